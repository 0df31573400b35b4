"""Tuned planner values of Gymnasium's ``InvertedPendulum-v5`` (MuJoCo rollouts, the shipped cost)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from soppi_gym.envs.defaults.common import task_values

__all__ = ["EVERY_PLANNER", "SOPPI", "TUNED", "TUNING", "hyperparameters"]

EVERY_PLANNER: dict[str, Any] = {"num_samples": 256, "horizon": 30, "noise_sigma": 0.3, "temperature": 0.1}
"""K = 256, H = 30 (0.6 s). σ and λ: MPPI's best of a 3 × 3 grid (σ ∈ {0.3, 0.5, 0.8}, λ ∈ {0.03, 0.1, 0.3},
seeds 0-1, 1000 steps); every σ = 0.3 setting kept the pole up, no σ ≥ 0.5 did on both seeds. The values of
``results/mujoco_pendulum/report.md`` (``+experiment=mujoco_pendulum``)."""

SOPPI: dict[str, Any] = {"svgd_step_size": 0.005}
"""SOPPI's ε keeps the cart-pole's ε/σ² (0.5 / 3²): the repulsive move ε·|∇k| scales as ε/σ (bandwidth ∝ σ²),
so a move that is a fixed fraction of σ needs ε ∝ σ² (not tuned on the pendulum itself)."""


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
    """The pendulum's tuned values for a config of ``config_class``, with the generated :data:`TUNED` laid
    over them per planner (the user's keywords ``given`` override both)."""
    return task_values(config_class, given, EVERY_PLANNER, TUNED, per_planner={"soppi": SOPPI})
