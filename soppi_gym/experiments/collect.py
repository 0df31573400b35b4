"""Recording transitions of an env's planning state, the data a learned dynamics model
(:class:`~soppi_gym.models.learned.RecurrentDynamicsModel`) is trained on (``python -m
soppi_gym.train_dynamics``)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from tqdm import tqdm

from soppi_gym.envs.wrappers import planning_state_reader
from soppi_gym.models.learned import Transitions

__all__ = ["collect_transitions"]


def collect_transitions(
    env: Any,
    num_steps: int,
    policy: Callable[[np.ndarray, np.random.Generator], np.ndarray] | None = None,
    seed: int = 0,
    action_smoothing: float = 0.8,
    progress: bool = False,
) -> Transitions:
    """Record ``num_steps`` transitions of the planning state: the env's own ``planning_state()`` (e.g.
    the pushing task's block pose) when ``env.unwrapped`` has one, else the MuJoCo simulator state
    ``x = [qpos, qvel, act]``.

    Args:
        env: a Gymnasium env with ``unwrapped.planning_state()``, or a MuJoCo env (its state is read through
            ``env.unwrapped``).
        num_steps: transitions to record (episodes restart when they end).
        policy: ``policy(observation, rng) -> action``; None: random actions, uniform in the action
            space and smoothed as ``a_t = s a_{t-1} + sqrt(1 - s²) ξ`` with ``s = action_smoothing``
            (smooth actions reach more of the states a controller visits than white noise).
        seed: seeds the env resets and the random actions.
        action_smoothing: s in [0, 1) for the random policy.
        progress: show a progress bar.
    """
    if not isinstance(num_steps, int) or num_steps < 1:
        raise ValueError(f"num_steps must be a positive integer, got {num_steps!r}")
    if not 0 <= action_smoothing < 1:
        raise ValueError(f"action_smoothing must be in [0, 1), got {action_smoothing!r}")
    read_state = planning_state_reader(env)
    if read_state is None:
        raise TypeError(f"env {type(env.unwrapped).__name__} has no planning_state() and is not a MuJoCo env")
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low.astype(np.float64), env.action_space.high.astype(np.float64)
    centre, half = (high + low) / 2, (high - low) / 2
    states, actions = [], []
    bar = tqdm(total=num_steps, disable=not progress, desc="collect", unit="step")
    episode = 0
    while sum(len(a) for a in actions) < num_steps:
        observation, _ = env.reset(seed=seed + episode)
        episode += 1
        xs, us = [read_state()], []
        noise = rng.uniform(-1, 1, size=low.shape)
        done = False
        while not done and sum(len(a) for a in actions) + len(us) < num_steps:
            if policy is None:
                noise = action_smoothing * noise + math.sqrt(1 - action_smoothing**2) * rng.uniform(-1, 1, low.shape)
                action = np.clip(centre + half * noise, low, high)
            else:
                action = np.asarray(policy(observation, rng), dtype=np.float64)
            action = action.astype(env.action_space.dtype)
            observation, _, terminated, truncated, _ = env.step(action)
            us.append(np.asarray(action, dtype=np.float64))
            xs.append(read_state())
            bar.update(1)
            done = terminated or truncated
        if us:
            states.append(np.asarray(xs))
            actions.append(np.asarray(us))
    bar.close()
    return Transitions(states, actions)
