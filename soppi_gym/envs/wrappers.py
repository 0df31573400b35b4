"""Cloneable simulator state for Gymnasium MuJoCo envs, found through ``env.unwrapped``.

:class:`MujocoSimulator` reads and restores the exact simulator state of any env whose ``unwrapped``
object holds a ``mujoco.MjModel`` as ``model`` and its ``mujoco.MjData`` as ``data`` (every Gymnasium
``MujocoEnv``, and ours). :func:`make_plannable` is the same as a Gymnasium wrapper, with batched
rollouts from the current state.

``get_state``/``set_state`` use ``mjSTATE_INTEGRATION`` (time, qpos, qvel, act, warm start, ctrl,
applied forces, ...): a step after a restore equals, bit for bit, the step without the detour. Restoring
touches the physics only: the env's random generator and the counters of wrappers such as ``TimeLimit``
stay as they are. Planning never uses the env's ``MjData`` at all (rollouts run on their own).

A :class:`MujocoSimulator` pickles (and deep-copies) the exact simulator state with its env: Gymnasium's
MuJoCo envs pickle as their constructor arguments (``EzPickle``), so a copied env starts at its model's
initial state; the simulator restores the saved ``mjSTATE_INTEGRATION`` state (and the env's random
generator) into the copy, so an agent copied with ``copy.deepcopy`` or ``pickle`` continues exactly as the
original. :func:`real_array` is the envs' check of actions (and the agents' of observations).
"""

from __future__ import annotations

import numbers
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import mujoco
import numpy as np

from soppi_gym.models.mujoco_rollout import FULLPHYSICS, MujocoDynamics, MujocoRollout, state_size

__all__ = ["CloneableState", "MujocoSimulator", "PlannableEnv", "is_mujoco_env", "make_plannable",
           "mujoco_dynamics", "planning_state_reader", "real_array"]

INTEGRATION = int(mujoco.mjtState.mjSTATE_INTEGRATION)


def real_array(value: Any, name: str) -> np.ndarray:
    """``value`` as a float64 array, refusing what NumPy would coerce silently.

    ``np.asarray(["1.0"], dtype=float)`` parses strings and a complex array loses its imaginary part (with a
    warning only); here bool, integer and float arrays (and object arrays of real numbers) are accepted, and
    strings, bytes, complex numbers and other objects raise. Finiteness and shape are the caller's checks.

    Raises:
        ValueError: naming ``name`` and the dtype given.
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as error:  # ragged nesting
        message = f"{name} must be a numeric array of real numbers, got {type(value).__name__}: {error}"
        raise ValueError(message) from None
    if raw.dtype.kind == "O" and all(
        isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) for v in raw.reshape(-1)
    ):
        raw = raw.astype(np.float64)
    if raw.dtype.kind not in "biuf":
        raise ValueError(
            f"{name} must be a numeric array of real numbers (bool, int or float), got dtype {raw.dtype} "
            f"({type(value).__name__})"
        )
    return raw.astype(np.float64, copy=False)


@runtime_checkable
class CloneableState(Protocol):
    """A simulator whose complete state can be read and restored."""

    def get_state(self) -> np.ndarray:
        """A copy of the simulator's state."""
        ...

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state returned by :meth:`get_state`."""
        ...


def _base(env: Any) -> Any:
    if hasattr(env, "env_method") and hasattr(env, "num_envs"):  # a Stable-Baselines3 VecEnv
        envs = getattr(env, "envs", None)
        if envs is None:
            raise TypeError(
                f"{type(env).__name__} keeps its envs in other processes; planning needs their simulators "
                "in this process (use DummyVecEnv)"
            )
        env = envs[0]
    return getattr(env, "unwrapped", env)


def is_mujoco_env(env: Any) -> bool:
    """Whether ``env.unwrapped`` (or a DummyVecEnv's first env) holds a MuJoCo model and data."""
    try:
        base = _base(env)
    except TypeError:
        return False
    return isinstance(getattr(base, "model", None), mujoco.MjModel) and isinstance(
        getattr(base, "data", None), mujoco.MjData
    )


def planning_state_reader(env: Any) -> Callable[[], np.ndarray] | None:
    """A function returning ``env``'s planning state: ``env.unwrapped.planning_state()`` where the env names
    one (the pushing task: the block pose), else the MuJoCo simulator state ``[qpos, qvel, act]``; None for
    an env with neither."""
    own = getattr(getattr(env, "unwrapped", env), "planning_state", None)
    if callable(own):
        return own
    if is_mujoco_env(env):
        return MujocoSimulator(env).planning_state
    return None


class MujocoSimulator:
    """The MuJoCo simulator inside a Gymnasium env: exact state read/restore and the planning state.

    Args:
        env: a Gymnasium MuJoCo env (wrapped or not; ``env.unwrapped.model``/``.data`` are used), or a
            Stable-Baselines3 ``DummyVecEnv`` of them (its first env).

    Raises:
        TypeError: when the env has no MuJoCo model and data.
    """

    def __init__(self, env: Any) -> None:
        if not is_mujoco_env(env):
            raise TypeError(
                f"{type(getattr(env, 'unwrapped', env)).__name__} is not a MuJoCo env: env.unwrapped needs a "
                "mujoco.MjModel as .model and its mujoco.MjData as .data"
            )
        self.env = _base(env)
        self.model: mujoco.MjModel = self.env.model
        self.frame_skip = int(getattr(self.env, "frame_skip", 1))
        self.nq, self.nv, self.na, self.nu = self.model.nq, self.model.nv, self.model.na, self.model.nu
        self.nx = state_size(self.model)
        self._size = int(mujoco.mj_stateSize(self.model, INTEGRATION))

    @property
    def data(self) -> mujoco.MjData:
        """The env's current ``MjData`` (looked up each time: ``reset`` may replace it)."""
        return self.env.data

    def __getstate__(self) -> dict[str, Any]:
        """The attributes plus the simulator's exact state and the env's random generator: the env itself
        pickles as its constructor arguments, which rebuild it at its initial state."""
        state = self.__dict__.copy()
        state["_saved_state"] = self.get_state()
        state["_saved_np_random"] = getattr(self.env, "_np_random", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore the attributes, then the saved simulator state (and random generator) into the env."""
        saved = state.pop("_saved_state", None)
        np_random = state.pop("_saved_np_random", None)
        self.__dict__.update(state)
        self.model = self.env.model  # the rebuilt env's model (an equal copy was pickled with this object)
        if saved is not None:
            self.set_state(saved)
        if np_random is not None:
            self.env._np_random = np_random

    @property
    def dt(self) -> float:
        """Seconds per env step: ``timestep * frame_skip``."""
        return float(self.model.opt.timestep) * self.frame_skip

    def get_state(self) -> np.ndarray:
        """A copy of the complete integration state (``mjSTATE_INTEGRATION``)."""
        state = np.empty(self._size)
        mujoco.mj_getState(self.model, self.data, state, INTEGRATION)
        return state

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_state`, then ``mj_forward`` so derived quantities (positions,
        contacts, sensors, renders) match it. The env's RNG and wrapper counters are not touched."""
        state = np.asarray(state, dtype=np.float64).reshape(-1)
        if state.shape[0] != self._size:
            raise ValueError(
                f"state must have {self._size} values (mjSTATE_INTEGRATION of this model), got {state.shape[0]}"
            )
        mujoco.mj_setState(self.model, self.data, state, INTEGRATION)
        mujoco.mj_forward(self.model, self.data)

    def physics_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(full-physics state [nstate], qacc_warmstart [nv])``: what a bit-exact rollout starts from."""
        state = np.empty(int(mujoco.mj_stateSize(self.model, FULLPHYSICS)))
        mujoco.mj_getState(self.model, self.data, state, FULLPHYSICS)
        return state, self.data.qacc_warmstart.copy()

    def planning_state(self) -> np.ndarray:
        """The planning state ``x = [qpos, qvel, act]`` [nx] (a copy)."""
        data = self.data
        return np.concatenate((data.qpos, data.qvel, data.act))


def mujoco_dynamics(env: Any, nthread: int | None = None) -> MujocoDynamics:
    """The :class:`~soppi_gym.models.mujoco_rollout.MujocoDynamics` of a Gymnasium MuJoCo env (its
    ``env.unwrapped.model`` and ``frame_skip``; a DummyVecEnv's first env).

    Raises:
        TypeError: when the env has no MuJoCo model and data.
    """
    simulator = MujocoSimulator(env)
    return MujocoDynamics(simulator.model, simulator.frame_skip, nthread)


class PlannableEnv(gym.Wrapper):
    """A Gymnasium MuJoCo env with cloneable state and batched rollouts from its current state.

    ``get_state``/``set_state`` as :class:`MujocoSimulator`; ``rollout(actions [K, H, nu])`` gives the
    planning states ``[K, H + 1, nx]`` (the current state first) without changing the env.

    Args:
        env: a Gymnasium MuJoCo env.
        nthread: rollout threads (default: the CPU cores available).
    """

    def __init__(self, env: gym.Env, nthread: int | None = None) -> None:
        super().__init__(env)
        self.simulator = MujocoSimulator(env)
        self._rollout = MujocoRollout(self.simulator.model, self.simulator.frame_skip, nthread)

    def get_state(self) -> np.ndarray:
        """See :meth:`MujocoSimulator.get_state`."""
        return self.simulator.get_state()

    def set_state(self, state: np.ndarray) -> None:
        """See :meth:`MujocoSimulator.set_state`."""
        self.simulator.set_state(state)

    def planning_state(self) -> np.ndarray:
        """See :meth:`MujocoSimulator.planning_state`."""
        return self.simulator.planning_state()

    def rollout(self, actions: np.ndarray) -> np.ndarray:
        """States ``[K, H + 1, nx]`` of K action sequences ``[K, H, nu]`` from the current state, exactly as
        ``env.step`` would reach them (the env itself is not changed)."""
        physics, warmstart = self.simulator.physics_state()
        return self._rollout.rollout(physics, actions, warmstart)

    def close(self) -> None:
        """Stop the rollout threads and close the env."""
        self._rollout.close()
        super().close()


def make_plannable(env: gym.Env, nthread: int | None = None) -> PlannableEnv:
    """Wrap a Gymnasium MuJoCo env as a :class:`PlannableEnv` (cloneable state, batched rollouts).

    Raises:
        TypeError: when ``env`` is not a MuJoCo env.
    """
    return PlannableEnv(env, nthread)
