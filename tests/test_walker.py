"""The walker task: reference hooks, the stairs env, forward kinematics, the walker cost, walking time,
and a short walker run through the CLI. Real MuJoCo, real SB3, small sizes."""

import json
import os
import pickle
import subprocess
import sys

import gymnasium as gym
import mujoco
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import soppi_gym  # noqa: F401
from soppi_gym import MPPIAgent, SOPPIAgent
from soppi_gym.agents.reference import (
    REFERENCE_DIR,
    CallableReference,
    ReferenceTracker,
    SB3Reference,
    as_reference_policy,
)
from soppi_gym.agents.sb3 import SB3Agent
from soppi_gym.agents.sb3_files import export_safe, vecnormalize_path
from soppi_gym.costs.walker import WalkerCost
from soppi_gym.envs.mujoco_tasks import SHIPPED_WALKER_DYNAMICS
from soppi_gym.envs.walker import StairsTerrain, Walker2dStairsEnv, walker_feet_x, walker_observation
from soppi_gym.envs.wrappers import MujocoSimulator
from soppi_gym.experiments.walker_metrics import walker_metrics, walking_time

SHIPPED_REFERENCE = REFERENCE_DIR / "walker2d" / "policy.json"


@pytest.fixture(scope="module")
def small_reference(tmp_path_factory):
    """A briefly trained PPO with non-trivial VecNormalize statistics, saved like train_sb3 saves it: the
    folder holds the pickle-free export (returned) and SB3's own model.zip / model_vecnormalize.pkl."""
    folder = tmp_path_factory.mktemp("reference")
    venv = VecNormalize(make_vec_env("Walker2d-v5", n_envs=1, seed=0))
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    path = folder / "model.zip"
    model.save(path)
    venv.save(vecnormalize_path(path))
    return export_safe(model, folder, venv)


def _state(env):
    return MujocoSimulator(env).planning_state()


# -- reference hooks -------------------------------------------------------------------------------------
def test_reference_returns_the_sb3_models_deterministic_action(small_reference):
    agent = SB3Agent.load(small_reference)
    assert agent.obs_rms is not None and not np.allclose(agent.obs_rms.var, 1.0)
    reference = as_reference_policy(small_reference)
    assert isinstance(reference, SB3Reference)
    env = gym.make("Walker2d-v5")
    obs, _ = env.reset(seed=3)
    for _ in range(10):
        expected = agent.predict(obs, deterministic=True)[0]
        got = reference(torch.as_tensor(obs[None]))[0].numpy()
        np.testing.assert_allclose(got, expected, atol=1e-6)
        obs, *_ = env.step(expected)
    # an SB3 model object, an SB3Agent and a plain function work too
    np.testing.assert_allclose(as_reference_policy(agent)(torch.as_tensor(obs[None]))[0].numpy(),
                               agent.predict(obs)[0], atol=1e-6)
    model = PPO.load(small_reference / "model.zip")
    np.testing.assert_allclose(as_reference_policy(model)(torch.as_tensor(obs[None]))[0].numpy(),
                               model.predict(obs, deterministic=True)[0], atol=1e-6)
    function = as_reference_policy(lambda o: np.full(6, 0.25))
    assert isinstance(function, CallableReference)
    assert torch.equal(function(torch.zeros(2, 17)), torch.full((2, 6), 0.25))
    with pytest.raises(ValueError, match="reference must be"):
        as_reference_policy(42)


def test_tracker_rolls_the_reference_forward_from_the_current_state(small_reference):
    env = gym.make("Walker2d-v5")
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(env.action_space.sample())
    H = 6
    agent = MPPIAgent(env, reference=small_reference, num_samples=8, horizon=H, nthread=1, gradient_model=None)
    tracker = agent.reference
    assert isinstance(tracker, ReferenceTracker)
    # the reference's own closed-loop rollout in a copy of the real env
    policy = SB3Agent.load(small_reference)
    twin = gym.make("Walker2d-v5")
    twin.reset(seed=0)
    MujocoSimulator(twin).set_state(MujocoSimulator(env).get_state())
    expected, twin_obs = [], obs
    for _ in range(H):
        action = policy.predict(twin_obs)[0]
        expected.append(action)
        twin_obs, *_ = twin.unwrapped.step(action)
    agent.predict(obs, episode_start=np.array([True]))
    np.testing.assert_allclose(tracker.last_reference.numpy(), np.array(expected), atol=2e-4)
    # the first plan was warm-started from the reference; later plans end with policy(x_{N-1})
    plan = agent._plan_states[0]
    x0 = torch.as_tensor(_state(env))
    state = tracker.prepare(x0, plan, agent.model, agent.cost)
    x = x0.to(torch.float32)[None]
    for t in range(H - 1):
        x = agent.model.step(x, plan.nominal[t][None])
    fill = tracker.policy(walker_observation(x))[0]
    np.testing.assert_allclose(state.nominal[-1].numpy(), fill.numpy(), atol=2e-4)
    assert torch.equal(state.nominal[:-1], plan.nominal[:-1])
    # the tracking term is part of the cost
    u = torch.zeros(3, 6)
    previous = x0.to(torch.float32).expand(3, -1)
    base = agent.cost.base.running(previous, u, 0, previous=previous)
    tracked = agent.cost.running(previous, u, 0, previous=previous)
    np.testing.assert_allclose(tracked - base, agent.cost.weight * tracker.last_reference[0].square().sum(),
                               rtol=1e-4, atol=1e-7)


def test_reference_false_and_bad_weight():
    env = gym.make("Walker2d-v5")
    agent = MPPIAgent(env, reference=False, num_samples=4, horizon=3, nthread=1)
    assert agent.reference is None and isinstance(agent.cost, WalkerCost)
    with pytest.raises(ValueError, match="reference_weight"):
        MPPIAgent(env, reference=lambda o: np.zeros(6), reference_weight=-1.0, num_samples=4, horizon=3, nthread=1)


@pytest.mark.skipif(not SHIPPED_REFERENCE.is_file() or not SHIPPED_WALKER_DYNAMICS.is_file(),
                    reason="shipped walker files not installed")
def test_walker_agents_load_the_shipped_gait_and_learned_gradients_by_default():
    env = gym.make("Walker2d-v5")
    agent = SOPPIAgent(env, num_samples=8, horizon=4, nthread=1)
    assert isinstance(agent.reference.policy, SB3Reference)
    assert type(agent.planner.gradient_model).__name__ == "SurrogateGradientDynamics"
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs)
    assert action.shape == (6,) and np.all(np.abs(action) <= 1)


# -- the stairs env --------------------------------------------------------------------------------------
def test_stairs_env_checks_pickles_and_has_contacts_on_the_treads():
    env = gym.make("soppi_gym/Walker2dStairs-v0")
    check_env(env.unwrapped, skip_render_check=True)
    base = env.unwrapped
    clone = pickle.loads(pickle.dumps(base))
    assert clone.terrain.step_height == base.terrain.step_height and clone.model.ngeom == base.model.ngeom
    custom = gym.make("soppi_gym/Walker2dStairs-v0", step_height=0.1, num_steps=2, stairs_start=1.0).unwrapped
    assert custom.model.ngeom == gym.make("Walker2d-v5").unwrapped.model.ngeom + 2
    with pytest.raises(ValueError, match="step_height"):
        Walker2dStairsEnv(step_height=-0.1)
    with pytest.raises(ValueError, match="num_steps"):
        Walker2dStairsEnv(num_steps=0)
    # drop the walker onto the third tread: it touches a stair geom and stays healthy on it
    env.reset(seed=0)
    qpos = base.init_qpos.copy()
    qpos[0] = base.terrain.start + 2.2 * base.terrain.step_depth
    qpos[1] += base.terrain.height_at(qpos[0])
    base.set_state(qpos, base.init_qvel)
    stairs = {base.model.geom(f"stair_{i}").id for i in range(base.terrain.num_steps)}
    touched = False
    for _ in range(20):
        _, _, terminated, _, info = env.step(np.zeros(6))
        touched |= any(c.geom1 in stairs or c.geom2 in stairs for c in base.data.contact[: base.data.ncon])
    assert touched and not terminated and info["terrain_height"] == pytest.approx(3 * base.terrain.step_height)


def test_stairs_env_renders_headless():
    os.environ.setdefault("MUJOCO_GL", "egl")
    env = gym.make("soppi_gym/Walker2dStairs-v0", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.std() > 0
    env.close()


def test_terrain_height_function():
    terrain = StairsTerrain(start=2.0, step_height=0.05, step_depth=0.5, num_steps=3)
    x = torch.tensor([0.0, 1.99, 2.0, 2.49, 2.5, 3.4, 10.0])
    np.testing.assert_allclose(terrain.height(x).numpy(), [0, 0, 0.05, 0.05, 0.1, 0.15, 0.15], atol=1e-7)
    assert [terrain.height_at(float(v)) for v in x] == pytest.approx(terrain.height(x.double()).tolist())


# -- kinematics and cost ---------------------------------------------------------------------------------
def test_feet_kinematics_and_observation_match_mujoco():
    env = gym.make("Walker2d-v5")
    env.reset(seed=1)
    base = env.unwrapped
    rng = np.random.default_rng(0)
    right_id, left_id = base.model.geom("foot_geom").id, base.model.geom("foot_left_geom").id
    for _ in range(100):
        obs, _, terminated, _, _ = env.step(rng.uniform(-1, 1, 6))
        mujoco.mj_forward(base.model, base.data)
        x = torch.as_tensor(_state(env))
        right, left = walker_feet_x(x)
        assert right.item() == pytest.approx(base.data.geom_xpos[right_id][0], abs=1e-9)
        assert left.item() == pytest.approx(base.data.geom_xpos[left_id][0], abs=1e-9)
        np.testing.assert_allclose(walker_observation(x).numpy(), obs, atol=1e-12)
        if terminated:
            env.reset()


def test_walker_cost_with_zero_shaping_is_the_envs_negative_reward():
    cost = WalkerCost(height_weight=0, angle_weight=0, feet_weight=0, health_weight=0)
    env = gym.make("Walker2d-v5")
    env.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(60):
        previous = torch.as_tensor(_state(env))
        action = rng.uniform(-1, 1, 6)
        _, reward, terminated, _, _ = env.step(action)
        x = torch.as_tensor(_state(env))
        value = cost.running(x[None], torch.as_tensor(action)[None], 0, previous=previous[None])
        assert value.item() == pytest.approx(-reward, abs=1e-6)
        if terminated:
            break
    with pytest.raises(ValueError, match="previous"):
        cost.running(x[None], torch.zeros(1, 6))
    with pytest.raises(ValueError, match="feet_weight"):
        WalkerCost(feet_weight=-1)


def test_walker_cost_is_terrain_relative_and_differentiable():
    stairs = StairsTerrain(start=0.0, step_height=0.2, step_depth=1.0, num_steps=2)
    flat, on_stairs = WalkerCost(), WalkerCost(terrain=stairs)
    x = torch.zeros(1, 18)
    x[0, 0], x[0, 1] = 0.5, 1.2 + 0.2  # 1.2 m above the first tread
    assert on_stairs.healthy(x).item() and on_stairs.torso_height(x).item() == pytest.approx(1.2)
    assert flat.torso_height(x).item() == pytest.approx(1.4)
    u = torch.zeros(1, 6, requires_grad=True)
    x_next = x.clone().requires_grad_(True)
    on_stairs.running(x_next, u, 0, previous=x).sum().backward()
    assert torch.isfinite(x_next.grad).all() and x_next.grad[0, 1] < 0  # higher torso, lower cost


# -- metric ----------------------------------------------------------------------------------------------
def test_walking_time_on_synthetic_traces():
    dt = 0.1
    never = 1.2 + 0.05 * np.sin(np.arange(50))
    assert walking_time(never, dt) == pytest.approx(4.9)
    # peaks at 1, 3 and 5 (samples), then the fall below 1 m at sample 8
    trace = np.array([1.20, 1.25, 1.20, 1.26, 1.21, 1.24, 1.15, 1.05, 0.95, 0.7, 0.5])
    assert walking_time(trace, dt) == pytest.approx(0.5)
    assert walking_time(np.array([1.3, 1.1, 0.9]), dt) == pytest.approx(0.0)  # falling from the start: peak at 0
    assert walking_time(np.array([0.9, 0.8]), dt) == 0.0
    # a dip below 1 m that the walker recovers from is not a fall (the PPO gait's start)
    dip = np.array([1.2, 1.1, 0.97, 0.96, 1.05, 1.2, 1.3, 1.2, 1.25])
    assert walking_time(dip, dt) == pytest.approx(0.8)
    assert walking_time(np.concatenate((dip, [1.1, 0.9, 0.7])), dt) == pytest.approx(0.8)  # peak at 8
    # the env ended the episode (a fall by pitch) with the torso still above 1 m
    assert walking_time(np.array([1.2, 1.3, 1.2, 1.25, 1.1]), dt, terminated=True) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="dt"):
        walking_time(trace, 0)
    states = np.zeros((len(trace), 18))
    states[:, 0] = np.arange(len(trace)) * 0.2
    states[:, 1] = trace
    metrics = walker_metrics(states, dt)
    assert metrics["walking_time"] == pytest.approx(0.5) and metrics["fell"] == 1.0
    assert metrics["distance"] == pytest.approx(1.0) and metrics["mean_speed"] == pytest.approx(2.0)
    stairs = StairsTerrain(start=0.3, step_height=0.05, step_depth=0.2, num_steps=5)
    climbed = walker_metrics(states + np.array([0, 0.2] + [0] * 16), dt, stairs)
    assert climbed["stairs_climbed"] == 2.0  # up to x = 0.8 (two treads) before the walk ends at sample 5


# -- CLI -------------------------------------------------------------------------------------------------
@pytest.mark.skipif(not SHIPPED_REFERENCE.is_file() or not SHIPPED_WALKER_DYNAMICS.is_file(),
                    reason="shipped walker files not installed")
@pytest.mark.parametrize("env_name", ["walker2d", "walker2d_stairs"])
def test_short_walker_run_through_the_cli(tmp_path, env_name):
    args = ["agent=soppi", f"env={env_name}", "agent.num_samples=8", "agent.horizon=5", "agent.nthread=1",
            "episode_steps=20", "progress=false", f"hydra.run.dir={tmp_path}/run"]
    result = subprocess.run([sys.executable, "-m", "soppi_gym", *args], capture_output=True, text=True,
                            timeout=600, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert result.returncode == 0, result.stderr[-3000:]
    record = json.loads((tmp_path / "run" / "result.json").read_text())
    metrics = record["metrics"]
    assert record["status"] == "complete" and len(record["series"]["action"]) == 20
    assert 0 < metrics["walking_time"] <= 20 * 0.008 + 1e-9 and metrics["distance"] > 0


@pytest.mark.slow
@pytest.mark.skipif(not SHIPPED_REFERENCE.is_file() or not SHIPPED_WALKER_DYNAMICS.is_file(),
                    reason="shipped walker files not installed")
@pytest.mark.parametrize("agent_class", [MPPIAgent, SOPPIAgent])
def test_planners_walk_300_steps_without_falling(agent_class):
    # the tuning run's size (K=64, H=50, seed 100): ~1.5 min (MPPI) / ~4 min (SOPPI) on one core
    from soppi_gym.experiments.runner import run_episode

    env = gym.make("Walker2d-v5")
    agent = agent_class(env, num_samples=64, horizon=50, nthread=1)
    episode = run_episode(agent, env, max_steps=300, seed=100)
    metrics = walker_metrics(episode.states, episode.dt, None, episode.terminated)
    assert len(episode.actions) == 300 and metrics["fell"] == 0.0 and metrics["distance"] > 1.0


def test_any_agent_takes_a_callable_reference_on_any_env():
    # the cart-pole (an analytic torch model): a constant reference warm-starts the plan and is tracked
    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    agent = SOPPIAgent(env, reference=lambda obs: np.array([2.5]), reference_weight=0.3, num_samples=16,
                       horizon=8)
    obs, _ = env.reset(seed=0)
    agent.predict(obs, episode_start=np.array([True]))
    assert torch.equal(agent.reference.last_reference, torch.full((8, 1), 2.5))
    assert agent.cost.weight == 0.3
    plan = agent._plan_states[0]
    prepared = agent.reference.prepare(torch.as_tensor(env.unwrapped.state), plan, agent.model, agent.cost)
    assert prepared.nominal[-1].item() == 2.5 and torch.equal(prepared.nominal[:-1], plan.nominal[:-1])


def test_render_strip_of_a_recorded_run(tmp_path):
    from soppi_gym.experiments.render import main as render_main
    from soppi_gym.experiments.results import write_json_atomic

    os.environ.setdefault("MUJOCO_GL", "egl")
    env = gym.make("soppi_gym/Walker2dStairs-v0")
    env.reset(seed=0)
    states = [_state(env)]
    for _ in range(5):
        env.step(np.zeros(6))
        states.append(_state(env))
    record = {"status": "complete", "label": "zeros", "seed": 0, "dt": 0.008, "metrics": {},
              "config": {"agent": {"name": "mppi"},
                         "env": {"name": "walker2d_stairs", "id": "soppi_gym/Walker2dStairs-v0", "kwargs": None}},
              "series": {"state": np.array(states[1:]).tolist()}}
    write_json_atomic(tmp_path / "result.json", record)
    path = render_main([str(tmp_path / "result.json"), "--frames", "3"])
    assert path == tmp_path / "strip.png" and path.stat().st_size > 1000
