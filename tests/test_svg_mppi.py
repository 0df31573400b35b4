"""SVG-MPPI (Honda et al. 2024): the guide, the fitted covariance, robustness and the swing-up."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from planner_checks import InfiniteCost, assert_swings_up

import soppi_gym  # noqa: F401
from soppi_gym import SVGMPPIAgent
from soppi_gym.core import SVGMPPIConfig, SVGMPPIPlanner
from soppi_gym.envs import cartpole_swingup_cost
from soppi_gym.models import CartPoleDynamics

ENV_ID = "soppi_gym/CartPoleSwingUp-v0"


@pytest.mark.parametrize("grad_mode", ["score", "autograd"])
def test_guide_descends_and_sigma_is_fitted_within_its_range(grad_mode):
    config = SVGMPPIConfig(num_samples=64, horizon=20, guide_samples=64, guide_iterations=8, grad_mode=grad_mode,
                           guide_step_size=None if grad_mode == "score" else 0.5, noise_sigma=2.0, temperature=10.0,
                           action_low=-10.0, action_high=10.0, seed=0)
    planner = SVGMPPIPlanner(config, CartPoleDynamics(), cartpole_swingup_cost())
    x0 = torch.tensor([0.0, 0.0, 0.4, 0.0])
    state = planner.initial_state()
    start_cost = planner._sequence_cost(x0, state.carry["guide"])
    _, new_state = planner.plan(x0, state)
    extras = new_state.last.extras
    assert planner._sequence_cost(x0, extras["guide"]) < start_cost
    assert planner._sequence_cost(x0, extras["prior_mean"]) <= start_cost
    sigma = extras["sampling_sigma"]
    assert sigma.shape == (20, 1) and (sigma >= 0.3 * 2.0 - 1e-6).all() and (sigma <= 3.0 * 2.0 + 1e-6).all()
    assert new_state.carry["guide"].shape == (20, 1)  # the shifted guide travels to the next step


class ZeroCost:
    def running(self, x_next, u, t=0):
        return torch.zeros(x_next.shape[:-1], dtype=x_next.dtype)

    def terminal(self, x):
        return torch.zeros(x.shape[:-1], dtype=x.dtype)


def test_prior_term_pulls_the_mppi_step_toward_the_nominal():
    """With a zero task cost only the prior term weighs the samples: E_w[ε] = (1 − α)(μ − U)."""
    config = SVGMPPIConfig(num_samples=20000, horizon=4, guide_samples=16, guide_iterations=3, noise_sigma=1.0,
                           temperature=10.0, prior_weight=0.1, sigma_range=(0.3, 3.0), seed=0)
    planner = SVGMPPIPlanner(config, CartPoleDynamics(), ZeroCost())
    state = planner.initial_state()
    # all iterates cost 0, so the nominal is the starting guide; it is near U = 0 so that the importance
    # weights keep a large effective sample size at the fitted σ (the 0.3 σ floor)
    state.carry = {"guide": torch.full((4, 1), 0.2)}
    _, new_state = planner.plan(torch.zeros(4), state)
    torch.testing.assert_close(new_state.last.extras["prior_mean"], torch.full((4, 1), 0.2))
    torch.testing.assert_close(new_state.last.plan, torch.full((4, 1), 0.9 * 0.2), atol=0.02, rtol=0)


def test_sampling_sigma_is_the_cost_weighted_std_of_the_guide_path():
    config = SVGMPPIConfig(num_samples=32, horizon=6, guide_samples=32, guide_iterations=6, noise_sigma=1.0,
                           temperature=10.0, sigma_range=(1e-6, 1e6), seed=1)
    planner = SVGMPPIPlanner(config, CartPoleDynamics(), cartpole_swingup_cost())
    x0 = torch.tensor([0.0, 0.0, 2.5, 0.0])
    recorded = []
    original = planner._guide_score

    def spy(x, guide, generator):
        score, cost = original(x, guide, generator)
        recorded.append((guide, cost))
        return score, cost

    planner._guide_score = spy
    _, state = planner.plan(x0, planner.initial_state())
    path = torch.stack([g for g, _ in recorded] + [state.last.extras["guide"]])
    costs = torch.stack([c for _, c in recorded] + [planner._sequence_cost(x0, state.last.extras["guide"])])
    omega = torch.softmax(-(costs - costs.min()) / config.temperature, 0)
    mean = (omega[:, None, None] * path).sum(0)
    expected = ((omega[:, None, None] * (path - mean) ** 2).sum(0)).sqrt()
    torch.testing.assert_close(state.last.extras["sampling_sigma"], expected, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("grad_mode", ["score", "autograd"])
def test_actions_finite_and_bounded_when_every_cost_is_inf(grad_mode):
    agent = SVGMPPIAgent(model=CartPoleDynamics(), cost=InfiniteCost(), num_samples=32, horizon=8, noise_sigma=3.0,
                         temperature=10.0, guide_samples=16, guide_iterations=3, grad_mode=grad_mode, action_low=-2.0,
                         action_high=1.0)
    for _ in range(4):
        action, _ = agent.predict(np.array([0.0, 0.0, math.pi, 0.0]))
        assert np.isfinite(action).all() and -2.0 <= action[0] <= 1.0
    assert torch.isfinite(agent.last_diagnostics.extras["sampling_sigma"]).all()


@pytest.mark.parametrize("grad_mode", ["score", "autograd"])
def test_seeded_determinism(grad_mode):
    env = gym.make(ENV_ID)

    def run(seed):
        agent = SVGMPPIAgent(env, seed=seed, num_samples=32, horizon=10, guide_samples=16, guide_iterations=2,
                             grad_mode=grad_mode)
        obs, actions = env.reset()[0], []
        for _ in range(3):
            action, _ = agent.predict(obs)
            obs, *_ = env.step(action)
            actions.append(action)
        return np.array(actions)

    np.testing.assert_array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


@pytest.mark.parametrize(
    ("field", "value"),
    [("guide_samples", 0), ("guide_iterations", 0), ("guide_step_size", -0.1), ("guide_noise_sigma", 0.0),
     ("sigma_range", (0.0, 1.0)), ("sigma_range", (2.0, 1.0)), ("prior_weight", 1.5), ("grad_mode", "fd"),
     ("num_samples", 0)],
)
def test_bad_hyperparameters_raise_naming_the_parameter(field, value):
    with pytest.raises(ValueError, match=field):
        SVGMPPIConfig(**{field: value})


@pytest.mark.parametrize("seed", range(3))
def test_score_mode_swings_up_within_6_seconds(seed):
    assert_swings_up("svg_mppi", 6.0, 400, seed=seed)  # defaults: K=500, H=80, 100 guide samples x 10 iterations


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_autograd_mode_swings_up_within_6_seconds(seed):
    """At the SOPPI paper's settings (100 guide iterations, step 0.05): ~2.5 s per control step."""
    assert_swings_up("svg_mppi", 6.0, 400, seed=seed, grad_mode="autograd")
