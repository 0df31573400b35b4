"""The walker task's metrics: walking time (the paper's definition), distance, stairs climbed.

*Walking time* is the time of the last peak of torso height before the torso falls below ``threshold``
(1 m) above the terrain, the paper's definition. A *fall* is a drop below the threshold that the walker
does not recover from (the torso stays below it until the episode ends, or the env ends the episode):
the PPO gait's brief crouch to 0.96 m in its first half second, after which it runs on for 25 m, is not a
fall. An episode without a fall walks for its whole duration; a fall without an earlier peak walks 0 s.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["WALKER_METRIC_NAMES", "torso_heights", "walker_metrics", "walking_time"]

WALKER_METRIC_NAMES = ("walking_time", "fell", "distance", "mean_speed", "stairs_climbed")
"""The columns of the walker table."""


def walking_time(heights: np.ndarray, dt: float, threshold: float = 1.0, terminated: bool = False) -> float:
    """Walking time of a torso-height trace.

    Args:
        heights: torso height above the terrain at times ``0, dt, 2dt, …``, shape [N + 1].
        dt: seconds per sample (> 0).
        threshold: the fall height (m).
        terminated: the env ended the episode early (unhealthy); the last sample then counts as the fall
            even when the torso stayed above ``threshold`` (a fall by pitch).

    The fall is the first sample of the final stretch below ``threshold`` when the trace ends below it.

    Returns:
        seconds: the time of the last local maximum before the fall, or the trace's duration
        ``N·dt`` when there is no fall.
    """
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    h = np.asarray(heights, dtype=np.float64).reshape(-1)
    if h.size == 0:
        raise ValueError("heights must not be empty")
    above = np.flatnonzero(h >= threshold)
    if h[-1] < threshold:  # down at the end: the fall began after the last sample above the threshold
        fall = int(above[-1]) + 1 if above.size else 0
    elif terminated:  # ended by the env (e.g. pitch) while still above the threshold
        fall = h.size - 1
    else:
        return (h.size - 1) * dt
    if fall == 0:
        return 0.0
    before = h[: fall + 1]
    # local maxima strictly before the fall: rising (or flat) into i, falling after it
    peaks = np.flatnonzero((before[1:-1] >= before[:-2]) & (before[1:-1] > before[2:])) + 1
    if h[0] > h[1 if h.size > 1 else 0]:
        peaks = np.concatenate(([0], peaks))
    return float(peaks[-1] * dt) if peaks.size else 0.0


def torso_heights(states: np.ndarray, terrain: Any = None) -> np.ndarray:
    """Torso height above the terrain under it for ``[qpos, qvel]`` rows [N, nx] -> [N]."""
    states = np.asarray(states, dtype=np.float64)
    x, z = states[:, 0], states[:, 1]
    if terrain is None:
        return z.copy()
    return z - np.array([terrain.height_at(float(v)) for v in x])


def walker_metrics(states: np.ndarray, dt: float, terrain: Any = None, terminated: bool = False,
                   threshold: float = 1.0) -> dict[str, float]:
    """Walking time, whether it fell, distance to the end of the walk, mean speed and stairs climbed.

    Args:
        states: the simulator's ``[qpos, qvel]`` per step, shape [N + 1, 18] (the initial state first).
        dt: seconds per env step.
        terrain: an object with ``height_at(x)`` (the stairs env's ``terrain``) or None (flat ground).
        terminated: the env ended the episode (a fall).
        threshold: the fall height (m).
    """
    states = np.asarray(states, dtype=np.float64)
    x = states[:, 0]
    heights = torso_heights(states, terrain)
    ground = states[:, 1] - heights
    walked = walking_time(heights, dt, threshold, terminated)
    end = min(round(walked / dt), len(x) - 1)
    fell = bool(heights[-1] < threshold or terminated)
    distance = float(x[end] - x[0])
    step = getattr(terrain, "step_height", 0.0) or 0.0
    climbed = float(np.round(ground[: end + 1].max() / step)) if step > 0 else 0.0
    return {"walking_time": walked, "fell": float(fell), "distance": distance,
            "mean_speed": distance / walked if walked > 0 else 0.0, "stairs_climbed": climbed}
