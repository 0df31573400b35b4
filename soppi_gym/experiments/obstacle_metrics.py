"""Metrics of the point-mass obstacle tasks (``soppi_gym/PointMassObstacle-v0``, ``soppi_gym/PointMassGap-v0``)
from a recorded trajectory of states ``[x, y, vx, vy]``.

Collisions are checked on the straight segment between consecutive states
(:func:`~soppi_gym.costs.obstacles.segment_clearance`), as the env does, so a step that jumps through an
obstacle's edge counts.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from soppi_gym.costs.obstacles import ObstacleCourse, segment_clearance
from soppi_gym.experiments.runner import EpisodeResult

__all__ = ["obstacle_metrics", "obstacle_task_metrics"]


def obstacle_metrics(states: np.ndarray, dt: float, course: ObstacleCourse) -> dict[str, float | None]:
    """The metrics of one episode.

    Args:
        states: ``[N + 1, ≥2]``, the start state first (positions in the first two columns).
        dt: seconds per step.
        course: the geometry (obstacles, arena, goal and its radius).

    Returns:
        ``success`` (1.0 when the goal was reached within ``course.goal_radius`` and nothing was hit, else
        0.0), ``collided`` (1.0 when any step's segment entered an obstacle or left the arena), ``time_to_goal``
        (s, the first state within the goal radius; None if never reached), ``path_length`` (m, along the
        states up to the first arrival, or the whole episode if it never arrived) and ``min_clearance``
        (m, signed: the least distance of the path to an obstacle surface or arena wall, negative once it
        hit one).
    """
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or states.shape[1] < 2 or len(states) < 1:
        raise ValueError(f"states must be [N + 1, nx >= 2], got shape {states.shape}")
    positions = states[:, :2]
    if len(positions) > 1:
        clearance = segment_clearance(course, positions[:-1], positions[1:])
    else:
        clearance = course.clearance(positions)
    collided = bool(np.any(clearance < 0.0))
    distance = np.linalg.norm(positions - np.asarray(course.goal), axis=1)
    arrivals = np.nonzero(distance <= course.goal_radius)[0]
    arrival = int(arrivals[0]) if len(arrivals) else None
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    path = steps[:arrival] if arrival is not None else steps
    return {
        "success": float(arrival is not None and not collided),
        "collided": float(collided),
        "time_to_goal": None if arrival is None else arrival * float(dt),
        "path_length": float(path.sum()),
        "min_clearance": float(clearance.min()),
    }


def obstacle_task_metrics(episode: EpisodeResult, env: Any = None) -> dict[str, float | None]:
    """The experiments app's ``metrics: obstacle``: :func:`obstacle_metrics` on the env's course
    (``env.unwrapped.course``), plus the episode's ``return`` and ``length``.

    Raises:
        ValueError: when ``env`` has no :class:`~soppi_gym.costs.obstacles.ObstacleCourse`.
    """
    course = getattr(getattr(env, "unwrapped", None), "course", None)
    if not isinstance(course, ObstacleCourse):
        raise ValueError("metrics: obstacle needs an env with an ObstacleCourse as env.unwrapped.course "
                         f"(soppi_gym/PointMassObstacle-v0 or -Gap-v0), got {type(env).__name__}")
    return {**obstacle_metrics(episode.states, episode.dt, course), "return": episode.total_reward,
            "length": float(len(episode.actions))}
