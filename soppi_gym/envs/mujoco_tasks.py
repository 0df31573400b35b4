"""Planning tasks for Gymnasium MuJoCo envs: simulator rollouts, a shipped cost, the simulator's state.

Any env whose ``unwrapped`` holds a MuJoCo model and data is plannable: the agent rolls out on
:class:`~soppi_gym.models.mujoco_rollout.MujocoDynamics` and reads ``x0 = [qpos, qvel, act]`` from the
env's simulator (the observation of most MuJoCo envs drops ``rootx`` and clips velocities). The cost comes
from the agent's ``cost=`` or, for the envs in :data:`MUJOCO_COSTS`, is built from the env's own
reward parameters (so ``gym.make("Hopper-v5", healthy_z_range=...)`` gets a matching cost).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from soppi_gym.core import Cost
from soppi_gym.core.task import PlanningTask
from soppi_gym.costs.mujoco import InvertedPendulumCost, LocomotionCost
from soppi_gym.costs.walker import WalkerCost
from soppi_gym.envs.defaults import task_defaults
from soppi_gym.envs.wrappers import MujocoSimulator
from soppi_gym.models.mujoco_rollout import MujocoDynamics
from soppi_gym.models.walker import walker_observation

__all__ = [
    "MUJOCO_COSTS",
    "SHIPPED_WALKER_DYNAMICS",
    "WALKER_REFERENCE_WEIGHT",
    "SimulatorStateReader",
    "env_name",
    "mujoco_planning_task",
]


def env_name(env: Any) -> str | None:
    """The env's registered name without its version (``"Hopper"`` for ``Hopper-v5``), or None. For a vector
    env (a SB3 ``DummyVecEnv``, a Gymnasium ``SyncVectorEnv`` or ``AsyncVectorEnv``): its spec's (``gym.make_vec``
    sets one), else its first sub-env's where the sub-envs are in this process."""
    spec = getattr(env, "spec", None) or getattr(getattr(env, "unwrapped", None), "spec", None)
    if spec is None and getattr(env, "envs", None):  # a DummyVecEnv or SyncVectorEnv built by hand
        first = env.envs[0]
        spec = getattr(first, "spec", None) or getattr(getattr(first, "unwrapped", None), "spec", None)
    if spec is None:
        return None
    return spec.id.split("/")[-1].rsplit("-v", 1)[0]


def _inverted_pendulum_cost(env: Any) -> Cost:
    return InvertedPendulumCost()


def _locomotion_cost(env: Any) -> Cost:
    base = env.unwrapped
    state_range = getattr(base, "_healthy_state_range", None)
    return LocomotionCost(
        dt=float(base.dt),
        nq=int(base.model.nq),
        forward_reward_weight=float(getattr(base, "_forward_reward_weight", 1.0)),
        ctrl_cost_weight=float(getattr(base, "_ctrl_cost_weight", 1e-3)),
        healthy_reward=float(getattr(base, "_healthy_reward", 1.0)),
        healthy_z_range=tuple(getattr(base, "_healthy_z_range", (0.8, 2.0))),
        healthy_angle_range=tuple(getattr(base, "_healthy_angle_range", (-1.0, 1.0))),
        healthy_state_range=None if state_range is None else tuple(state_range),
    )


def _walker_cost(env: Any) -> Cost:
    base = env.unwrapped
    return WalkerCost(
        dt=float(base.dt),
        terrain=getattr(base, "terrain", None),
        forward_weight=float(getattr(base, "_forward_reward_weight", 1.0)),
        ctrl_cost_weight=float(getattr(base, "_ctrl_cost_weight", 1e-3)),
        healthy_reward=float(getattr(base, "_healthy_reward", 1.0)),
        healthy_z_range=tuple(getattr(base, "_healthy_z_range", (0.8, 2.0))),
        healthy_angle_range=tuple(getattr(base, "_healthy_angle_range", (-1.0, 1.0))),
    )


MUJOCO_COSTS: dict[str, Callable[[Any], Cost]] = {
    "InvertedPendulum": _inverted_pendulum_cost,
    "Hopper": _locomotion_cost,
    "Walker2d": _walker_cost,
    "Walker2dStairs": _walker_cost,
}
"""Cost factories by env name (``env -> Cost``), reading the env's reward parameters."""

WALKER_REFERENCE_WEIGHT = 0.5
"""R of the walker's reference-tracking term (the state terms' weights are ≫ R, as the paper asks)."""


class SimulatorStateReader:
    """``reader(i)``: the planning state ``[qpos, qvel, act]`` of env i's simulator, after registering its
    full-physics state and warm start with the dynamics (so the next rollout starts from the exact state)."""

    def __init__(self, simulators: list[MujocoSimulator], dynamics: MujocoDynamics) -> None:
        self.simulators = simulators
        self.dynamics = dynamics

    def __call__(self, index: int) -> np.ndarray:
        """The state of env ``index`` (0 for a single env)."""
        if not 0 <= index < len(self.simulators):
            raise ValueError(
                f"observation batch has more entries than the {len(self.simulators)} env(s) the agent was built "
                f"with (env index {index}); build the agent with the vec env it plans for"
            )
        simulator = self.simulators[index]
        self.dynamics.set_root(*simulator.physics_state())
        return simulator.planning_state()


def mujoco_planning_task(env: Any, cost: Cost | None = None, nthread: int | None = None) -> PlanningTask:
    """The :class:`PlanningTask` of a Gymnasium MuJoCo env (or a SB3 ``DummyVecEnv`` or Gymnasium
    ``SyncVectorEnv`` of them: the task's ``state_from_env(i)`` reads sub-env i's simulator).

    Args:
        env: the env; its simulator is found through ``env.unwrapped`` (each sub-env's, for a vector env).
        cost: the task cost; default: the shipped cost for the env (see :data:`MUJOCO_COSTS`).
        nthread: rollout threads (default: the CPU cores available).

    Raises:
        TypeError: when ``env`` is not a MuJoCo env.
        ValueError: when no cost is given and none is shipped for the env.
    """
    envs = list(env.envs) if hasattr(env, "envs") and hasattr(env, "num_envs") else [env]
    simulators = [MujocoSimulator(e) for e in envs]
    name = env_name(envs[0])
    if cost is None:
        if name not in MUJOCO_COSTS:
            raise ValueError(
                f"no cost is shipped for the MuJoCo env {name!r} (shipped: {sorted(MUJOCO_COSTS)}); pass cost= "
                "(a Cost, or a function cost(x_next [K, nx], u [K, nu]) -> [K] with x = [qpos, qvel, act])"
            )
        cost = MUJOCO_COSTS[name](envs[0])
    dynamics = MujocoDynamics(simulators[0].model, simulators[0].frame_skip, nthread)
    task = PlanningTask(
        dynamics=dynamics,
        cost=cost,
        hyperparameters=task_defaults(name),
        state_from_env=SimulatorStateReader(simulators, dynamics),
    )
    if name in ("Walker2d", "Walker2dStairs"):
        _add_walker_defaults(task, envs[0])
    return task


SHIPPED_WALKER_DYNAMICS = Path(__file__).resolve().parent.parent / "assets" / "dynamics" / "walker2d.pt"
"""The learned one-step model of Walker2d-v5 the walker task takes gradients from (see the README)."""


def _add_walker_defaults(task: PlanningTask, env: Any) -> None:
    """The walker task: the shipped PPO gait as reference, learned gradients from the shipped model."""
    base = env.unwrapped
    skipped = 1 if getattr(base, "_exclude_current_positions_from_observation", True) else 0
    task.observation_from_state = partial(walker_observation, nq=int(base.model.nq), skipped=skipped)
    # the task names its reference; the agent loads it only when it uses the default (reference=None). The
    # shipped reference is a pickle-free export (assets/reference/walker2d/policy.json): no trust_pickle needed
    task.reference, task.reference_weight = "walker2d", WALKER_REFERENCE_WEIGHT
    if SHIPPED_WALKER_DYNAMICS.is_file():
        task.gradient_model, task.gradient_weights = "learned", str(SHIPPED_WALKER_DYNAMICS)
