"""Planner values of the point-mass obstacle tasks (``soppi_gym/PointMassObstacle-v0`` and
``soppi_gym/PointMassGap-v0``).

K, H and λ are **hand-set** (the same for every planner), and SOPPI's step size comes from a hand scan on tuning
seeds. **σ is tuned** per planner with ``python -m soppi_gym.tune``: a grid over ``sigma_fraction`` at K = 32
on 8 tuning seeds, objective ``success`` (the commands and the grid are in ``results/point_mass_obstacle/``,
each planner's record in ``results/point_mass_obstacle/tune/``). Every planner's best was the same σ, so it
stands in the table below; the generated block stays empty. Both variants share this module: the gap uses the
values found on the single obstacle. The other planners' own step sizes keep their config defaults.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from soppi_gym.envs.defaults.common import task_values

__all__ = ["EVERY_PLANNER", "POSTERIOR_SOPPI", "SOPPI", "TUNED", "TUNING", "hyperparameters"]

EVERY_PLANNER: dict[str, Any] = {"num_samples": 64, "horizon": 20, "noise_sigma": 1.0, "temperature": 1.0}
"""K = 64 and H = 20 (2 s, the time to get round the obstacle) and λ = 1 (in cost units), set by hand on MPPI.
σ = 1.0, the whole half-range of the [−1, 1] action box: tuned for each planner (``sigma_fraction`` over
0.1 / 0.2 / 0.35 / 0.5 / 0.7 / 1.0 / 1.4 at K = 32, seeds 100–107; success in 8 of 8 episodes at 1.0 for MPPI,
SOPPI, Stein MPC and SVG-MPPI alike, 7 of 8 or fewer at σ ≤ 0.7; ties went to the smaller σ). The hand-set
σ = 0.5 it replaces is the first comparison's (``results/point_mass_obstacle/README.md``)."""

SOPPI: dict[str, Any] = {"svgd_step_size": 0.03}
"""SOPPI's ε (its config default is 0.5): at K = 32 and σ = 0.5 on seeds 100–107, ε = 0.01 / 0.03 / 0.1 / 0.5
reached the goal without collision in 7 / 7 / 7 / 3 of 8 episodes on the single obstacle and 7 / 7 / 4 / 0 in
the gap (MPPI: 7 and 7). The barrier's gradient is steep (2000 per metre): at ε = 0.5 the one-step score brakes
the point mass instead of steering it round (its collided episodes: mean ux −0.25 to −0.61 and mean |uy|
0.5–0.8, against +0.1 and 0.95 in MPPI's one)."""


POSTERIOR_SOPPI: dict[str, Any] = {"svgd_step_size": 0.03, "noise_sigma": 0.35}
"""Posterior SOPPI (an extension) with the budget SOPPI had. Its ε (a multiple of σ², not SOPPI's step) first, as
SOPPI's was: at K = 32 and σ = 0.5 on seeds 100–107, ε = 0.03 / 0.1 / 0.3 / 1.0 (its config default 0.3) reached
the goal without collision in 8 / 8 / 7 / 3 of 8 episodes on the single obstacle and 8 / 3 / 3 / 1 in the gap.
Then its σ on the same grid as every planner's (``sigma_fraction`` 0.1 … 1.4 at K = 32, seeds 100–107, objective
``success``, ties to the smaller σ): 8 of 8 from σ = 0.35 to 1.0 on the obstacle (0 / 1 / 8 / 8 / 8 / 8 / 2), so
σ = 0.35, where MPPI succeeded 2 of 8 (``results/point_mass_obstacle/run.sh``, steps 2–3;
``results/point_mass_obstacle/tune/posterior_soppi.json``)."""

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
    """The point-mass tasks' values for a config of ``config_class``, with the generated :data:`TUNED` laid
    over them per planner (the user's keywords ``given`` override both)."""
    per_planner = {"soppi": SOPPI, "posterior_soppi": POSTERIOR_SOPPI}
    return task_values(config_class, given, EVERY_PLANNER, TUNED, per_planner=per_planner)
