"""Batched rollouts of a MuJoCo model from cloned states, on MuJoCo's own thread pool.

:class:`MujocoRollout` runs B action sequences of H env steps (each action held for ``frame_skip``
physics steps) with ``mujoco.rollout.Rollout``: one ``MjData`` per thread, the pool kept alive between
calls, no Python loop over samples. :class:`MujocoDynamics` puts it behind the planners'
:class:`~soppi_gym.core.types.Dynamics` contract, with the state ``x = [qpos, qvel, act]``.

Exactness: a rollout started from the env's full-physics state and warm start reproduces ``env.step``
bit for bit (same MuJoCo build). ``mujoco.rollout`` records the full-physics state but not the warm
start, so a rollout restarted mid-horizon (SOPPI's step-by-step rollout, finite differences) starts
cold: ~1e-13 from the env's own trajectory, far below any planning tolerance.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import mujoco
import numpy as np
import torch
from mujoco import rollout as mj_rollout
from torch import Tensor

__all__ = ["MujocoDynamics", "MujocoRollout", "default_thread_count", "state_size"]

FULLPHYSICS = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)


def default_thread_count() -> int:
    """The number of CPU cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def state_size(model: mujoco.MjModel) -> int:
    """nx = nq + nv + na, the size of the planning state ``[qpos, qvel, act]``."""
    return int(model.nq + model.nv + model.na)


class MujocoRollout:
    """Batched MuJoCo rollouts of B action sequences.

    Args:
        model: the ``MjModel`` (shared read-only by the threads; never the env's ``MjData``).
        frame_skip: physics steps per action (Gymnasium's ``env.unwrapped.frame_skip``).
        nthread: threads of the pool (default: the CPU cores available); 1 runs on the calling thread.

    The object pickles (the pool is rebuilt lazily); call :meth:`close` (or use it as a context manager)
    to stop the pool's threads early.
    """

    def __init__(self, model: mujoco.MjModel, frame_skip: int = 1, nthread: int | None = None) -> None:
        if not isinstance(model, mujoco.MjModel):
            raise TypeError(f"model must be a mujoco.MjModel, got {type(model).__name__}")
        if not isinstance(frame_skip, (int, np.integer)) or isinstance(frame_skip, bool) or frame_skip < 1:
            raise ValueError(f"frame_skip must be a positive integer, got {frame_skip!r}")
        nthread = default_thread_count() if nthread is None else nthread
        if not isinstance(nthread, (int, np.integer)) or isinstance(nthread, bool) or nthread < 1:
            raise ValueError(f"nthread must be a positive integer (or None for the core count), got {nthread!r}")
        self.model = model
        self.frame_skip = int(frame_skip)
        self.nthread = int(nthread)
        self.nq, self.nv, self.na, self.nu = int(model.nq), int(model.nv), int(model.na), int(model.nu)
        self.nx = state_size(model)
        self.nstate = int(mujoco.mj_stateSize(model, FULLPHYSICS))
        self._pool: Any = None
        self._datas: list[mujoco.MjData] = []
        self._buffers: dict[tuple[int, int], np.ndarray] = {}

    # -- the pool ------------------------------------------------------------------------------------
    def _ensure_pool(self) -> None:
        if self._pool is None:
            self._datas = [mujoco.MjData(self.model) for _ in range(self.nthread)]
            # nthread=0: no pool, the calling thread runs the single MjData
            self._pool = mj_rollout.Rollout(nthread=0 if self.nthread == 1 else self.nthread)

    def close(self) -> None:
        """Stop the thread pool (a later call starts a new one)."""
        if self._pool is not None:
            self._pool.close()
        self._pool, self._datas = None, []

    def __enter__(self) -> MujocoRollout:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self, _finalizing: Any = sys.is_finalizing) -> None:
        # silent in every case: a half-built object has no pool; at interpreter exit module globals may
        # already be None and mujoco torn down (so nothing here looks up a global, and the OS ends the
        # threads); a failing close is never worth a message from a destructor
        pool = self.__dict__.get("_pool")
        if pool is None or _finalizing():
            return
        try:
            pool.close()
        except Exception:  # (not contextlib.suppress: that is a global lookup, see above)
            return

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.update(_pool=None, _datas=[], _buffers={})  # the pool does not pickle; rebuilt on use
        return state

    # -- rollouts ------------------------------------------------------------------------------------
    def physics_rollout(
        self, initial_state: np.ndarray, actions: np.ndarray, warmstart: np.ndarray | None = None
    ) -> np.ndarray:
        """The full-physics states after every env step.

        Args:
            initial_state: full-physics states (``mjSTATE_FULLPHYSICS``), [nstate] or [B or 1, nstate].
            actions: [B, H, nu] (any float dtype; MuJoCo clamps them to ``ctrlrange``).
            warmstart: ``qacc_warmstart`` of the initial state(s), [nv] or [B or 1, nv]; None: cold start.

        Returns:
            [B, H, nstate], float64; row t is the state after env step t + 1. The array is a buffer reused
            by the next call with the same B and H: copy it to keep it.
        """
        actions = np.asarray(actions, dtype=np.float64)
        if actions.ndim != 3 or actions.shape[2] != self.nu:
            raise ValueError(f"actions must have shape [B, H, {self.nu}], got {actions.shape}")
        B, H, _ = actions.shape
        initial_state = np.atleast_2d(np.asarray(initial_state, dtype=np.float64))
        if initial_state.shape[1] != self.nstate or initial_state.shape[0] not in (1, B):
            raise ValueError(
                f"initial_state must have shape [{self.nstate}] or [1 or {B}, {self.nstate}] "
                f"(mjSTATE_FULLPHYSICS), got {initial_state.shape}"
            )
        if warmstart is not None:
            warmstart = np.atleast_2d(np.asarray(warmstart, dtype=np.float64))
            if warmstart.shape[1] != self.nv or warmstart.shape[0] not in (1, B):
                raise ValueError(
                    f"warmstart must have shape [{self.nv}] or [1 or {B}, {self.nv}], got {warmstart.shape}"
                )
        self._ensure_pool()
        control = np.repeat(actions, self.frame_skip, axis=1) if self.frame_skip > 1 else actions
        nstep = H * self.frame_skip
        out = self._buffers.get((B, nstep))
        if out is None:
            out = self._buffers[(B, nstep)] = np.empty((B, nstep, self.nstate))
        self._pool.rollout(self.model, self._datas, initial_state, control, initial_warmstart=warmstart,
                           state=out)
        return out[:, self.frame_skip - 1 :: self.frame_skip]

    def rollout(
        self, initial_state: np.ndarray, actions: np.ndarray, warmstart: np.ndarray | None = None
    ) -> np.ndarray:
        """The planning states ``x = [qpos, qvel, act]`` of B sequences, the initial one included.

        Args: as :meth:`physics_rollout`.

        Returns:
            ``[B, H + 1, nx]`` float64: ``[:, 0]`` the initial state, ``[:, t]`` the state after t env steps.
        """
        physics = self.physics_rollout(initial_state, actions, warmstart)
        B, H, _ = physics.shape
        states = np.empty((B, H + 1, self.nx))
        initial_state = np.atleast_2d(np.asarray(initial_state, dtype=np.float64))
        states[:, 0] = initial_state[:, 1 : 1 + self.nx]
        states[:, 1:] = physics[..., 1 : 1 + self.nx]
        return states


class MujocoDynamics:
    """A MuJoCo model as a planner's batched :class:`~soppi_gym.core.types.Dynamics`.

    The state is ``x = [qpos, qvel, act]`` (nx = nq + nv + na); the action is ``ctrl`` (nu), held for
    ``frame_skip`` physics steps. Not differentiable: pair it with a gradient source (finite differences
    or a learned model) for SOPPI and the baselines' autograd mode.

    The agent registers the real env's current full-physics state and warm start with
    :meth:`set_root` before each plan; a rollout from that state (``x0`` equal to the root's x in the
    planner's dtype) starts from the exact float64 state, so the planner's float32 copy of ``x0`` costs
    no precision. :meth:`step` from a state that :meth:`step` itself returned continues from the exact
    float64 state too; any other state is rebuilt as ``[time, x]``, which needs a model whose
    full-physics state is just that (no history buffers or plugin states).

    The dynamics of a Gymnasium env: :func:`soppi_gym.envs.wrappers.mujoco_dynamics`.

    Args:
        model: the ``MjModel``.
        frame_skip: physics steps per env step.
        nthread: rollout threads (default: the CPU cores available).

    Attributes:
        mujoco_rollout: the :class:`MujocoRollout` (thread pool and buffers) the steps run on.
    """

    differentiable = False

    def __init__(self, model: mujoco.MjModel, frame_skip: int = 1, nthread: int | None = None) -> None:
        self.mujoco_rollout = MujocoRollout(model, frame_skip, nthread)
        self.nx, self.nu = self.mujoco_rollout.nx, self.mujoco_rollout.nu
        self.dt = float(model.opt.timestep) * self.mujoco_rollout.frame_skip
        self._root: tuple[np.ndarray, np.ndarray | None] | None = None  # (full-physics state, warm start)
        self._root_x: dict[tuple[torch.dtype, torch.device], Tensor] = {}
        # the last few (tensor step returned, its version, its float64 physics rows): a step from one of
        # them continues from the exact state (a few, because gradient sources call step in between)
        self._recent: list[tuple[Tensor, int, np.ndarray]] = []

    def close(self) -> None:
        """Stop the rollout threads."""
        self.mujoco_rollout.close()

    def set_root(self, physics_state: np.ndarray, warmstart: np.ndarray | None = None) -> None:
        """The state the next plan starts from: full-physics state [nstate] and ``qacc_warmstart`` [nv]."""
        physics_state = np.array(physics_state, dtype=np.float64).reshape(-1)
        if physics_state.shape[0] != self.mujoco_rollout.nstate:
            raise ValueError(
                f"physics_state must have {self.mujoco_rollout.nstate} values (mjSTATE_FULLPHYSICS), "
                f"got {physics_state.shape[0]}"
            )
        warm = None if warmstart is None else np.array(warmstart, dtype=np.float64).reshape(1, -1)
        self._root = (physics_state[None], warm)
        self._root_x = {}

    def _root_matches(self, x0: Tensor) -> bool:
        if self._root is None:
            return False
        key = (x0.dtype, x0.device)
        if key not in self._root_x:
            self._root_x[key] = torch.from_numpy(self._root[0][0, 1 : 1 + self.nx]).to(x0.dtype).to(x0.device)
        return torch.equal(x0, self._root_x[key].expand_as(x0))

    def _physics_of(self, x: Tensor) -> tuple[np.ndarray, np.ndarray | None]:
        """Full-physics rows (and warm start) for the states x [K, nx]."""
        for tensor, version, rows in self._recent:
            if x is tensor and x._version == version:
                return rows, None
        if self._root_matches(x):
            return self._root
        if self.mujoco_rollout.nstate != 1 + self.nx:
            raise ValueError(
                f"this model's full-physics state has {self.mujoco_rollout.nstate} values, more than [time, x] "
                f"(1 + {self.nx}): a step from an arbitrary x cannot rebuild it; roll out from the root state"
            )
        rows = np.empty((x.shape[0], self.mujoco_rollout.nstate))
        rows[:, 0] = 0.0 if self._root is None else self._root[0][0, 0]
        rows[:, 1:] = x.detach().cpu().double().numpy()
        return rows, None

    def step(self, x: Tensor, u: Tensor) -> Tensor:
        """One env step of each of the K states: x [K, nx], u [K, nu] -> [K, nx] (x's dtype and device)."""
        physics, warm = self._physics_of(x)
        actions = u.detach().cpu().double().numpy()[:, None]
        rows = self.mujoco_rollout.physics_rollout(physics, actions, warm)[:, 0].copy()  # [K, nstate]
        out = torch.from_numpy(rows[:, 1 : 1 + self.nx]).to(dtype=x.dtype, device=x.device)
        self._recent = [(out, out._version, rows), *self._recent[:3]]
        return out

    def rollout(self, x0: Tensor, actions: Tensor) -> Tensor:
        """States of K action sequences: x0 [K, nx] (or [nx]), actions [K, H, nu] -> [K, H, nx]."""
        K = actions.shape[0]
        x0 = x0.expand(K, -1) if x0.dim() == 1 else x0
        physics, warm = self._physics_of(x0)
        states = self.mujoco_rollout.physics_rollout(physics, actions.detach().cpu().double().numpy(), warm)
        # copy: the simulator's buffer is reused by the next call
        return torch.from_numpy(states[..., 1 : 1 + self.nx]).to(dtype=actions.dtype, device=actions.device, copy=True)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.update(_root_x={}, _recent=[])
        return state

