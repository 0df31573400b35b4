"""The pushing task's scene: the Franka Panda of ``gymnasium-robotics`` (its model files read in place,
never copied) on a table, a 0.1 m block with a free joint, a green target marker without contacts, and a
small capsule pusher under the closed fingers. The arm carries gravity compensation and only the pusher
touches the block. Used by :class:`~soppi_gym.envs.panda_push.PandaPushEnv`.
"""

from __future__ import annotations

import importlib.util
import math
import os
from pathlib import Path

import mujoco
import numpy as np

__all__ = ["BLOCK_HALF", "build_push_spec", "franka_assets_dir", "yaw_of"]

BLOCK_HALF = 0.05
"""Half the block's edge (m)."""


def franka_assets_dir() -> Path:
    """The Franka Panda model folder of the installed ``gymnasium-robotics`` package (found without
    importing it, which would register its envs and print warnings).

    Raises:
        ImportError: when ``gymnasium-robotics`` is not installed.
    """
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError(
            "soppi_gym/PandaPush-v0 reads the Franka Panda model of the gymnasium-robotics package; "
            "install it: pip install gymnasium-robotics"
        )
    folder = Path(spec.submodule_search_locations[0]) / "envs" / "assets" / "kitchen_franka" / "franka_assets"
    if not (folder / "chain.xml").is_file():
        raise ImportError(f"gymnasium-robotics is installed but has no Franka Panda model at {folder}")
    return folder


def build_push_spec(robot_base: tuple[float, float, float], block_mass: float, friction: float) -> mujoco.MjSpec:
    """The scene as an :class:`mujoco.MjSpec`: the Panda (gymnasium-robotics' files, included in place)
    on a table, a block, a target marker and a capsule pusher under the fingers."""
    root = franka_assets_dir()
    base = " ".join(f"{v:g}" for v in robot_base)
    xml = f"""<mujoco model="panda_push">
  <include file="{root / 'assets.xml'}"/>
  <include file="{root / 'actuator.xml'}"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0.5 -0.5 2" dir="0 0.3 -1" diffuse="0.8 0.8 0.8"/>
    <light pos="0.5 0.8 2" dir="0 -0.3 -1" diffuse="0.4 0.4 0.4"/>
    <camera name="overview" pos="0.6 -0.95 0.85" xyaxes="1 0 0 0 0.62 0.78"/>
    <camera name="top" pos="0.6 0 1.6" xyaxes="1 0 0 0 1 0"/>
    <geom name="floor" type="plane" pos="0 0 -0.75" size="3 3 0.1" rgba="0.25 0.27 0.3 1" contype="0"
          conaffinity="0"/>
    <geom name="table" type="box" pos="0.55 0 -0.025" size="0.65 0.55 0.025" rgba="0.55 0.45 0.35 1"
          friction="{friction:g} 0.005 0.0001" contype="1" conaffinity="1"/>
    <geom name="table_leg" type="box" pos="0.55 0 -0.4" size="0.5 0.4 0.35" rgba="0.4 0.33 0.26 1" contype="0"
          conaffinity="0"/>
    <body name="robot" pos="{base}"><include file="{root / 'chain.xml'}"/></body>
    <body name="block" pos="0.4 0 {BLOCK_HALF}">
      <freejoint name="block"/>
      <geom name="block" type="box" size="{BLOCK_HALF} {BLOCK_HALF} {BLOCK_HALF}" mass="{block_mass:g}"
            rgba="0.95 0.95 0.95 1" friction="{friction:g} 0.005 0.0001" contype="3" conaffinity="3"/>
      <site name="block_edge" pos="-{BLOCK_HALF} 0 {BLOCK_HALF}" size="0.004" rgba="0.9 0.2 0.2 1"/>
    </body>
    <body name="target" mocap="true" pos="0.8 0 0.0005">
      <geom name="target" type="box" size="{BLOCK_HALF} {BLOCK_HALF} 0.0005" rgba="0.2 0.8 0.3 0.6" contype="0"
            conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>"""
    spec = mujoco.MjSpec.from_string(xml)
    for mesh in spec.meshes:  # the include resolves mesh files against franka_assets/, not its meshdir
        mesh.file = str(root / "meshes" / os.path.relpath(mesh.file, root))
    for geom in spec.geoms:  # only the pusher (added below) touches the block; the arm touches nothing
        if geom.name not in ("table", "block"):
            geom.contype, geom.conaffinity = 0, 0
    for body in spec.bodies:
        if body.name.startswith("panda0_"):
            body.gravcomp = 1.0
    hand = spec.body("panda0_link7")
    hand.add_geom(name="pusher", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.01, 0.015, 0],
                  pos=[0, 0, 0.22], rgba=[0.9, 0.4, 0.1, 1], contype=2, conaffinity=2,
                  friction=[friction, 0.005, 0.0001], mass=0.01)
    hand.add_site(name="pusher_tip", pos=[0, 0, 0.235], size=[0.005, 0, 0])
    return spec


def yaw_of(quaternion: np.ndarray) -> float:
    """The yaw (rad, about +z) of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = quaternion
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
