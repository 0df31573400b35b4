"""Helpers the task modules share: what a config will hold, keeping only a config's fields, and applying a
task's generated ``TUNED`` values (:mod:`soppi_gym.envs.defaults.block`) per planner."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from soppi_gym.core import MPPIConfig, PosteriorSOPPIConfig, SOPPIConfig, SteinMPCConfig, SVGMPPIConfig

__all__ = ["EXCLUSIVE_FIELDS", "PLANNER_NAMES", "only_fields", "overlay", "planner_name", "planner_values", "resolved",
           "task_values", "tuned_keys"]

PLANNER_NAMES: dict[type, str] = {MPPIConfig: "mppi", SOPPIConfig: "soppi", PosteriorSOPPIConfig: "posterior_soppi",
                                  SteinMPCConfig: "stein_mpc", SVGMPPIConfig: "svg_mppi"}
"""Each planner config class and its planner's name (the agent's ``AGENTS`` name), the keys of ``TUNED``."""

EXCLUSIVE_FIELDS: tuple[tuple[str, str], ...] = (("noise_sigma", "sigma_fraction"), ("temperature", "target_ess"))
"""Pairs of fields a config refuses together: a fixed σ or σ as a fraction of the action box; a fixed λ or
an adaptive λ with a target ESS. Setting one of a pair displaces the other where values are layered."""


def resolved(config_class: type, given: Mapping[str, Any], name: str) -> Any:
    """The value the field ``name`` of a ``config_class`` built from ``given`` will hold: the user's keyword,
    else the field's default (None when the class has no such field)."""
    if name in given:
        return given[name]
    for f in dataclasses.fields(config_class):
        if f.name == name:
            return f.default if f.default is not dataclasses.MISSING else None
    return None


def only_fields(config_class: type, values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` restricted to the fields of ``config_class`` (a task's table may name fields of other planners)."""
    names = {f.name for f in dataclasses.fields(config_class)}
    return {k: v for k, v in values.items() if k in names}


def overlay(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated with ``top``, where a non-null field of ``top`` displaces its partner in
    :data:`EXCLUSIVE_FIELDS` from ``base`` (a tuned ``sigma_fraction`` replaces the task's fixed ``noise_sigma``)."""
    merged = dict(base)
    for a, b in EXCLUSIVE_FIELDS:
        for field, partner in ((a, b), (b, a)):
            if top.get(field) is not None and partner not in top:
                merged.pop(partner, None)
    merged.update(top)
    return merged


def planner_name(config_class: type) -> str | None:
    """The planner name of a config class (or of the nearest class it derives from) in :data:`PLANNER_NAMES`."""
    for cls in getattr(config_class, "__mro__", ()):
        if cls in PLANNER_NAMES:
            return PLANNER_NAMES[cls]
    return None


def planner_values(config_class: type, every_planner: Mapping[str, Any],
                   per_planner: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """A task's table for a config of ``config_class``: ``every_planner`` with the entry of ``per_planner`` for
    this class's :func:`planner_name` laid over it. A planner's own values reach that planner only: SOPPI's
    ε (``svgd_step_size``, a step in action units) is not Posterior SOPPI's ε (a multiple of σ²), although the
    two configs share the field's name."""
    return {**every_planner, **per_planner.get(planner_name(config_class) or "", {})}


def tuned_keys(config_class: type, given: Mapping[str, Any]) -> list[str]:
    """The keys of ``TUNED`` that apply to a config of ``config_class`` built from ``given``, most specific
    first: the planner name, plus ``_autograd`` when the config's ``grad_mode`` is ``"autograd"`` (the
    gradient baselines' other mode is another planner in effect), and first of all that key plus ``_noisy``
    when it has a nonzero ``gradient_noise_std`` (a noisy variant falls back on its noiseless values)."""
    name = planner_name(config_class)
    if name is None:
        return []
    if resolved(config_class, given, "grad_mode") == "autograd":
        name += "_autograd"
    noise = resolved(config_class, given, "gradient_noise_std")
    return [f"{name}_noisy", name] if noise else [name]


def task_values(config_class: type, given: Mapping[str, Any], values: Mapping[str, Any],
                tuned: Mapping[str, Mapping[str, Any]] | None = None,
                per_planner: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """A task's values for a config of ``config_class`` given the user's keywords ``given``: ``values`` (the
    task's table for every planner) with this planner's own entry of ``per_planner`` (:func:`planner_values`),
    overlaid with the first entry of ``tuned`` (the module's generated ``TUNED``) among
    :func:`tuned_keys`; a field the user gives displaces its partner in :data:`EXCLUSIVE_FIELDS` (the user's
    ``noise_sigma`` drops a tuned ``sigma_fraction``, the user's ``temperature`` a tuned ``target_ess``, and
    conversely); restricted to the class's fields."""
    merged = planner_values(config_class, values, per_planner or {})
    for key in tuned_keys(config_class, given):
        if tuned and key in tuned:
            merged = overlay(merged, tuned[key])
            break
    for a, b in EXCLUSIVE_FIELDS:
        for field, partner in ((a, b), (b, a)):
            if given.get(field) is not None and partner not in given:
                merged.pop(partner, None)
    return only_fields(config_class, merged)
