"""Issue 19 (a step): the adaptive temperature, λ chosen each step so the weights' ESS is a fraction of K."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

import soppi_gym  # noqa: F401
from soppi_gym import MPPIAgent, SOPPIAgent
from soppi_gym.core import MPPIConfig, SOPPIConfig, adaptive_temperature, effective_sample_size, mppi_weights
from soppi_gym.core.weighting import MIN_TARGET_ESS, cost_spread

INF, NAN = float("inf"), float("nan")


@pytest.mark.parametrize("k", [3, 16, 256])
@pytest.mark.parametrize("target", [0.02, 0.05, 0.1, 0.5, 0.9, 1.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_search_reaches_the_target_ess_never_fewer_than_five_samples(k, target, seed):
    generator = torch.Generator().manual_seed(seed)
    for scale in (1e-8, 1e-2, 1.0, 1e3, 1e8):
        costs = scale * torch.randn(k, generator=generator, dtype=torch.float64).exp()
        lam = adaptive_temperature(costs, target)
        assert lam.ndim == 0 and lam.dtype == costs.dtype and 0 < lam.item() < math.inf
        ess = effective_sample_size(mppi_weights(costs, lam)).item()
        expected = min(max(target * k, min(MIN_TARGET_ESS, k)), k)
        assert ess == pytest.approx(expected, rel=2e-3, abs=1e-3)


def test_lambda_scales_with_the_costs_and_ignores_an_offset():
    costs = torch.rand(256, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    lam = adaptive_temperature(costs, 0.02)
    assert adaptive_temperature(1e6 * costs, 0.02).item() == pytest.approx(1e6 * lam.item(), rel=1e-6)
    assert adaptive_temperature(costs + 1e4, 0.02).item() == pytest.approx(lam.item(), rel=1e-6)


def test_cost_spread_is_finite_free_of_offsets_and_nan():
    assert cost_spread(torch.tensor([1.0, 3.0])).item() == pytest.approx(1.0)
    assert cost_spread(torch.tensor([1001.0, 1003.0])).item() == pytest.approx(1.0)
    assert cost_spread(torch.tensor([NAN, 1.0, 3.0, INF])).item() == pytest.approx(1.0)
    assert cost_spread(torch.tensor([-250.0])).item() == pytest.approx(250.0)  # one sequence: its magnitude
    assert cost_spread(torch.tensor([NAN, NAN])).item() == 1.0 and cost_spread(torch.zeros(3)).item() == 1.0


def test_effective_sample_size():
    assert effective_sample_size(torch.full((8,), 1 / 8)).item() == pytest.approx(8.0)
    assert effective_sample_size(torch.tensor([1.0, 0.0, 0.0])).item() == pytest.approx(1.0)
    assert effective_sample_size(torch.tensor([2.0, 2.0])).item() == pytest.approx(2.0)  # unnormalised


@pytest.mark.parametrize(
    "costs",
    [
        [1.0],  # K = 1
        [NAN],
        [3.0, 3.0, 3.0, 3.0],  # all equal
        [NAN, NAN, NAN],
        [INF, INF],
        [-INF, -INF, 1.0],
        [-INF, 0.0, 1.0, NAN],
        [NAN, 1.0, INF, 2.0, -1.0],
        [1e38, -1e38, 0.0, 3e38],
        [0.0, 1e-30, 2e-30],
    ],
)
@pytest.mark.parametrize("target", [1e-3, 0.1, 1.0])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_never_nan(costs, target, dtype):
    costs = torch.tensor(costs, dtype=dtype)
    lam = adaptive_temperature(costs, target)
    assert torch.isfinite(lam) and lam.item() > 0
    weights = mppi_weights(costs, lam)
    assert torch.isfinite(weights).all() and weights.sum().item() == pytest.approx(1.0, rel=1e-5)
    assert torch.isfinite(effective_sample_size(weights))


def test_bad_arguments_of_the_function():
    with pytest.raises(ValueError, match="target_ess_fraction"):
        adaptive_temperature(torch.zeros(3), 0.0)
    with pytest.raises(ValueError, match="temperature_range"):
        adaptive_temperature(torch.zeros(3), 0.5, temperature_range=(1.0, 0.1))


def _agent(agent_class=MPPIAgent, **kwargs):
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    return env, agent_class(env, num_samples=32, horizon=10, seed=3, **kwargs)


def _actions(env, agent, steps=4):
    observation, _ = env.reset(seed=0)
    actions = []
    for i in range(steps):
        action, _ = agent.predict(observation, episode_start=np.array([i == 0]))
        actions.append(np.asarray(action))
        observation, *_ = env.step(action)
    return np.array(actions)


@pytest.mark.parametrize("agent_class", [MPPIAgent, SOPPIAgent])
def test_agent_with_target_ess_records_temperature_and_ess(agent_class):
    env, agent = _agent(agent_class, target_ess=0.1)
    observation, _ = env.reset(seed=0)
    for i in range(3):
        action, _ = agent.predict(observation, episode_start=np.array([i == 0]))
        assert np.isfinite(action).all()
        extras = agent.last_diagnostics.extras
        lam, ess = extras["temperature"], extras["ess"]
        assert lam.ndim == 0 and ess.ndim == 0 and torch.isfinite(lam) and lam.item() > 0
        assert ess.item() == pytest.approx(MIN_TARGET_ESS, rel=1e-2)  # 0.1 × 32 = 3.2 < 5: the floor
        weights = agent.last_diagnostics.weights
        torch.testing.assert_close(weights, mppi_weights(agent.last_diagnostics.costs, lam), rtol=0, atol=0)
        observation, *_ = env.step(action)


def test_fixed_temperature_is_unchanged():
    """target_ess=None is today's MPPI exactly: the weights are mppi_weights(S, temperature) bit for bit,
    and the actions equal those of an agent built without the keyword."""
    env, agent = _agent(target_ess=None)
    env2, default = _agent()
    np.testing.assert_array_equal(_actions(env, agent), _actions(env2, default))
    last = agent.last_diagnostics
    assert torch.equal(last.weights, mppi_weights(last.costs, agent.config.temperature))
    assert last.extras["temperature"].item() == pytest.approx(agent.config.temperature)
    assert last.extras["ess"].item() == pytest.approx(effective_sample_size(last.weights).item())


@pytest.mark.parametrize("config_class", [MPPIConfig, SOPPIConfig])
@pytest.mark.parametrize("value", [0, 0.0, -0.1, 1.5, "x", NAN, INF, True])
def test_bad_target_ess_rejected_naming_the_field(config_class, value):
    with pytest.raises(ValueError, match="target_ess"):
        config_class(target_ess=value)


@pytest.mark.parametrize("value", [None, 1e-3, 0.1, 1, 1.0])
def test_good_target_ess_accepted(value):
    assert MPPIConfig(target_ess=value).target_ess == value
