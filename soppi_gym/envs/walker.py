"""The walker task's envs: Walker2d-v5 on unseen stairs (``soppi_gym/Walker2dStairs-v0``).

``soppi_gym/Walker2dStairs-v0`` is Gymnasium's Walker2d-v5 with a flight of stairs added to its model
with :class:`mujoco.MjSpec` (no copied XML): ``num_steps`` treads of ``step_depth`` metres rising by
``step_height`` each, starting ``stairs_start`` metres ahead, then a long landing. Its health test (and the
walker cost's) measures the torso height above the terrain under the torso, so climbing is not
"unhealthy". The observation is Walker2d's (the walker is blind to the stairs), so a policy trained on
flat ground runs unchanged. The terrain, the feet's forward kinematics and the observation rebuilt from the
planning state are pure torch, in :mod:`soppi_gym.models.walker` (re-exported here).
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
from gymnasium import utils
from gymnasium.envs.mujoco.walker2d_v5 import Walker2dEnv

from soppi_gym.envs.wrappers import real_array
from soppi_gym.models.walker import FlatTerrain, StairsTerrain, walker_feet_x, walker_observation

__all__ = [
    "FlatTerrain",
    "StairsTerrain",
    "Walker2dStairsEnv",
    "walker_feet_x",
    "walker_observation",
]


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
