"""Run one episode of an agent on an env and keep what the metrics and plots need."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from soppi_gym.envs.wrappers import planning_state_reader

__all__ = ["EpisodeResult", "evaluate_agent", "run_episode"]


@dataclass
class EpisodeResult:
    """One episode. Shapes: ``states`` [N + 1, nx] (the initial state first), ``actions`` [N, nu],
    ``rewards`` [N], ``plan_seconds`` [N] (wall time of each ``predict``); ``dt`` is the env step;
    ``extras`` maps each scalar diagnostic of ``agent.last_diagnostics.extras`` to its values per step [N];
    ``terminated`` says whether the env ended the episode (a fall, not a time limit)."""

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    plan_seconds: np.ndarray
    dt: float
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    terminated: bool = False

    @property
    def times(self) -> np.ndarray:
        """Times of ``states`` in seconds, shape [N + 1]."""
        return np.arange(len(self.states)) * self.dt

    @property
    def total_reward(self) -> float:
        """Sum of the rewards."""
        return float(self.rewards.sum())


def _true_state(env: Any, observation: np.ndarray) -> np.ndarray:
    read = planning_state_reader(env)  # the env's own planning state, or MuJoCo's, not the (partial) observation
    if read is not None:
        return np.array(read(), dtype=np.float64)
    state = getattr(env.unwrapped, "state", None)
    return np.array(state if state is not None else observation, dtype=np.float64)


def run_episode(
    agent: Any,
    env: Any,
    max_steps: int | None = None,
    seed: int | None = None,
    progress: bool | str = False,
    on_step: Callable[[int, float, float], None] | None = None,
) -> EpisodeResult:
    """Reset ``env`` and step it with ``agent.predict`` until the episode ends or ``max_steps``.

    Args:
        agent: anything with SB3's ``predict``; its plan is reset at the first step.
        env: a Gymnasium env; the recorded states are ``env.unwrapped.planning_state()`` when it has one,
            else the MuJoCo simulator state, else ``env.unwrapped.state``, else the observation.
        max_steps: stop after this many steps (default: until terminated or truncated).
        seed: passed to ``env.reset``.
        progress: show a progress bar (a string is used as its label).
        on_step: called after each env step with ``(step, reward, plan_seconds)`` (step counts from 0), e.g.
            to log it (the experiments app's ``logger=``).
    """
    if max_steps is not None and max_steps <= 0:
        raise ValueError(f"max_steps must be a positive integer or None, got {max_steps!r}")
    observation, _ = env.reset(seed=seed)
    dt = float(getattr(env.unwrapped, "dt", 1.0))
    limit = (max_steps or getattr(getattr(env, "spec", None), "max_episode_steps", None)
             or getattr(env.unwrapped, "max_episode_steps", None))
    states, actions, rewards, seconds = [_true_state(env, observation)], [], [], []
    extras: dict[str, list[float]] = {}
    bar = tqdm(total=limit, desc=progress if isinstance(progress, str) else None, disable=not progress, leave=False)
    start, terminated = True, False
    while max_steps is None or len(actions) < max_steps:
        tic = time.perf_counter()
        action, _ = agent.predict(observation, episode_start=np.array([start]) if start else None)
        seconds.append(time.perf_counter() - tic)
        start = False
        diagnostics = getattr(agent, "last_diagnostics", None)
        for key, value in (getattr(diagnostics, "extras", None) or {}).items():
            if value.numel() == 1:  # scalar diagnostics become per-step series
                extras.setdefault(key, []).append(float(value))
        observation, reward, terminated, truncated, _ = env.step(action)
        states.append(_true_state(env, observation))
        actions.append(np.asarray(action, dtype=np.float64).reshape(-1))
        rewards.append(float(reward))
        if on_step is not None:
            on_step(len(actions) - 1, float(reward), seconds[-1])
        bar.update(1)
        if terminated or truncated:
            break
    bar.close()
    return EpisodeResult(np.array(states), np.array(actions), np.array(rewards), np.array(seconds), dt,
                         {key: np.array(values) for key, values in extras.items()}, bool(terminated))


def evaluate_agent(
    agent: Any,
    env: Any,
    n_eval_episodes: int = 10,
    seed: int | None = 0,
    max_steps: int | None = None,
    progress: bool = True,
    return_episode_rewards: bool = False,
) -> tuple[float, float] | tuple[list[float], list[int]]:
    """SB3's ``evaluate_policy`` for any agent with ``predict`` (a planner or an SB3 policy), with progress bars
    (episodes, and the steps of the current one) and seeded resets: episode ``i`` starts from
    ``env.reset(seed=seed + i)`` (``seed=None``: unseeded).

    Returns:
        ``(mean_return, std_return)``, or with ``return_episode_rewards`` the lists of returns and lengths, as SB3.

    Raises:
        ValueError: naming ``n_eval_episodes`` when it is not a positive integer.
    """
    if isinstance(n_eval_episodes, bool) or not isinstance(n_eval_episodes, int) or n_eval_episodes <= 0:
        raise ValueError(f"n_eval_episodes must be a positive integer, got {n_eval_episodes!r}")
    returns, lengths = [], []
    for i in tqdm(range(n_eval_episodes), desc="episodes", disable=not progress):
        episode = run_episode(agent, env, max_steps=max_steps, seed=None if seed is None else seed + i,
                              progress=f"episode {i}" if progress else False)
        returns.append(episode.total_reward)
        lengths.append(len(episode.actions))
    if return_episode_rewards:
        return returns, lengths
    return float(np.mean(returns)), float(np.std(returns))
