"""The paper's pushing task: a Franka Panda arm pushes a 0.1 m block on a table to a target pose.

``soppi_gym/PandaPush-v0``. The scene is built with :class:`mujoco.MjSpec` around the Franka Panda model
files shipped in the ``gymnasium-robotics`` package (read in place, never copied): a table, a block with a
free joint, a green target marker without contacts, and a small capsule pusher added below the closed
fingers. The arm carries gravity compensation and only the pusher touches the block
(:mod:`soppi_gym.envs.panda_scene`).

One env step is one push ``u = (p, φ, ℓ)``, executed by the arm:

* ``p ∈ [−1, 1]``: the contact point along the block's lower edge (its −x face in the block frame),
  from −0.05 m to +0.05 m along the face;
* ``φ ∈ [−π/2, π/2]``: the push direction, rotated from the face's inward normal (the block's +x);
* ``ℓ ∈ [0, 1]``: the push length past contact, as a fraction of ``max_push_length`` (0.1 m).

The push primitive moves the pusher above a point ``approach_distance`` behind the contact point, descends
to ``push_height``, pushes along the line by the approach distance plus ``ℓ · max_push_length``, retracts
upwards and lets the block settle. A Cartesian controller drives the real arm: each control tick
(``control_substeps`` physics steps) it integrates damped-least-squares differential inverse kinematics
of the pusher tip (position, and the tip pointing down; yaw is free) along the path on a kinematic copy of
the arm, and sends the joint targets to the Panda's position actuators
(:class:`~soppi_gym.envs.panda_arm.PandaArmController`).

State, observation and reward: the block pose ``[x, y, θ]`` (world frame, metres, radians; θ the yaw,
starting in (−π, π] and continuous over the episode) is the planning state; the observation is
``[x, y, θ, x*, y*, θ*]`` (block pose, then the target's). Reward = −(push cost of the pose after the
push) (:func:`soppi_gym.costs.push.push_cost`). An action outside the bounds is clipped;
``info["action_clipped"]`` says so and ``info["action"]`` is what was executed. A push whose start the
arm cannot reach (:data:`REACH`) is not executed (``info["pushed"]`` is False), and a push line is cut
where it leaves the reach (``info["reach_limited"]``).
The episode terminates when the block leaves the workspace or tips over.

Planning: :meth:`PandaPushEnv.planning_task` plans with the shipped learned recurrent model of the block
pose after a push (``soppi_gym/assets/dynamics/panda_push.pt``, made by ``python -m
soppi_gym.train_dynamics env=panda_push``), for rollouts and gradients, as in the paper; the simulator is
the ground truth executed each step.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
import torch
from gymnasium import spaces, utils

from soppi_gym.core.task import PlanningTask
from soppi_gym.costs.push import push_cost
from soppi_gym.envs.defaults import panda_push as tuned
from soppi_gym.envs.panda_arm import ARM_JOINTS, REACH, PandaArmController
from soppi_gym.envs.panda_scene import BLOCK_HALF, build_push_spec, franka_assets_dir, yaw_of
from soppi_gym.envs.wrappers import real_array
from soppi_gym.models.learned import RecurrentDynamicsModel, WeightsError

__all__ = [
    "PUSH_ACTION_HIGH",
    "PUSH_ACTION_LOW",
    "REACH",
    "SHIPPED_PUSH_DYNAMICS",
    "PandaPushEnv",
    "franka_assets_dir",
]

PUSH_ACTION_LOW = np.array([-1.0, -math.pi / 2, 0.0], dtype=np.float32)
"""Lower bounds of ``(p, φ, ℓ)``."""
PUSH_ACTION_HIGH = np.array([1.0, math.pi / 2, 1.0], dtype=np.float32)
"""Upper bounds of ``(p, φ, ℓ)``."""

SHIPPED_PUSH_DYNAMICS = Path(__file__).resolve().parent.parent / "assets" / "dynamics" / "panda_push.pt"
"""The learned push model the env plans with by default (``make push-assets`` rebuilds it)."""

_WORKSPACE_X = (0.15, 1.05)
_WORKSPACE_Y = 0.45
_TIPPED = 0.5  # rad of tilt: the block fell over


class PandaPushEnv(gym.Env, utils.EzPickle):
    """Gymnasium env ``soppi_gym/PandaPush-v0``: push a block from ``start`` to ``target`` (see the module
    docstring for the action, state and push primitive).

    Args:
        start: initial block pose ``(x, y, θ)``; the paper's ``(0.4, 0, π/5)``.
        target: target pose ``(x*, y*, θ*)``; the paper's ``(0.8, 0, 0)``.
        start_noise: uniform noise on the start pose, ``(±m, ±m, ±rad)`` (0: the same start every episode).
        random_start: draw the start uniformly over the workspace (``x ∈ [0.3, 0.85]``, ``|y| ≤ 0.2``,
            ``|θ| ≤ π/3``) instead, for collecting model-training data.
        max_push_length: the length ``ℓ = 1`` pushes past contact (m).
        approach_distance: how far behind the contact point a push starts (m).
        push_height: height of the pusher tip above the table during a push (m).
        push_speed, move_speed: pusher speeds while pushing and while moving above the table (m/s).
        settle_time: time the block is left to settle after a push (s).
        control_substeps: physics steps per control tick of the Cartesian controller.
        position_weight, angle_weight: the push cost's weights (per m², per rad²) of the reward.
        robot_base: the arm's base position (m).
        block_mass, friction: the block's mass (kg) and the sliding friction of the block, table and pusher.
        render_mode: ``None`` or ``"rgb_array"`` (headless; ``MUJOCO_GL=egl`` without a display).
        width, height: rendered image size; camera_name: ``"overview"`` or ``"top"``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        start: tuple[float, float, float] = (0.4, 0.0, math.pi / 5),
        target: tuple[float, float, float] = (0.8, 0.0, 0.0),
        start_noise: tuple[float, float, float] = (0.0, 0.0, 0.0),
        random_start: bool = False,
        max_push_length: float = 0.1,
        approach_distance: float = 0.04,
        push_height: float = 0.035,
        push_speed: float = 0.15,
        move_speed: float = 0.3,
        settle_time: float = 0.2,
        control_substeps: int = 2,
        position_weight: float = 100.0,
        angle_weight: float = 1.0,
        robot_base: tuple[float, float, float] = (0.0, 0.0, 0.0),
        block_mass: float = 0.5,
        friction: float = 0.5,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        camera_name: str = "overview",
    ) -> None:
        utils.EzPickle.__init__(
            self, start, target, start_noise, random_start, max_push_length, approach_distance, push_height,
            push_speed, move_speed, settle_time, control_substeps, position_weight, angle_weight, robot_base,
            block_mass, friction, render_mode, width, height, camera_name,
        )
        self.start = self._pose("start", start)
        self.target = self._pose("target", target)
        self.start_noise = self._pose("start_noise", start_noise)
        if np.any(self.start_noise < 0):
            raise ValueError(f"start_noise must be >= 0 in every dim, got {start_noise!r}")
        for name, value in (("max_push_length", max_push_length), ("approach_distance", approach_distance),
                            ("push_height", push_height), ("push_speed", push_speed), ("move_speed", move_speed),
                            ("block_mass", block_mass), ("friction", friction)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (isinstance(settle_time, (int, float)) and settle_time >= 0):
            raise ValueError(f"settle_time must be a number >= 0, got {settle_time!r}")
        if not isinstance(control_substeps, int) or control_substeps < 1:
            raise ValueError(f"control_substeps must be a positive integer, got {control_substeps!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if camera_name not in ("overview", "top"):
            raise ValueError(f"camera_name must be 'overview' or 'top', got {camera_name!r}")
        self.random_start = bool(random_start)
        self.max_push_length = float(max_push_length)
        self.approach_distance = float(approach_distance)
        self.push_height = float(push_height)
        self.push_speed, self.move_speed = float(push_speed), float(move_speed)
        self.settle_time = float(settle_time)
        self.control_substeps = control_substeps
        self.position_weight, self.angle_weight = float(position_weight), float(angle_weight)
        self.cost = push_cost(target=tuple(self.target), position_weight=self.position_weight,
                              angle_weight=self.angle_weight)
        self.render_mode, self.width, self.height, self.camera_name = render_mode, width, height, camera_name

        self.model = build_push_spec(tuple(robot_base), float(block_mass), float(friction)).compile()
        self.data = mujoco.MjData(self.model)
        self.arm = PandaArmController(self.model, self.data, control_substeps, np.asarray(robot_base))
        joint = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "block")
        self._block_qpos = int(self.model.jnt_qposadr[joint])
        self._block_dof = int(self.model.jnt_dofadr[joint])
        self._target_mocap = int(self.model.body_mocapid[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY,
                                                                            "target")])
        self._renderer: Any = None

        self.action_space = spaces.Box(PUSH_ACTION_LOW, PUSH_ACTION_HIGH, dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float32)
        self.pushes = 0
        self._theta = 0.0

    @staticmethod
    def _pose(name: str, value: Any) -> np.ndarray:
        pose = np.asarray(value, dtype=np.float64)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"{name} must be three finite numbers (x, y, θ), got {value!r}")
        return pose

    def tip_position(self) -> np.ndarray:
        """The pusher tip's position in the world (m)."""
        return self.arm.tip_position()

    # -- the block ---------------------------------------------------------------------------------------
    def block_pose(self) -> np.ndarray:
        """The block pose ``[x, y, θ]`` (world frame; θ the yaw, continuous over the episode: it starts in
        (−π, π] and then changes by each push's rotation, never jumping by 2π)."""
        q = self.data.qpos[self._block_qpos : self._block_qpos + 7]
        yaw = yaw_of(q[3:7])
        theta = self._theta + (yaw - self._theta + math.pi) % (2 * math.pi) - math.pi
        return np.array([q[0], q[1], theta])

    def _block_tilt(self) -> float:
        """The angle (rad) between the block's up axis and the world's."""
        _w, x, y, _z = self.data.qpos[self._block_qpos + 3 : self._block_qpos + 7]
        up = 1 - 2 * (x * x + y * y)  # the z component of the block's z axis
        return math.acos(max(-1.0, min(1.0, up)))

    def planning_state(self) -> np.ndarray:
        """The planning state: the block pose ``[x, y, θ]``."""
        return self.block_pose()

    def _set_block(self, pose: np.ndarray) -> None:
        a = self._block_qpos
        self.data.qpos[a : a + 3] = [pose[0], pose[1], BLOCK_HALF]
        self.data.qpos[a + 3 : a + 7] = [math.cos(pose[2] / 2), 0.0, 0.0, math.sin(pose[2] / 2)]
        self.data.qvel[self._block_dof : self._block_dof + 6] = 0.0

    def push_line(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The contact point on the block's lower edge (xy, world) and the unit push direction for
        ``action = (p, φ, ℓ)`` at the current block pose."""
        x, y, theta = self.block_pose()
        p, phi = float(action[0]), float(action[1])
        c, s = math.cos(theta), math.sin(theta)
        local = np.array([-BLOCK_HALF - 0.011, p * BLOCK_HALF])  # pusher radius plus a millimetre of clearance
        contact = np.array([x + c * local[0] - s * local[1], y + s * local[0] + c * local[1]])
        direction = np.array([math.cos(theta + phi), math.sin(theta + phi)])
        return contact, direction

    def _observation(self) -> np.ndarray:
        return np.concatenate([self.block_pose(), self.target]).astype(np.float32)

    def push_cost(self, pose: np.ndarray) -> float:
        """The cost of a block pose: ``position_weight·‖(x, y) − (x*, y*)‖² + angle_weight·wrap(θ − θ*)²``
        (the planners' :func:`~soppi_gym.costs.push.push_cost`, evaluated on one pose)."""
        x = torch.as_tensor(np.asarray(pose, dtype=np.float64)).reshape(1, 3)
        return float(self.cost.running(x, torch.zeros(1, 3, dtype=x.dtype))[0])

    # -- Gymnasium API -------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Arm at home above the table, block at the start pose (``options={"block_pose": (x, y, θ)}`` sets
        another)."""
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        if options and "block_pose" in options:
            pose = self._pose("options['block_pose']", options["block_pose"])
        elif self.random_start:
            pose = self.np_random.uniform([0.3, -0.2, -math.pi / 3], [0.85, 0.2, math.pi / 3])
        else:
            pose = self.start + self.np_random.uniform(-1, 1, 3) * self.start_noise
        self.data.qpos[:ARM_JOINTS] = self.arm.home
        self.data.ctrl[:ARM_JOINTS] = self.arm.home
        self._theta = (float(pose[2]) + math.pi) % (2 * math.pi) - math.pi
        self._set_block(pose)
        self.data.mocap_pos[self._target_mocap] = [self.target[0], self.target[1], 0.0005]
        self.data.mocap_quat[self._target_mocap] = [math.cos(self.target[2] / 2), 0, 0, math.sin(self.target[2] / 2)]
        mujoco.mj_forward(self.model, self.data)
        self.arm.reset()
        self.pushes = 0
        return self._observation(), {"block_pose": self.block_pose(), "cost": self.push_cost(self.block_pose())}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Execute one push with the arm (see the module docstring)."""
        requested = real_array(action, "action").reshape(-1)
        if requested.shape != (3,):
            raise ValueError(f"action must be three numbers (p, φ, ℓ), got shape {np.shape(action)}")
        if not np.all(np.isfinite(requested)):
            raise ValueError(f"action must be finite, got {requested.tolist()}")
        applied = np.clip(requested, PUSH_ACTION_LOW, PUSH_ACTION_HIGH)
        clipped = bool(np.any(applied != requested))
        contact, direction = self.push_line(applied)
        start = contact - self.approach_distance * direction
        reachable = self.arm.reachable(start)
        reach_limited = not reachable
        if reachable:  # otherwise the arm cannot start this push: it stays put and the block does not move
            end, reach_limited = self.arm.reachable_end(
                start, direction, self.approach_distance + applied[2] * self.max_push_length)
            above = 0.16
            self.arm.move(np.array([*start, above]), self.move_speed)
            self.arm.move(np.array([*start, self.push_height]), self.move_speed / 2)
            self.arm.move(np.array([*end, self.push_height]), self.push_speed)
            self.arm.move(np.array([*end, above]), self.move_speed / 2)
            self.arm.hold(self.settle_time)
        self.pushes += 1
        pose = self.block_pose()
        self._theta = pose[2]
        cost = self.push_cost(pose)
        tipped = self._block_tilt() > _TIPPED
        out = not (_WORKSPACE_X[0] <= pose[0] <= _WORKSPACE_X[1] and abs(pose[1]) <= _WORKSPACE_Y) or tipped
        info = {"action": applied.astype(np.float32), "action_clipped": clipped, "pushed": reachable,
                "reach_limited": reach_limited, "block_tipped": tipped, "block_pose": pose, "cost": cost,
                "tip_position": self.tip_position(),
                "distance_error": float(np.linalg.norm(pose[:2] - self.target[:2]))}
        return self._observation(), -cost, bool(out), False, info

    def render(self) -> np.ndarray | None:
        """An RGB image (``render_mode="rgb_array"``) from the ``camera_name`` camera; None otherwise."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:  # Gymnasium's renderer picks the GL backend from MUJOCO_GL when it starts
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            self._renderer = MujocoRenderer(self.model, self.data, width=self.width, height=self.height,
                                            camera_name=self.camera_name)
        return np.asarray(self._renderer.render("rgb_array")).copy()

    def close(self) -> None:
        """Release the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- planning -----------------------------------------------------------------------------------------
    def planning_task(self) -> PlanningTask:
        """Plan with the shipped learned push model (rollouts and gradients) and the push cost, with the planner
        values tuned for the task (:mod:`soppi_gym.envs.defaults.panda_push`)."""
        try:
            model = RecurrentDynamicsModel.load(SHIPPED_PUSH_DYNAMICS, nx=3, nu=3, env_id="soppi_gym/PandaPush-v0")
        except WeightsError as error:
            raise WeightsError(
                f"{error}. The push task plans with a learned model; build it with `make push-assets` "
                "(python -m soppi_gym.train_dynamics env=panda_push ...), or pass model= to the agent"
            ) from error
        return PlanningTask(
            dynamics=model,
            cost=self.cost,
            state_from_observation=lambda observation: np.asarray(observation, dtype=np.float64)[:3],
            hyperparameters=tuned.hyperparameters,
            dynamics_file=str(SHIPPED_PUSH_DYNAMICS),
        )
