"""Stein MPC (Lambert et al. 2020): equivalences, the kernel's repulsion, multi-modality, robustness."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from planner_checks import InfiniteCost, assert_swings_up

import soppi_gym  # noqa: F401
from soppi_gym import MPPIAgent, SteinMPCAgent
from soppi_gym.core import MPPIConfig, MPPIPlanner, SteinMPCConfig, SteinMPCPlanner
from soppi_gym.envs import cartpole_swingup_cost
from soppi_gym.models import CartPoleDynamics

ENV_ID = "soppi_gym/CartPoleSwingUp-v0"


def test_one_particle_without_prior_reproduces_mppi_exactly():
    env = gym.make(ENV_ID)
    mppi = MPPIAgent(env, seed=3, num_samples=64, horizon=15, update="noise")
    stein = SteinMPCAgent(env, seed=3, num_samples=64, horizon=15, num_particles=1, prior_sigma=math.inf)
    obs = env.reset()[0]
    for _ in range(6):
        action_mppi, _ = mppi.predict(obs)
        action_stein, _ = stein.predict(obs)
        np.testing.assert_allclose(action_stein, action_mppi, rtol=1e-5, atol=1e-5)
        obs, *_ = env.step(action_mppi)


class Identity:
    """x' = u: the planned action is the state (nx = nu = 1)."""

    nx, nu, differentiable = 1, 1, True

    def step(self, x, u):
        return u.clone()


class DoubleWell:
    """L = (x² − 1)²: two equally good wells at x = ±1."""

    def running(self, x_next, u, t=0):
        return (x_next[..., 0] ** 2 - 1) ** 2

    def terminal(self, x):
        return torch.zeros(x.shape[:-1], dtype=x.dtype, device=x.device)


def test_particles_cover_both_wells_while_an_mppi_nominal_ends_in_one():
    """From one basin (all particles near x = 0.5), the repulsion carries some over the barrier."""
    config = SteinMPCConfig(num_samples=8 * 64, horizon=1, noise_sigma=0.3, temperature=0.5, num_particles=8,
                            iterations=100, prior_sigma=math.inf, action_low=-3.0, action_high=3.0, seed=0)
    planner = SteinMPCPlanner(config, Identity(), DoubleWell())
    state = planner.initial_state()
    state.nominal = (0.5 + 0.02 * torch.arange(8.0)).view(8, 1, 1)
    _, state = planner.plan(torch.zeros(1), state)
    particles = state.last.extras["particles"][:, 0, 0]
    assert (particles - 1).abs().min() < 0.25 and (particles + 1).abs().min() < 0.25, particles
    assert (particles > 0).sum() >= 2 and (particles < 0).sum() >= 2, particles
    mppi = MPPIPlanner(MPPIConfig(num_samples=512, horizon=1, noise_sigma=0.3, temperature=0.5,
                                  action_low=-3.0, action_high=3.0, seed=0), Identity(), DoubleWell())
    mppi_state, action = mppi.initial_state(), None
    for _ in range(60):  # iterate MPPI's update on the same state: the nominal carries over as the last action
        previous = action
        action, mppi_state = mppi.plan(torch.zeros(1), mppi_state)
        if previous is not None:
            mppi_state = mppi.set_last_action(mppi_state, previous)
    assert abs(abs(action.item()) - 1) < 0.2  # in one well


class Identity2:
    nx, nu, differentiable = 2, 2, True

    def step(self, x, u):
        return u.clone()


class Bowl:
    def running(self, x_next, u, t=0):
        return ((x_next - torch.tensor([1.0, -2.0], dtype=x_next.dtype)) ** 2).sum(-1)

    def terminal(self, x):
        return torch.zeros(x.shape[:-1], dtype=x.dtype)


def test_one_particle_reproduces_mppi_with_a_different_sigma_per_action_dim():
    common = dict(num_samples=256, horizon=3, noise_sigma=(0.5, 3.0), temperature=1.0, seed=4)
    mppi = MPPIPlanner(MPPIConfig(**common), Identity2(), Bowl())
    stein = SteinMPCPlanner(SteinMPCConfig(**common, num_particles=1, prior_sigma=math.inf), Identity2(), Bowl())
    action_mppi, _ = mppi.plan(torch.zeros(2), mppi.initial_state())
    action_stein, _ = stein.plan(torch.zeros(2), stein.initial_state())
    torch.testing.assert_close(action_stein, action_mppi, rtol=1e-5, atol=1e-5)


def test_kernel_term_pushes_two_particles_apart_without_driving_term():
    config = SteinMPCConfig(num_samples=2, horizon=3, num_particles=2, iterations=1, prior_sigma=math.inf,
                            step_size=0.1, noise_sigma=3.0, temperature=10.0)
    planner = SteinMPCPlanner(config, CartPoleDynamics(), cartpole_swingup_cost())
    state = planner.initial_state()
    state.nominal = torch.stack([torch.full((3, 1), -0.01), torch.full((3, 1), 0.01)])

    def no_driving(x0, particles, generator):
        zeros = torch.zeros(2, dtype=particles.dtype)
        return torch.zeros_like(particles), zeros, (particles, particles, zeros, torch.ones(2, 1), 10.0)

    planner._sampled_score = no_driving
    _, new_state = planner.plan(torch.zeros(4), state)
    moved = new_state.last.extras["particles"]
    assert (moved[1] - moved[0]).min() > 0.02  # further apart than the 0.02 they started at


@pytest.mark.parametrize("grad_mode", ["score", "autograd"])
def test_actions_finite_and_bounded_when_every_cost_is_inf(grad_mode):
    agent = SteinMPCAgent(model=CartPoleDynamics(), cost=InfiniteCost(), num_samples=32, horizon=8,
                          noise_sigma=3.0, temperature=10.0, grad_mode=grad_mode, iterations=3, action_low=-2.0,
                          action_high=1.0)
    for _ in range(4):
        action, _ = agent.predict(np.array([0.0, 0.0, math.pi, 0.0]))
        assert np.isfinite(action).all() and -2.0 <= action[0] <= 1.0
    weights = agent.last_diagnostics.extras["particle_weights"]
    assert torch.isfinite(weights).all() and weights.sum().item() == pytest.approx(1.0)


@pytest.mark.parametrize("grad_mode", ["score", "autograd"])
def test_seeded_determinism_and_diagnostics(grad_mode):
    env = gym.make(ENV_ID)

    def run(seed):
        agent = SteinMPCAgent(env, seed=seed, num_samples=32, horizon=10, grad_mode=grad_mode, iterations=2)
        obs, actions = env.reset()[0], []
        for _ in range(3):
            action, _ = agent.predict(obs)
            obs, *_ = env.step(action)
            actions.append(action)
        return np.array(actions), agent.last_diagnostics

    first, diagnostics = run(1)
    np.testing.assert_array_equal(first, run(1)[0])
    assert not np.array_equal(first, run(2)[0])
    assert diagnostics.extras["particles"].shape == (4, 10, 1)
    assert diagnostics.extras["particle_weights"].shape == (4,)
    assert diagnostics.weights.sum().item() == pytest.approx(1.0, abs=1e-5)


def test_autograd_mode_descends_the_cost():
    config = SteinMPCConfig(num_samples=4, horizon=20, num_particles=1, iterations=30, prior_sigma=math.inf,
                            grad_mode="autograd", step_size=0.5, noise_sigma=3.0, temperature=10.0,
                            action_low=-10.0, action_high=10.0)
    planner = SteinMPCPlanner(config, CartPoleDynamics(), cartpole_swingup_cost())
    x0 = torch.tensor([0.0, 0.0, 0.3, 0.0])
    _, state = planner.plan(x0, planner.initial_state())
    cost = cartpole_swingup_cost()
    def total(plan):
        x, c = x0.expand(1, 4), 0.0
        for t in range(20):
            x = CartPoleDynamics().step(x, plan[None, t])
            c = c + cost.running(x, plan[None, t])
        return (c + cost.terminal(x)).item()
    assert total(state.last.extras["particles"][0]) < total(torch.zeros(20, 1))
    assert state.last.weights.shape == (1,) and state.last.samples.shape == (1, 20, 1)  # the particle itself
    with pytest.raises(ValueError, match="differentiable"):
        SteinMPCPlanner(config, type("Frozen", (CartPoleDynamics,), {"differentiable": False})(),
                        cartpole_swingup_cost())


@pytest.mark.parametrize(
    ("field", "value"),
    [("num_particles", 0), ("num_particles", -2), ("iterations", 0), ("step_size", -0.1), ("prior_sigma", 0.0),
     ("bandwidth", -1.0), ("grad_mode", "finite_differences"), ("num_samples", 2)],
)
def test_bad_hyperparameters_raise_naming_the_parameter(field, value):
    with pytest.raises(ValueError, match=field):
        SteinMPCConfig(**{field: value})


@pytest.mark.parametrize("seed", range(3))
def test_score_mode_swings_up_within_6_seconds(seed):
    assert_swings_up("stein_mpc", 6.0, 400, seed=seed)  # defaults: K=500 shared by N=4 particles, H=80, L=1


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_autograd_mode_swings_up_within_6_seconds(seed):
    """At the SOPPI paper's settings (100 iterations, step 0.05): ~2.5 s per control step on one core."""
    assert_swings_up("stein_mpc", 6.0, 400, seed=seed, grad_mode="autograd")
