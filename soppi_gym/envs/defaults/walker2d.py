"""Tuned planner values of the walker task: ``Walker2d-v5`` and ``soppi_gym/Walker2dStairs-v0`` (the same
values on both terrains; the stairs are unseen, nothing was tuned on them)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from soppi_gym.envs.defaults.common import only_fields

__all__ = ["EVERY_PLANNER", "SOPPI", "hyperparameters"]

EVERY_PLANNER: dict[str, Any] = {"num_samples": 256, "horizon": 50, "noise_sigma": 0.3, "temperature": 1.0}
"""H = 50 as in the paper; K reduced from its 1000 for 2 CPU cores (``+experiment=paper_walker`` sets the
paper's K = 1000, ``results/paper_walker/run.sh`` ran K = 64). σ tuned with ``+experiment=tune_walker``
(MPPI, K = 64, seed 100, 300 steps; every setting walked all 300 steps, so the distance decided):
σ ∈ {0.2, 0.3, 0.5} → 3.66, 3.91, 3.79 m. λ = 1 (not in the sweep; ``results/paper_walker/comparison.md``)."""

SOPPI: dict[str, Any] = {"svgd_step_size": 0.1}
"""SOPPI's ε tuned the same way at σ = 0.3: ε ∈ {0.1, 0.5, 2} → 3.79, 2.74, 2.00 m (SVGD moves of ~0.005,
0.03, 0.1 per step)."""


def hyperparameters(config_class: type, given: Mapping[str, Any]) -> dict[str, Any]:
    """The walker's tuned values for a config of ``config_class`` (the user's keywords ``given`` override
    them; none of the values depends on them)."""
    return only_fields(config_class, {**EVERY_PLANNER, **SOPPI})
