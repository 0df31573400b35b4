"""soppi_gym: sampling-based MPC (MPPI, SOPPI, Stein MPC, SVG-MPPI) as Stable-Baselines3-style agents
for Gymnasium envs, and a Hydra experiments app (``python -m soppi_gym``).

Importing the package registers its envs (``soppi_gym/CartPoleSwingUp-v0``).
"""

from soppi_gym import envs  # noqa: F401  (registers the envs)
from soppi_gym.agents import (
    AGENTS,
    MPCAgent,
    MPPIAgent,
    SB3Agent,
    SOPPIAgent,
    SteinMPCAgent,
    SVGMPPIAgent,
    make_agent,
)
from soppi_gym.core import MPPIConfig, SOPPIConfig
from soppi_gym.envs import CartPoleSwingUpEnv, PlanningTask

__all__ = [
    "AGENTS",
    "CartPoleSwingUpEnv",
    "MPCAgent",
    "MPPIAgent",
    "MPPIConfig",
    "PlanningTask",
    "SB3Agent",
    "SOPPIAgent",
    "SOPPIConfig",
    "SVGMPPIAgent",
    "SteinMPCAgent",
    "make_agent",
]
__version__ = "0.1.0"
