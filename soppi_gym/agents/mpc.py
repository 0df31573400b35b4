"""The concrete agents: each is the :class:`MPCAgent` shell around one planner, plus a name registry."""

from __future__ import annotations

from typing import Any

from soppi_gym.agents.base import MPCAgent
from soppi_gym.agents.saving import SavedAgentError, read_agent_file
from soppi_gym.core import (
    MPPIConfig,
    MPPIPlanner,
    PosteriorSOPPIConfig,
    PosteriorSOPPIPlanner,
    SOPPIConfig,
    SOPPIPlanner,
    SteinMPCConfig,
    SteinMPCPlanner,
    SVGMPPIConfig,
    SVGMPPIPlanner,
)

__all__ = ["AGENTS", "MPPIAgent", "PosteriorSOPPIAgent", "SOPPIAgent", "SVGMPPIAgent", "SteinMPCAgent", "load_agent",
           "make_agent"]


class MPPIAgent(MPCAgent):
    """MPPI as an SB3-style agent: ``MPPIAgent(env, num_samples=500, horizon=80, seed=0)``.

    Keywords are the fields of :class:`~soppi_gym.core.MPPIConfig`; see :class:`MPCAgent`.
    """

    config_class = MPPIConfig
    planner_class = MPPIPlanner


class SOPPIAgent(MPCAgent):
    """SOPPI as an SB3-style agent: ``SOPPIAgent(env, num_samples=500, horizon=80, svgd_steps=1)``.

    Keywords are the fields of :class:`~soppi_gym.core.SOPPIConfig`; pass
    ``planner_kwargs={"gradient_source": source}`` for a gradient source other than autograd.
    """

    config_class = SOPPIConfig
    planner_class = SOPPIPlanner


class PosteriorSOPPIAgent(MPCAgent):
    """Posterior SOPPI, **an extension** (not the paper's SOPPI, which stays :class:`SOPPIAgent`), as an
    SB3-style agent: ``PosteriorSOPPIAgent(env, svgd_steps=1, svgd_step_size=0.3)``.

    MPPI whose K sampled sequences are moved by M SVGD iterations towards the MPPI posterior of each
    sequence, every timestep at once (:mod:`soppi_gym.core.posterior_soppi`). Keywords are the fields of
    :class:`~soppi_gym.core.PosteriorSOPPIConfig`; a MuJoCo env takes ``gradient_model="finite_difference"``
    (the default for a non-differentiable model) or ``"learned"``, as SOPPI.
    """

    config_class = PosteriorSOPPIConfig
    planner_class = PosteriorSOPPIPlanner


class SteinMPCAgent(MPCAgent):
    """Stein MPC (Lambert et al. 2020) as an SB3-style agent: ``SteinMPCAgent(env, grad_mode="score")``.

    Keywords are the fields of :class:`~soppi_gym.core.SteinMPCConfig`.
    """

    config_class = SteinMPCConfig
    planner_class = SteinMPCPlanner


class SVGMPPIAgent(MPCAgent):
    """SVG-MPPI (Honda et al. 2024) as an SB3-style agent: ``SVGMPPIAgent(env, grad_mode="score")``.

    Keywords are the fields of :class:`~soppi_gym.core.SVGMPPIConfig`.
    """

    config_class = SVGMPPIConfig
    planner_class = SVGMPPIPlanner


AGENTS: dict[str, type[MPCAgent]] = {
    "mppi": MPPIAgent,
    "soppi": SOPPIAgent,
    "posterior_soppi": PosteriorSOPPIAgent,
    "stein_mpc": SteinMPCAgent,
    "svg_mppi": SVGMPPIAgent,
}
"""Agents by registry name (the same names as the Hydra ``agent=`` group)."""


def make_agent(name: str, env: Any = None, **kwargs: Any) -> MPCAgent:
    """Build the agent registered as ``name`` (``"mppi"``, ``"soppi"``) with the given keywords."""
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; expected one of {sorted(AGENTS)}")
    return AGENTS[name](env, **kwargs)


def load_agent(path: Any, env: Any = None, **kwargs: Any) -> MPCAgent:
    """The agent saved in ``path`` (by :meth:`MPCAgent.save`), loaded with the class the file names (one of
    :data:`AGENTS`): ``load_agent("soppi_cartpole.zip", env=env)``; ``kwargs`` as :meth:`MPCAgent.load`.

    Raises:
        ValueError: naming the file, as :meth:`MPCAgent.load`, or when it names no agent class of :data:`AGENTS`.
    """
    saved = read_agent_file(path)
    name = saved.description["agent_class"]
    classes = {cls.__name__: cls for cls in AGENTS.values()}
    if name not in classes:
        raise SavedAgentError(f"saved agent {str(saved.path)!r} is a {name}, not one of {sorted(classes)}: load it "
                              f"with its own class ({name}.load)")
    return classes[name].load(saved.path, env, **kwargs)
