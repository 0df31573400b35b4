"""Planner values of Gymnasium's ``Hopper-v5`` (MuJoCo rollouts, the shipped locomotion cost): an untuned
starting point, no experiment or report uses them yet."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from soppi_gym.envs.defaults.common import only_fields

__all__ = ["EVERY_PLANNER", "SOPPI", "hyperparameters"]

EVERY_PLANNER: dict[str, Any] = {"num_samples": 256, "horizon": 50, "noise_sigma": 0.5, "temperature": 1.0}
"""K = 256 and H = 50 as the walker (see :mod:`soppi_gym.envs.defaults.walker2d`); σ = 0.5 and λ = 1 chosen
by hand, not swept."""

SOPPI: dict[str, Any] = {"svgd_step_size": 0.014}
"""SOPPI's ε from the cart-pole's ε/σ² (0.5 / 3² × 0.5² ≈ 0.014; see
:data:`soppi_gym.envs.defaults.inverted_pendulum.SOPPI`), not swept."""


def hyperparameters(config_class: type, given: Mapping[str, Any]) -> dict[str, Any]:
    """The hopper's values for a config of ``config_class`` (the user's keywords ``given`` override them;
    none of the values depends on them)."""
    return only_fields(config_class, {**EVERY_PLANNER, **SOPPI})
