"""An obstacle course for a 2-D point mass and its cost: reach a goal, keep clear of circles and the arena walls.

The state is ``[x, y, vx, vy]`` (:class:`~soppi_gym.models.point_mass.PointMassDynamics`). The cost of a step is

    L(x', u) = q_p ‖p' − g‖² + q_v ‖v'‖² + r ‖u‖² + Σ_obstacles B(d_i(p')) + Σ_walls B(d_wall(p'))
    B(d) = w s · softplus((m − d) / s)

with ``d_i`` the signed distance of the position to circle i's surface (negative inside) and ``d_wall`` to
each arena wall: a smooth barrier, ~0 beyond the margin ``m`` by a few widths ``s``, rising to ``w`` per
metre inside it (the gradient ``−w`` per metre of ``d``), so gradient-based planners (SOPPI's score) feel it.
The terminal cost is ``terminal_scale · (q_p ‖p − g‖² + q_v ‖v‖²)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

__all__ = ["ObstacleCost", "ObstacleCourse", "segment_clearance"]


def _finite(name: str, values: Sequence[float], length: int | None = None) -> tuple[float, ...]:
    values = tuple(float(v) for v in values)
    if (length is not None and len(values) != length) or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be {length or 'some'} finite numbers, got {values!r}")
    return values


@dataclass(frozen=True)
class ObstacleCourse:
    """The geometry of a point-mass task (metres): start, goal, circular obstacles and a rectangular arena.

    Attributes:
        start: the start position ``(x, y)``.
        start_velocity: the velocity ``(vx, vy)`` at the start (m/s).
        goal: the goal position ``(x, y)``.
        obstacles: circles ``(cx, cy, radius)``.
        arena: the walls ``(x_min, x_max, y_min, y_max)``; leaving the arena is a collision.
        goal_radius: the goal is reached within this distance.
    """

    start: tuple[float, float] = (0.0, 0.0)
    start_velocity: tuple[float, float] = (0.0, 0.0)
    goal: tuple[float, float] = (4.0, 0.0)
    obstacles: tuple[tuple[float, float, float], ...] = ((2.0, 0.0, 0.6),)
    arena: tuple[float, float, float, float] = (-1.0, 5.0, -2.0, 2.0)
    goal_radius: float = 0.2

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _finite("start", self.start, 2))
        object.__setattr__(self, "start_velocity", _finite("start_velocity", self.start_velocity, 2))
        object.__setattr__(self, "goal", _finite("goal", self.goal, 2))
        obstacles = tuple(_finite("each obstacle (cx, cy, radius)", o, 3) for o in self.obstacles)
        if any(o[2] <= 0 for o in obstacles):
            raise ValueError(f"obstacle radii must be > 0, got {obstacles!r}")
        object.__setattr__(self, "obstacles", obstacles)
        arena = _finite("arena (x_min, x_max, y_min, y_max)", self.arena, 4)
        if not (arena[0] < arena[1] and arena[2] < arena[3]):
            raise ValueError(f"arena must have x_min < x_max and y_min < y_max, got {arena!r}")
        object.__setattr__(self, "arena", arena)
        if not (math.isfinite(self.goal_radius) and self.goal_radius > 0):
            raise ValueError(f"goal_radius must be a finite number > 0, got {self.goal_radius!r}")
        for name, point in (("start", self.start), ("goal", self.goal)):
            if self.clearance(np.array(point)) <= 0:
                raise ValueError(f"the {name} {point} is inside an obstacle or outside the arena")

    def clearance(self, positions: np.ndarray) -> np.ndarray:
        """The signed distance (m) of positions ``[..., 2]`` to the nearest obstacle surface or arena wall
        (negative inside an obstacle or outside the arena) -> ``[...]``."""
        p = np.asarray(positions, dtype=np.float64)
        x_min, x_max, y_min, y_max = self.arena
        walls = np.minimum.reduce([p[..., 0] - x_min, x_max - p[..., 0], p[..., 1] - y_min, y_max - p[..., 1]])
        for cx, cy, r in self.obstacles:
            walls = np.minimum(walls, np.hypot(p[..., 0] - cx, p[..., 1] - cy) - r)
        return walls


def segment_clearance(course: ObstacleCourse, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The signed clearance (m) of the straight segments ``a → b`` (positions ``[N, 2]`` each) from the
    course's obstacles and walls -> ``[N]``: the least over each segment, exact for the circles (the closest
    point of the segment to each centre) and the walls (an arena is convex: its least is at an end point).
    A step that passes through an obstacle between two states outside it has a negative clearance."""
    a = np.atleast_2d(np.asarray(a, dtype=np.float64))
    b = np.atleast_2d(np.asarray(b, dtype=np.float64))
    x_min, x_max, y_min, y_max = course.arena
    ends = np.stack([a, b])
    walls = np.minimum.reduce([ends[..., 0] - x_min, x_max - ends[..., 0], ends[..., 1] - y_min,
                               y_max - ends[..., 1]]).min(axis=0)
    delta = b - a
    length2 = np.sum(delta * delta, axis=-1)
    for cx, cy, r in course.obstacles:
        centre = np.array([cx, cy])
        s = np.where(length2 > 0, np.sum((centre - a) * delta, axis=-1) / np.where(length2 > 0, length2, 1.0), 0.0)
        closest = a + np.clip(s, 0.0, 1.0)[:, None] * delta
        walls = np.minimum(walls, np.linalg.norm(closest - centre, axis=-1) - r)
    return walls


class ObstacleCost:
    """The point-mass obstacle cost (see the module docstring), batched over any leading dims.

    Args:
        course: the geometry (goal, obstacles, arena).
        goal_weight: q_p, per m² of distance to the goal.
        velocity_weight: q_v, per (m/s)² of speed.
        action_weight: r, per unit² of action.
        terminal_scale: the terminal cost's factor on the goal and velocity terms.
        obstacle_weight: w, the barrier's slope inside the margin (cost per metre, per step).
        barrier_width: s (m), the softness of the barrier.
        margin: m (m), where the barrier starts to rise (the obstacles as the planner sees them, inflated).
        wall_weight: w of the arena walls' barrier (default: ``obstacle_weight``).
    """

    def __init__(
        self,
        course: ObstacleCourse | None = None,
        goal_weight: float = 1.0,
        velocity_weight: float = 0.1,
        action_weight: float = 0.1,
        terminal_scale: float = 10.0,
        obstacle_weight: float = 2000.0,
        barrier_width: float = 0.03,
        margin: float = 0.05,
        wall_weight: float | None = None,
    ) -> None:
        self.course = course or ObstacleCourse()
        wall_weight = obstacle_weight if wall_weight is None else wall_weight
        values = {"goal_weight": goal_weight, "velocity_weight": velocity_weight, "action_weight": action_weight,
                  "terminal_scale": terminal_scale, "obstacle_weight": obstacle_weight, "margin": margin,
                  "wall_weight": wall_weight}
        for name, value in values.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not (isinstance(barrier_width, (int, float)) and math.isfinite(barrier_width) and barrier_width > 0):
            raise ValueError(f"barrier_width must be a finite number > 0, got {barrier_width!r}")
        self.goal_weight = float(goal_weight)
        self.velocity_weight = float(velocity_weight)
        self.action_weight = float(action_weight)
        self.terminal_scale = float(terminal_scale)
        self.obstacle_weight = float(obstacle_weight)
        self.barrier_width = float(barrier_width)
        self.margin = float(margin)
        self.wall_weight = float(wall_weight)

    def _barrier(self, distance: Tensor, weight: float) -> Tensor:
        s = self.barrier_width
        return torch.nn.functional.softplus((self.margin - distance) / s) * (weight * s)

    def obstacle_distances(self, position: Tensor) -> Tensor:
        """Signed distances of positions ``[..., 2]`` to each obstacle's surface -> ``[..., n_obstacles]``."""
        centres = position.new_tensor([o[:2] for o in self.course.obstacles]).reshape(-1, 2)
        radii = position.new_tensor([o[2] for o in self.course.obstacles]).reshape(-1)
        offset = position.unsqueeze(-2) - centres
        return torch.sqrt((offset * offset).sum(-1) + 1e-12) - radii

    def wall_distances(self, position: Tensor) -> Tensor:
        """Distances of positions ``[..., 2]`` to the four arena walls (negative outside) -> ``[..., 4]``."""
        x_min, x_max, y_min, y_max = self.course.arena
        x, y = position[..., 0], position[..., 1]
        return torch.stack((x - x_min, x_max - x, y - y_min, y_max - y), dim=-1)

    def penalty(self, x: Tensor) -> Tensor:
        """The barrier terms of states ``[..., 4]`` (obstacles and walls) -> ``[...]``."""
        position = x[..., :2]
        total = self._barrier(self.wall_distances(position), self.wall_weight).sum(-1)
        if self.course.obstacles:
            total = total + self._barrier(self.obstacle_distances(position), self.obstacle_weight).sum(-1)
        return total

    def _goal_terms(self, x: Tensor) -> Tensor:
        error = x[..., :2] - x.new_tensor(self.course.goal)
        velocity = x[..., 2:4]
        return self.goal_weight * (error * error).sum(-1) + self.velocity_weight * (velocity * velocity).sum(-1)

    def running(self, x_next: Tensor, u: Tensor, t: int = 0) -> Tensor:
        """Shapes: ``x_next`` [..., 4], ``u`` [..., 2] -> [...]."""
        return self._goal_terms(x_next) + self.action_weight * (u * u).sum(-1) + self.penalty(x_next)

    def terminal(self, x: Tensor) -> Tensor:
        """Shape: [..., 4] -> [...]."""
        return self.terminal_scale * self._goal_terms(x)
