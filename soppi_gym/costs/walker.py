"""The walker task's cost (the paper's Walker2d cost): ``xᵀQx`` state terms that prioritise torso height
and reward the feet being apart (by forward kinematics), on top of Walker2d's own reward; the reference
tracking term ``(v − u_ref)ᵀ R (v − u_ref)`` is added by
:class:`~soppi_gym.agents.reference.ReferenceTrackingCost`.

All heights are measured above the terrain under the torso, so the same cost works on the stairs.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import Tensor

from soppi_gym.models.walker import FlatTerrain, walker_feet_x

__all__ = ["WalkerCost"]


class WalkerCost:
    """Walker2d's running cost on ``x = [qpos (9), qvel (9)]``, a transition cost (``uses_previous_state``).

    ``running = −forward_weight·(rootx' − rootx)/dt − healthy_reward·healthy(x')
    + height_weight·relu(height_target − z')² + angle_weight·rooty'²
    − feet_weight·min(|foot_x,right − foot_x,left|, feet_gap)
    + health_weight·(distance of z' and rooty' outside the healthy ranges)² + ctrl_cost_weight·‖u‖²``,

    with ``z' = rootz' − terrain(rootx')``. With ``height_weight = angle_weight = feet_weight =
    health_weight = 0`` it is Walker2d-v5's negative reward.

    Args:
        dt: seconds per env step (0.008 for Walker2d-v5).
        terrain: an object with ``height(x) -> Tensor`` (default flat ground).
        forward_weight, healthy_reward, ctrl_cost_weight: Walker2d's reward terms.
        height_weight, height_target: the torso-height term (m).
        angle_weight: the torso-pitch term.
        feet_weight, feet_gap: the feet-apart term, saturating at ``feet_gap`` m.
        health_weight: the penalty outside ``healthy_z_range`` / ``healthy_angle_range``.
    """

    uses_previous_state = True

    def __init__(
        self,
        dt: float = 0.008,
        terrain: Any = None,
        forward_weight: float = 1.0,
        healthy_reward: float = 1.0,
        ctrl_cost_weight: float = 1e-3,
        height_weight: float = 20.0,
        height_target: float = 1.35,
        angle_weight: float = 1.0,
        feet_weight: float = 1.0,
        feet_gap: float = 0.5,
        health_weight: float = 10.0,
        healthy_z_range: tuple[float, float] = (0.8, 2.0),
        healthy_angle_range: tuple[float, float] = (-1.0, 1.0),
    ) -> None:
        values = {"dt": dt, "forward_weight": forward_weight, "healthy_reward": healthy_reward,
                  "ctrl_cost_weight": ctrl_cost_weight, "height_weight": height_weight,
                  "height_target": height_target, "angle_weight": angle_weight, "feet_weight": feet_weight,
                  "feet_gap": feet_gap, "health_weight": health_weight}
        for name, value in values.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
            if name != "height_target" and value < 0:
                raise ValueError(f"{name} must be >= 0, got {value!r}")
        if dt <= 0:
            raise ValueError(f"dt must be > 0, got {dt!r}")
        for name, bounds in (("healthy_z_range", healthy_z_range), ("healthy_angle_range", healthy_angle_range)):
            if len(bounds) != 2 or not bounds[0] < bounds[1]:
                raise ValueError(f"{name} must be (low, high) with low < high, got {bounds!r}")
        for name, value in values.items():
            setattr(self, name, float(value))
        self.terrain = terrain if terrain is not None else FlatTerrain()
        self.healthy_z_range = tuple(float(v) for v in healthy_z_range)
        self.healthy_angle_range = tuple(float(v) for v in healthy_angle_range)

    def torso_height(self, x: Tensor) -> Tensor:
        """Torso height above the terrain under it [..., nx] -> [...]."""
        return x[..., 1] - self.terrain.height(x[..., 0].detach())

    def healthy(self, x: Tensor) -> Tensor:
        """Walker2d's health test, height above the terrain [..., nx] -> bool [...]."""
        z, angle = self.torso_height(x), x[..., 2]
        (z_lo, z_hi), (a_lo, a_hi) = self.healthy_z_range, self.healthy_angle_range
        return (z > z_lo) & (z < z_hi) & (angle > a_lo) & (angle < a_hi)

    def reward(self, previous: Tensor, x_next: Tensor, u: Tensor) -> Tensor:
        """Walker2d-v5's reward of the step ``previous → x_next`` (terrain-relative health)."""
        forward = (x_next[..., 0] - previous[..., 0]) * (self.forward_weight / self.dt)
        alive = self.healthy(x_next).to(x_next.dtype) * self.healthy_reward
        return forward + alive - self.ctrl_cost_weight * u.square().sum(-1)

    def running(self, x_next: Tensor, u: Tensor, t: int = 0, previous: Tensor | None = None) -> Tensor:
        """The running cost (see the class docstring); ``previous`` is required."""
        if previous is None:
            raise ValueError("WalkerCost is a transition cost: pass previous= (the state before the step)")
        cost = -self.reward(previous, x_next, u)
        z, angle = self.torso_height(x_next), x_next[..., 2]
        if self.height_weight:
            cost = cost + self.height_weight * torch.relu(self.height_target - z).square()
        if self.angle_weight:
            cost = cost + self.angle_weight * angle.square()
        if self.feet_weight:
            right, left = walker_feet_x(x_next)
            cost = cost - self.feet_weight * (right - left).abs().clamp(max=self.feet_gap)
        if self.health_weight:
            (z_lo, z_hi), (a_lo, a_hi) = self.healthy_z_range, self.healthy_angle_range
            violation = (torch.relu(z_lo - z).square() + torch.relu(z - z_hi).square()
                         + torch.relu(a_lo - angle).square() + torch.relu(angle - a_hi).square())
            cost = cost + self.health_weight * violation
        return cost

    def terminal(self, x: Tensor) -> Tensor:
        """No terminal cost: zeros [K]."""
        return torch.zeros(x.shape[:-1], dtype=x.dtype, device=x.device)

    def __repr__(self) -> str:
        return (f"WalkerCost(height_weight={self.height_weight}, height_target={self.height_target}, "
                f"feet_weight={self.feet_weight}, terrain={self.terrain!r})")
