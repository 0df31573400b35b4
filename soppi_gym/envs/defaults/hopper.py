"""Planner values of Gymnasium's ``Hopper-v5`` (MuJoCo rollouts, the shipped locomotion cost): an untuned
starting point, no experiment or report uses them yet."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from soppi_gym.envs.defaults.common import task_values

__all__ = ["EVERY_PLANNER", "SOPPI", "TUNED", "TUNING", "hyperparameters"]

EVERY_PLANNER: dict[str, Any] = {"num_samples": 256, "horizon": 50, "noise_sigma": 0.5, "temperature": 1.0}
"""K = 256 and H = 50 as the walker (see :mod:`soppi_gym.envs.defaults.walker2d`); σ = 0.5 and λ = 1 chosen
by hand, not swept."""

SOPPI: dict[str, Any] = {"svgd_step_size": 0.014}
"""SOPPI's ε from the cart-pole's ε/σ² (0.5 / 3² × 0.5² ≈ 0.014; see
:data:`soppi_gym.envs.defaults.inverted_pendulum.SOPPI`), not swept."""


# BEGIN tuned by python -m soppi_gym.tune (generated: rerun it with write=true; edits here are lost)
TUNED: dict[str, dict[str, Any]] = {}
"""Values found by ``python -m soppi_gym.tune … write=true``, per planner key (``mppi``, ``soppi``, ...,
``…_autograd``, ``…_noisy``), laid over the values above; how each was found is in :data:`TUNING`."""

TUNING: dict[str, dict[str, Any]] = {}
"""How each entry of :data:`TUNED` was found: its budget (``trials`` × the tuning ``seeds`` × ``episode_steps``),
the objective, its best value, the search space, the command and the code version. Compare planners only
at the same budget."""
# END tuned


def hyperparameters(config_class: type, given: Mapping[str, Any]) -> dict[str, Any]:
    """The hopper's values for a config of ``config_class``, with the generated :data:`TUNED` laid over them
    per planner (the user's keywords ``given`` override both)."""
    return task_values(config_class, given, EVERY_PLANNER, TUNED, per_planner={"soppi": SOPPI})
