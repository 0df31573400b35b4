"""Observation features for learned policies: an angle as its cosine and sine.

The cart-pole's observation holds θ unwrapped (θ = 0 upright, and 2π after one turn is upright again). A
planner does not mind (its cost wraps θ), but a policy network sees 0 and 2π as far apart, and after a few
turns during exploration the observation's θ range keeps growing. :class:`AngleFeatures` replaces each angle
by ``(cos θ, sin θ)``, a continuous and bounded encoding, for training (``python -m soppi_gym.train_sb3``,
the hyperparameter files' ``env_wrapper: {angle_features: [2]}``); the pickle-free SB3 export records the
angle dimensions and :class:`~soppi_gym.agents.sb3.SB3Agent` applies the same map (:func:`angle_features`) to
the raw observations it is given, so the policy runs on the env the planners get.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["AngleFeatures", "angle_features", "check_angle_dims"]


def check_angle_dims(angle_dims: Any, size: int, name: str = "angle_dims") -> tuple[int, ...]:
    """``angle_dims`` as a sorted tuple of distinct indices into an observation of ``size`` entries.

    Raises:
        ValueError: naming ``name`` when it is not a non-empty list of distinct integers in ``[0, size)``.
    """
    if isinstance(angle_dims, (str, bytes)) or not isinstance(angle_dims, Sequence) or not angle_dims:
        raise ValueError(f"{name} must be a non-empty list of observation indices, got {angle_dims!r}")
    dims = []
    for dim in angle_dims:
        if isinstance(dim, bool) or not isinstance(dim, numbers.Integral) or not 0 <= int(dim) < size:
            raise ValueError(f"{name} must hold integers in [0, {size}) (the observation's indices), "
                             f"got {angle_dims!r}")
        dims.append(int(dim))
    if len(set(dims)) != len(dims):
        raise ValueError(f"{name} must not repeat an index, got {angle_dims!r}")
    return tuple(sorted(dims))


def angle_features(observation: np.ndarray, angle_dims: Sequence[int]) -> np.ndarray:
    """``observation`` (``[..., n]``) with entry ``d`` replaced by ``cos``, ``sin`` of it for each ``d`` in
    ``angle_dims`` (in place of the angle, so the result has ``n + len(angle_dims)`` entries on its last axis)."""
    observation = np.asarray(observation, dtype=np.float64)
    columns = []
    for i in range(observation.shape[-1]):
        if i in angle_dims:
            columns += [np.cos(observation[..., i]), np.sin(observation[..., i])]
        else:
            columns.append(observation[..., i])
    return np.stack(columns, axis=-1)


class AngleFeatures(gym.ObservationWrapper):
    """Gymnasium wrapper: the observation's ``angle_dims`` entries as ``(cos, sin)`` (:func:`angle_features`).

    Args:
        env: an env with a one-dimensional ``Box`` observation space.
        angle_dims: the indices of the angles (the cart-pole: ``[2]``, θ).
    """

    def __init__(self, env: gym.Env, angle_dims: Sequence[int]) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"AngleFeatures needs a one-dimensional Box observation space, got {space!r}")
        self.angle_dims = check_angle_dims(list(angle_dims), space.shape[0])
        size = space.shape[0] + len(self.angle_dims)
        low = np.full(size, -np.inf)
        high = np.full(size, np.inf)
        j = 0
        for i in range(space.shape[0]):
            if i in self.angle_dims:
                low[j : j + 2], high[j : j + 2] = -1.0, 1.0
                j += 2
            else:
                low[j], high[j] = space.low[i], space.high[i]
                j += 1
        self.observation_space = spaces.Box(low, high, dtype=np.float64)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """The wrapped observation (:func:`angle_features`)."""
        return angle_features(observation, self.angle_dims)
