"""Metrics of the pushing task (the paper's Table II and Fig. 6) from a recorded trajectory of block poses.

The errors are measured at the end of the episode against the target pose, in the frame of the line
from the start position to the target: "along" is the push direction (start → target), "lateral" is
perpendicular to it. Overshoot is how far the block ever went past the target along that line; the arm
cannot reach around a block it pushed too far, so an overshoot is unrecoverable.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["distance_errors", "push_metrics"]


def distance_errors(poses: np.ndarray, target: Sequence[float]) -> np.ndarray:
    """Distance (m) of each pose's position ``poses`` [N, 3] to the target's ``(x*, y*)`` -> [N]."""
    poses = np.asarray(poses, dtype=np.float64)
    return np.linalg.norm(poses[:, :2] - np.asarray(target, dtype=np.float64)[None, :2], axis=1)


def push_metrics(poses: np.ndarray, target: Sequence[float], tolerance: float = 0.01) -> dict[str, float | None]:
    """Errors of a pushing episode.

    Args:
        poses: block poses ``[x, y, θ]`` [N + 1, 3], the start pose first.
        target: the target pose ``(x*, y*, θ*)``.
        tolerance: the distance (m) for ``pushes_to_tolerance``.

    Returns:
        ``distance_error_mm`` (final distance to the target), ``along_error_mm`` and ``lateral_error_mm``
        (its absolute components along and across the start → target line), ``angle_error_deg`` (final
        ``|wrap(θ − θ*)|``), ``overshoot_mm`` (the largest distance the block got past the target along the
        line, 0 if never), ``min_distance_error_mm`` (the closest it came), and ``pushes_to_tolerance`` (the
        first push after which the block was within ``tolerance`` of the target; None if never).
    """
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] < 3 or len(poses) < 1:
        raise ValueError(f"poses must be [N + 1, 3] block poses, got shape {poses.shape}")
    target = np.asarray(target, dtype=np.float64)
    if target.shape != (3,):
        raise ValueError(f"target must be a pose (x, y, θ), got {target.tolist()}")
    line = target[:2] - poses[0, :2]
    length = float(np.linalg.norm(line))
    along_axis = line / length if length > 1e-9 else np.array([1.0, 0.0])
    across_axis = np.array([-along_axis[1], along_axis[0]])
    offsets = poses[:, :2] - target[None, :2]
    along = offsets @ along_axis  # > 0: past the target
    errors = np.linalg.norm(offsets, axis=1)
    angle = (poses[-1, 2] - target[2] + math.pi) % (2 * math.pi) - math.pi
    within = np.nonzero(errors[1:] <= tolerance)[0]
    return {
        "distance_error_mm": float(errors[-1] * 1e3),
        "along_error_mm": float(abs(along[-1]) * 1e3),
        "lateral_error_mm": float(abs(offsets[-1] @ across_axis) * 1e3),
        "angle_error_deg": float(abs(math.degrees(angle))),
        "overshoot_mm": float(max(0.0, float(along.max())) * 1e3),
        "min_distance_error_mm": float(errors.min() * 1e3),
        "pushes_to_tolerance": float(within[0] + 1) if len(within) else None,
    }
