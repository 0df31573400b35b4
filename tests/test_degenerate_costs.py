"""A cost that does not depend on the state or the action has a zero gradient: every gradient-using planner
plans with it (old code: SOPPI raised autograd's "element 0 of tensors does not require grad")."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import soppi_gym  # noqa: F401  (registers the envs)
from soppi_gym import SOPPIAgent, SteinMPCAgent, SVGMPPIAgent


def _constant_cost(x_next, u):
    return torch.zeros(x_next.shape[:-1], dtype=x_next.dtype)


@pytest.mark.parametrize("env_id", ["soppi_gym/CartPoleSwingUp-v0", "InvertedPendulum-v5"])
def test_soppi_plans_with_a_constant_cost(env_id):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    agent = SOPPIAgent(env, cost=_constant_cost, num_samples=8, horizon=3, noise_sigma=1.0, temperature=1.0)
    action, _ = agent.predict(obs)
    assert np.all(np.isfinite(action)) and env.action_space.contains(action)
    env.close()


@pytest.mark.parametrize("agent_class", [SteinMPCAgent, SVGMPPIAgent])
def test_gradient_baselines_plan_with_a_constant_cost(agent_class):
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    obs, _ = env.reset(seed=0)
    agent = agent_class(env, cost=_constant_cost, grad_mode="autograd", num_samples=8, horizon=3, noise_sigma=1.0,
                        temperature=1.0, **({"iterations": 2} if agent_class is SteinMPCAgent else
                                            {"guide_iterations": 2}))
    action, _ = agent.predict(obs)
    assert np.all(np.isfinite(action)) and env.action_space.contains(action)
