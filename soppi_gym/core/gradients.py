"""Gradient sources for SOPPI's SVGD step: ``∇_u L(f(x, u), u)`` through one dynamics step.

Torch-only sources live here; sources that need a simulator (finite differences through MuJoCo, a
learned model) implement the same :class:`~soppi_gym.core.types.GradientSource` protocol elsewhere.
"""

from __future__ import annotations

import torch
from torch import Tensor

from soppi_gym.core.rollout import rollout_costs, rollout_states
from soppi_gym.core.sampling import clamp_actions
from soppi_gym.core.types import Cost, Dynamics

__all__ = ["AutogradGradient", "sequence_cost_gradient", "sequence_cost_gradient_autograd"]


class AutogradGradient:
    """Autograd through one step of a differentiable model: one backward pass for all K particles.

    Args:
        dynamics: a model with ``differentiable = True``.
        cost: the task cost.
        horizon: H; at the last timestep (t = H - 1) the terminal cost is added to the one-step cost,
            as the paper's text says ("for all but the last time-step, the terminal cost is undefined").
    """

    def __init__(self, dynamics: Dynamics, cost: Cost, horizon: int) -> None:
        if not getattr(dynamics, "differentiable", False):
            raise ValueError(
                "dynamics must be differentiable (dynamics.differentiable is False); "
                "pass a gradient source that does not need autograd"
            )
        self.dynamics = dynamics
        self.cost = cost
        self.horizon = horizon

    def __call__(self, x: Tensor, u: Tensor, t: int) -> Tensor:
        """Shapes: ``x`` [K, nx] (a constant), ``u`` [K, nu] -> ``∇_u L`` [K, nu]."""
        with torch.enable_grad():
            u = u.detach().requires_grad_(True)
            x_next = self.dynamics.step(x.detach(), u)
            loss = self.cost.running(x_next, u, t)
            if t == self.horizon - 1:
                loss = loss + self.cost.terminal(x_next)
            (grad,) = torch.autograd.grad(loss.sum(), u)
        return grad


def sequence_cost_gradient(
    dynamics: Dynamics, cost: Cost, x0: Tensor, sequences: Tensor, low: Tensor | None, high: Tensor | None
) -> tuple[Tensor, Tensor]:
    """Costs of whole action sequences and their gradients through the whole horizon (the adjoint
    method: equal to backpropagation through the rollout, to float rounding).

    One graph-free rollout gives the states; the one-step Jacobians ``∂f/∂x`` and ``∂f/∂u`` of every
    (sequence, timestep) pair come from ``nx`` backward passes through *one* batched dynamics step over
    all B·H pairs, and the cost's partial derivatives from one backward pass over the whole trajectories;
    then ``g_H = ∂C/∂x_H``, ``∂C/∂u_t = ∂C/∂u_t|explicit + J_u,tᵀ g_{t+1}``, ``g_t = ∂C/∂x_t|explicit +
    J_x,tᵀ g_{t+1}``. This takes a few small batched products per timestep instead of a backward pass
    through an H-step graph (~6× faster on the cart-pole at H=80; :func:`sequence_cost_gradient_autograd`
    is the plain-autograd oracle it is tested against).

    The bounds are applied with a straight-through clamp (forward clamped, gradient passed through), so
    clamping never zeroes a gradient. Non-finite gradients become 0; a cost that does not depend on the
    actions gives a zero gradient.

    Args:
        dynamics: a differentiable model.
        cost: the task cost.
        x0: the initial state [nx].
        sequences: B action sequences [B, H, nu].
        low, high: action bounds [nu] or None.

    Returns:
        ``(costs [B], gradients [B, H, nu])``, both detached.
    """
    B, H, nu = sequences.shape
    with torch.no_grad():
        bounded = clamp_actions(sequences.detach(), low, high)
        states = rollout_states(dynamics, x0, bounded)  # [B, H, nx], states[:, t] = x_{t+1}
        nx = states.shape[-1]
        previous = torch.cat((x0.expand(B, 1, nx).to(states), states[:, :-1]), dim=1)  # x_0 .. x_{H-1}
    with torch.enable_grad():
        x = previous.reshape(B * H, nx).requires_grad_(True)
        u = bounded.reshape(B * H, nu).requires_grad_(True)
        y = dynamics.step(x, u)
        jac_x = torch.zeros((B * H, nx, nx), dtype=states.dtype, device=states.device)  # [pair, out, in]
        jac_u = torch.zeros((B * H, nx, nu), dtype=states.dtype, device=states.device)
        if y.requires_grad:
            for i in range(nx):
                gx, gu = torch.autograd.grad(y[:, i].sum(), (x, u), retain_graph=i < nx - 1, allow_unused=True)
                if gx is not None:
                    jac_x[:, i] = gx
                if gu is not None:
                    jac_u[:, i] = gu
        trajectory = states.detach().requires_grad_(True)
        actions = bounded.detach().requires_grad_(True)
        costs = rollout_costs(cost, trajectory, actions)
        grad_states, grad_actions = None, None
        if costs.requires_grad:
            grad_states, grad_actions = torch.autograd.grad(costs.sum(), (trajectory, actions), allow_unused=True)
    grad_states = torch.zeros_like(states) if grad_states is None else grad_states
    grad = torch.zeros_like(bounded) if grad_actions is None else grad_actions.clone()
    # the backward recursion over time; adjoints[:, t] = g_{t+1} = dC/dx_{t+1}
    jac_x_t = jac_x.view(B, H, nx, nx).transpose(-1, -2).unbind(1)  # J_xᵀ per timestep, each [B, nx, nx]
    explicit = grad_states.unsqueeze(-1).unbind(1)  # ∂C/∂x_{t+1} explicit, each [B, nx, 1]
    adjoints = torch.empty((B, H, nx, 1), dtype=states.dtype, device=states.device)
    rows = adjoints.unbind(1)
    adjoint = explicit[H - 1]
    rows[H - 1].copy_(adjoint)
    for t in range(H - 1, 0, -1):
        adjoint = torch.baddbmm(explicit[t - 1], jac_x_t[t], adjoint, out=rows[t - 1])
    # all the action gradients at once: ∂C/∂u_t = explicit + J_u,tᵀ g_{t+1}
    grad += torch.matmul(jac_u.view(B, H, nx, nu).transpose(-1, -2), adjoints).squeeze(-1)
    grad = torch.nan_to_num(grad, nan=0.0, posinf=0.0, neginf=0.0)
    return costs.detach(), grad


def sequence_cost_gradient_autograd(
    dynamics: Dynamics, cost: Cost, x0: Tensor, sequences: Tensor, low: Tensor | None, high: Tensor | None
) -> tuple[Tensor, Tensor]:
    """The same as :func:`sequence_cost_gradient` by plain backpropagation through an H-step graph
    (the reference implementation: slower, kept as the test oracle)."""
    with torch.enable_grad():
        theta = sequences.detach().requires_grad_(True)
        bounded = theta + (clamp_actions(theta, low, high) - theta).detach()
        x, states = x0.expand(theta.shape[0], -1), []
        for t in range(theta.shape[1]):
            x = dynamics.step(x, bounded[:, t])
            states.append(x)
        costs = rollout_costs(cost, torch.stack(states, dim=1), bounded)
        grad = None
        if costs.requires_grad:
            (grad,) = torch.autograd.grad(costs.sum(), theta, allow_unused=True)
    grad = torch.zeros_like(sequences) if grad is None else torch.nan_to_num(grad, nan=0.0, posinf=0.0, neginf=0.0)
    return costs.detach(), grad
