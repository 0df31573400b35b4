"""Costs for Gymnasium's MuJoCo envs, on the planning state ``x = [qpos, qvel]`` (plus ``act`` when the
model has activations).

Each cost is ``−(the env's own reward) + shaping``: :meth:`reward` rebuilds the env's reward exactly
from the states before and after a step (tested against ``env.step`` on real trajectories), and the
shaping terms (zero weights reproduce the negative reward exactly) give the planners a graded,
differentiable signal where the env's reward is an indicator (alive bonus, pole-angle limit).

The locomotion costs are *transition* costs (``uses_previous_state = True``): the env's forward reward
is ``(rootx' − rootx) / dt``, the progress of the step, which the end-of-step velocity misses by up to
0.1 per step on Walker2d.

Ready instances with the env defaults: :data:`inverted_pendulum_balance`, :data:`hopper_forward`,
:data:`walker2d_forward`.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = [
    "InvertedPendulumCost",
    "LocomotionCost",
    "hopper_forward",
    "inverted_pendulum_balance",
    "walker2d_forward",
]


class InvertedPendulumCost:
    """InvertedPendulum-v5: ``x = [slider, hinge, slider_vel, hinge_vel]``.

    ``reward = 1`` while ``|hinge| ≤ 0.2`` (the env's termination bound) and the state is finite, else 0;
    ``running = −reward + angle_weight·hinge² + angular_velocity_weight·hinge_vel² + position_weight·slider²``.

    Args:
        angle_weight, angular_velocity_weight, position_weight: shaping weights (0, 0, 0: the negative
            reward exactly).
        terminal_weight: multiplies the running shaping terms at the horizon's end.
    """

    def __init__(
        self,
        angle_weight: float = 10.0,
        angular_velocity_weight: float = 0.1,
        position_weight: float = 0.1,
        terminal_weight: float = 1.0,
    ) -> None:
        for name, value in (("angle_weight", angle_weight), ("angular_velocity_weight", angular_velocity_weight),
                            ("position_weight", position_weight), ("terminal_weight", terminal_weight)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self.angle_weight = float(angle_weight)
        self.angular_velocity_weight = float(angular_velocity_weight)
        self.position_weight = float(position_weight)
        self.terminal_weight = float(terminal_weight)

    def reward(self, x_next: Tensor, u: Tensor) -> Tensor:
        """The env's reward for reaching ``x_next`` [..., 4] -> [...] (exactly)."""
        alive = (x_next[..., 1].abs() <= 0.2) & torch.isfinite(x_next).all(-1)
        return alive.to(x_next.dtype)

    def _shaping(self, x: Tensor) -> Tensor:
        return (self.angle_weight * x[..., 1].square() + self.angular_velocity_weight * x[..., 3].square()
                + self.position_weight * x[..., 0].square())

    def running(self, x_next: Tensor, u: Tensor, t: int = 0) -> Tensor:
        """``−reward + shaping``. Shapes: [..., 4], [..., 1] -> [...]."""
        return self._shaping(x_next) - self.reward(x_next, u)

    def terminal(self, x: Tensor) -> Tensor:
        """``terminal_weight · shaping(x_H)``. Shape: [K, 4] -> [K]."""
        return self.terminal_weight * self._shaping(x)


class LocomotionCost:
    """Hopper-v5 and Walker2d-v5 (and any planar walker with ``qpos = [rootx, rootz, rooty, joints...]``).

    ``reward = forward_reward_weight·(rootx' − rootx)/dt + healthy_reward·healthy(x') −
    ctrl_cost_weight·‖u‖²``, healthy as the env defines it (open intervals; Hopper also bounds
    ``qpos[2:]`` and ``qvel``); ``running = −reward + health_weight·(squared distance of rootz and rooty
    outside their healthy ranges)``.

    Args:
        dt: seconds per env step (``env.unwrapped.dt``).
        nq: the model's number of position coordinates (= nv for these planar models; qvel follows qpos in x).
        forward_reward_weight, ctrl_cost_weight, healthy_reward: as the env's constructor arguments.
        healthy_z_range, healthy_angle_range: as the env's; ``healthy_state_range``: Hopper's bound on
            ``qpos[2:]`` and ``qvel`` (None: no such bound, as Walker2d).
        health_weight: weight of the shaping term (0: the negative reward exactly).
    """

    uses_previous_state = True

    def __init__(
        self,
        dt: float,
        nq: int,
        forward_reward_weight: float = 1.0,
        ctrl_cost_weight: float = 1e-3,
        healthy_reward: float = 1.0,
        healthy_z_range: tuple[float, float] = (0.8, 2.0),
        healthy_angle_range: tuple[float, float] = (-1.0, 1.0),
        healthy_state_range: tuple[float, float] | None = None,
        health_weight: float = 10.0,
    ) -> None:
        if not (isinstance(dt, (int, float)) and dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        if not (isinstance(nq, int) and nq >= 3):
            raise ValueError(f"nq must be an integer >= 3 (rootx, rootz, rooty, ...), got {nq!r}")
        for name, value in (("forward_reward_weight", forward_reward_weight), ("ctrl_cost_weight", ctrl_cost_weight),
                            ("healthy_reward", healthy_reward), ("health_weight", health_weight)):
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        for name, bounds in (("healthy_z_range", healthy_z_range), ("healthy_angle_range", healthy_angle_range),
                             ("healthy_state_range", healthy_state_range)):
            if bounds is not None and (len(bounds) != 2 or not bounds[0] < bounds[1]):
                raise ValueError(f"{name} must be (low, high) with low < high, got {bounds!r}")
        self.dt = float(dt)
        self.nq = nq
        self.forward_reward_weight = float(forward_reward_weight)
        self.ctrl_cost_weight = float(ctrl_cost_weight)
        self.healthy_reward = float(healthy_reward)
        self.healthy_z_range = tuple(float(v) for v in healthy_z_range)
        self.healthy_angle_range = tuple(float(v) for v in healthy_angle_range)
        self.healthy_state_range = None if healthy_state_range is None else tuple(float(v) for v in healthy_state_range)
        self.health_weight = float(health_weight)

    def healthy(self, x: Tensor) -> Tensor:
        """The env's health test of each state [..., nx] -> bool [...]."""
        z, angle = x[..., 1], x[..., 2]
        (z_lo, z_hi), (a_lo, a_hi) = self.healthy_z_range, self.healthy_angle_range
        ok = (z > z_lo) & (z < z_hi) & (angle > a_lo) & (angle < a_hi)
        if self.healthy_state_range is not None:
            lo, hi = self.healthy_state_range
            rest = x[..., 2 : 2 * self.nq]  # qpos[2:] and qvel (nv = nq for these planar models)
            ok = ok & ((rest > lo) & (rest < hi)).all(-1)
        return ok

    def reward(self, previous: Tensor, x_next: Tensor, u: Tensor) -> Tensor:
        """The env's reward of the step ``previous → x_next`` with action ``u`` (exactly). Shapes: [..., nx],
        [..., nx], [..., nu] -> [...]."""
        forward = (x_next[..., 0] - previous[..., 0]) * (self.forward_reward_weight / self.dt)
        alive = self.healthy(x_next).to(x_next.dtype) * self.healthy_reward
        return forward + alive - self.ctrl_cost_weight * u.square().sum(-1)

    def _outside(self, value: Tensor, bounds: tuple[float, float]) -> Tensor:
        low, high = bounds
        below = torch.relu(low - value) if math.isfinite(low) else torch.zeros_like(value)
        above = torch.relu(value - high) if math.isfinite(high) else torch.zeros_like(value)
        return below.square() + above.square()

    def running(self, x_next: Tensor, u: Tensor, t: int = 0, previous: Tensor | None = None) -> Tensor:
        """``−reward + health_weight·violation``; ``previous`` (the state before the step) is required."""
        if previous is None:
            raise ValueError("LocomotionCost is a transition cost: pass previous= (the state before the step)")
        cost = -self.reward(previous, x_next, u)
        if self.health_weight:
            violation = self._outside(x_next[..., 1], self.healthy_z_range) + self._outside(
                x_next[..., 2], self.healthy_angle_range
            )
            cost = cost + self.health_weight * violation
        return cost

    def terminal(self, x: Tensor) -> Tensor:
        """No terminal cost: zeros [K]."""
        return torch.zeros(x.shape[:-1], dtype=x.dtype, device=x.device)


inverted_pendulum_balance = InvertedPendulumCost()
"""InvertedPendulum-v5's negative reward plus angle, angular-velocity and position shaping."""

hopper_forward = LocomotionCost(dt=0.008, nq=6, healthy_z_range=(0.7, math.inf), healthy_angle_range=(-0.2, 0.2),
                                healthy_state_range=(-100.0, 100.0))
"""Hopper-v5's negative reward (forward progress, alive bonus, control) plus a health shaping term."""

walker2d_forward = LocomotionCost(dt=0.008, nq=9)
"""Walker2d-v5's negative reward (forward progress, alive bonus, control) plus a health shaping term."""
