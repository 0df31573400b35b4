"""The walker's geometry in pure torch: the terrain under it, its feet by forward kinematics, and the
policy observation rebuilt from the planning state ``x = [qpos, qvel]`` of Walker2d-v5.

The walker cost (:class:`~soppi_gym.costs.walker.WalkerCost`) and the walker envs
(:mod:`soppi_gym.envs.walker`) share these.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = ["FlatTerrain", "StairsTerrain", "walker_feet_x", "walker_observation"]


class FlatTerrain:
    """Ground height 0 everywhere (Walker2d-v5's floor)."""

    def height(self, x: Tensor) -> Tensor:
        """Terrain height under horizontal positions ``x`` [...] -> [...]."""
        return torch.zeros_like(x)

    def __repr__(self) -> str:
        return "FlatTerrain()"


class StairsTerrain:
    """Stairs: height ``step_height · clip(floor((x − start)/step_depth) + 1, 0, num_steps)``.

    Args:
        start: x (m) of the first riser.
        step_height: rise of each step (m).
        step_depth: tread depth (m).
        num_steps: number of steps; the last tread continues as a landing.
    """

    def __init__(self, start: float, step_height: float, step_depth: float, num_steps: int) -> None:
        self.start = float(start)
        self.step_height = float(step_height)
        self.step_depth = float(step_depth)
        self.num_steps = int(num_steps)

    def height(self, x: Tensor) -> Tensor:
        """Terrain height under ``x`` [...] -> [...] (piecewise constant: no gradient, as the real ground)."""
        steps = torch.floor((x - self.start) / self.step_depth) + 1
        return self.step_height * steps.clamp(0, self.num_steps)

    def height_at(self, x: float) -> float:
        """The height under one position (numpy/float version of :meth:`height`)."""
        steps = math.floor((x - self.start) / self.step_depth) + 1
        return self.step_height * min(max(steps, 0), self.num_steps)

    def __repr__(self) -> str:
        return (f"StairsTerrain(start={self.start}, step_height={self.step_height}, "
                f"step_depth={self.step_depth}, num_steps={self.num_steps})")


def walker_observation(x: Tensor, nq: int = 9, skipped: int = 1, velocity_clip: float = 10.0) -> Tensor:
    """Walker2d-v5's observation from the planning state ``x = [qpos, qvel]``: ``[qpos[skipped:], clip(qvel,
    ±velocity_clip)]`` (``skipped = 1``: the default ``exclude_current_positions_from_observation=True``).

    Shapes: [..., 2·nq] -> [..., 2·nq − skipped]. Equal to ``env.unwrapped._get_obs()`` (tested).
    """
    return torch.cat((x[..., skipped:nq], x[..., nq : 2 * nq].clamp(-velocity_clip, velocity_clip)), dim=-1)


def _rotate(px: Tensor | float, pz: Tensor | float, angle: Tensor) -> tuple[Tensor, Tensor]:
    # rotation about +y in the x-z plane: x' = x cos a + z sin a, z' = −x sin a + z cos a
    c, s = torch.cos(angle), torch.sin(angle)
    return px * c + pz * s, -px * s + pz * c


def walker_feet_x(x: Tensor) -> tuple[Tensor, Tensor]:
    """Horizontal positions of the right and left foot centres by forward kinematics of Walker2d-v5.

    ``x = [rootx, rootz, rooty, thigh, leg, foot, thigh_left, leg_left, foot_left, qvel...]``; the torso
    frame sits at ``(rootx, rootz)`` rotated by ``rooty`` about +y, and the six joints turn about −y
    (the XML's ``axis="0 -1 0"``). Differentiable; matches MuJoCo's ``geom_xpos`` of the foot geoms
    (tested). Shapes: [..., nx] -> two [...].
    """
    feet = []
    for offset in (3, 6):
        hip, knee, ankle = x[..., offset], x[..., offset + 1], x[..., offset + 2]
        # each body's origin in world coordinates, composing the planar rotations down the chain
        angle = x[..., 2]
        dx, dz = _rotate(0.0, -0.2, angle)  # torso → thigh body (joint at its origin)
        ox, oz = x[..., 0] + dx, x[..., 1] + dz
        angle = angle - hip
        dx, dz = _rotate(0.0, -0.45, angle)  # thigh origin → knee joint (leg body at −0.7, joint at +0.25)
        ox, oz = ox + dx, oz + dz
        angle = angle - knee
        # knee joint → ankle joint: foot body (0.2, −0.35) + its joint (−0.2, 0.1) − the knee (0, 0.25)
        dx, dz = _rotate(0.0, -0.5, angle)
        ox, oz = ox + dx, oz + dz
        angle = angle - ankle
        dx, dz = _rotate(0.1, 0.0, angle)  # ankle joint → foot geom centre ((−0.1, 0.1) − (−0.2, 0.1))
        feet.append(ox + dx)
    return feet[0], feet[1]
