"""The point-mass obstacle tasks (issue 20 §2): the env, its model, cost and metrics, and a planner that solves it."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from hydra import compose, initialize_config_module
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import soppi_gym  # noqa: F401  (registers the envs)
from soppi_gym.agents import MPPIAgent
from soppi_gym.costs.obstacles import ObstacleCost, ObstacleCourse, segment_clearance
from soppi_gym.envs.point_mass_obstacle import GAP_COURSE, OBSTACLE_COURSE, PointMassObstacleEnv
from soppi_gym.experiments.app import run_experiment
from soppi_gym.experiments.obstacle_metrics import obstacle_metrics
from soppi_gym.experiments.results import NEVER_METRICS, NONNEGATIVE_METRICS, SIGNED_METRICS
from soppi_gym.experiments.runner import run_episode
from soppi_gym.models.point_mass import PointMassDynamics, PointMassParams

ENV_IDS = ["soppi_gym/PointMassObstacle-v0", "soppi_gym/PointMassGap-v0"]
METRICS = ("success", "collided", "time_to_goal", "path_length", "min_clearance")


def _route(sign: float, steps: int, coast: int = 0, brake: float = -0.3) -> np.ndarray:
    """A route round the obstacle from (0, 0) at 2.5 m/s, braking lightly: full lateral acceleration towards
    ``sign`` (+1 above, −1 below) for ``steps``, ``coast`` steps without, as many back, then a stop."""
    return np.array([(brake, sign)] * steps + [(brake, 0.0)] * coast + [(brake, -sign)] * steps + [(-1.0, 0.0)] * 6)


def _drive(env: PointMassObstacleEnv, actions: np.ndarray) -> tuple[bool, float]:
    """Step ``env`` from (0, 0) at 2.5 m/s through ``actions``: (whether it collided, the least clearance)."""
    env.reset(options={"state": [0.0, 0.0, 2.5, 0.0]})
    clearances = []
    for action in actions:
        _, _, terminated, _, info = env.step(action)
        clearances.append(info["clearance"])
        assert info["collided"] == terminated
        if terminated:
            return True, min(clearances)
    return False, min(clearances)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_passes_gymnasium_and_sb3_checks(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the unbounded observation box's advice
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped)
    env.reset(seed=3)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert env.spec.max_episode_steps == 80


def test_reset_is_seeded_and_starts_at_the_course_start():
    env = gym.make(ENV_IDS[0])
    first, _ = env.reset(seed=5)
    again, _ = env.reset(seed=5)
    other, _ = env.reset(seed=6)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    assert np.all(np.abs(first[:2] - np.array(OBSTACLE_COURSE.start)) <= 0.05)
    np.testing.assert_array_equal(first[2:], OBSTACLE_COURSE.start_velocity)
    assert gym.make(ENV_IDS[1]).unwrapped.course == GAP_COURSE


def test_model_step_matches_a_hand_computation():
    params = PointMassParams(dt=0.1, max_accel=2.0, damping=0.5)
    model = PointMassDynamics(params)
    x = torch.tensor([[1.0, -2.0, 0.5, 1.0], [0.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    u = torch.tensor([[1.0, -0.5], [0.25, 0.0]], dtype=torch.float64)
    # v' = v (1 − dt c) + dt a u;  p' = p + dt v'
    vx = 0.5 * 0.95 + 0.1 * 2.0 * 1.0
    vy = 1.0 * 0.95 + 0.1 * 2.0 * -0.5
    expected = torch.tensor([[1.0 + 0.1 * vx, -2.0 + 0.1 * vy, vx, vy], [0.005, 0.0, 0.05, 0.0]], dtype=torch.float64)
    torch.testing.assert_close(model.step(x, u), expected)
    assert (model.nx, model.nu, model.differentiable) == (4, 2, True)
    low = model.step(x.float(), u.float())
    assert low.dtype == torch.float32 and low.shape == (2, 4)
    assert model.step(x.expand(3, 2, 4), u.expand(3, 2, 2)).shape == (3, 2, 4)  # any leading dims


def test_model_and_cost_gradients_are_finite_and_match_finite_differences():
    model = PointMassDynamics()
    cost = ObstacleCost(GAP_COURSE)
    generator = torch.Generator().manual_seed(0)
    x = torch.cat([torch.rand(6, 2, generator=generator, dtype=torch.float64) * torch.tensor([4.0, 3.0])
                   - torch.tensor([0.0, 1.5]), torch.randn(6, 2, generator=generator, dtype=torch.float64)], dim=1)
    u = torch.rand(6, 2, generator=generator, dtype=torch.float64) * 2 - 1
    x.requires_grad_(True)
    u.requires_grad_(True)

    def step_cost(x, u):
        return cost.running(model.step(x, u), u) + cost.terminal(model.step(x, u))

    total = step_cost(x, u).sum()
    grad_x, grad_u = torch.autograd.grad(total, (x, u))
    assert torch.isfinite(grad_x).all() and torch.isfinite(grad_u).all() and grad_u.abs().sum() > 0
    assert torch.autograd.gradcheck(model.step, (x, u))
    assert torch.autograd.gradcheck(step_cost, (x, u))


def test_the_cost_is_symmetric_about_the_start_goal_line():
    mirror = torch.tensor([1.0, -1.0, 1.0, -1.0], dtype=torch.float64)
    for course in (OBSTACLE_COURSE, GAP_COURSE):
        cost = ObstacleCost(course)
        generator = torch.Generator().manual_seed(1)
        x = torch.randn(50, 4, generator=generator, dtype=torch.float64) * torch.tensor([2.0, 1.0, 2.0, 2.0])
        u = torch.rand(50, 2, generator=generator, dtype=torch.float64) * 2 - 1
        torch.testing.assert_close(cost.running(x * mirror, u * mirror[:2]), cost.running(x, u))
        torch.testing.assert_close(cost.terminal(x * mirror), cost.terminal(x))


def test_the_cost_barrier_is_steep_inside_and_small_well_outside():
    cost = ObstacleCost(OBSTACLE_COURSE)
    at = torch.tensor([[2.0, 0.0, 0.0, 0.0], [2.0, 0.61, 0.0, 0.0], [2.0, 0.9, 0.0, 0.0]], dtype=torch.float64)
    penalty = cost.penalty(at)
    assert penalty[0] > 1000 and penalty[2] < 0.1 < penalty[1]


@pytest.mark.parametrize("course", ["obstacle", "gap"])
def test_the_average_of_the_two_routes_collides_while_each_route_does_not(course):
    """The point of the task: the upper and lower routes are mirror images and both clear; their average (the
    model is linear: the straight line) hits the obstacle."""
    env = PointMassObstacleEnv(course=course)
    steps, coast = (6, 1) if course == "gap" else (7, 0)  # through a gap (y from ±0.6 to ±0.85), or round
    upper, lower = _route(+1.0, steps, coast), _route(-1.0, steps, coast)
    for route in (upper, lower):
        collided, clearance = _drive(env, route)
        assert not collided and clearance > 0.0
        assert env.state[0] > 2.6  # past the obstacles
    collided, clearance = _drive(env, (upper + lower) / 2)
    assert collided and clearance < 0.0
    np.testing.assert_allclose(((upper + lower) / 2)[:, 1], 0.0)


def test_metrics_on_hand_made_trajectories():
    course = OBSTACLE_COURSE
    dt = 0.1
    above = np.array([[0.0, 0.0], [1.0, 0.9], [2.0, 0.9], [3.0, 0.9], [3.9, 0.1], [4.0, 0.0]])
    metrics = obstacle_metrics(above, dt, course)
    assert metrics["success"] == 1.0 and metrics["collided"] == 0.0
    assert metrics["time_to_goal"] == pytest.approx(0.4)  # (3.9, 0.1) is within 0.2 m of the goal
    expected_length = np.linalg.norm(np.diff(above[:5], axis=0), axis=1).sum()
    assert metrics["path_length"] == pytest.approx(expected_length)
    assert metrics["min_clearance"] == pytest.approx(0.3)  # 0.9 − 0.6 above the circle's top
    short = np.array([[0.0, 0.0], [1.0, 0.0], [1.3, 0.0]])  # stopped 0.1 m short of the circle
    metrics = obstacle_metrics(short, dt, course)
    assert metrics["collided"] == 0.0 and metrics["success"] == 0.0 and metrics["time_to_goal"] is None
    assert metrics["min_clearance"] == pytest.approx(0.1) and metrics["path_length"] == pytest.approx(1.3)
    metrics = obstacle_metrics(np.array([[0.0, 0.0], [1.5, 0.0]]), dt, course)
    assert metrics["collided"] == 1.0 and metrics["min_clearance"] == pytest.approx(-0.1)  # 0.1 m inside
    jump = np.array([[1.3, 0.5], [2.7, 0.5]])  # both ends outside the circle, the segment through it
    assert obstacle_metrics(jump, dt, course)["collided"] == 1.0
    assert segment_clearance(course, jump[:1], jump[1:])[0] == pytest.approx(0.5 - 0.6)
    hit_then_goal = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]])
    metrics = obstacle_metrics(hit_then_goal, dt, course)
    assert metrics["collided"] == 1.0 and metrics["success"] == 0.0 and metrics["time_to_goal"] == pytest.approx(0.2)
    assert set(METRICS) <= NONNEGATIVE_METRICS | SIGNED_METRICS and "time_to_goal" in NEVER_METRICS
    with pytest.raises(ValueError):
        ObstacleCourse(start=(2.0, 0.0))  # inside the obstacle


def test_mppi_reaches_the_goal_without_collision_with_the_task_defaults():
    env = gym.make(ENV_IDS[0])
    agent = MPPIAgent(env, seed=0)
    config = agent.config
    assert (config.num_samples, config.horizon, config.temperature) == (64, 20, 1.0)
    assert config.noise_sigma == 1.0 and config.sigma_fraction is None  # σ tuned: the whole half-range
    episode = run_episode(agent, env, seed=0)
    metrics = obstacle_metrics(episode.states, episode.dt, env.unwrapped.course)
    assert metrics["success"] == 1.0 and metrics["collided"] == 0.0, metrics
    assert metrics["time_to_goal"] < 5.0 and metrics["min_clearance"] > 0.0


@pytest.mark.parametrize("env_choice", ["point_mass_obstacle", "point_mass_gap"])
def test_the_app_runs_a_short_episode_and_records_the_obstacle_metrics(env_choice, tmp_path):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        cfg = compose(config_name="config", overrides=["agent=mppi", f"env={env_choice}", "agent.num_samples=16",
                                                       "episode_steps=5", "progress=false"])
    record = run_experiment(cfg, tmp_path)
    assert record["status"] == "complete" and len(record["series"]["action"]) == 5
    metrics = record["metrics"]
    assert set(METRICS) <= set(metrics)
    assert metrics["time_to_goal"] is None and metrics["success"] == 0.0 and metrics["collided"] == 0.0
    assert metrics["length"] == 5.0 and metrics["path_length"] > 0.5


def test_a_larger_clearance_and_more_successes_are_better_in_the_report():
    from soppi_gym.experiments.significance import HIGHER_IS_BETTER

    assert {"success", "min_clearance"} <= HIGHER_IS_BETTER
    assert "time_to_goal" not in HIGHER_IS_BETTER and "path_length" not in HIGHER_IS_BETTER
