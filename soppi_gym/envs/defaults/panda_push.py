"""Tuned planner values of the pushing task (``soppi_gym/PandaPush-v0``, planned on the shipped learned
push model). Tuned with ``+experiment=tune_push`` (seeds 100-103, 20 pushes, mean end distance error in mm;
the commands are in ``results/paper_push/run.sh``, the reading in ``results/paper_push/report.md``).

Stein MPC keeps its config default: in ``grad_mode="autograd"`` its learning rate 0.05 was the best of
0.01 / 0.05 / 0.2 (4.7 / 4.3 / 5.4 mm).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from soppi_gym.core import SVGMPPIConfig
from soppi_gym.envs.defaults.common import resolved, task_values

__all__ = ["EVERY_PLANNER", "POSTERIOR_SOPPI", "SOPPI", "SVG_MPPI_AUTOGRAD", "TUNED", "TUNING", "hyperparameters"]

EVERY_PLANNER: dict[str, Any] = {
    "num_samples": 1000, "horizon": 10, "noise_sigma": (0.3, 0.3, 0.2), "temperature": 0.01,
}
"""The paper's K = 1000 and H = 10 pushes; σ per action dim ``(p, φ, ℓ)`` and λ tuned on MPPI (end distance
error at λ = 0.01 / 0.1 / 1: σ = (0.15, 0.15, 0.1) 25.4 / 24.5 / 27.2; σ = (0.3, 0.3, 0.2) 10.2 / 11.5 / 10.8;
σ = (0.5, 0.5, 0.3) 11.3 / 16.1 / 23.0), kept for every planner."""

SOPPI: dict[str, Any] = {"svgd_step_size": 0.1}
"""SOPPI's ε: 0.01 / 0.1 / 1 gave 10.1 / 8.7 / 12.4 mm."""

POSTERIOR_SOPPI: dict[str, Any] = {"svgd_step_size": 0.03}
"""Posterior SOPPI's ε (an extension; a multiple of σ², not SOPPI's step) with SOPPI's budget on the same tuning
seeds: 0.03 / 0.1 / 0.3 gave 7.0 / 9.6 / 7.6 mm (``bash results/soppi_verdict/run.sh posterior``)."""

SVG_MPPI_AUTOGRAD: dict[str, Any] = {"guide_step_size": 0.2}
"""SVG-MPPI's guide learning rate in ``grad_mode="autograd"`` (also with gradient noise): 0.01 / 0.05 (its
config default) / 0.2 gave 8.5 / 5.4 / 3.6 mm. The score mode keeps its default σ_g²/2 (not tuned)."""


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
    """The pushing task's tuned values for a config of ``config_class``, given the user's keywords ``given``
    (which override them): SVG-MPPI gets its autograd-tuned guide step only when ``given`` (or its config
    default) puts it in ``grad_mode="autograd"``; the generated :data:`TUNED` is laid over them per planner."""
    values = dict(EVERY_PLANNER)
    if issubclass(config_class, SVGMPPIConfig) and resolved(config_class, given, "grad_mode") == "autograd":
        values.update(SVG_MPPI_AUTOGRAD)
    return task_values(config_class, given, values, TUNED,
                       per_planner={"soppi": SOPPI, "posterior_soppi": POSTERIOR_SOPPI})
