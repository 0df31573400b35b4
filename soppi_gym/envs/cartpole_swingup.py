"""Cart-pole swing-up (the paper's first task): start hanging down at θ = π, x = 0; swing up and balance.

Florian's (2007) equations with friction, see :mod:`soppi_gym.models.cartpole`. The observation is the
state ``[x, x_dot, theta, theta_dot]`` (θ not wrapped; θ = 0 upright), also ``env.unwrapped.state``.
The action is the force on the cart in newtons, bounded to ±10 N by default. Reward = −(task cost) of the
step: the running cost of :func:`cartpole_swingup_cost` at the next state and the applied force.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from soppi_gym.core.task import PlanningTask
from soppi_gym.costs.quadratic import QuadraticCost
from soppi_gym.envs.defaults import cartpole_swingup as tuned
from soppi_gym.envs.wrappers import real_array
from soppi_gym.models.cartpole import CartPoleDynamics, CartPoleParams

__all__ = ["CartPoleSwingUpEnv", "cartpole_swingup_cost"]


def cartpole_swingup_cost(
    position: float = 5.0,
    velocity: float = 0.1,
    angle: float = 10.0,
    angular_velocity: float = 0.1,
    force: float = 0.01,
    terminal_scale: float = 10.0,
) -> QuadraticCost:
    """The swing-up cost: ``q_x x² + q_v ẋ² + q_θ wrap(θ)² + q_ω θ̇² + r F²`` per step, and the state
    terms times ``terminal_scale`` at the end of the horizon."""
    state = (position, velocity, angle, angular_velocity)
    return QuadraticCost(state, (force,), tuple(terminal_scale * w for w in state), angle_dims=(2,))


class CartPoleSwingUpEnv(gym.Env):
    """Gymnasium env ``soppi_gym/CartPoleSwingUp-v0`` (10 s episodes: 500 steps of 0.02 s).

    Args:
        render_mode: ``None`` or ``"rgb_array"`` (headless, drawn with pygame).
        params: physical parameters (masses, friction, dt, force bound, integrator).
        cost: the task cost (reward = −running cost); default :func:`cartpole_swingup_cost`.
        episode_seconds: episode length; the env truncates after ``round(episode_seconds / dt)`` steps
            (also with another ``dt``). The registered env's ``TimeLimit`` is 500 steps (the default 10 s at
            dt = 0.02 s, ``spec.max_episode_steps``): a longer episode also needs
            ``gym.make(..., max_episode_steps=n)``.
        reset_noise_scale: each entry of the start state gets uniform noise in ±this from the env's seeded
            generator (Gymnasium's MuJoCo convention), so seeded resets differ; 0 (default) is the paper's start.
        width, height: the size of a rendered frame in pixels (default 600 × 400; the track shows 6 m of x
            across the width whatever the size).

    ``reset(options={"state": [x, x_dot, theta, theta_dot]})`` starts from another state.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        render_mode: str | None = None,
        params: CartPoleParams | None = None,
        cost: QuadraticCost | None = None,
        episode_seconds: float = 10.0,
        width: int = 600,
        height: int = 400,
        reset_noise_scale: float = 0.0,
    ) -> None:
        if not (isinstance(episode_seconds, (int, float)) and math.isfinite(episode_seconds) and episode_seconds > 0):
            raise ValueError(f"episode_seconds must be a finite number > 0, got {episode_seconds!r}")
        if (isinstance(reset_noise_scale, bool) or not isinstance(reset_noise_scale, (int, float))
                or not math.isfinite(reset_noise_scale) or reset_noise_scale < 0):
            raise ValueError(f"reset_noise_scale must be a finite number >= 0, got {reset_noise_scale!r}")
        self.reset_noise_scale = float(reset_noise_scale)
        for name, value in (("width", width), ("height", height)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or not 16 <= value <= 8192:
                raise ValueError(f"{name} must be an integer number of pixels in [16, 8192], got {value!r}")
        self.width, self.height = int(width), int(height)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.params = params or CartPoleParams()
        self.cost = cost or cartpole_swingup_cost()
        self.dynamics = CartPoleDynamics(self.params)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.params.dt)}
        f = np.float32(self.params.force_max)
        self.action_space = spaces.Box(-f, f, shape=(1,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)
        self.max_episode_steps = max(1, round(episode_seconds / self.params.dt))
        self.state = np.array([0.0, 0.0, math.pi, 0.0])
        self._steps = 0
        self._surface = None

    @property
    def dt(self) -> float:
        """Seconds per env step."""
        return self.params.dt

    def planning_task(self) -> PlanningTask:
        """The env's own differentiable model and cost, with the planner values tuned for it
        (:mod:`soppi_gym.envs.defaults.cartpole_swingup`)."""
        return PlanningTask(
            dynamics=CartPoleDynamics(self.params),
            cost=self.cost,
            hyperparameters=tuned.hyperparameters,
        )

    def get_state(self) -> np.ndarray:
        """A copy of the physics state ``[x, x_dot, theta, theta_dot]`` (the
        :class:`~soppi_gym.envs.wrappers.CloneableState` protocol; the step counter is not part of it)."""
        return self.state.copy()

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_state`."""
        state = real_array(state, "state").reshape(-1)
        if state.shape != (4,) or not np.all(np.isfinite(state)):
            raise ValueError(f"state must be 4 finite numbers [x, x_dot, theta, theta_dot], got {state!r}")
        self.state = state.copy()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start at θ = π, x = 0 at rest, each entry plus uniform noise in ±``reset_noise_scale`` from the env's
        seeded generator (none by default: the paper's start); or exactly at ``options["state"]``. Returns
        ``(obs, info)``."""
        super().reset(seed=seed)
        given = "state" in (options or {})
        start = (options or {}).get("state", (0.0, 0.0, math.pi, 0.0))
        state = real_array(start, "options['state']").reshape(-1)
        if state.shape != (4,) or not np.all(np.isfinite(state)):
            raise ValueError(f"options['state'] must be 4 finite numbers [x, x_dot, theta, theta_dot], got {start!r}")
        if not given and self.reset_noise_scale > 0:
            state = state + self.np_random.uniform(-self.reset_noise_scale, self.reset_noise_scale, size=4)
        self.state = state
        self._steps = 0
        return self.state.copy(), {}

    def step(self, action):
        """Apply the force (clipped to the bound). Returns ``(obs, reward, terminated, truncated, info)``."""
        force = real_array(action, "action").reshape(-1)
        if force.shape != (1,) or not np.isfinite(force[0]):
            raise ValueError(f"action must be one finite force in newtons, got {action!r}")
        force = np.clip(force, -self.params.force_max, self.params.force_max)
        with torch.no_grad():
            x = torch.from_numpy(self.state).reshape(1, 4)
            u = torch.from_numpy(force).reshape(1, 1)
            x_next = self.dynamics.step(x, u)
            cost = float(self.cost.running(x_next, u)[0])
        self.state = x_next[0].numpy().copy()
        self._steps += 1
        truncated = self._steps >= self.max_episode_steps
        return self.state.copy(), -cost, False, truncated, {"cost": cost}

    def render(self):
        """An RGB frame (H×W×3 uint8) of the cart and pole, drawn off-screen; None without render_mode."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        import pygame  # imported lazily: only rendering needs it

        width, height = self.width, self.height
        if self._surface is None or self._surface.get_size() != (width, height):
            # an off-screen surface needs no pygame.init() (which would open a display and an audio device)
            self._surface = pygame.Surface((width, height))
        surface = self._surface
        surface.fill((255, 255, 255))
        world_width = 6.0
        scale = width / world_width  # pixels per metre (100 at the default 600 px)
        x, _, theta, _ = self.state
        cart_x = width / 2 + x * scale
        cart_y = height * 0.6
        pygame.draw.line(surface, (0, 0, 0), (0, cart_y), (width, cart_y), 1)
        cart = pygame.Rect(0, 0, max(2, round(0.5 * scale)), max(2, round(0.3 * scale)))  # 0.5 m × 0.3 m
        cart.center = (int(cart_x), int(cart_y))
        pygame.draw.rect(surface, (40, 40, 40), cart)
        pole_length = 2 * self.params.pole_half_length * scale
        tip = (cart_x + pole_length * math.sin(theta), cart_y - pole_length * math.cos(theta))
        pygame.draw.line(surface, (202, 152, 101), (cart_x, cart_y), tip, max(1, round(0.08 * scale)))
        pygame.draw.circle(surface, (129, 132, 203), (int(cart_x), int(cart_y)), max(1, round(0.05 * scale)))
        return np.transpose(pygame.surfarray.array3d(surface), (1, 0, 2)).copy()

    def close(self) -> None:
        """Release the drawing surface."""
        self._surface = None
