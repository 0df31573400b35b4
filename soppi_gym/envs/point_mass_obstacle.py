"""A 2-D point mass that must reach a goal behind an obstacle: a task where the modes of the plan matter.

``soppi_gym/PointMassObstacle-v0``: the point mass starts at (0, 0) moving at 2.5 m/s straight at a circle
of radius 0.6 m centred at (2, 0), on the line to the goal at (4, 0), in an arena x ∈ [−1, 5], y ∈ [−2, 2].
By symmetry, the route above the circle and the route below it are equally good; their average (the model
is linear, so averaging two action sequences averages their trajectories) is the straight line, through
the obstacle. It cannot stop in time (its braking distance, about 1.5 m, is longer than the 1.4 m to the
circle), so it must commit to a side within about half a second: a planner that averages its samples across
the two modes, or hesitates between them, drives into it.

``soppi_gym/PointMassGap-v0``: the harder variant. The straight line is blocked by the same circle, flanked
by circles of radius 0.65 m at (2, ±1.5) that close off the arena walls, leaving two narrow gaps (0.25 m wide,
between y = ±0.6 and ±0.85), again mirror images of each other.

- **State, observation**: ``[x, y, vx, vy]`` (m, m/s), also ``env.unwrapped.state``; the model is
  :class:`~soppi_gym.models.point_mass.PointMassDynamics` (dt 0.1 s, semi-implicit Euler, 2 m/s² per unit
  action, damping 0.1 /s).
- **Action**: ``[ux, uy]`` ∈ [−1, 1]² (clipped), the acceleration as a fraction of ``max_accel``.
- **Reset**: the course's start position plus seeded uniform noise of ±``start_noise`` m per axis (which
  breaks the tie between the two routes), at the course's start velocity.
- **Reward**: −(the running cost of :class:`~soppi_gym.costs.obstacles.ObstacleCost`) at the next state.
- **Termination**: a collision ends the episode (``terminated=True``): the straight segment of the step hits
  an obstacle or leaves the arena (checked exactly on the segment, so a fast step cannot jump through an
  obstacle edge). Reaching the goal does not end it: the planner is expected to stay there. ``info`` holds
  ``cost``, ``collided``, ``reached`` (within ``goal_radius`` of the goal at this step) and ``clearance``
  (of the step's segment, m). The episode is truncated by the registration's ``max_episode_steps`` (80
  steps, 8 s).
- **Success** (:func:`soppi_gym.experiments.obstacle_metrics.obstacle_metrics`): the goal reached within its
  radius (0.2 m) without any collision.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from soppi_gym.core.task import PlanningTask
from soppi_gym.costs.obstacles import ObstacleCost, ObstacleCourse, segment_clearance
from soppi_gym.envs.defaults import point_mass_obstacle as tuned
from soppi_gym.envs.wrappers import real_array
from soppi_gym.models.point_mass import PointMassDynamics, PointMassParams

__all__ = ["COURSES", "GAP_COURSE", "OBSTACLE_COURSE", "PointMassObstacleEnv"]

OBSTACLE_COURSE = ObstacleCourse(start_velocity=(2.5, 0.0))
"""One circle of radius 0.6 m at (2, 0) between the start (0, 0), left at 2.5 m/s towards it, and the goal
(4, 0)."""

GAP_COURSE = ObstacleCourse(start_velocity=(2.5, 0.0),
                            obstacles=((2.0, 0.0, 0.6), (2.0, 1.5, 0.65), (2.0, -1.5, 0.65)))
"""Three circles across the arena leaving two mirrored gaps 0.25 m wide (y from ±0.6 to ±0.85)."""

COURSES = {"obstacle": OBSTACLE_COURSE, "gap": GAP_COURSE}
"""The named courses ``PointMassObstacleEnv(course=...)`` accepts."""


class PointMassObstacleEnv(gym.Env):
    """Gymnasium env ``soppi_gym/PointMassObstacle-v0`` (and ``soppi_gym/PointMassGap-v0``, ``course="gap"``).

    Args:
        render_mode: ``None`` or ``"rgb_array"`` (a numpy raster, no extra package).
        course: ``"obstacle"`` (default), ``"gap"`` or an :class:`~soppi_gym.costs.obstacles.ObstacleCourse`.
        params: the point mass's dt, acceleration bound and damping.
        cost: the task cost (reward = −running cost); default ``ObstacleCost(course)``.
        start_noise: the half-width (m) of the uniform noise added to each start coordinate at reset.

    ``reset(options={"state": [x, y, vx, vy]})`` starts from another state.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        render_mode: str | None = None,
        course: str | ObstacleCourse = "obstacle",
        params: PointMassParams | None = None,
        cost: ObstacleCost | None = None,
        start_noise: float = 0.05,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if isinstance(course, str):
            if course not in COURSES:
                raise ValueError(f"course must be one of {sorted(COURSES)} or an ObstacleCourse, got {course!r}")
            course = COURSES[course]
        if not isinstance(course, ObstacleCourse):
            raise TypeError(f"course must be a name or an ObstacleCourse, got {type(course).__name__}")
        if not (isinstance(start_noise, (int, float)) and math.isfinite(start_noise) and start_noise >= 0):
            raise ValueError(f"start_noise must be a finite number >= 0, got {start_noise!r}")
        self.render_mode = render_mode
        self.course = course
        self.params = params or PointMassParams()
        self.cost = cost or ObstacleCost(course)
        self.start_noise = float(start_noise)
        self.dynamics = PointMassDynamics(self.params)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.params.dt)}
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)
        self.state = np.array([*course.start, *course.start_velocity])

    @property
    def dt(self) -> float:
        """Seconds per env step."""
        return self.params.dt

    def planning_task(self) -> PlanningTask:
        """The env's own differentiable model and cost, with the planner values set for it
        (:mod:`soppi_gym.envs.defaults.point_mass_obstacle`)."""
        return PlanningTask(dynamics=PointMassDynamics(self.params), cost=self.cost,
                            hyperparameters=tuned.hyperparameters)

    def get_state(self) -> np.ndarray:
        """A copy of the state ``[x, y, vx, vy]`` (the :class:`~soppi_gym.envs.wrappers.CloneableState` protocol)."""
        return self.state.copy()

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_state`."""
        self.state = self._check_state(state, "state")

    @staticmethod
    def _check_state(value: Any, name: str) -> np.ndarray:
        state = real_array(value, name).reshape(-1)
        if state.shape != (4,) or not np.all(np.isfinite(state)):
            raise ValueError(f"{name} must be 4 finite numbers [x, y, vx, vy], got {value!r}")
        return state.astype(np.float64).copy()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start at the course's start plus seeded noise, at rest (or at ``options["state"]``). Returns
        ``(obs, info)``."""
        super().reset(seed=seed)
        if options and "state" in options:
            self.state = self._check_state(options["state"], "options['state']")
        else:
            noise = self.np_random.uniform(-self.start_noise, self.start_noise, size=2)
            self.state = np.array([*(np.asarray(self.course.start) + noise), *self.course.start_velocity])
        return self.state.copy(), {}

    def step(self, action):
        """Apply the acceleration (clipped to [−1, 1]²). Returns ``(obs, reward, terminated, truncated, info)``;
        ``terminated`` at a collision."""
        u = real_array(action, "action").reshape(-1)
        if u.shape != (2,) or not np.all(np.isfinite(u)):
            raise ValueError(f"action must be two finite numbers [ux, uy], got {action!r}")
        u = np.clip(u, -1.0, 1.0).astype(np.float64)
        with torch.no_grad():
            x = torch.from_numpy(self.state).reshape(1, 4)
            x_next = self.dynamics.step(x, torch.from_numpy(u).reshape(1, 2))
            cost = float(self.cost.running(x_next, torch.from_numpy(u).reshape(1, 2))[0])
        previous = self.state
        self.state = x_next[0].numpy().copy()
        clearance = float(segment_clearance(self.course, previous[None, :2], self.state[None, :2])[0])
        collided = clearance < 0.0
        reached = bool(np.hypot(*(self.state[:2] - np.asarray(self.course.goal))) <= self.course.goal_radius)
        info = {"cost": cost, "collided": collided, "reached": reached, "clearance": clearance}
        return self.state.copy(), -cost, collided, False, info

    def render(self):
        """An RGB frame (H×W×3 uint8): the arena, the obstacles (grey), the goal (green) and the point mass
        (blue), drawn with numpy; None without ``render_mode``."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        x_min, x_max, y_min, y_max = self.course.arena
        scale = 60.0  # pixels per metre
        width, height = round((x_max - x_min) * scale), round((y_max - y_min) * scale)
        xs = x_min + (np.arange(width) + 0.5) / scale
        ys = y_max - (np.arange(height) + 0.5) / scale
        px, py = np.meshgrid(xs, ys)
        frame = np.full((height, width, 3), 255, dtype=np.uint8)
        for cx, cy, r in self.course.obstacles:
            frame[np.hypot(px - cx, py - cy) <= r] = (150, 150, 150)
        gx, gy = self.course.goal
        frame[np.hypot(px - gx, py - gy) <= self.course.goal_radius] = (60, 170, 60)
        frame[np.hypot(px - self.state[0], py - self.state[1]) <= 0.08] = (40, 70, 200)
        return frame
