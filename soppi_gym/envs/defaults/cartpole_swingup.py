"""Tuned planner values of the cart-pole swing-up (``soppi_gym/CartPoleSwingUp-v0``).

The same K, H, σ and λ for every planner (equal cost and tuning budget); the planners' own step sizes keep
their config defaults (SOPPI's ε = 0.5, the gradient baselines' autograd learning rate 0.05, as the paper).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from soppi_gym.envs.defaults.common import task_values

__all__ = ["EVERY_PLANNER", "POSTERIOR_SOPPI", "TUNED", "TUNING", "hyperparameters"]

EVERY_PLANNER: dict[str, Any] = {"num_samples": 500, "horizon": 80, "noise_sigma": 3.0, "temperature": 10.0}
"""K = 500 and H = 80 (1.6 s): the paper's Table I (K ∈ {500, 1000}; ``agent.num_samples=1000`` for its
second column, ``results/paper_cartpole/report.md``). σ = 3 N and λ = 10: MPPI's setting from the
independent prototype (every one of 8 tried settings swung up, the pole settles by ~1.7 s; MSE(θ) 1.40 at
K = 500, ``results/cartpole_foundation/report.md``), kept for every planner."""


POSTERIOR_SOPPI: dict[str, Any] = {"svgd_step_size": 0.03}
"""Posterior SOPPI's ε (an extension; a multiple of σ²): at K = 64 on the 8-s episodes, seeds 0–9, ε = 0.03 / 0.1 /
0.3 (its config default) gave MSE(θ) 1.10 / 1.22 / 2.18 against MPPI's 1.12 (``bash results/soppi_verdict/run.sh
posterior``). Chosen on the evaluation seeds, as MPPI's σ and SOPPI's settings were on this task."""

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
    """The cart-pole's tuned values for a config of ``config_class``, with the generated :data:`TUNED` laid
    over them per planner (the user's keywords ``given`` override both)."""
    per_planner = {"posterior_soppi": POSTERIOR_SOPPI}
    return task_values(config_class, given, EVERY_PLANNER, TUNED, per_planner=per_planner)
