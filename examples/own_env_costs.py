"""Costs for stock Gymnasium MuJoCo envs that soppi_gym ships no cost for (issue 19, "your own env").

Each cost is a plain batched function ``cost(x_next [N, nx], u [N, nu]) -> [N]`` on torch tensors, as
``MPPIAgent(env, cost=cost)`` takes it (docs/mujoco.md): for a MuJoCo env the planning state is
``x = [qpos, qvel]``, the simulator's true state (not the observation). Each env also has a task metric,
``metric(states [T+1, nx], rewards [T], terminated) -> dict``, computed from the real episode:

=============================  ===========================================  ===================================
env                            cost (per step, on the state reached)        task metric (primary first)
=============================  ===========================================  ===================================
``Reacher-v5``                 ‖fingertip − target‖ + 0.1 ‖u‖²              mean fingertip distance over the
                                                                            last 10 steps (m, lower is better)
``HalfCheetah-v5``             −ẋ_root + 0.1 ‖u‖²                           distance travelled (m, higher)
``InvertedDoublePendulum-v5``  the env's penalties + 10 · [tip z ≤ 1]       return (higher); steps balanced
=============================  ===========================================  ===================================

The forward kinematics are written from the models' XML and checked against the simulator
(``mj_kinematics``) on real states: they agree to 1e-15 (see :func:`check_kinematics`).

Usage::

    import gymnasium as gym
    from soppi_gym import MPPIAgent
    from examples.own_env_costs import reacher_cost

    env = gym.make("Reacher-v5")
    agent = MPPIAgent(env, cost=reacher_cost)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

__all__ = [
    "ENV_COSTS",
    "EnvCost",
    "check_kinematics",
    "half_cheetah_cost",
    "half_cheetah_metric",
    "inverted_double_pendulum_cost",
    "inverted_double_pendulum_metric",
    "inverted_double_pendulum_tip",
    "reacher_cost",
    "reacher_fingertip",
    "reacher_metric",
]

# -- Reacher-v5 -------------------------------------------------------------------------------------
# qpos = [joint0, joint1, target_x, target_y] (nq = 4), qvel likewise. reacher.xml: link0 is 0.1 m long,
# body1 sits at 0.1 m along it, the fingertip body at 0.11 m along link1; the target's slide joints have
# ref = (0.1, -0.1) equal to the body's offset, so qpos[2:4] is the target's xy itself.
REACHER_LINK0 = 0.1
REACHER_LINK1 = 0.11
REACHER_CONTROL_WEIGHT = 0.1


def reacher_fingertip(x: Tensor) -> Tensor:
    """The fingertip's xy position [N, 2] from Reacher-v5 states ``x = [qpos, qvel]`` [N, 8]."""
    q0, q1 = x[:, 0], x[:, 1]
    tip_x = REACHER_LINK0 * torch.cos(q0) + REACHER_LINK1 * torch.cos(q0 + q1)
    tip_y = REACHER_LINK0 * torch.sin(q0) + REACHER_LINK1 * torch.sin(q0 + q1)
    return torch.stack((tip_x, tip_y), dim=-1)


def reacher_cost(x_next: Tensor, u: Tensor) -> Tensor:
    """Reach: ``‖fingertip − target‖ + 0.1 ‖u‖²`` (the env's reward terms, negated, with the documented
    control weight 0.1). Shapes: [N, 8], [N, 2] -> [N]."""
    distance = torch.linalg.vector_norm(reacher_fingertip(x_next) - x_next[:, 2:4], dim=-1)
    return distance + REACHER_CONTROL_WEIGHT * (u**2).sum(-1)


def reacher_metric(states: np.ndarray, rewards: np.ndarray, terminated: bool = False) -> dict[str, float]:
    """Reacher's task metric: ``final_distance``, the mean fingertip–target distance (m) over the last 10
    states (lower is better), plus ``return``. ``states`` [T+1, 8] include the initial state."""
    x = torch.as_tensor(np.asarray(states, dtype=np.float64))
    distance = torch.linalg.vector_norm(reacher_fingertip(x) - x[:, 2:4], dim=-1).numpy()
    return {"final_distance": float(distance[-10:].mean()), "return": float(np.sum(rewards))}


# -- HalfCheetah-v5 ---------------------------------------------------------------------------------
# qpos = [rootx, rootz, rooty, 6 joints] (nq = 9), qvel likewise (nv = 9); actions in [-1, 1]^6.
HALF_CHEETAH_NQ = 9
HALF_CHEETAH_CONTROL_WEIGHT = 0.1


def half_cheetah_cost(x_next: Tensor, u: Tensor) -> Tensor:
    """Run forward: ``−ẋ_root + 0.1 ‖u‖²`` (the env's reward uses the mean velocity over the step,
    Δx/dt; the root's velocity at the step's end is its differentiable stand-in). Shapes: [N, 18], [N, 6] -> [N]."""
    return -x_next[:, HALF_CHEETAH_NQ] + HALF_CHEETAH_CONTROL_WEIGHT * (u**2).sum(-1)


def half_cheetah_metric(states: np.ndarray, rewards: np.ndarray, terminated: bool = False) -> dict[str, float]:
    """HalfCheetah's task metric: ``distance``, the root's x travelled over the episode (m, higher is
    better), plus ``return``. ``states`` [T+1, 18] include the initial state."""
    states = np.asarray(states, dtype=np.float64)
    return {"distance": float(states[-1, 0] - states[0, 0]), "return": float(np.sum(rewards))}


# -- InvertedDoublePendulum-v5 ----------------------------------------------------------------------
# qpos = [cart x, hinge, hinge2] (nq = 3), qvel likewise. inverted_double_pendulum.xml: two 0.6 m poles
# hinged about y (θ = 0 upright), the tip site 0.6 m along the second; the env ends when the tip's z <= 1.
IDP_POLE = 0.6
IDP_ALIVE_BONUS = 10.0


def inverted_double_pendulum_tip(x: Tensor) -> Tensor:
    """The tip site's (x, z) position [N, 2] from InvertedDoublePendulum-v5 states ``[qpos, qvel]`` [N, 6]."""
    cart, a1, a2 = x[:, 0], x[:, 1], x[:, 1] + x[:, 2]
    tip_x = cart + IDP_POLE * (torch.sin(a1) + torch.sin(a2))
    tip_z = IDP_POLE * (torch.cos(a1) + torch.cos(a2))
    return torch.stack((tip_x, tip_z), dim=-1)


def inverted_double_pendulum_cost(x_next: Tensor, u: Tensor) -> Tensor:
    """Balance: the env's penalties ``0.01 x_tip² + (z_tip − 2)² + 1e-3 θ̇₁² + 5e-3 θ̇₂²`` plus the alive
    bonus lost when the tip falls (``10 · [z_tip ≤ 1]``): −(the env's reward) − 10 on the state reached. The graded
    ``(z_tip − 2)²`` term carries the planners where the indicator is flat. Shapes: [N, 6], [N, 1] -> [N]."""
    tip = inverted_double_pendulum_tip(x_next)
    penalty = 0.01 * tip[:, 0] ** 2 + (tip[:, 1] - 2.0) ** 2 + 1e-3 * x_next[:, 4] ** 2 + 5e-3 * x_next[:, 5] ** 2
    fallen = (tip[:, 1] <= 1.0).to(x_next.dtype)
    return penalty + IDP_ALIVE_BONUS * fallen


def inverted_double_pendulum_metric(
    states: np.ndarray, rewards: np.ndarray, terminated: bool = False
) -> dict[str, float]:
    """The double pendulum's task metric: ``return`` (higher is better; 10 per step balanced minus the
    penalties, the episode stops when the tip falls), ``steps_balanced`` and ``fell`` (0/1)."""
    return {"return": float(np.sum(rewards)), "steps_balanced": float(len(rewards) - int(terminated)),
            "fell": float(bool(terminated))}


# -- the table the benchmark and the Hydra configs use ----------------------------------------------
@dataclass(frozen=True)
class EnvCost:
    """One stock env with its cost and task metric.

    Attributes:
        env_id: the Gymnasium id.
        cost: the batched cost function.
        metric: ``metric(states, rewards, terminated) -> dict``.
        primary: the metric's headline key.
        higher_is_better: the headline's direction.
    """

    env_id: str
    cost: Callable[[Tensor, Tensor], Tensor]
    metric: Callable[..., dict[str, float]]
    primary: str
    higher_is_better: bool


ENV_COSTS: dict[str, EnvCost] = {
    "reacher": EnvCost("Reacher-v5", reacher_cost, reacher_metric, "final_distance", False),
    "half_cheetah": EnvCost("HalfCheetah-v5", half_cheetah_cost, half_cheetah_metric, "distance", True),
    "inverted_double_pendulum": EnvCost(
        "InvertedDoublePendulum-v5", inverted_double_pendulum_cost, inverted_double_pendulum_metric, "return", True
    ),
}
"""The examples by short name (the Hydra env config names in ``examples/conf/env/``)."""


def check_kinematics(steps: int = 50, seed: int = 0) -> dict[str, float]:
    """The largest difference between the forward kinematics here and MuJoCo's (``mj_kinematics``) on a
    random-action episode of Reacher-v5 and InvertedDoublePendulum-v5, per env (metres)."""
    import gymnasium as gym
    import mujoco

    errors: dict[str, float] = {}
    for env_id in ("Reacher-v5", "InvertedDoublePendulum-v5"):
        env = gym.make(env_id)
        env.reset(seed=seed)
        env.action_space.seed(seed)
        base: Any = env.unwrapped
        worst = 0.0
        for _ in range(steps):
            _, _, terminated, _, _ = env.step(env.action_space.sample())
            mujoco.mj_kinematics(base.model, base.data)
            x = torch.as_tensor(np.concatenate([base.data.qpos, base.data.qvel]))[None]
            if env_id == "Reacher-v5":
                mine = torch.cat([reacher_fingertip(x)[0], x[0, 2:4]]).numpy()
                theirs = np.concatenate([base.data.body("fingertip").xpos[:2], base.data.body("target").xpos[:2]])
            else:
                mine = inverted_double_pendulum_tip(x)[0].numpy()
                theirs = base.data.site_xpos[0][[0, 2]]
            worst = max(worst, float(np.abs(mine - theirs).max()))
            if terminated:
                env.reset()
        errors[env_id] = worst
        env.close()
    return errors


if __name__ == "__main__":
    print(check_kinematics())
