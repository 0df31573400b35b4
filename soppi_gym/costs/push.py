"""The pushing task's cost: distance of the block pose to the target pose."""

from __future__ import annotations

import math

from soppi_gym.costs.quadratic import QuadraticCost

__all__ = ["push_cost"]


def push_cost(
    target: tuple[float, float, float] = (0.8, 0.0, 0.0),
    position_weight: float = 100.0,
    angle_weight: float = 1.0,
    terminal_scale: float = 1.0,
) -> QuadraticCost:
    """``L(x) = w_p ((x − x*)² + (y − y*)²) + w_θ wrap(θ − θ*)²`` on the block pose after each push, and
    ``terminal_scale`` times the same at the end of the horizon; pushes themselves cost nothing.

    With the defaults (100 per m², 1 per rad²) a 1 cm position error weighs as much as 0.1 rad of yaw, and
    the env's reward is −L of the pose after the push.
    """
    for name, value in (("position_weight", position_weight), ("angle_weight", angle_weight),
                        ("terminal_scale", terminal_scale)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    if len(target) != 3:
        raise ValueError(f"target must be a pose (x, y, θ), got {target!r}")
    weights = (position_weight, position_weight, angle_weight)
    return QuadraticCost(weights, (0.0, 0.0, 0.0), tuple(terminal_scale * w for w in weights),
                         target=tuple(float(v) for v in target), angle_dims=(2,))
