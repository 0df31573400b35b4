"""MuJoCo machinery: cloneable state, batched rollouts, gradient sources, shipped costs, agents on
Gymnasium's own MuJoCo envs. Real MuJoCo, small sizes."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import soppi_gym
from soppi_gym import MPPIAgent, SOPPIAgent, SteinMPCAgent, SVGMPPIAgent, make_plannable
from soppi_gym.core.gradients import AutogradGradient, FiniteDifferenceDynamics, SurrogateGradientDynamics
from soppi_gym.core.rollout import rollout_costs
from soppi_gym.costs import InvertedPendulumCost, LocomotionCost, as_cost
from soppi_gym.costs.walker import WalkerCost
from soppi_gym.envs.mujoco_tasks import MUJOCO_COSTS
from soppi_gym.envs.wrappers import MujocoSimulator, mujoco_dynamics
from soppi_gym.experiments.collect import collect_transitions
from soppi_gym.models import CartPoleDynamics, MujocoRollout
from soppi_gym.models.learned import (
    RecurrentDynamicsModel,
    WeightsError,
    one_step_errors,
    split_episodes,
    train_model,
)

ENV_IDS = ["InvertedPendulum-v5", "Hopper-v5", "Walker2d-v5"]


def _advanced(env_id, steps=15, seed=0):
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(steps):
        env.step(env.action_space.sample())
    return env


def _actions(env, K, H, seed=0):
    low, high = env.action_space.low, env.action_space.high
    return np.random.default_rng(seed).uniform(low, high, (K, H, low.shape[0])).astype(np.float32)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_state_round_trip_is_bit_exact(env_id):
    env = _advanced(env_id)
    simulator = MujocoSimulator(env)
    saved = simulator.get_state()
    action = env.action_space.sample()
    env.unwrapped.step(action)
    reference = simulator.get_state()
    simulator.set_state(saved)
    for _ in range(5):  # a detour that changes everything, including warm starts
        env.unwrapped.step(env.action_space.sample())
    simulator.set_state(saved)
    env.unwrapped.step(action)
    assert np.array_equal(simulator.get_state(), reference)
    with pytest.raises(ValueError, match="mjSTATE_INTEGRATION"):
        simulator.set_state(saved[:-1])


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("nthread", [1, 2])
def test_rollout_states_equal_env_step_trajectories(env_id, nthread):
    env = make_plannable(_advanced(env_id), nthread=nthread)
    actions = _actions(env, K=5, H=12)
    states = env.rollout(actions)
    assert states.shape == (5, 13, env.simulator.nx)
    saved = env.get_state()
    for k in (0, 4):
        env.set_state(saved)
        trajectory = [env.simulator.planning_state()]
        for t in range(12):
            env.unwrapped.step(actions[k, t])
            trajectory.append(env.simulator.planning_state())
        assert np.array_equal(np.asarray(trajectory), states[k])  # bit-exact, warm starts included
    env.close()


def test_dynamics_rollout_and_steps_follow_the_simulator():
    env = _advanced("Walker2d-v5")
    simulator = MujocoSimulator(env)
    dynamics = mujoco_dynamics(env, nthread=2)
    dynamics.set_root(*simulator.physics_state())
    reference = MujocoRollout(simulator.model, simulator.frame_skip, 1)
    actions = _actions(env, K=4, H=10)
    expected = reference.rollout(*simulator.physics_state()[:1], actions, simulator.physics_state()[1])[:, 1:]
    x0 = torch.from_numpy(simulator.planning_state())
    fused = dynamics.rollout(x0.float(), torch.from_numpy(actions))
    assert fused.dtype == torch.float32 and fused.shape == (4, 10, dynamics.nx)
    np.testing.assert_allclose(fused.double().numpy(), expected, rtol=1e-6, atol=1e-6)
    exact = dynamics.rollout(x0, torch.from_numpy(actions).double())
    assert np.array_equal(exact.numpy(), expected)  # from the registered root state: exact
    x, stepped = x0.expand(4, -1), []
    for t in range(10):  # step-by-step (SOPPI's rollout): cold warm starts after the first step
        x = dynamics.step(x, torch.from_numpy(actions[:, t]).double())
        stepped.append(x)
    np.testing.assert_allclose(torch.stack(stepped, 1).numpy(), expected, rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match="actions must have shape"):
        reference.physics_rollout(simulator.physics_state()[0], actions[..., :2])
    with pytest.raises(ValueError, match="FULLPHYSICS"):
        reference.physics_rollout(np.zeros(3), actions)
    restored = pickle.loads(pickle.dumps(dynamics))  # the thread pool is rebuilt lazily
    restored.set_root(*simulator.physics_state())
    assert torch.equal(restored.rollout(x0, torch.from_numpy(actions).double()), exact)
    dynamics.close()


@pytest.mark.parametrize("name", ["mppi", "soppi"])
def test_planning_leaves_the_env_unchanged(name):
    env = _advanced("Hopper-v5")
    base = env.unwrapped
    state, rng = MujocoSimulator(env).get_state(), base.np_random.bit_generator.state
    elapsed = env._elapsed_steps
    observation = base._get_obs()
    agent = soppi_gym.make_agent(name, env, num_samples=16, horizon=5, nthread=1)
    for _ in range(2):
        agent.predict(observation)
    assert np.array_equal(MujocoSimulator(env).get_state(), state)
    assert base.np_random.bit_generator.state == rng
    assert env._elapsed_steps == elapsed


def test_hopper_example_from_the_issue():
    env = gym.make("Hopper-v5")
    agent = SOPPIAgent(env, cost=soppi_gym.costs.hopper_forward, gradient_model="finite_difference",
                       num_samples=16, horizon=8, nthread=1)
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs)
    assert action.shape == (3,) and action.dtype == np.float32 and np.all(np.abs(action) <= 1)
    assert isinstance(agent.planner.gradient_model, FiniteDifferenceDynamics)


# -- costs --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_shipped_costs_rebuild_the_env_reward(env_id):
    env = gym.make(env_id)
    simulator = MujocoSimulator(env)
    cost = MUJOCO_COSTS[env_id.split("-")[0]](env)
    env.reset(seed=1)
    env.action_space.seed(1)
    previous, rewards, states, actions = [], [], [], []
    for _ in range(200):
        x = simulator.planning_state()
        action = env.action_space.sample()
        _, reward, terminated, truncated, _ = env.step(action)
        previous.append(x)
        states.append(simulator.planning_state())
        actions.append(action.astype(np.float64))
        rewards.append(reward)
        if terminated or truncated:
            break
    x, x_next, u = (torch.from_numpy(np.asarray(a)) for a in (previous, states, actions))
    transition = getattr(cost, "uses_previous_state", False)  # Hopper's LocomotionCost, the WalkerCost
    rebuilt = cost.reward(x, x_next, u) if transition else cost.reward(x_next, u)
    # exact up to the env's float32 arithmetic of its control cost (||a||² of a float32 action)
    np.testing.assert_allclose(rebuilt.numpy(), np.asarray(rewards), rtol=0, atol=1e-9)
    # with zero shaping the running cost is the negative reward, also through rollout_costs
    if isinstance(cost, LocomotionCost):
        cost.health_weight = 0.0
    elif isinstance(cost, WalkerCost):
        cost = WalkerCost(height_weight=0, angle_weight=0, feet_weight=0, health_weight=0)
    else:
        cost = InvertedPendulumCost(0.0, 0.0, 0.0, 0.0)
    total = rollout_costs(cost, x_next[None], u[None], x[0])
    np.testing.assert_allclose(total.item(), -sum(rewards), rtol=0, atol=1e-9 * len(rewards))


def test_transition_cost_needs_the_previous_state():
    cost = soppi_gym.costs.walker2d_forward
    x = torch.zeros(2, 3, 18)
    with pytest.raises(ValueError, match="x0"):
        rollout_costs(cost, x, torch.zeros(2, 3, 6))
    with pytest.raises(ValueError, match="previous"):
        cost.running(x, torch.zeros(2, 3, 6))


def test_cost_functions_as_costs():
    cost = as_cost(lambda x, u: (x**2).sum(-1) + (u**2).sum(-1), terminal_cost=lambda x: 10 * x[:, 0] ** 2)
    x, u = torch.randn(4, 6, 2), torch.randn(4, 6, 1)
    torch.testing.assert_close(cost.running(x, u), (x**2).sum(-1) + (u**2).sum(-1))
    torch.testing.assert_close(cost.terminal(x[:, -1]), 10 * x[:, -1, 0] ** 2)
    with pytest.raises(ValueError, match=r"shape \[N\]"):
        as_cost(lambda x, u: x).running(x, u)
    with pytest.raises(TypeError, match="cost must be"):
        as_cost(3.0)
    env = gym.make("InvertedPendulum-v5")
    agent = MPPIAgent(env, cost=lambda x, u: 10 * x[:, 1] ** 2, num_samples=16, horizon=5, nthread=1)
    obs, _ = env.reset(seed=0)
    assert agent.predict(obs)[0].shape == (1,)


def test_non_mujoco_env_without_a_model_says_what_the_agent_needs():
    with pytest.raises(TypeError, match=r"not a MuJoCo env.*model=.*step\(x"):
        SOPPIAgent(gym.make("CartPole-v1"))


def test_mujoco_env_without_a_shipped_cost_asks_for_one():
    with pytest.raises(ValueError, match=r"no cost is shipped.*cost="):
        MPPIAgent(gym.make("Swimmer-v5"))
    agent = MPPIAgent(gym.make("Swimmer-v5"), cost=lambda x, u: -x[:, 0], num_samples=8, horizon=4, nthread=1)
    assert agent.model.nx == 10


# -- gradient sources ---------------------------------------------------------------------------------
def test_finite_difference_jacobians_match_autograd_on_the_cartpole():
    dynamics = CartPoleDynamics()
    torch.manual_seed(0)
    x = torch.randn(32, 4, dtype=torch.float64) * torch.tensor([1.0, 2.0, 3.0, 2.0], dtype=torch.float64)
    u = torch.rand(32, 1, dtype=torch.float64) * 16 - 8
    fd = FiniteDifferenceDynamics(dynamics, eps=1e-6, action_high=10.0)
    for wrt, argument in (("u", 1), ("x", 0)):
        exact = torch.autograd.functional.jacobian(lambda x, u: dynamics.step(x, u).sum(0), (x, u))[argument]
        exact = exact.permute(1, 0, 2)  # [K, nx, n]
        _, approximate = fd.jacobian(x, u, wrt)
        scale = exact.abs().amax(dim=(1, 2), keepdim=True).clamp_min(1e-12)
        assert ((approximate - exact).abs() / scale).max() < 1e-3
    # and through autograd: the one-step cost gradient, and the whole-horizon (adjoint) gradient
    cost = soppi_gym.envs.cartpole_swingup_cost()
    exact = AutogradGradient(dynamics, cost, 10)(x, u, 3)
    approximate = AutogradGradient(fd, cost, 10)(x, u, 3)
    torch.testing.assert_close(approximate, exact, rtol=1e-3, atol=1e-6 * exact.abs().max().item())


def test_finite_differences_point_into_the_action_box():
    dynamics = CartPoleDynamics()
    x = torch.tensor([[0.0, 0.0, 3.0, 0.0]], dtype=torch.float64)
    fd = FiniteDifferenceDynamics(dynamics, eps=1e-3, action_high=10.0)
    clamped = CartPoleDynamics()
    clamped.step = lambda x, u: dynamics.step(x, u.clamp(-10.0, 10.0))  # a model that clamps, as MuJoCo does
    fd_clamped = FiniteDifferenceDynamics(clamped, eps=1e-3, action_high=10.0)
    at_bound = torch.tensor([[10.0]], dtype=torch.float64)
    torch.testing.assert_close(fd_clamped.jacobian(x, at_bound, "u")[1], fd.jacobian(x, at_bound, "u")[1])
    assert fd_clamped.jacobian(x, at_bound, "u")[1].abs().max() > 0


def test_finite_difference_gradients_through_mujoco():
    env = _advanced("InvertedPendulum-v5", steps=3)
    simulator = MujocoSimulator(env)
    dynamics = mujoco_dynamics(env, nthread=1)
    dynamics.set_root(*simulator.physics_state())
    cost = soppi_gym.costs.inverted_pendulum_balance
    fd = FiniteDifferenceDynamics(dynamics, eps=1e-5, action_high=3.0)
    x = torch.from_numpy(simulator.planning_state()).expand(6, -1)
    u = torch.linspace(-2.5, 2.5, 6, dtype=torch.float64)[:, None]
    gradient = AutogradGradient(fd, cost, 10)(x, u, 0)

    def one_step_cost(v):
        return cost.running(dynamics.step(x, v), v)

    h = 1e-4
    central = (one_step_cost(u + h) - one_step_cost(u - h)) / (2 * h)
    torch.testing.assert_close(gradient[:, 0], central, rtol=1e-3, atol=1e-6)


def test_surrogate_gradients_take_values_from_one_model_and_derivatives_from_another():
    values, gradients = CartPoleDynamics(), CartPoleDynamics()
    gradients.step = lambda x, u: 2.0 * u.expand(-1, 4)  # a "surrogate" with ∂f/∂u = 2
    surrogate = SurrogateGradientDynamics(values, gradients)
    x, u = torch.zeros(3, 4, dtype=torch.float64), torch.ones(3, 1, dtype=torch.float64, requires_grad=True)
    y = surrogate.step(x, u)
    torch.testing.assert_close(y.detach(), values.step(x, u.detach()))
    (grad,) = torch.autograd.grad(y.sum(), u)
    torch.testing.assert_close(grad, torch.full_like(u, 8.0))


def test_gradient_noise_is_added_and_seeded():
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    obs, _ = env.reset(seed=0)
    kw = {"num_samples": 32, "horizon": 10, "seed": 3}
    exact = SOPPIAgent(env, **kw).predict(obs)[0]
    noisy = [SOPPIAgent(env, gradient_noise_std=50.0, **kw).predict(obs)[0] for _ in range(2)]
    assert np.array_equal(noisy[0], noisy[1]) and not np.array_equal(noisy[0], exact)
    with pytest.raises(ValueError, match=r"gradient_noise_std.*autograd"):
        SteinMPCAgent(env, gradient_noise_std=0.1)
    with pytest.raises(ValueError, match="gradient_noise_std"):
        SOPPIAgent(env, gradient_noise_std=-1.0)


@pytest.mark.parametrize("agent_class", [SteinMPCAgent, SVGMPPIAgent])
def test_baselines_autograd_mode_runs_on_mujoco_with_finite_differences(agent_class):
    env = gym.make("InvertedPendulum-v5")
    obs, _ = env.reset(seed=0)
    keys = {"iterations": 2} if agent_class is SteinMPCAgent else {"guide_iterations": 2}
    agent = agent_class(env, grad_mode="autograd", num_samples=8, horizon=5, nthread=1, gradient_noise_std=0.01,
                        **keys)
    action, _ = agent.predict(obs)
    assert np.all(np.isfinite(action)) and action.shape == (1,)
    with pytest.raises(ValueError, match=r"needs a differentiable model.*finite_difference"):
        agent_class(env, grad_mode="autograd", gradient_model="autograd", nthread=1)


def test_evaluate_policy_on_a_mujoco_vec_env():
    venv = make_vec_env("InvertedPendulum-v5", n_envs=2, seed=0)
    agent = MPPIAgent(venv, num_samples=32, horizon=10, nthread=1)
    mean, _ = evaluate_policy(agent, venv, n_eval_episodes=2)
    assert mean > 5
    single = MPPIAgent(gym.make("InvertedPendulum-v5"), num_samples=8, horizon=4, nthread=1)
    with pytest.raises(ValueError, match="more entries than the 1 env"):
        single.predict(venv.reset())


# -- the learned model --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pendulum_model(tmp_path_factory):
    env = gym.make("InvertedPendulum-v5", reset_noise_scale=0.1)
    data = collect_transitions(env, 1500, seed=0)
    train, held_out = split_episodes(data)
    model = RecurrentDynamicsModel(4, 1, hidden_size=32, history=3, env_id="InvertedPendulum-v5")
    losses = train_model(model, train, epochs=25, batch_size=128, learning_rate=3e-3)
    path = model.save(tmp_path_factory.mktemp("learned") / "pendulum.pt", one_step_errors(model, held_out))
    return model, held_out, losses, path


def test_learned_model_beats_the_zero_change_baseline(pendulum_model):
    model, held_out, losses, _ = pendulum_model
    errors = one_step_errors(model, held_out)
    assert losses[-1] < losses[0]
    assert errors["model_mse"] < 0.1 * errors["zero_change_mse"], errors


def test_learned_weights_load_and_give_gradients(pendulum_model):
    model, _, _, path = pendulum_model
    loaded = RecurrentDynamicsModel.load(path, nx=4, nu=1, env_id="InvertedPendulum-v5")
    x, u = torch.randn(5, 4), torch.randn(5, 1)
    torch.testing.assert_close(loaded.step(x, u), model.step(x, u))
    assert "model_mse" in loaded.extra
    env = gym.make("InvertedPendulum-v5")
    agent = SOPPIAgent(env, gradient_model="learned", gradient_weights=str(path), num_samples=16, horizon=5, nthread=1)
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(agent.predict(obs)[0]))
    assert isinstance(agent.planner.gradient_model, SurrogateGradientDynamics)


def test_bad_weights_files_raise_naming_the_file_and_the_mismatch(pendulum_model, tmp_path):
    _, _, _, path = pendulum_model
    with pytest.raises(WeightsError, match=r"pendulum\.pt.*nx=4.*nx=18"):
        RecurrentDynamicsModel.load(path, nx=18)
    with pytest.raises(WeightsError, match=r"env_id='InvertedPendulum-v5'.*'Walker2d-v5'"):
        RecurrentDynamicsModel.load(path, env_id="Walker2d-v5")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a torch file")
    with pytest.raises(WeightsError, match=r"corrupt.pt.*corrupt"):
        RecurrentDynamicsModel.load(corrupt)
    with pytest.raises(WeightsError, match=r"missing.pt does not exist.*train_dynamics"):
        RecurrentDynamicsModel.load(tmp_path / "missing.pt")
    other = tmp_path / "other.pt"
    torch.save({"metadata": {"format": "something else"}}, other)
    with pytest.raises(WeightsError, match=r"other.pt is not a"):
        RecurrentDynamicsModel.load(other)
    with pytest.raises(WeightsError, match="nx=4"):
        SOPPIAgent(gym.make("Hopper-v5"), gradient_model="learned", gradient_weights=str(path), nthread=1)
    with pytest.raises(ValueError, match="gradient_weights"):
        SOPPIAgent(gym.make("Hopper-v5"), gradient_model="learned", nthread=1)


# -- control on the real simulator ----------------------------------------------------------------------
def _balance(agent_class, seed, steps, **keywords):
    env = gym.make("InvertedPendulum-v5")
    agent = agent_class(env, seed=seed, nthread=1, **keywords)
    obs, _ = env.reset(seed=seed)
    for step in range(steps):
        action, _ = agent.predict(obs)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            return step + 1, terminated
    return steps, False


@pytest.mark.parametrize("agent_class", [MPPIAgent, SOPPIAgent])
def test_inverted_pendulum_stays_up_at_small_sizes(agent_class):
    steps, fell = _balance(agent_class, seed=0, steps=100, num_samples=64, horizon=20)
    assert not fell and steps == 100


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("agent_class", [MPPIAgent, SOPPIAgent])
def test_inverted_pendulum_stays_up_for_the_whole_episode(agent_class, seed):
    """The issue's target: K=256, H=30, MuJoCo rollouts, 1000 steps (the env's time limit), seeds 0-4."""
    steps, fell = _balance(agent_class, seed=seed, steps=1000, num_samples=256, horizon=30)
    assert not fell and steps == 1000


def test_steps_continue_from_the_exact_state_when_gradients_step_in_between():
    env = _advanced("Walker2d-v5")
    simulator = MujocoSimulator(env)
    dynamics = mujoco_dynamics(env, nthread=1)
    dynamics.set_root(*simulator.physics_state())
    actions = torch.from_numpy(_actions(env, K=4, H=2))
    expected = torch.from_numpy(dynamics.mujoco_rollout.rollout(*simulator.physics_state()[:1], actions.numpy(),
                                                                simulator.physics_state()[1]))
    x0 = torch.from_numpy(simulator.planning_state()).float().expand(4, -1)
    first = dynamics.step(x0, actions[:, 0])
    fd = FiniteDifferenceDynamics(dynamics, action_high=1.0)
    AutogradGradient(fd, soppi_gym.costs.walker2d_forward, 2)(first, actions[:, 1], 1)  # steps other rows
    second = dynamics.step(first, actions[:, 1])  # continues from first's float64 rows, not its float32 copy
    torch.testing.assert_close(second, expected[:, 2].float(), rtol=1.2e-7, atol=1e-12)
    rebuilt = dynamics.step(first.clone(), actions[:, 1])  # a new tensor: rebuilt from the float32 values
    assert (rebuilt.double() - expected[:, 2]).abs().max() > (second.double() - expected[:, 2]).abs().max()
