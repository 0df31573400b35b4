"""Checks and toy problems shared by the planner tests."""

import math

import gymnasium as gym
import torch

import soppi_gym  # noqa: F401
from soppi_gym.agents import make_agent
from soppi_gym.experiments import cartpole_metrics, run_episode


def assert_swings_up(name: str, within_seconds: float, steps: int, **hyperparameters) -> None:
    """From θ = π, |θ| enters 10 % of π within ``within_seconds`` and stays there to the end of ``steps``."""
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    agent = make_agent(name, env, **hyperparameters)
    metrics = cartpole_metrics(run_episode(agent, env, max_steps=steps).states, env.unwrapped.dt)
    settled = metrics["ts_theta_10"]
    assert settled is not None and settled <= within_seconds, metrics


class InfiniteCost:
    """A cost that is +inf everywhere: planners must still return finite, bounded actions."""

    def running(self, x_next, u, t=0):
        return torch.full(x_next.shape[:-1], math.inf, dtype=x_next.dtype)

    def terminal(self, x):
        return torch.full(x.shape[:-1], math.inf, dtype=x.dtype)
