"""soppi_gym: sampling-based MPC (MPPI, SOPPI, Stein MPC, SVG-MPPI) as Stable-Baselines3-style agents
for Gymnasium envs, and a Hydra experiments app (``python -m soppi_gym``).

Importing the package registers its envs (``soppi_gym/CartPoleSwingUp-v0``). Any Gymnasium MuJoCo env is
plannable as it comes: ``SOPPIAgent(gym.make("Hopper-v5"), gradient_model="finite_difference")``.
"""

from soppi_gym import costs, envs  # noqa: F401  (envs: registers the envs)
from soppi_gym.agents import (
    AGENTS,
    MPCAgent,
    MPPIAgent,
    PosteriorSOPPIAgent,
    SB3Agent,
    SOPPIAgent,
    SteinMPCAgent,
    SVGMPPIAgent,
    load_agent,
    make_agent,
)
from soppi_gym.core import MPPIConfig, PosteriorSOPPIConfig, SOPPIConfig
from soppi_gym.envs import CartPoleSwingUpEnv, PlanningTask
from soppi_gym.envs.wrappers import MujocoSimulator, PlannableEnv, make_plannable
from soppi_gym.experiments.runner import evaluate_agent

__all__ = [
    "AGENTS",
    "CartPoleSwingUpEnv",
    "MPCAgent",
    "MPPIAgent",
    "MPPIConfig",
    "MujocoSimulator",
    "PlannableEnv",
    "PlanningTask",
    "PosteriorSOPPIAgent",
    "PosteriorSOPPIConfig",
    "SB3Agent",
    "SOPPIAgent",
    "SOPPIConfig",
    "SVGMPPIAgent",
    "SteinMPCAgent",
    "costs",
    "evaluate_agent",
    "load_agent",
    "make_agent",
    "make_plannable",
]
__version__ = "0.1.0"
