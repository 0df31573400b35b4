"""Rolling K action sequences through a model and costing the trajectories.

A model may provide its own fused ``rollout(x0, actions, out=None)`` (the cart-pole does, with the
same arithmetic as ``step``); otherwise the horizon is stepped here. Shapes: K samples, H timesteps.
"""

from __future__ import annotations

import torch
from torch import Tensor

from soppi_gym.core.types import Cost, Dynamics

__all__ = ["rollout_costs", "rollout_states", "running_cost", "uses_previous_state"]


def rollout_states(dynamics: Dynamics, x0: Tensor, actions: Tensor) -> Tensor:
    """States reached by each action sequence.

    Args:
        dynamics: the model.
        x0: initial state, shape [nx] (shared by all samples) or [K, nx].
        actions: shape [K, H, nu].

    Returns:
        ``X[:, t] = x_{t+1}``, shape [K, H, nx].
    """
    K, H, _ = actions.shape
    x = x0.expand(K, -1) if x0.dim() == 1 else x0
    fused = getattr(dynamics, "rollout", None)
    if fused is not None:
        return fused(x, actions)
    states = torch.empty((K, H, x.shape[1]), dtype=actions.dtype, device=actions.device)
    for t in range(H):
        x = dynamics.step(x, actions[:, t])
        states[:, t] = x
    return states


def uses_previous_state(cost: Cost) -> bool:
    """Whether ``cost`` is a transition cost ``L(x_t, x_{t+1}, u_t)`` (see :class:`~soppi_gym.core.types.Cost`)."""
    return bool(getattr(cost, "uses_previous_state", False))


def running_cost(cost: Cost, x_next: Tensor, u: Tensor, t: int, previous: Tensor | None) -> Tensor:
    """``cost.running`` for plain and transition costs: ``previous`` (the state before the step, shaped
    like ``x_next``) is passed only to costs with ``uses_previous_state``."""
    if uses_previous_state(cost):
        if previous is None:
            raise ValueError(f"{type(cost).__name__} uses the previous state; pass previous= (or x0=)")
        return cost.running(x_next, u, t, previous=previous)
    return cost.running(x_next, u, t)


def rollout_costs(cost: Cost, states: Tensor, actions: Tensor, x0: Tensor | None = None) -> Tensor:
    """``S_k = Σ_t L(x_{t+1}, v_t) + φ(x_H)`` (Eq. 3), vectorised over time.

    Args:
        cost: the task cost.
        states: shape [K, H, nx], ``states[:, t] = x_{t+1}``.
        actions: shape [K, H, nu].
        x0: the initial state [nx] or [K, nx]; needed by transition costs (``uses_previous_state``),
            whose step t also sees ``x_t``.

    Returns:
        S, shape [K].
    """
    previous = None
    if uses_previous_state(cost):
        if x0 is None:
            raise ValueError(f"{type(cost).__name__} uses the previous state; rollout_costs needs x0=")
        K, _, nx = states.shape
        first = x0.to(states).expand(K, nx).unsqueeze(1)
        previous = torch.cat((first, states[:, :-1]), dim=1)
    # contiguous before the sum: the reduction order (and so the rounding) must not depend on the
    # memory layout the rollout backend chose, so that equal trajectories give bit-equal costs
    running = running_cost(cost, states, actions, 0, previous)
    return running.contiguous().sum(1) + cost.terminal(states[:, -1])
