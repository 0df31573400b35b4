"""SB3-compatible planning agents."""

from soppi_gym.agents.base import MPCAgent
from soppi_gym.agents.mpc import (
    AGENTS,
    MPPIAgent,
    PosteriorSOPPIAgent,
    SOPPIAgent,
    SteinMPCAgent,
    SVGMPPIAgent,
    load_agent,
    make_agent,
)
from soppi_gym.agents.sb3 import SB3Agent

__all__ = ["AGENTS", "MPCAgent", "MPPIAgent", "PosteriorSOPPIAgent", "SB3Agent", "SOPPIAgent", "SVGMPPIAgent",
           "SteinMPCAgent", "load_agent", "make_agent"]
