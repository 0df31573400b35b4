"""Tuned planner values of the walker task: ``Walker2d-v5`` and ``soppi_gym/Walker2dStairs-v0`` (the same
values on both terrains; the stairs are unseen, nothing was tuned on them)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from soppi_gym.envs.defaults.common import task_values

__all__ = ["EVERY_PLANNER", "POSTERIOR_SOPPI", "SOPPI", "TUNED", "TUNING", "hyperparameters"]

EVERY_PLANNER: dict[str, Any] = {"num_samples": 256, "horizon": 50, "noise_sigma": 0.3, "temperature": 1.0}
"""H = 50 as in the paper; K reduced from its 1000 for 2 CPU cores (``+experiment=paper_walker`` sets the
paper's K = 1000, ``results/paper_walker/run.sh`` ran K = 64). σ tuned with ``+experiment=tune_walker``
(MPPI, K = 64, seed 100, 300 steps; every setting walked all 300 steps, so the distance decided):
σ ∈ {0.2, 0.3, 0.5} → 3.66, 3.91, 3.79 m. λ = 1 (not in the sweep; ``results/paper_walker/comparison.md``)."""

SOPPI: dict[str, Any] = {"svgd_step_size": 0.1}
"""SOPPI's ε tuned the same way at σ = 0.3: ε ∈ {0.1, 0.5, 2} → 3.79, 2.74, 2.00 m (SVGD moves of ~0.005,
0.03, 0.1 per step)."""


POSTERIOR_SOPPI: dict[str, Any] = {"svgd_step_size": 0.3}
"""Posterior SOPPI's ε (an extension; a multiple of σ², not SOPPI's step) with the same budget, at σ = 0.3:
ε ∈ {0.1, 0.3, 1.0} → 3.16, 4.88, 4.57 m (``bash results/walker_10s/run.sh tune``). 0.3 is its config default."""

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
    """The walker's tuned values for a config of ``config_class``, with the generated :data:`TUNED` laid
    over them per planner (the user's keywords ``given`` override both)."""
    per_planner = {"soppi": SOPPI, "posterior_soppi": POSTERIOR_SOPPI}
    return task_values(config_class, given, EVERY_PLANNER, TUNED, per_planner=per_planner)
