"""The walker task's envs and geometry: Walker2d-v5 on unseen stairs, the terrain under the walker,
its feet by forward kinematics, and the policy observation rebuilt from the planning state.

``soppi_gym/Walker2dStairs-v0`` is Gymnasium's Walker2d-v5 with a flight of stairs added to its model
with :class:`mujoco.MjSpec` (no copied XML): ``num_steps`` treads of ``step_depth`` metres rising by
``step_height`` each, starting ``stairs_start`` metres ahead, then a long landing. Its health test (and the
walker cost's) measures the torso height above the terrain under the torso, so climbing is not
"unhealthy". The observation is Walker2d's (the walker is blind to the stairs), so a policy trained on
flat ground runs unchanged.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
import torch
from gymnasium import utils
from gymnasium.envs.mujoco.walker2d_v5 import Walker2dEnv
from torch import Tensor

from soppi_gym.envs.wrappers import real_array

__all__ = [
    "FlatTerrain",
    "StairsTerrain",
    "Walker2dStairsEnv",
    "walker_feet_x",
    "walker_observation",
]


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


class Walker2dStairsEnv(Walker2dEnv):
    """Walker2d-v5 with stairs ahead (registered as ``soppi_gym/Walker2dStairs-v0``).

    Args:
        step_height: rise of each step (m; default 0.05, short stairs the reference gait never saw).
        step_depth: tread depth (m).
        num_steps: number of steps (the last tread continues as a 20 m landing).
        stairs_start: x (m) of the first riser (the walker starts at x = 0).
        **kwargs: Walker2d-v5's constructor arguments (``healthy_z_range`` is measured above the terrain).
    """

    compatible_model_env_ids = ("Walker2d-v5",)
    """Learned one-step models of flat-ground Walker2d-v5 are accepted here: the stairs are the unseen change."""

    def __init__(self, step_height: float = 0.05, step_depth: float = 0.5, num_steps: int = 6,
                 stairs_start: float = 2.0, **kwargs: Any) -> None:
        for name, value, low in (("step_height", step_height, 0.0), ("step_depth", step_depth, 0.05),
                                 ("stairs_start", stairs_start, 0.5)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= low):
                raise ValueError(f"{name} must be a number >= {low}, got {value!r}")
        if not (isinstance(num_steps, int) and num_steps >= 1):
            raise ValueError(f"num_steps must be an integer >= 1, got {num_steps!r}")
        self.terrain = StairsTerrain(stairs_start, step_height, step_depth, num_steps)
        super().__init__(**kwargs)
        utils.EzPickle.__init__(self, step_height, step_depth, num_steps, stairs_start, **kwargs)

    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        spec = mujoco.MjSpec.from_file(self.fullpath)
        terrain = self.terrain
        for i in range(terrain.num_steps):
            last = i == terrain.num_steps - 1
            depth = 20.0 if last else terrain.step_depth
            top = (i + 1) * terrain.step_height
            x0 = terrain.start + i * terrain.step_depth
            spec.worldbody.add_geom(
                name=f"stair_{i}", type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[depth / 2, 1.0, top / 2], pos=[x0 + depth / 2, 0.0, top / 2],
                contype=0, conaffinity=1, condim=3, friction=[0.9, 0.1, 0.1],
                rgba=[0.55, 0.6, 0.7, 1.0],
            )
        model = spec.compile()
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, mujoco.MjData(model)

    @property
    def is_healthy(self) -> bool:
        """Walker2d's test with the torso height measured above the terrain under the torso."""
        z = self.data.qpos[1] - self.terrain.height_at(float(self.data.qpos[0]))
        angle = self.data.qpos[2]
        min_z, max_z = self._healthy_z_range
        min_angle, max_angle = self._healthy_angle_range
        return bool(min_z < z < max_z and min_angle < angle < max_angle)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Walker2d's step; ``info`` adds ``terrain_height`` under the torso.

        Raises:
            ValueError: for an action that is not ``action_space.shape`` finite real numbers (MuJoCo would
                run a NaN control and return a NaN reward).
        """
        requested = real_array(action, "action")
        if requested.shape != self.action_space.shape or not np.all(np.isfinite(requested)):
            raise ValueError(
                f"action must be {self.action_space.shape[0]} finite numbers (the joint torques), got {action!r}"
            )
        observation, reward, terminated, truncated, info = super().step(action)
        info["terrain_height"] = self.terrain.height_at(float(self.data.qpos[0]))
        return observation, reward, terminated, truncated, info
