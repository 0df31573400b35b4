"""The algorithms: pure torch, no Gymnasium or MuJoCo.

One module per planner, its config beside it: :mod:`~soppi_gym.core.mppi` (MPPI), :mod:`~soppi_gym.core.soppi`
(SOPPI, Algorithm 1, derived from MPPI), :mod:`~soppi_gym.core.posterior_soppi` (Posterior SOPPI, an extension:
SVGD on the MPPI posterior of whole sequences), :mod:`~soppi_gym.core.stein_mpc` and :mod:`~soppi_gym.core.svg_mppi`
(the baselines). :mod:`~soppi_gym.core.planner` is the contract they share, :mod:`~soppi_gym.core.types` the
protocols, base configs and plan state, :mod:`~soppi_gym.core.compiled` the ``compile=True`` execution; the
shared maths are free functions (sampling, weighting, kernels, rollout, gradients, optim).
"""

from soppi_gym.core.gradients import AutogradGradient
from soppi_gym.core.kernels import median_bandwidth, pairwise_sq_distances, rbf_kernel, svgd_direction
from soppi_gym.core.mppi import MPPIConfig, MPPIPlanner
from soppi_gym.core.planner import Planner, check_plan_state
from soppi_gym.core.posterior_soppi import PosteriorSOPPIConfig, PosteriorSOPPIPlanner
from soppi_gym.core.rollout import rollout_costs, rollout_states
from soppi_gym.core.sampling import clamp_actions, clamp_or_keep, sample_noise, shift_plan
from soppi_gym.core.soppi import SOPPIConfig, SOPPIPlanner
from soppi_gym.core.stein_mpc import SteinMPCConfig, SteinMPCPlanner
from soppi_gym.core.svg_mppi import SVGMPPIConfig, SVGMPPIPlanner
from soppi_gym.core.types import (
    DEFAULT_SIGMA_FRACTION,
    DEFAULT_TARGET_ESS,
    BaselineConfig,
    Cost,
    Dynamics,
    GradientSource,
    PlanDiagnostics,
    PlannerConfig,
    PlanState,
    UpdateRule,
)
from soppi_gym.core.weighting import (
    adaptive_temperature,
    effective_sample_size,
    mppi_update,
    mppi_weights,
    weighted_update,
)

__all__ = [
    "DEFAULT_SIGMA_FRACTION",
    "DEFAULT_TARGET_ESS",
    "AutogradGradient",
    "BaselineConfig",
    "Cost",
    "Dynamics",
    "GradientSource",
    "MPPIConfig",
    "MPPIPlanner",
    "PlanDiagnostics",
    "PlanState",
    "Planner",
    "PlannerConfig",
    "PosteriorSOPPIConfig",
    "PosteriorSOPPIPlanner",
    "SOPPIConfig",
    "SOPPIPlanner",
    "SVGMPPIConfig",
    "SVGMPPIPlanner",
    "SteinMPCConfig",
    "SteinMPCPlanner",
    "UpdateRule",
    "adaptive_temperature",
    "check_plan_state",
    "clamp_actions",
    "clamp_or_keep",
    "effective_sample_size",
    "median_bandwidth",
    "mppi_update",
    "mppi_weights",
    "pairwise_sq_distances",
    "rbf_kernel",
    "rollout_costs",
    "rollout_states",
    "sample_noise",
    "shift_plan",
    "svgd_direction",
    "weighted_update",
]
