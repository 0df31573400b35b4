"""The pushing task's arm controller: Cartesian moves of the Panda's pusher tip by differential inverse
kinematics, sent to the arm's position actuators.

Each control tick (``control_substeps`` physics steps) :class:`PandaArmController` integrates
damped-least-squares differential inverse kinematics of the pusher tip (position, and the tip pointing
down; yaw is free) along the path on a kinematic copy of the arm, and sends the joint targets to the
Panda's position actuators (leading them by the servos' lag). Used by
:class:`~soppi_gym.envs.panda_push.PandaPushEnv`, whose push primitive is a few :meth:`~PandaArmController.move`
calls.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

__all__ = ["ARM_JOINTS", "HOME_TIP", "REACH", "PandaArmController"]

REACH = (0.3, 0.78)
"""The horizontal distances from the arm's base (m) its pusher reaches at push height, fingers down. A push
whose start is outside this annulus is not executed (the block stays), and a push line is cut where it
leaves it, so the arm cannot push back a block it overshot to the far side."""
HOME_TIP = np.array([0.4, 0.0, 0.25])
"""Where the pusher tip waits between episodes (m, world frame)."""
ARM_JOINTS = 7
"""The Panda's arm joints (the first ``qpos``, ``ctrl`` entries; the fingers follow)."""


class PandaArmController:
    """The Cartesian controller of the Panda's pusher tip in the env's simulation.

    Args:
        model: the scene's model (:func:`~soppi_gym.envs.panda_scene.build_push_spec`, compiled).
        data: the env's ``MjData``, which :meth:`apply` steps.
        control_substeps: physics steps per control tick.
        base: the arm's base position (m).

    Attributes:
        home: the arm's joint posture [7] with the tip at :data:`HOME_TIP`, fingers down.
        command_q, command_tip: the joint targets last sent and the tip position last commanded (set by
            :meth:`reset`).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, control_substeps: int,
                 base: np.ndarray) -> None:
        self.model, self.data = model, data
        self.control_substeps = control_substeps
        self.base = np.asarray(base, dtype=np.float64)
        self._kinematic = mujoco.MjData(model)  # the controller's copy of the arm (kinematics only)
        self._tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "pusher_tip")
        self._arm_low = model.jnt_range[:ARM_JOINTS, 0].copy()
        self._arm_high = model.jnt_range[:ARM_JOINTS, 1].copy()
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self.home = self._solve_home()
        kp = model.actuator_gainprm[:ARM_JOINTS, 0]
        self._servo_lag = model.dof_damping[:ARM_JOINTS] / kp
        force_limit = model.actuator_forcerange[:ARM_JOINTS, 1]
        self._joint_speed_limit = 0.7 * force_limit / model.dof_damping[:ARM_JOINTS]
        self.command_q = self.home.copy()
        self.command_tip = HOME_TIP.copy()

    def reset(self) -> None:
        """Take the arm's current posture (the env just put it at :attr:`home`) as the command."""
        self.command_q = self.home.copy()
        self.command_tip = self.tip_position()

    def ik_step(self, q: np.ndarray, tip_target: np.ndarray, gain: float = 1.0) -> np.ndarray:
        """One damped-least-squares step of the arm joints ``q`` [7] towards the tip at ``tip_target``
        pointing down (position and the tip axis; yaw free), with a pull towards the home posture in the
        null space."""
        data = self._kinematic
        data.qpos[:ARM_JOINTS] = q
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)
        mujoco.mj_jacSite(self.model, data, self._jacp, self._jacr, self._tip)
        frame = data.site_xmat[self._tip].reshape(3, 3)
        e1, e2, axis = frame[:, 0], frame[:, 1], frame[:, 2]  # the tip's z axis should point down
        rotation_error = np.cross(axis, np.array([0.0, 0.0, -1.0]))
        J = np.vstack([self._jacp[:, :ARM_JOINTS], e1 @ self._jacr[:, :ARM_JOINTS],
                       e2 @ self._jacr[:, :ARM_JOINTS]])
        error = np.concatenate([tip_target - data.site_xpos[self._tip],
                                [e1 @ rotation_error, e2 @ rotation_error]])
        size = np.linalg.norm(error[:3])
        if size > 0.05:  # far or unreachable targets: bounded steps, so the arm stretches out instead of flailing
            error[:3] *= 0.05 / size
        damping = 1e-3
        JJt = J @ J.T + damping * np.eye(5)
        step = J.T @ np.linalg.solve(JJt, gain * error)
        if self.home is not None:
            null = np.eye(ARM_JOINTS) - J.T @ np.linalg.solve(JJt, J)
            step = step + null @ (0.05 * (self.home - q))
        return np.clip(q + step, self._arm_low, self._arm_high)

    def _solve_home(self) -> np.ndarray:
        self.home = None  # no null-space pull while solving for it
        q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 0.4, 0.0])  # a bent, fingers-down guess for this chain
        q = np.clip(q, self._arm_low + 1e-3, self._arm_high - 1e-3)
        for _ in range(300):
            q = self.ik_step(q, HOME_TIP, gain=0.5)
        return q

    def tip_position(self) -> np.ndarray:
        """The pusher tip's position in the world (m)."""
        return self.data.site_xpos[self._tip].copy()

    def move(self, goal: np.ndarray, speed: float) -> None:
        """Drive the tip along a straight line to ``goal`` at up to ``speed`` (smooth start and stop), slower
        where a joint would exceed the speed its servo sustains (the Panda model's joint damping times that
        speed must stay under the actuator's force limit; near full reach the elbow would otherwise lag)."""
        dt = self.model.opt.timestep * self.control_substeps
        start = self.command_tip.copy()
        distance = float(np.linalg.norm(goal - start))
        nominal = 1.0 / max(1, math.ceil(distance / (speed * dt)))  # progress per tick at full speed
        progress = 0.0
        while progress < 1.0:
            step = min(nominal, 1.0 - progress)
            candidate = self.ik_step(self.command_q, self._on_line(start, goal, progress + step))
            ratio = float(np.max(np.abs(candidate - self.command_q) / dt / self._joint_speed_limit))
            if ratio > 1.0:
                step /= ratio
                candidate = self.ik_step(self.command_q, self._on_line(start, goal, progress + step))
            progress += step
            self.apply(candidate)
        self.command_tip = goal.copy()

    @staticmethod
    def _on_line(start: np.ndarray, goal: np.ndarray, progress: float) -> np.ndarray:
        s = min(progress, 1.0)
        return start + s * s * (3 - 2 * s) * (goal - start)

    def reachable(self, point: np.ndarray) -> bool:
        """Whether the horizontal ``point`` (xy, m) lies in the annulus :data:`REACH` around the base."""
        radius = float(np.linalg.norm(point - self.base[:2]))
        return REACH[0] <= radius <= REACH[1]

    def reachable_end(self, start: np.ndarray, direction: np.ndarray, length: float) -> tuple[np.ndarray, bool]:
        """The end of the push line from ``start`` along ``direction``: ``length`` metres, or as far as the
        pusher reaches without leaving the reachable annulus; and whether it was cut."""
        steps = np.linspace(0.0, length, 201)
        points = start[None] + steps[:, None] * direction[None]
        radii = np.linalg.norm(points - self.base[None, :2], axis=1)
        outside = np.nonzero((radii < REACH[0]) | (radii > REACH[1]))[0]
        if not len(outside):
            return points[-1], False
        return points[max(outside[0] - 1, 0)], True

    def track(self, tip: np.ndarray) -> None:
        """One control tick towards the tip position ``tip``."""
        self.apply(self.ik_step(self.command_q, tip))

    def apply(self, command: np.ndarray) -> None:
        """Send the joint targets ``command`` and step the physics for one control tick."""
        velocity = (command - self.command_q) / (self.model.opt.timestep * self.control_substeps)
        self.command_q = command
        # position servos with joint damping d lag a moving target by (d / kp)·q̇: lead the target by as much
        self.data.ctrl[:ARM_JOINTS] = command + self._servo_lag * velocity
        mujoco.mj_step(self.model, self.data, nstep=self.control_substeps)

    def hold(self, seconds: float) -> None:
        """Keep the tip at the commanded position for ``seconds`` (whole control ticks)."""
        ticks = math.ceil(seconds / (self.model.opt.timestep * self.control_substeps))
        for _ in range(ticks):
            self.track(self.command_tip)
