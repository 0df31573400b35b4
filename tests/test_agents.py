"""The SB3 contract, shared over every agent (as SB3's own tests/test_predict.py does)."""

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from planner_checks import assert_swings_up
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import soppi_gym  # noqa: F401
from soppi_gym import AGENTS, MPPIAgent, SOPPIAgent, make_agent
from soppi_gym.core import AutogradGradient, MPPIConfig, MPPIPlanner, SOPPIConfig, SOPPIPlanner
from soppi_gym.envs import cartpole_swingup_cost
from soppi_gym.models import CartPoleDynamics

AGENT_CLASSES = list(AGENTS.values())
ENV_ID = "soppi_gym/CartPoleSwingUp-v0"


@pytest.fixture
def env():
    return gym.make(ENV_ID)


@pytest.mark.parametrize("agent_class", AGENT_CLASSES)
def test_predict_single_observation(agent_class, env, small):
    agent = agent_class(env, seed=0, **small)
    obs, _ = env.reset(seed=0)
    action, state = agent.predict(obs, deterministic=True)
    assert isinstance(action, np.ndarray) and action.shape == (1,) and action.dtype == np.float32
    assert env.action_space.contains(action)
    assert len(state) == 1 and agent.last_diagnostics.weights.shape == (small["num_samples"],)


@pytest.mark.parametrize("agent_class", AGENT_CLASSES)
def test_predict_batched_observations(agent_class, env, small):
    agent = agent_class(env, seed=5, **small)
    batch = np.stack([env.reset()[0], [0.1, 0.0, 0.5, 0.0], [0.0, 1.0, -2.0, 0.3]])
    actions, states = agent.predict(batch)
    assert actions.shape == (3, 1) and len(states) == 3
    # each env has its own plan, seeded with seed + i: row i equals a single-env agent with that seed
    for i in range(3):
        single, _ = agent_class(env, seed=5 + i, **small).predict(batch[i])
        np.testing.assert_array_equal(actions[i], single)
    # the returned state carries the plan: passing it back continues those plans
    again, _ = agent.predict(batch, state=states)
    assert again.shape == (3, 1)
    single = agent_class(env, seed=6, **small)
    single.predict(batch[1])
    continued, _ = single.predict(batch[1])
    np.testing.assert_array_equal(again[1], continued)


@pytest.mark.parametrize("agent_class", AGENT_CLASSES)
def test_same_seed_gives_identical_actions(agent_class, env, small):
    def actions(seed):
        agent, obs = agent_class(env, seed=seed, **small), env.reset()[0]
        out = []
        for _ in range(5):
            action, _ = agent.predict(obs)
            obs, *_ = env.step(action)
            out.append(action)
        return np.array(out)

    np.testing.assert_array_equal(actions(3), actions(3))
    assert not np.array_equal(actions(3), actions(4))


@pytest.mark.parametrize("update", ["noise", "samples"])
def test_soppi_with_zero_step_size_reproduces_mppi_exactly(env, small, update):
    mppi = MPPIAgent(env, seed=1, update=update, **small)
    soppi = SOPPIAgent(env, seed=1, update=update, svgd_steps=2, svgd_step_size=0.0, **small)
    obs_m = obs_s = env.reset()[0]
    env_s = gym.make(ENV_ID)
    env_s.reset()
    for _ in range(8):
        action_m, _ = mppi.predict(obs_m)
        action_s, _ = soppi.predict(obs_s)
        np.testing.assert_array_equal(action_m, action_s)
        obs_m, *_ = env.step(action_m)
        obs_s, *_ = env_s.step(action_s)


@pytest.mark.parametrize("update", ["noise", "samples"])
def test_soppi_through_a_vanishing_svgd_step_reproduces_mppi(env, small, update):
    """The whole SVGD path runs (gradient, kernel, update) but moves nothing: α = 0 and a huge bandwidth."""
    mppi = MPPIAgent(env, seed=2, update=update, **small)
    soppi = SOPPIAgent(env, seed=2, update=update, svgd_step_size=1.0, likelihood_scale=0.0, bandwidth=1e30,
                       **small)
    assert soppi.planner.uses_gradients
    obs = env.reset()[0]
    for _ in range(3):
        action_m, _ = mppi.predict(obs)
        action_s, _ = soppi.predict(obs)
        np.testing.assert_array_equal(action_m, action_s)
        obs, *_ = env.step(action_m)


@pytest.mark.parametrize("update", ["noise", "samples"])
def test_soppi_svgd_moves_the_samples(env, small, update):
    soppi = SOPPIAgent(env, seed=1, update=update, svgd_step_size=5.0, likelihood_scale=10.0, **small)
    soppi.predict(env.reset()[0])
    diagnostics = soppi.last_diagnostics
    original = (diagnostics.noise + 0.0).clamp(-10, 10)  # U = 0 at the first step
    moved = diagnostics.samples
    assert not torch.equal(moved, original)
    assert moved.abs().max() <= 10.0
    extras = diagnostics.extras
    assert extras["driving_step"] > 0 and extras["repulsive_step"] > 0
    mean_move = (moved - original).abs().mean()
    assert mean_move <= extras["driving_step"] + extras["repulsive_step"] + 1e-6  # triangle inequality
    mppi = MPPIAgent(env, seed=1, **small)
    mppi.predict(env.reset()[0])
    assert set(mppi.last_diagnostics.extras) == {"temperature", "ess"}  # MPPI records only its λ and ESS


def test_episode_start_resets_the_warm_start(env, small):
    agent = MPPIAgent(env, seed=0, **small)
    obs = env.reset()[0]
    _, (state,) = agent.predict(obs)
    assert state.nominal.abs().sum() > 0
    _, (fresh,) = agent.predict(obs, state=[state], episode_start=np.array([True]))
    assert fresh.step == 1  # counted from the reset
    last = agent.last_diagnostics  # planned from U = 0: the samples are the clamped noise itself
    torch.testing.assert_close(last.samples, last.noise.clamp(-10.0, 10.0), rtol=0, atol=0)
    agent.predict(obs, state=[fresh])
    assert not torch.equal(agent.last_diagnostics.samples, agent.last_diagnostics.noise.clamp(-10.0, 10.0))
    with pytest.raises(ValueError, match="episode_start"):
        agent.predict(obs, episode_start=np.array([True, False]))


@pytest.mark.parametrize("agent_class", AGENT_CLASSES)
def test_evaluate_policy(agent_class, small):
    env = gym.make(ENV_ID, max_episode_steps=10)
    agent = agent_class(env, seed=0, **small)
    mean_return, std_return = evaluate_policy(agent, env, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean_return) and mean_return < 0 and std_return >= 0


def test_evaluate_policy_on_a_vec_env(small):
    vec_env = make_vec_env(ENV_ID, n_envs=2, seed=0, env_kwargs={"max_episode_steps": 5})
    agent = MPPIAgent(vec_env, seed=0, **small)
    mean_return, _ = evaluate_policy(agent, vec_env, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean_return)


@pytest.mark.parametrize("agent_class", AGENT_CLASSES)
def test_bad_observations_raise_clear_errors(agent_class, env, small):
    agent = agent_class(env, **small)
    obs, info = env.reset()
    with pytest.raises(ValueError, match=r"observation must have shape \(4,\)"):
        agent.predict(np.zeros(3))
    with pytest.raises(ValueError, match="observation must have shape"):
        agent.predict(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="NaN"):
        agent.predict(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"tuple \(observation, info\)"):
        agent.predict((obs, info))
    with pytest.raises(ValueError, match="numeric"):
        agent.predict("not an observation")
    with pytest.raises(ValueError, match="state"):
        agent.predict(obs, state=["nope"])


@pytest.mark.parametrize("agent_class", AGENT_CLASSES)
@pytest.mark.parametrize(
    ("field", "value"),
    [("num_samples", 0), ("num_samples", -5), ("horizon", 0), ("noise_sigma", -1.0), ("temperature", -0.5),
     ("temperature", 0.0)],
)
def test_bad_hyperparameters_raise_naming_the_parameter(agent_class, env, field, value):
    with pytest.raises(ValueError, match=field):
        agent_class(env, **{field: value})


def test_unknown_hyperparameter_and_missing_task(env):
    with pytest.raises(ValueError, match="svgd_steps"):
        MPPIAgent(env, svgd_steps=3)
    with pytest.raises(TypeError, match=r"model= .*and cost="):
        MPPIAgent(gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("ppo", env)


def test_agent_from_model_and_cost_without_env():
    agent = MPPIAgent(model=CartPoleDynamics(), cost=cartpole_swingup_cost(), num_samples=32, horizon=10,
                      noise_sigma=3.0, temperature=10.0, action_low=-10.0, action_high=10.0)
    action, _ = agent.predict(np.array([0.0, 0.0, math.pi, 0.0]))
    assert action.shape == (1,) and abs(action[0]) <= 10


class NaNForSomeSamples(CartPoleDynamics):
    """A model that blows up (NaN) for forces above 1 N: planners must still return finite, bounded actions."""

    def step(self, x, u):
        out = super().step(x, u)
        return torch.where(u.abs() > 1.0, torch.full_like(out, float("nan")), out)

    rollout = None  # use the generic stepping path


@pytest.mark.parametrize("name", sorted(AGENTS))
@pytest.mark.parametrize("update", ["noise", "samples"])
def test_no_nan_or_out_of_bounds_actions(name, update):
    rule = {"update": update} if "update" in {f.name for f in dataclasses.fields(AGENTS[name].config_class)} else {}
    agent = make_agent(name, model=NaNForSomeSamples(), cost=cartpole_swingup_cost(), num_samples=64,
                       horizon=10, noise_sigma=20.0, temperature=10.0, action_low=-3.0, action_high=2.0, **rule)
    for state in ([0.0, 0.0, math.pi, 0.0], [1e3, -1e3, 1e3, 1e4], [0.0, 0.0, 0.0, 0.0]):
        for _ in range(12):  # NaN could only reach the action through the warm-started plan
            action, _ = agent.predict(np.array(state))
            assert np.isfinite(action).all() and -3.0 <= action[0] <= 2.0
        assert torch.isfinite(agent.last_diagnostics.samples).all()


@pytest.mark.parametrize("agent_class", AGENT_CLASSES)
def test_same_plan_state_twice_gives_the_same_action(agent_class, env, small):
    agent = agent_class(env, seed=0, **small)
    obs = env.reset()[0]
    _, state = agent.predict(obs)
    first, _ = agent.predict(obs, state=state)
    second, _ = agent.predict(obs, state=state)  # plan() never mutates the state it is given
    np.testing.assert_array_equal(first, second)


def test_svgd_step_without_repulsion_descends_the_one_step_cost():
    """A tiny bandwidth switches the kernel off: φ = -α ∇L / K, so every particle's cost goes down."""
    cost = cartpole_swingup_cost()
    planner = SOPPIPlanner(SOPPIConfig(num_samples=32, horizon=10, noise_sigma=3.0, temperature=10.0, dtype="float64",
                                       bandwidth=1e-8, svgd_step_size=0.5, likelihood_scale=1.0, action_low=-10.0,
                                       action_high=10.0), CartPoleDynamics(), cost)
    generator = torch.Generator().manual_seed(0)
    x = torch.randn(32, 4, generator=generator, dtype=torch.float64) + torch.tensor([0, 0, 2.0, 0])
    v = torch.randn(32, 1, generator=generator, dtype=torch.float64) * 3
    for t in (0, 9):  # t = 9 = H - 1 includes the terminal cost
        def one_step(u, t=t):
            x_next = planner.dynamics.step(x, u)
            return cost.running(x_next, u, t) + (cost.terminal(x_next) if t == 9 else 0.0)
        moved = planner.svgd_step(x, v, t)
        assert (one_step(moved) < one_step(v)).all()


def test_autograd_gradient_matches_finite_differences():
    cost, dynamics = cartpole_swingup_cost(), CartPoleDynamics()
    gradient = AutogradGradient(dynamics, cost, horizon=5)
    x = torch.tensor([[0.2, -0.5, 2.5, 1.0], [0.0, 0.3, -0.4, -2.0]], dtype=torch.float64)
    u = torch.tensor([[1.5], [-4.0]], dtype=torch.float64)
    for t in (0, 4):
        def loss(uu, t=t):
            x_next = dynamics.step(x, uu)
            return cost.running(x_next, uu, t) + (cost.terminal(x_next) if t == 4 else 0.0)
        numeric = (loss(u + 1e-6) - loss(u - 1e-6)) / 2e-6
        torch.testing.assert_close(gradient(x, u, t)[:, 0], numeric, rtol=1e-6, atol=1e-8)
    with pytest.raises(ValueError, match="differentiable"):
        AutogradGradient(NotDifferentiable(), cost, 5)


class NotDifferentiable(CartPoleDynamics):
    differentiable = False


@pytest.mark.parametrize("device", ["cpu", pytest.param("cuda", marks=pytest.mark.skipif(
    not torch.cuda.is_available(), reason="no CUDA device"))])
@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize(("name", "mode"), [("mppi", {}), ("soppi", {}), ("soppi", {"kernel": "binned"}),
                                            ("stein_mpc", {}), ("svg_mppi", {}),
                                            ("stein_mpc", {"grad_mode": "autograd", "iterations": 2}),
                                            ("svg_mppi", {"grad_mode": "autograd", "guide_iterations": 2})])
def test_agents_run_on_every_device_and_dtype(name, mode, device, dtype, env, small):
    agent = make_agent(name, env, device=device, dtype=dtype, **small, **mode)
    obs = env.reset()[0]
    for _ in range(3):
        action, _ = agent.predict(obs)
        assert action.dtype == np.float32 and np.isfinite(action).all()
        obs, *_ = env.step(action)
    assert agent.last_diagnostics.samples.dtype == getattr(torch, dtype)
    assert agent.last_diagnostics.samples.device.type == device


def test_config_object_gets_the_env_bounds(env):
    agent = MPPIAgent(env, config=MPPIConfig(num_samples=np.int64(16), horizon=5, temperature=np.float32(10)))
    assert agent.config.action_low == (-10.0,) and agent.config.action_high == (10.0,)
    with pytest.raises(ValueError, match="config must be a SOPPIConfig"):
        SOPPIAgent(env, config=MPPIConfig())


def test_planner_checks_state_shape_and_runs_in_float64():
    planner = MPPIPlanner(MPPIConfig(num_samples=16, horizon=5, noise_sigma=3.0, temperature=10.0, dtype="float64"),
                          CartPoleDynamics(),
                          cartpole_swingup_cost())
    action, state = planner.plan(torch.zeros(4), planner.initial_state())
    assert action.dtype == torch.float64 and state.nominal.shape == (5, 1)
    with pytest.raises(ValueError, match="x0"):
        planner.plan(torch.zeros(3), state)


@pytest.mark.parametrize("name", ["mppi", "soppi"])
def test_swing_up_within_4_seconds(name):
    """From θ = π, |θ| enters 10 % of π and stays there (to the end of a 6 s run) within 4 s; K=500, H=80."""
    assert_swings_up(name, 4.0, 300, seed=0)
