"""What an agent needs from an env to plan: a dynamics model, a cost and how to read the state.

One mechanism: an env whose ``unwrapped`` object has a ``planning_task()`` method provides it (our own
envs do); any other MuJoCo env gets simulator rollouts, its simulator state and a shipped cost
(:mod:`soppi_gym.envs.mujoco_tasks`). A user can always pass ``model=`` and ``cost=`` to any agent instead.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from soppi_gym.core.types import Cost, Dynamics

__all__ = ["PlanningTask", "PlanningTaskProvider", "get_planning_task"]


def _identity(observation: np.ndarray) -> np.ndarray:
    return observation


@dataclass
class PlanningTask:
    """A planning problem extracted from an env.

    Attributes:
        dynamics: the batched model the planner rolls out (see :class:`~soppi_gym.core.types.Dynamics`).
        cost: the task cost (see :class:`~soppi_gym.core.types.Cost`).
        state_from_observation: maps one observation to the model's state ``x0`` [nx]; identity by
            default (the observation is the state).
        hyperparameters: planner defaults tuned for this task, overridden by the agent's keywords; each
            applies to the planners that have the field (so one dict can hold SOPPI's step size too).
        state_from_env: when set, reads the true state ``x0`` [nx] of env ``index`` (of a vec env; 0 for a
            single env) from the simulator instead of the observation (MuJoCo envs, whose observations
            drop coordinates), and prepares the dynamics to roll out from it.
        observation_from_state: maps planning states [B, nx] (torch) to the env's observations, for a
            reference policy rolled forward in the model (None: the state is the observation).
        reference: the task's default reference tracker
            (:class:`~soppi_gym.agents.reference.ReferenceTracker`; the walker's PPO gait), or None.
        gradients, gradient_weights: the task's default gradient source and learned-model weights
            (the walker: ``"learned"`` with the shipped model), used when the agent is given none.
    """

    dynamics: Dynamics
    cost: Cost
    state_from_observation: Callable[[np.ndarray], np.ndarray] = _identity
    hyperparameters: Mapping[str, Any] = field(default_factory=dict)
    state_from_env: Callable[[int], np.ndarray] | None = None
    observation_from_state: Callable[[Any], Any] | None = None
    reference: Any = None
    gradients: str | None = None
    gradient_weights: str | None = None


@runtime_checkable
class PlanningTaskProvider(Protocol):
    """An env that can describe itself as a :class:`PlanningTask`."""

    def planning_task(self) -> PlanningTask:
        """The model, cost and state reader for planning in this env."""
        ...


def get_planning_task(env: Any, cost: Cost | None = None, nthread: int | None = None) -> PlanningTask:
    """The :class:`PlanningTask` of ``env``: ``env.unwrapped.planning_task()`` (or the first env's, for a
    Stable-Baselines3 VecEnv), else, for a MuJoCo env, simulator rollouts with ``cost`` or the shipped one.

    Args:
        env: a Gymnasium env or a Stable-Baselines3 VecEnv.
        cost: for MuJoCo envs, the cost to plan with (default: the shipped cost of the env).
        nthread: for MuJoCo envs, the rollout threads (default: the CPU cores available).

    Raises:
        TypeError: when the env provides no planning task and is not a MuJoCo env (then pass
            ``model=`` and ``cost=`` to the agent).
    """
    from soppi_gym.envs.mujoco_tasks import mujoco_planning_task
    from soppi_gym.envs.wrappers import is_mujoco_env

    if hasattr(env, "env_method") and hasattr(env, "num_envs"):  # a Stable-Baselines3 VecEnv
        try:
            return env.env_method("planning_task", indices=[0])[0]
        except AttributeError:
            base = env
    else:
        base = getattr(env, "unwrapped", env)
    if isinstance(base, PlanningTaskProvider):
        return base.planning_task()
    if is_mujoco_env(env):
        return mujoco_planning_task(env, cost=cost, nthread=nthread)
    if hasattr(env, "env_method") and not hasattr(env, "envs"):
        raise TypeError(
            f"{type(env).__name__} keeps its envs in other processes, so the agent cannot read their simulators "
            "or planning tasks; use a DummyVecEnv (or pass model= and cost=)"
        )
    raise TypeError(
        f"env {type(base).__name__} provides no planning task: it has no planning_task() method on "
        "env.unwrapped and is not a MuJoCo env (env.unwrapped.model / .data). Pass model= (a batched "
        "dynamics with step(x [K, nx], u [K, nu]) -> [K, nx]) and cost= to the agent"
    )
