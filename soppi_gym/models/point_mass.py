"""A 2-D point mass (double integrator with linear damping), batched and differentiable.

State ``[x, y, vx, vy]`` (m, m/s); action ``[ux, uy]`` ∈ [−1, 1]², the acceleration as a fraction of
``max_accel``. One step of semi-implicit Euler (the velocity first, so the next position depends on the
action within the step):

    v' = v + dt (a_max u − c v)
    p' = p + dt v'

The model is linear in ``(x, u)``: the average of two action sequences rolls out to the average of their
trajectories, which is what makes averaging two routes around an obstacle drive into it
(:mod:`soppi_gym.envs.point_mass_obstacle`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

__all__ = ["PointMassDynamics", "PointMassParams"]


@dataclass(frozen=True)
class PointMassParams:
    """Parameters of the point mass (SI units)."""

    dt: float = 0.1
    """Integration timestep (s)."""
    max_accel: float = 2.0
    """The acceleration (m/s²) of a unit action in each axis; the action box is [−1, 1]²."""
    damping: float = 0.1
    """c, linear velocity damping (1/s; 0 disables it): the top speed is ``max_accel / c`` per axis."""

    def __post_init__(self) -> None:
        for name in ("dt", "max_accel"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                    and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        value = self.damping
        if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                and 0 <= value * self.dt < 1):
            raise ValueError(f"damping must be a finite number >= 0 with damping * dt < 1, got {value!r}")


class PointMassDynamics:
    """Batched point-mass model, ``step(x [K, 4], u [K, 2]) -> [K, 4]`` (any leading dims); the dtype and
    device follow the inputs. The action is used as given (bounding it is the planner's job, via the action
    bounds)."""

    nx = 4
    nu = 2
    differentiable = True

    def __init__(self, params: PointMassParams | None = None) -> None:
        self.params = params or PointMassParams()

    def step(self, x: Tensor, u: Tensor) -> Tensor:
        """One step. Shapes: ``x`` [..., 4], ``u`` [..., 2] -> [..., 4]. Differentiable."""
        p = self.params
        position, velocity = x[..., :2], x[..., 2:]
        velocity = torch.add(velocity * (1.0 - p.dt * p.damping), u, alpha=p.dt * p.max_accel)
        position = torch.add(position, velocity, alpha=p.dt)
        return torch.cat((position, velocity), dim=-1)
