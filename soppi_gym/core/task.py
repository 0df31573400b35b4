"""What an agent needs from an env to plan: a dynamics model, a cost and how to read the state.

An env describes itself as a :class:`PlanningTask` in one of two ways: its ``unwrapped`` object has a
``planning_task()`` method (our own envs), or a *task provider* registered with
:func:`register_task_provider` recognises it (``soppi_gym.envs`` registers the one for any MuJoCo env, as
Gymnasium's ``register`` fills its registry on import). :func:`get_planning_task` asks the env first, then
the providers in registration order. A user can always pass ``model=`` and ``cost=`` to an agent instead.

This module knows no env library: it sees envs through duck typing only.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from soppi_gym.core.types import Cost, Dynamics

__all__ = [
    "TASK_PROVIDERS",
    "PlanningTask",
    "PlanningTaskProvider",
    "TaskHyperparameters",
    "TaskProvider",
    "get_planning_task",
    "is_gymnasium_vector_env",
    "register_task_provider",
    "vector_sub_envs",
]


def _identity(observation: np.ndarray) -> np.ndarray:
    return observation


TaskHyperparameters = Mapping[str, Any] | Callable[[type, Mapping[str, Any]], dict[str, Any]]
"""A task's tuned planner values: ``hyperparameters(config_class, given) -> {field: value}`` (the values for
a config of ``config_class`` given the user's explicit keywords), or a plain mapping applied where the
config has the field."""


@dataclass
class PlanningTask:
    """A planning problem extracted from an env.

    Attributes:
        dynamics: the batched model the planner rolls out (see :class:`~soppi_gym.core.types.Dynamics`).
        cost: the task cost (see :class:`~soppi_gym.core.types.Cost`).
        state_from_observation: maps one observation to the model's state ``x0`` [nx]; identity by
            default (the observation is the state).
        hyperparameters: planner defaults tuned for this task, overridden by the agent's keywords: a
            function ``(config_class, given) -> dict`` or a mapping (each entry applies to the planners whose
            config has the field).
        state_from_env: when set, reads the true state ``x0`` [nx] of env ``index`` (of a vec env; 0 for a
            single env) from the simulator instead of the observation (MuJoCo envs, whose observations
            drop coordinates), and prepares the dynamics to roll out from it.
        observation_from_state: maps planning states [B, nx] (torch) to the env's observations, for a
            reference policy rolled forward in the model (None: the state is the observation).
        reference: the name of the shipped reference policy the agent tracks by default (``"walker2d"``: the
            PPO gait installed in ``assets/reference/walker2d/``), or None. The task names it; the agent
            builds the tracker (:class:`~soppi_gym.agents.reference.ReferenceTracker`).
        reference_weight: R of the default reference's tracking term (None: the agent's default).
        gradient_model, gradient_weights: the task's default gradient model (``"autograd"``, ``"finite_difference"``,
            ``"learned"``) and learned-model weights
            (the walker: ``"learned"`` with the shipped model), used when the agent is given none.
        dynamics_file: the file ``dynamics`` was loaded from (a shipped learned model: the push task's), or None;
            the experiments app hashes it into a run's identity (``MPCAgent.asset_files``).
    """

    dynamics: Dynamics
    cost: Cost
    state_from_observation: Callable[[np.ndarray], np.ndarray] = _identity
    hyperparameters: TaskHyperparameters = field(default_factory=dict)
    state_from_env: Callable[[int], np.ndarray] | None = None
    observation_from_state: Callable[[Any], Any] | None = None
    reference: str | None = None
    reference_weight: float | None = None
    gradient_model: str | None = None
    gradient_weights: str | None = None
    dynamics_file: str | None = None


@runtime_checkable
class PlanningTaskProvider(Protocol):
    """An env that can describe itself as a :class:`PlanningTask`."""

    def planning_task(self) -> PlanningTask:
        """The model, cost and state reader for planning in this env."""
        ...


class TaskProvider(NamedTuple):
    """A registered way to make the planning task of envs that do not describe themselves."""

    matches: Callable[[Any], bool]
    """``matches(env) -> bool``: whether this provider plans for ``env`` (a Gymnasium env or a VecEnv; for a
    Gymnasium vector env it is asked about the vector env, then about its first sub-env)."""
    make: Callable[..., PlanningTask]
    """``make(env, cost=None, nthread=None) -> PlanningTask`` (a vector env is passed whole: its sub-envs are
    ``env.envs``)."""
    description: str
    """What the provider recognises, for error messages (``"a MuJoCo env (env.unwrapped.model / .data)"``)."""


TASK_PROVIDERS: dict[str, TaskProvider] = {}
"""The registered task providers by name, asked in registration order (filled by ``soppi_gym.envs``)."""


def register_task_provider(
    name: str, matches: Callable[[Any], bool], make: Callable[..., PlanningTask], description: str
) -> None:
    """Register (or replace) the task provider ``name`` (see :class:`TaskProvider`)."""
    TASK_PROVIDERS[name] = TaskProvider(matches, make, description)


def _is_vec_env(env: Any) -> bool:
    return hasattr(env, "env_method") and hasattr(env, "num_envs")  # a Stable-Baselines3 VecEnv


def is_gymnasium_vector_env(env: Any) -> bool:
    """Whether ``env`` is one of Gymnasium's own vector envs (``gym.make_vec``: a ``SyncVectorEnv``, whose
    sub-envs are in ``env.envs``, or an ``AsyncVectorEnv``, whose sub-envs live in other processes)."""
    return (hasattr(env, "num_envs") and hasattr(env, "single_observation_space")
            and hasattr(env, "call") and not _is_vec_env(env))


def vector_sub_envs(env: Any) -> list[Any] | None:
    """The sub-envs of a vector env that keeps them in this process (a SB3 ``DummyVecEnv``'s or a Gymnasium
    ``SyncVectorEnv``'s ``.envs``), or None for a single env.

    Raises:
        TypeError: for a vector env whose sub-envs live in other processes (SB3's ``SubprocVecEnv``,
            Gymnasium's ``AsyncVectorEnv``): the agent must read their simulators in this process.
    """
    if not (_is_vec_env(env) or is_gymnasium_vector_env(env)):
        return None
    envs = getattr(env, "envs", None)
    if envs is None:
        fix = ('make it with gym.make_vec(id, num_envs=n, vectorization_mode="sync")'
               if is_gymnasium_vector_env(env) else "use a DummyVecEnv")
        raise TypeError(
            f"{type(env).__name__} keeps its envs in other processes, so the agent cannot read their simulators "
            f"or planning tasks; {fix} (or pass model= and cost=)"
        )
    return list(envs)


def get_planning_task(env: Any, cost: Cost | None = None, nthread: int | None = None) -> PlanningTask:
    """The :class:`PlanningTask` of ``env``: ``env.unwrapped.planning_task()`` (or the first env's, for a
    Stable-Baselines3 ``DummyVecEnv`` or a Gymnasium ``SyncVectorEnv``), else the first registered provider's
    that matches the env (for a vector env: the env or its first sub-env; the provider is then given the
    vector env, whose ``.envs`` it plans; for a MuJoCo env: simulator rollouts with ``cost`` or the shipped one).

    Args:
        env: a Gymnasium env, a Gymnasium vector env in this process (``gym.make_vec(id, num_envs=n)``, whose
            default ``vectorization_mode`` is ``"sync"``) or a Stable-Baselines3 VecEnv.
        cost: for provider-made tasks, the cost to plan with (default: the provider's, e.g. the cost shipped
            for a MuJoCo env).
        nthread: for provider-made tasks, the rollout threads (default: the CPU cores available).

    Raises:
        TypeError: when the env provides no planning task and no provider recognises it (then pass
            ``model=`` and ``cost=`` to the agent), or it is a vector env whose sub-envs live in other
            processes (``AsyncVectorEnv``, ``SubprocVecEnv``).
    """
    first = None
    if is_gymnasium_vector_env(env):
        first = vector_sub_envs(env)[0]  # (an AsyncVectorEnv raises, naming vectorization_mode="sync")
        base = getattr(first, "unwrapped", first)
    elif _is_vec_env(env):
        try:
            return env.env_method("planning_task", indices=[0])[0]
        except AttributeError:
            base = env
    else:
        base = getattr(env, "unwrapped", env)
    if isinstance(base, PlanningTaskProvider):
        return base.planning_task()
    for provider in TASK_PROVIDERS.values():
        if provider.matches(env) or (first is not None and provider.matches(first)):
            return provider.make(env, cost=cost, nthread=nthread)
    if hasattr(env, "env_method") and not hasattr(env, "envs"):
        raise TypeError(
            f"{type(env).__name__} keeps its envs in other processes, so the agent cannot read their simulators "
            "or planning tasks; use a DummyVecEnv (or pass model= and cost=)"
        )
    known = "".join(f" and is not {provider.description}" for provider in TASK_PROVIDERS.values())
    raise TypeError(
        f"env {type(base).__name__} provides no planning task: it has no planning_task() method on "
        f"env.unwrapped{known}. Pass model= (a batched dynamics with step(x [K, nx], u [K, nu]) -> [K, nx]) "
        "and cost= to the agent"
    )
