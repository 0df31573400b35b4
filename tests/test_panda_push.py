"""The pushing task: the Panda scene from gymnasium-robotics' files, the push primitive on the real arm,
action clipping, the learned push model, the push metrics and report pieces, and a short CLI run.
Real MuJoCo, real torch, real Hydra, small sizes."""

import json
import math
import os
import pickle
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import soppi_gym
from soppi_gym import MPPIAgent, SOPPIAgent
from soppi_gym.costs.push import push_cost
from soppi_gym.envs.panda_push import (
    PUSH_ACTION_HIGH,
    PUSH_ACTION_LOW,
    SHIPPED_PUSH_DYNAMICS,
    PandaPushEnv,
    franka_assets_dir,
)
from soppi_gym.experiments.collect import collect_transitions
from soppi_gym.experiments.push_metrics import distance_errors, push_metrics
from soppi_gym.models.learned import RecurrentDynamicsModel


@pytest.fixture(scope="module")
def env():
    environment = PandaPushEnv()
    yield environment
    environment.close()


def _push(env, pose, action):
    env.reset(options={"block_pose": pose})
    before = env.block_pose()
    _, reward, terminated, _truncated, info = env.step(np.asarray(action, dtype=np.float32))
    return env.block_pose() - before, reward, terminated, info


def test_scene_uses_the_gymnasium_robotics_panda_in_place(env):
    folder = franka_assets_dir()
    assert (folder / "chain.xml").is_file()
    meshes = {env.model.mesh(i).name for i in range(env.model.nmesh)}
    assert {"link0_col", "hand_viz"} <= meshes
    assert env.model.nu == 9 and env.model.nq == 9 + 7  # 7 arm joints, 2 fingers, the block's free joint
    # no copy of the Panda model in our package
    package = Path(soppi_gym.__file__).resolve().parent
    assert not list(package.rglob("chain.xml")) and not list(package.rglob("*.stl"))


@pytest.mark.parametrize(("pose", "action", "direction"), [
    ((0.5, 0.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0)),
    ((0.5, 0.0, 0.0), (0.0, 0.6, 1.0), (math.cos(0.6), math.sin(0.6))),
    ((0.5, 0.0, 0.0), (0.0, -0.6, 1.0), (math.cos(0.6), -math.sin(0.6))),
    ((0.5, -0.05, math.pi / 2), (0.0, 0.0, 1.0), (0.0, 1.0)),  # the lower edge now faces −y
])
def test_push_moves_the_block_in_the_commanded_direction(env, pose, action, direction):
    moved, _, terminated, info = _push(env, pose, action)
    step = np.linalg.norm(moved[:2])
    assert 0.06 < step < 0.11  # ℓ = 1: about 0.1 m past contact
    cosine = float(moved[:2] @ np.asarray(direction)) / step
    assert cosine > 0.9, (moved, direction)
    assert not terminated and not info["action_clipped"]
    # the arm did it: the block was touched by the pusher and the tip ended above the table
    assert info["tip_position"][2] > 0.1


def test_push_length_scales_the_displacement(env):
    short, _, _, _ = _push(env, (0.5, 0.0, 0.0), (0.0, 0.0, 0.3))
    long, _, _, _ = _push(env, (0.5, 0.0, 0.0), (0.0, 0.0, 1.0))
    none, _, _, _ = _push(env, (0.5, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert abs(none[0]) < 0.005
    assert 0.015 < short[0] < 0.045 < 0.07 < long[0]


def test_off_centre_pushes_turn_the_block_opposite_ways(env):
    left, _, _, _ = _push(env, (0.5, 0.0, 0.0), (1.0, 0.0, 1.0))  # contact at +y: the block turns clockwise
    right, _, _, _ = _push(env, (0.5, 0.0, 0.0), (-1.0, 0.0, 1.0))
    assert left[2] < -0.05 and right[2] > 0.05


def test_actions_outside_the_bounds_are_clipped_and_reported(env):
    env.reset()
    observation, reward, _terminated, _truncated, info = env.step(np.array([3.0, -4.0, 2.0], dtype=np.float32))
    assert info["action_clipped"]
    np.testing.assert_allclose(info["action"], [1.0, -math.pi / 2, 1.0], rtol=1e-6)
    assert np.all(np.isfinite(observation)) and math.isfinite(reward)
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.array([np.nan, 0.0, 0.5], dtype=np.float32))
    with pytest.raises(ValueError, match="three numbers"):
        env.step(np.zeros(2, dtype=np.float32))


def test_reward_is_minus_the_push_cost_and_observation_holds_pose_and_target(env):
    observation, info = env.reset()
    np.testing.assert_allclose(observation[:3], [0.4, 0.0, math.pi / 5], atol=1e-6)
    np.testing.assert_allclose(observation[3:], [0.8, 0.0, 0.0])
    observation, reward, _, _, info = env.step(np.array([0.0, 0.0, 0.5], dtype=np.float32))
    cost = push_cost()
    expected = cost.running(torch.tensor(info["block_pose"])[None], torch.zeros(1, 3))
    assert reward == pytest.approx(-float(expected), rel=1e-6)
    assert info["distance_error"] == pytest.approx(float(np.linalg.norm(info["block_pose"][:2] - [0.8, 0.0])))


def test_pushes_are_cut_to_the_arms_reach(env):
    moved, _, _, info = _push(env, (0.8, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert info["pushed"] and info["reach_limited"]
    assert 0.0 < moved[0] < 0.07  # cut short at the reach
    # a block beyond the reach cannot be pushed back: the arm does not start the push
    moved, _, _, info = _push(env, (0.9, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert not info["pushed"] and np.abs(moved).max() < 1e-6


def test_yaw_is_continuous_across_pi(env):
    # an off-centre push turns the block by ~0.7 rad; from θ = −π + 0.02 clockwise it must go below −π
    moved, _, _, _ = _push(env, (0.55, 0.0, -math.pi + 0.02), (1.0, 0.0, 1.0))
    assert -1.0 < moved[2] < -0.3 and env.block_pose()[2] < -math.pi
    moved, _, _, _ = _push(env, (0.55, 0.0, math.pi - 0.02), (-1.0, 0.0, 1.0))
    assert 0.3 < moved[2] < 1.0 and env.block_pose()[2] > math.pi


def test_bad_constructor_arguments_name_the_parameter():
    with pytest.raises(ValueError, match="start must be three"):
        PandaPushEnv(start=(0.4, 0.0))
    with pytest.raises(ValueError, match="push_speed"):
        PandaPushEnv(push_speed=0.0)
    with pytest.raises(ValueError, match="render_mode"):
        PandaPushEnv(render_mode="human")


def test_registered_env_checks_pickles_and_renders_headless():
    os.environ.setdefault("MUJOCO_GL", "egl")
    env = gym.make("soppi_gym/PandaPush-v0", render_mode="rgb_array", width=160, height=120)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.spec.max_episode_steps == 20
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.std() > 1
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    np.testing.assert_allclose(clone.reset()[0], env.reset()[0])
    env.close()


def test_collect_transitions_records_block_poses():
    env = gym.make("soppi_gym/PandaPush-v0", random_start=True, max_episode_steps=3)
    data = collect_transitions(env, 4, seed=0, action_smoothing=0.0)
    assert data.num_steps == 4
    assert all(s.shape[1] == 3 for s in data.states) and all(a.shape[1] == 3 for a in data.actions)
    low, high = PUSH_ACTION_LOW, PUSH_ACTION_HIGH
    assert all(np.all((a >= low) & (a <= high)) for a in data.actions)
    env.close()


def test_shipped_push_model_loads_with_weights_only_and_predicts_a_push(env):
    payload = torch.load(SHIPPED_PUSH_DYNAMICS, weights_only=True)
    assert payload["metadata"]["env_id"] == "soppi_gym/PandaPush-v0"
    model = RecurrentDynamicsModel.load(SHIPPED_PUSH_DYNAMICS, nx=3, nu=3, env_id="soppi_gym/PandaPush-v0")
    assert model.extra["model_mse"] < 0.5 * model.extra["zero_change_mse"]
    moved, _, _, _ = _push(env, (0.5, 0.0, 0.0), (0.0, 0.0, 1.0))
    with torch.no_grad():
        predicted = model.step(torch.tensor([[0.5, 0.0, 0.0]]), torch.tensor([[0.0, 0.0, 1.0]]))[0].numpy()
    assert np.linalg.norm(predicted[:2] - (np.array([0.5, 0.0]) + moved[:2])) < 0.03


def test_agents_plan_with_the_learned_model_and_move_the_block_towards_the_target():
    env = gym.make("soppi_gym/PandaPush-v0")
    observation, _ = env.reset(seed=0)
    for agent_class in (MPPIAgent, SOPPIAgent):
        agent = agent_class(env, num_samples=64, seed=0)
        assert isinstance(agent.model, RecurrentDynamicsModel)
        assert agent.config.horizon == 10
        action, _ = agent.predict(observation)
        assert action.shape == (3,) and env.action_space.contains(action)
    start = distance_errors(observation[None, :3], (0.8, 0.0, 0.0))[0]
    for _ in range(2):
        action, _ = agent.predict(observation)
        observation, *_ = env.step(action)
    assert distance_errors(observation[None, :3], (0.8, 0.0, 0.0))[0] < start - 0.02
    env.close()


def test_push_metrics_on_synthetic_trajectories():
    target = (0.8, 0.0, 0.0)
    poses = np.array([[0.4, 0.0, 0.6], [0.6, 0.01, 0.3], [0.83, -0.02, 0.1], [0.81, 0.004, -0.05]])
    m = push_metrics(poses, target, tolerance=0.015)
    assert m["distance_error_mm"] == pytest.approx(math.hypot(10, 4), rel=1e-6)
    assert m["along_error_mm"] == pytest.approx(10, rel=1e-6)
    assert m["lateral_error_mm"] == pytest.approx(4, rel=1e-6)
    assert m["angle_error_deg"] == pytest.approx(math.degrees(0.05), rel=1e-6)
    assert m["overshoot_mm"] == pytest.approx(30, rel=1e-6)
    assert m["pushes_to_tolerance"] == 3.0
    short = push_metrics(poses[:2], target)
    assert short["overshoot_mm"] == 0.0 and short["pushes_to_tolerance"] is None
    with pytest.raises(ValueError, match="poses"):
        push_metrics(np.zeros((3, 2)), target)


def test_short_push_run_through_the_cli(tmp_path):
    args = ["agent=soppi_noisy", "env=panda_push", "episode_steps=2", "agent.num_samples=32", "gradient_noise=0.5",
            "progress=false", f"hydra.run.dir={tmp_path}"]
    result = subprocess.run([sys.executable, "-m", "soppi_gym", *args], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    record = json.loads((tmp_path / "result.json").read_text())
    assert record["status"] == "complete"
    assert record["planner_config"]["gradient_noise_std"] == 0.5
    assert "gradient noise σ=0.5" in record["label"]
    assert len(record["series"]["distance_error_mm"]) == 3
    assert record["metrics"]["distance_error_mm"] == pytest.approx(record["series"]["distance_error_mm"][-1])
    assert np.asarray(record["series"]["state"]).shape == (2, 3)


def test_push_report_pairs_rows_at_equal_gradient_noise_and_draws_fig_6(tmp_path):
    from hydra import compose, initialize_config_module

    from soppi_gym.experiments.app import run_experiment
    from soppi_gym.experiments.report import write_report

    agents = ("mppi", "soppi", "stein_mpc_autograd", "soppi_noisy", "stein_mpc_noisy")
    for agent in agents:
        for seed in (0, 1):
            overrides = [f"agent={agent}", "env=panda_push", "episode_steps=1", "agent.num_samples=16",
                         "gradient_iterations=2", f"seed={seed}", "progress=false"]
            with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
                cfg = compose(config_name="config", overrides=overrides)
            run_experiment(cfg, tmp_path / f"{agent}_{seed}")
    report = write_report(tmp_path).read_text()
    assert "distance_error_mm" in report and "overshoot_mm" in report
    assert (tmp_path / "push_distance.png").is_file()
    assert not (tmp_path / "first_actions.png").exists()  # a 1-D action figure (the cart-pole's)
    pairs = [line for line in report.splitlines() if "Welch p" in line]
    noisy = [line for line in pairs if line.startswith("| SOPPI") and "σ=1" in line.split(" vs ")[0]]
    # noisy SOPPI is compared with noisy Stein MPC and with MPPI, never with noise-free Stein MPC
    assert any("Stein MPC" in line.split(" vs ")[1] and "σ=1" in line.split(" vs ")[1] for line in noisy)
    assert any("MPPI" in line.split(" vs ")[1] for line in noisy)
    assert not any("Stein MPC" in line.split(" vs ")[1] and "σ=1" not in line.split(" vs ")[1] for line in noisy)


@pytest.mark.slow
@pytest.mark.parametrize("agent_class", [MPPIAgent, SOPPIAgent])
def test_planners_push_the_block_to_the_target_within_3_cm(agent_class):
    from soppi_gym.experiments.runner import run_episode

    env = gym.make("soppi_gym/PandaPush-v0")
    episode = run_episode(agent_class(env, seed=0), env, seed=0)
    metrics = push_metrics(episode.states, (0.8, 0.0, 0.0))
    assert metrics["distance_error_mm"] < 30, metrics
    env.close()
