"""Gradient sources for SOPPI's SVGD step: ``∇_u L(f(x, u), u)`` through one dynamics step.

Torch-only sources live here; sources that need a simulator (finite differences through MuJoCo, a
learned model) implement the same :class:`~soppi_gym.core.types.GradientSource` protocol elsewhere.
"""

from __future__ import annotations

import torch
from torch import Tensor

from soppi_gym.core.rollout import rollout_costs, rollout_states, running_cost
from soppi_gym.core.sampling import clamp_actions
from soppi_gym.core.types import Cost, Dynamics

__all__ = [
    "AutogradGradient",
    "FiniteDifferenceDynamics",
    "SurrogateGradientDynamics",
    "add_gradient_noise",
    "gradient_noise",
    "sequence_cost_gradient",
    "sequence_cost_gradient_autograd",
    "step_jacobians",
]


def gradient_noise(std: float, like: Tensor, generator: torch.Generator | None) -> Tensor | None:
    """The paper's noisy-gradient trials: noise ``N(0, std²)`` shaped like the gradient ``like`` (any shape),
    drawn from ``generator`` (the plan's own; None: torch's global one). None when ``std <= 0``."""
    if std <= 0:
        return None
    return torch.randn(like.shape, generator=generator, dtype=like.dtype, device=like.device).mul_(std)


def add_gradient_noise(gradient: Tensor, std: float, generator: torch.Generator | None) -> Tensor:
    """``gradient`` with the noise of :func:`gradient_noise` added in place (unchanged when ``std <= 0``)."""
    noise = gradient_noise(std, gradient, generator)
    return gradient if noise is None else gradient.add_(noise)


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

    def functional(self, x: Tensor, u: Tensor, t: int) -> Tensor:
        """The same gradient through ``torch.func.grad``, which ``torch.compile`` traces into one graph
        (``autograd.grad`` breaks it). The model and cost must have built their cached constants outside
        any transform first (one plain call), or the cache would keep functorch's wrapped tensors."""

        def loss(v: Tensor) -> Tensor:
            x_next = self.dynamics.step(x, v)
            total = running_cost(self.cost, x_next, v, t, x)
            if t == self.horizon - 1:
                total = total + self.cost.terminal(x_next)
            return total.sum()

        return torch.func.grad(loss)(u.detach())

    def warm_up(self, x: Tensor, u: Tensor) -> None:
        """One plain (untransformed) call of the model and the cost, so their cached constants are real
        tensors before :meth:`functional` runs under a transform."""
        with torch.no_grad():
            x_next = self.dynamics.step(x, u)
            running_cost(self.cost, x_next, u, 0, x)
            self.cost.terminal(x_next)

    def __call__(self, x: Tensor, u: Tensor, t: int) -> Tensor:
        """Shapes: ``x`` [K, nx] (a constant), ``u`` [K, nu] -> ``∇_u L`` [K, nu]."""
        with torch.enable_grad():
            u = u.detach().requires_grad_(True)
            x = x.detach()
            x_next = self.dynamics.step(x, u)
            loss = running_cost(self.cost, x_next, u, t, x)
            if t == self.horizon - 1:
                loss = loss + self.cost.terminal(x_next)
            total = loss.sum()
            if not total.requires_grad:  # a cost that depends on neither the state nor the action
                return torch.zeros_like(u)
            (grad,) = torch.autograd.grad(total, u, allow_unused=True)
        return torch.zeros_like(u) if grad is None else grad  # a missing gradient is a zero gradient


def _own_step_jacobians(dynamics: Dynamics):
    # the model's step_jacobians, or None where it has none or where step is overridden below its definition
    own = getattr(dynamics, "step_jacobians", None)
    if own is None or "step" in getattr(dynamics, "__dict__", {}):
        return None
    mro = type(dynamics).__mro__
    defines_step = next((c for c in mro if "step" in vars(c)), None)
    defines_jacobians = next((c for c in mro if "step_jacobians" in vars(c)), None)
    overridden = None not in (defines_step, defines_jacobians) and defines_step is not defines_jacobians \
        and issubclass(defines_step, defines_jacobians)
    return None if overridden else own


def step_jacobians(dynamics: Dynamics, x: Tensor, u: Tensor) -> tuple[Tensor, Tensor]:
    """The one-step Jacobians ``(∂f/∂x [N, nx, nx], ∂f/∂u [N, nx, nu])`` ([pair, output, input]) of a
    differentiable model at N (state, action) pairs, detached.

    A model's own ``step_jacobians(x, u)`` is used where it has one (the cart-pole's analytic derivatives;
    a finite-difference or surrogate-gradient wrapper's), with ``x`` and ``u`` as given (any strides), unless
    its ``step`` is overridden below the class that defines ``step_jacobians`` (a subclass that changes the
    dynamics but not their derivatives) or it sets ``step_jacobians = None``. Otherwise ``nx`` autograd
    backward passes through one batched ``step`` of all N pairs, on contiguous copies (a model that does not
    depend on ``x`` or ``u`` gets zeros there).

    Raises:
        ValueError: naming ``dynamics`` when it is not differentiable (``dynamics.differentiable`` is False).
    """
    if not getattr(dynamics, "differentiable", False):
        raise ValueError(
            f"dynamics must be differentiable to take its Jacobians ({type(dynamics).__name__}.differentiable is "
            "False); wrap a simulator in FiniteDifferenceDynamics or SurrogateGradientDynamics"
        )
    own = _own_step_jacobians(dynamics)
    if own is not None:
        return own(x, u)
    x, u = x.contiguous(), u.contiguous()
    n, nx, nu = x.shape[0], x.shape[1], u.shape[1]
    jac_x = torch.zeros((n, nx, nx), dtype=x.dtype, device=x.device)
    jac_u = torch.zeros((n, nx, nu), dtype=x.dtype, device=x.device)
    with torch.enable_grad():
        x = x.detach().requires_grad_(True)
        u = u.detach().requires_grad_(True)
        y = dynamics.step(x, u)
        if y.requires_grad:
            for i in range(nx):
                gx, gu = torch.autograd.grad(y[:, i].sum(), (x, u), retain_graph=i < nx - 1, allow_unused=True)
                if gx is not None:
                    jac_x[:, i] = gx
                if gu is not None:
                    jac_u[:, i] = gu
    return jac_x, jac_u


def sequence_cost_gradient(
    dynamics: Dynamics, cost: Cost, x0: Tensor, sequences: Tensor, low: Tensor | None, high: Tensor | None
) -> tuple[Tensor, Tensor]:
    """Costs of whole action sequences and their gradients through the whole horizon (the adjoint
    method: equal to backpropagation through the rollout, to float rounding).

    One graph-free rollout gives the states; the one-step Jacobians ``∂f/∂x`` and ``∂f/∂u`` of every
    (sequence, timestep) pair come from :func:`step_jacobians` for all B·H pairs at once (the model's
    own, e.g. the cart-pole's analytic ones, or ``nx`` backward passes through one batched step), and the
    cost's partial derivatives from one backward pass over the whole trajectories;
    then ``g_H = ∂C/∂x_H``, ``∂C/∂u_t = ∂C/∂u_t|explicit + J_u,tᵀ g_{t+1}``, ``g_t = ∂C/∂x_t|explicit +
    J_x,tᵀ g_{t+1}``. This takes a few small batched products per timestep instead of a backward pass
    through an H-step graph (faster: ``results/benchmarks/``; :func:`sequence_cost_gradient_autograd`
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
        # the states x_0 .. x_{H-1} the actions act on, as [H·B, nx] (sequence, timestep) pairs, time-major (each
        # timestep's Jacobians one contiguous block) and component-major in memory (a model's elementwise
        # step_jacobians reads each state component as one contiguous row)
        components = torch.empty((nx, H, B), dtype=states.dtype, device=states.device)
        components[:, 0] = x0.to(states).unsqueeze(-1)
        components[:, 1:] = states[:, :-1].permute(2, 1, 0)
        previous = components.view(nx, H * B).T
    jac_x, jac_u = step_jacobians(dynamics, previous, bounded.transpose(0, 1).reshape(H * B, nu))
    with torch.enable_grad():
        trajectory = states.detach().requires_grad_(True)
        actions = bounded.detach().requires_grad_(True)
        costs = rollout_costs(cost, trajectory, actions, x0)
        grad_states, grad_actions = None, None
        if costs.requires_grad:
            grad_states, grad_actions = torch.autograd.grad(costs.sum(), (trajectory, actions), allow_unused=True)
    grad_states = torch.zeros_like(states) if grad_states is None else grad_states
    grad = torch.zeros_like(bounded) if grad_actions is None else grad_actions.clone()
    # the backward recursion over time in row-vector form, gᵀ_t = ∂C/∂x_t|explicitᵀ + gᵀ_{t+1} J_x,t, so that each
    # step multiplies by a contiguous [B, nx, nx] block (no transpose); adjoints[t] = gᵀ_{t+1} = dC/dx_{t+1}ᵀ
    jac_x_t = jac_x.view(H, B, nx, nx).unbind(0)
    explicit = grad_states.transpose(0, 1).unsqueeze(2).contiguous().unbind(0)  # each [B, 1, nx]
    adjoints = torch.empty((H, B, 1, nx), dtype=states.dtype, device=states.device)
    rows = adjoints.unbind(0)
    adjoint = explicit[H - 1]
    rows[H - 1].copy_(adjoint)
    for t in range(H - 1, 0, -1):
        adjoint = torch.baddbmm(explicit[t - 1], adjoint, jac_x_t[t], out=rows[t - 1])
    # all the action gradients at once: ∂C/∂u_tᵀ = explicitᵀ + gᵀ_{t+1} J_u,t
    grad += torch.matmul(adjoints, jac_u.view(H, B, nx, nu)).squeeze(2).transpose(0, 1)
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
        costs = rollout_costs(cost, torch.stack(states, dim=1), bounded, x0)
        grad = None
        if costs.requires_grad:
            (grad,) = torch.autograd.grad(costs.sum(), theta, allow_unused=True)
    grad = torch.zeros_like(sequences) if grad is None else torch.nan_to_num(grad, nan=0.0, posinf=0.0, neginf=0.0)
    return costs.detach(), grad


def _as_bound(value: Tensor | float | None, like: Tensor) -> Tensor | None:
    if value is None:
        return None
    return torch.as_tensor(value, dtype=like.dtype, device=like.device).expand(like.shape[-1])


class FiniteDifferenceDynamics:
    """A non-differentiable model made differentiable by finite differences of its ``step``.

    The forward pass is the model's own step; the backward pass gets the one-step Jacobians
    ``∂f/∂u`` (and ``∂f/∂x`` when the state needs a gradient, as in the baselines' whole-horizon
    gradients) from *one* batched call of ``step`` on the ``K·(n+1)`` perturbed rows (the base row
    included, so base and perturbed steps take the same path), computed once per forward pass and in
    float64 whatever the planner's dtype. Differences are one-sided: forward, except where ``u + eps``
    would leave the action bounds, there backward (MuJoCo clamps controls at ``ctrlrange``, so a
    difference across a bound would halve the derivative).

    Works for any :class:`~soppi_gym.core.types.Dynamics`, e.g. the MuJoCo rollout model with RK4
    integrators, where ``mjd_transitionFD`` refuses.

    Args:
        dynamics: the model (``step`` is all it needs).
        eps: the perturbation, in action (and state) units.
        action_high: the actions' upper bound (None: unbounded), where differences turn backward (a lower
            bound needs nothing: a forward step from it stays inside).
    """

    differentiable = True

    def __init__(
        self,
        dynamics: Dynamics,
        eps: float = 1e-4,
        action_high: Tensor | float | None = None,
    ) -> None:
        if not (isinstance(eps, (int, float)) and 0 < eps < 1):
            raise ValueError(f"eps must be a number in (0, 1), got {eps!r}")
        self.dynamics = dynamics
        self.nx, self.nu = dynamics.nx, dynamics.nu
        self.eps = float(eps)
        self.action_high = action_high

    def step(self, x: Tensor, u: Tensor) -> Tensor:
        """The model's step; differentiable (by finite differences) when ``x`` or ``u`` needs a gradient."""
        if torch.is_grad_enabled() and (x.requires_grad or u.requires_grad):
            return _FiniteDifferenceStep.apply(x, u, self)
        return self.dynamics.step(x, u)

    def rollout(self, x0: Tensor, actions: Tensor) -> Tensor:
        """The model's rollout (graph-free): states [K, H, nx]."""
        return rollout_states(self.dynamics, x0, actions)

    def step_jacobians(self, x: Tensor, u: Tensor) -> tuple[Tensor, Tensor]:
        """``(∂f/∂x [N, nx, nx], ∂f/∂u [N, nx, nu])`` at ``x`` [N, nx], ``u`` [N, nu] by finite differences
        (:meth:`jacobian`, two batched steps), without autograd: what
        :func:`~soppi_gym.core.gradients.step_jacobians` takes for whole horizons."""
        x, u = x.contiguous(), u.contiguous()
        return self.jacobian(x, u, "x")[1], self.jacobian(x, u, "u")[1]

    def jacobian(self, x: Tensor, u: Tensor, wrt: str) -> tuple[Tensor, Tensor]:
        """``(f(x, u) [K, nx], ∂f/∂u [K, nx, nu])`` for ``wrt="u"``, or ``(f, ∂f/∂x [K, nx, nx])`` for
        ``wrt="x"``, from one batched step of the K·(n+1) rows (in x's dtype)."""
        if wrt not in ("x", "u"):
            raise ValueError(f"wrt must be 'x' or 'u', got {wrt!r}")
        x64, u64 = x.detach().double(), u.detach().double()
        K = x64.shape[0]
        n = self.nu if wrt == "u" else self.nx
        point = u64 if wrt == "u" else x64
        step = torch.full((K, n), self.eps, dtype=torch.float64, device=x.device)
        if wrt == "u":
            high = _as_bound(self.action_high, u64)
            if high is not None:  # backward differences where a forward step would cross the upper bound
                step = torch.where(u64 + self.eps > high, -step, step)
        perturbed = point.unsqueeze(1).repeat(1, n + 1, 1)  # [K, n+1, n]: row 0 the base point
        perturbed[:, 1:].add_(torch.diag_embed(step))
        rows_x = x64.unsqueeze(1).expand(K, n + 1, self.nx) if wrt == "u" else perturbed
        rows_u = perturbed if wrt == "u" else u64.unsqueeze(1).expand(K, n + 1, self.nu)
        y = self.dynamics.step(rows_x.reshape(-1, self.nx), rows_u.reshape(-1, self.nu)).double()
        y = y.view(K, n + 1, self.nx)
        jac = (y[:, 1:] - y[:, :1]).div_(step.unsqueeze(-1))  # [K, n, nx]
        return y[:, 0].to(x.dtype), jac.transpose(1, 2).to(x.dtype)


class _FiniteDifferenceStep(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: Tensor, u: Tensor, model: FiniteDifferenceDynamics) -> Tensor:
        ctx.model = model
        ctx.jacobians = {}
        ctx.save_for_backward(x, u)
        if ctx.needs_input_grad[1]:  # SOPPI's case: the base step and ∂f/∂u in one batched call
            y, ctx.jacobians["u"] = model.jacobian(x, u, "u")
            return y
        return model.dynamics.step(x.detach(), u.detach())

    @staticmethod
    def backward(ctx, grad_output: Tensor):
        x, u = ctx.saved_tensors
        grads = []
        for index, wrt in enumerate(("x", "u")):
            if not ctx.needs_input_grad[index]:
                grads.append(None)
                continue
            if wrt not in ctx.jacobians:  # once per forward pass, however many backward passes use it
                ctx.jacobians[wrt] = ctx.model.jacobian(x, u, wrt)[1]
            grads.append(torch.einsum("ki,kij->kj", grad_output, ctx.jacobians[wrt].to(grad_output.dtype)))
        return grads[0], grads[1], None


class SurrogateGradientDynamics:
    """Values from one model, gradients from another: ``f(x, u) + g(x, u) − stop_grad(g(x, u))``.

    The planner's states (and so every cost) are the true model's (``dynamics``, e.g. MuJoCo), while
    ``∂f/∂u`` and ``∂f/∂x`` are the differentiable surrogate's (``gradient_model``, e.g. a learned
    one-step model): the paper's "recurrent neural network to approximate gradients of the dynamics".

    Args:
        dynamics: the model whose values are used.
        gradient_model: a differentiable model with the same ``nx`` and ``nu``.
    """

    differentiable = True

    def __init__(self, dynamics: Dynamics, gradient_model: Dynamics) -> None:
        for name in ("nx", "nu"):
            if getattr(gradient_model, name, None) != getattr(dynamics, name, None):
                raise ValueError(
                    f"gradient_model.{name} = {getattr(gradient_model, name, None)!r} must equal "
                    f"dynamics.{name} = {getattr(dynamics, name, None)!r}"
                )
        if not getattr(gradient_model, "differentiable", False):
            raise ValueError("gradient_model must be differentiable (gradient_model.differentiable is False)")
        self.dynamics = dynamics
        self.gradient_model = gradient_model
        self.nx, self.nu = dynamics.nx, dynamics.nu

    def step(self, x: Tensor, u: Tensor) -> Tensor:
        """The true model's step, carrying the surrogate's derivatives when a gradient is needed."""
        with torch.no_grad():
            value = self.dynamics.step(x.detach(), u.detach())
        if not (torch.is_grad_enabled() and (x.requires_grad or u.requires_grad)):
            return value
        surrogate = self.gradient_model.step(x, u).to(value.dtype)
        return value + (surrogate - surrogate.detach())

    def step_jacobians(self, x: Tensor, u: Tensor) -> tuple[Tensor, Tensor]:
        """The surrogate's one-step Jacobians ``(∂g/∂x, ∂g/∂u)`` (:func:`~soppi_gym.core.gradients.step_jacobians`
        of ``gradient_model``): those :meth:`step` carries, without stepping the true model."""
        return step_jacobians(self.gradient_model, x, u)

    def rollout(self, x0: Tensor, actions: Tensor) -> Tensor:
        """The true model's rollout (graph-free): states [K, H, nx]."""
        return rollout_states(self.dynamics, x0, actions)
