"""Each task's tuned planner hyperparameters, keyed by planner config: the one source of the values the
agent applies (Python) and the CLI resolves (``python -m soppi_gym``, whose agent configs keep ``null``
for "the task's tuned value or the planner's default").

One module per task; each has ``hyperparameters(config_class, given) -> dict``: the tuned values for a
config of ``config_class`` (a :class:`~soppi_gym.core.PlannerConfig` subclass) given the user's explicit
keywords ``given`` (so SVG-MPPI in ``grad_mode="autograd"`` gets its autograd-tuned values), restricted to
the class's fields. The user's keywords override the returned values; fields neither sets keep the
config's defaults. Every value's docstring says where it came from (a report under ``results/`` or a
tuning sweep ``+experiment=tune_*``). These modules import only :mod:`soppi_gym.core`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Any

from soppi_gym.envs.defaults import (
    cartpole_swingup,
    hopper,
    inverted_pendulum,
    panda_push,
    point_mass_obstacle,
    walker2d,
)

__all__ = ["TASK_DEFAULTS", "TASK_MODULES", "TaskDefaults", "no_defaults", "task_defaults", "task_tuning"]

TaskDefaults = Callable[[type, Mapping[str, Any]], dict[str, Any]]
"""``hyperparameters(config_class, given) -> {field: value}``: a task's tuned values for a planner config."""


def no_defaults(config_class: type, given: Mapping[str, Any]) -> dict[str, Any]:
    """The defaults of a task nobody tuned: none (the planner's config defaults apply)."""
    return {}


TASK_DEFAULTS: dict[str, TaskDefaults] = {
    "CartPoleSwingUp": cartpole_swingup.hyperparameters,
    "InvertedPendulum": inverted_pendulum.hyperparameters,
    "Hopper": hopper.hyperparameters,
    "Walker2d": walker2d.hyperparameters,
    "Walker2dStairs": walker2d.hyperparameters,
    "PandaPush": panda_push.hyperparameters,
    "PointMassObstacle": point_mass_obstacle.hyperparameters,
    "PointMassGap": point_mass_obstacle.hyperparameters,
}
"""The tasks' defaults by registered env name without namespace and version (``"Walker2d"`` for
``Walker2d-v5``, ``"PandaPush"`` for ``soppi_gym/PandaPush-v0``)."""


TASK_MODULES: dict[str, ModuleType] = {
    "CartPoleSwingUp": cartpole_swingup,
    "InvertedPendulum": inverted_pendulum,
    "Hopper": hopper,
    "Walker2d": walker2d,
    "Walker2dStairs": walker2d,
    "PandaPush": panda_push,
    "PointMassObstacle": point_mass_obstacle,
    "PointMassGap": point_mass_obstacle,
}
"""The module that holds each task's values (the same names as :data:`TASK_DEFAULTS`)."""


def task_tuning(name: str | None) -> dict[str, dict[str, Any]]:
    """How the values of the env named ``name`` were tuned by ``python -m soppi_gym.tune … write=true``: its
    module's ``TUNING`` (per planner key: budget, seeds, objective, command), or ``{}`` (no such tuning)."""
    module = TASK_MODULES.get(name or "")
    return dict(getattr(module, "TUNING", {}) or {}) if module is not None else {}


def task_defaults(name: str | None) -> TaskDefaults:
    """The defaults of the env named ``name`` (see :data:`TASK_DEFAULTS`); :func:`no_defaults` for others."""
    return TASK_DEFAULTS.get(name or "", no_defaults)
