"""Analytic cart-pole with friction (Florian 2007, "Correct equations for the dynamics of the cart-pole
system"), batched and differentiable.

State ``[x, x_dot, theta, theta_dot]`` with θ = 0 upright and θ > 0 leaning in +x; action ``[F]`` (N).
With s = sgn(N_c ẋ):

    θ̈ = [g sinθ + cosθ ((−F − m_p l θ̇² (sinθ + μ_c s cosθ)) / M + μ_c g s) − μ_p θ̇ / (m_p l)]
         / (l [4/3 − (m_p cosθ / M)(cosθ − μ_c s)])
    N_c = M g − m_p l (θ̈ sinθ + θ̇² cosθ)
    ẍ = [F + m_p l (θ̇² sinθ − θ̈ cosθ) − μ_c N_c s] / M,          M = m_c + m_p, l = half-length.

The sign of the normal force N_c is first assumed positive and θ̈ recomputed once where it is not, as
Florian prescribes. Integrators: ``"euler"`` (explicit, Gymnasium's default: the next x and θ do not
depend on F) or ``"semi_implicit_euler"`` (velocities first, so θ' depends on F within one step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import torch
from torch import Tensor

__all__ = ["CartPoleDynamics", "CartPoleParams"]


@dataclass(frozen=True)
class CartPoleParams:
    """Physical parameters of the cart-pole (SI units)."""

    cart_mass: float = 1.0
    """m_c (kg)."""
    pole_mass: float = 0.1
    """m_p (kg)."""
    pole_half_length: float = 0.5
    """l, half the pole length (m)."""
    gravity: float = 9.8
    """g (m/s²)."""
    cart_friction: float = 5e-4
    """μ_c, Coulomb friction coefficient of the cart on the track (0 disables it)."""
    pole_friction: float = 2e-6
    """μ_p, viscous friction coefficient of the pole joint (0 disables it)."""
    dt: float = 0.02
    """Integration timestep (s)."""
    force_max: float = 10.0
    """Bound of the force on the cart: F ∈ [−force_max, force_max] (N)."""
    integrator: Literal["euler", "semi_implicit_euler"] = "euler"
    """``"euler"`` (explicit) or ``"semi_implicit_euler"``."""

    def __post_init__(self) -> None:
        for name in ("cart_mass", "pole_mass", "pole_half_length", "gravity", "dt", "force_max"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                    and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("cart_friction", "pole_friction"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                    and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.integrator not in ("euler", "semi_implicit_euler"):
            raise ValueError(f"integrator must be 'euler' or 'semi_implicit_euler', got {self.integrator!r}")


class _AccelerationParts(NamedTuple):
    # the intermediate terms of CartPoleDynamics._accelerations that step_jacobians reuses (each [K])
    sin: Tensor
    cos: Tensor
    push: Tensor  # F + m_p l θ̇² sinθ
    weight: Tensor | None  # P = M g − m_p l θ̇² cosθ (None without cart friction)
    sign: Tensor | None  # s = sgn(N_c ẋ) (None without cart friction)
    denominator: Tensor  # θ̈'s denominator, with the friction term


class CartPoleDynamics:
    """Batched cart-pole model, ``step(x [K, 4], u [K, 1]) -> [K, 4]``; works for any dtype and device.

    The force is used as given (bounding it is the planner's job, via the action bounds).
    ``rollout`` runs a whole horizon with exactly the same arithmetic as repeated ``step`` calls but
    writes into one preallocated buffer, with fewer operations per timestep.
    """

    nx = 4
    nu = 1
    differentiable = True

    def __init__(self, params: CartPoleParams | None = None) -> None:
        self.params = params or CartPoleParams()
        p = self.params
        self._total_mass = p.cart_mass + p.pole_mass
        self._pole_ml = p.pole_mass * p.pole_half_length
        self._constant_cache: dict[tuple, dict[str, Tensor]] = {}
        self._template_cache: dict[tuple, Tensor] = {}

    def _constants(self, like: Tensor) -> dict[str, Tensor]:
        # 0-d tensors of the input's dtype/device: a Python scalar operand costs an extra conversion
        # per op in eager PyTorch (~2x the dispatch time of these small kernels).
        key = (like.dtype, like.device)
        if key not in self._constant_cache:
            p = self.params
            M, l, mu = self._total_mass, p.pole_half_length, p.cart_friction
            values = {
                "gravity": p.gravity,
                "inv_mass": 1.0 / M,
                "four_l_3": 4.0 * l / 3.0,
                "friction_den": l * p.pole_mass * mu / M,
                "total_weight": M * p.gravity,
                "one": 1.0,
            }
            self._constant_cache[key] = {
                k: torch.tensor(v, dtype=like.dtype, device=like.device) for k, v in values.items()
            }
        return self._constant_cache[key]

    def accelerations(self, x_dot: Tensor, theta: Tensor, theta_dot: Tensor, force: Tensor) -> tuple[Tensor, Tensor]:
        """``(ẍ, θ̈)`` for batches of the state components and force (each shape [K])."""
        mass_x_acc, theta_acc, _ = self._accelerations(x_dot, theta, theta_dot, force, self._constants(theta))
        return mass_x_acc * self._constants(theta)["inv_mass"], theta_acc

    def _accelerations(
        self, x_dot: Tensor, theta: Tensor, theta_dot: Tensor, force: Tensor, c: dict[str, Tensor]
    ) -> tuple[Tensor, Tensor, _AccelerationParts]:
        # (M ẍ, θ̈, parts): the integrator folds 1/M into its step, one operation less per timestep; the parts are
        # what step_jacobians reuses
        p = self.params
        M, ml, l, mu = self._total_mass, self._pole_ml, p.pole_half_length, p.cart_friction
        sin, cos = torch.sin(theta), torch.cos(theta)
        w2 = theta_dot * theta_dot
        w2_sin = w2 * sin
        # Frictionless parts of θ̈'s numerator and denominator.
        push = torch.add(force, w2_sin, alpha=ml)  # F + m_p l θ̇² sinθ
        numerator = torch.addcmul(sin * c["gravity"], cos, push, value=-1.0 / M)
        if p.pole_friction:
            numerator = torch.add(numerator, theta_dot, alpha=-p.pole_friction / ml)
        denominator = torch.addcmul(c["four_l_3"], cos, cos, value=-l * p.pole_mass / M)
        if mu:
            # N_c = M g − m_p l (θ̈ sinθ + θ̇² cosθ) = P − m_p l sinθ θ̈ with P = M g − m_p l θ̇² cosθ, and the
            # friction part of θ̈'s numerator is μ s cosθ P / M.
            weight = torch.addcmul(c["total_weight"], w2, cos, value=-ml)  # P
            cos_weight = cos * weight
            friction_den = cos * c["friction_den"]
            sign = torch.sign(x_dot)
            # Florian's check: with s = sgn(ẋ) (N_c assumed > 0), is N_c(s) < 0? Since θ̈'s denominator
            # is > 0, sgn N_c(s) = sgn(P (C + s D) − m_p l sinθ (A + s μ B)). sgn has zero gradient: the
            # check runs on detached values (a smaller graph for SOPPI's backward pass).
            first_num = torch.addcmul(numerator.detach(), sign, cos_weight, value=mu / M)
            check = torch.addcmul(weight * torch.addcmul(denominator, sign, friction_den), sin, first_num, value=-ml)
            sign = sign * torch.sign(check)  # s = sgn(N_c ẋ)
            denominator = torch.addcmul(denominator, sign, friction_den)
            theta_acc = torch.addcmul(numerator, sign, cos_weight, value=mu / M) / denominator
            normal = torch.addcmul(weight, sin, theta_acc, value=-ml)
            x_force = torch.add(force, torch.addcmul(w2_sin, theta_acc, cos, value=-1.0), alpha=ml)
            parts = _AccelerationParts(sin, cos, push, weight, sign, denominator)
            return torch.addcmul(x_force, normal, sign, value=-mu), theta_acc, parts
        theta_acc = numerator / denominator
        x_force = torch.add(force, torch.addcmul(w2_sin, theta_acc, cos, value=-1.0), alpha=ml)
        return x_force, theta_acc, _AccelerationParts(sin, cos, push, None, None, denominator)

    def _advance(self, x, x_dot, theta, theta_dot, force, out=None, constants=None):
        constants = constants if constants is not None else self._constants(theta)
        mass_x_acc, theta_acc, _ = self._accelerations(x_dot, theta, theta_dot, force, constants)
        dt = self.params.dt
        dt_over_mass = dt / self._total_mass
        o = out if out is not None else (None, None, None, None)
        if self.params.integrator == "euler":
            new_x = torch.add(x, x_dot, alpha=dt, out=o[0])
            new_theta = torch.add(theta, theta_dot, alpha=dt, out=o[2])
            new_x_dot = torch.add(x_dot, mass_x_acc, alpha=dt_over_mass, out=o[1])
            new_theta_dot = torch.add(theta_dot, theta_acc, alpha=dt, out=o[3])
        else:
            new_x_dot = torch.add(x_dot, mass_x_acc, alpha=dt_over_mass, out=o[1])
            new_theta_dot = torch.add(theta_dot, theta_acc, alpha=dt, out=o[3])
            new_x = torch.add(x, new_x_dot, alpha=dt, out=o[0])
            new_theta = torch.add(theta, new_theta_dot, alpha=dt, out=o[2])
        return new_x, new_x_dot, new_theta, new_theta_dot

    def step(self, x: Tensor, u: Tensor) -> Tensor:
        """One step. Shapes: ``x`` [K, 4], ``u`` [K, 1] -> [K, 4]. Differentiable.

        The result is column-major (a transposed [4, K] buffer): each state component is contiguous, so
        the next step's ``unbind`` yields contiguous rows; under ``torch.compile`` this is what lets
        inductor vectorise the step (interleaved [K, 4] loads and stores compile to scalar loops, several
        times slower)."""
        return torch.stack(self._advance(*x.unbind(1), u[:, 0]), dim=0).T

    def step_jacobians(self, x: Tensor, u: Tensor) -> tuple[Tensor, Tensor]:
        """The one-step Jacobians ``(∂f/∂x [N, 4, 4], ∂f/∂u [N, 4, 1])`` of :meth:`step` at ``x`` [N, 4] and
        ``u`` [N, 1] ([pair, output, input]), analytic: the derivatives of Florian's θ̈ and M ẍ below, with the
        contact sign s held fixed (it is piecewise constant, as autograd's zero gradient of ``sign`` has it).

        Equal to autograd through :meth:`step` to float rounding (tests/test_sequence_gradient.py), ~40 elementwise
        operations over all N pairs instead of 4 backward passes (results/benchmarks/posterior_soppi.txt):
        :func:`~soppi_gym.core.gradients.sequence_cost_gradient` uses it for all K·H (sequence, timestep) pairs
        of a horizon. With A = θ̈'s numerator, D its denominator, P = M g − m_p l θ̇² cosθ and N_c = P − m_p l
        sinθ θ̈:

            ∂θ̈ = (∂A − θ̈ ∂D) / D,   M ∂ẍ = ∂F + m_p l ∂(θ̇² sinθ − θ̈ cosθ) − μ_c s ∂N_c.
        """
        if x.dim() != 2 or x.shape[1] != 4:
            raise ValueError(f"x must have shape [N, 4], got {list(x.shape)}")
        if u.shape != (x.shape[0], 1):
            raise ValueError(f"u must have shape [N, 1] = [{x.shape[0]}, 1], got {list(u.shape)}")
        p = self.params
        M, ml, mu = self._total_mass, self._pole_ml, p.cart_friction
        lm = p.pole_half_length * p.pole_mass / M
        dt, dt_over_mass = p.dt, p.dt / M
        with torch.no_grad():
            # contiguous components: elementwise ops over strided columns of [N, 4] are several times slower
            _, x_dot, theta, w = x.detach().T.contiguous().unbind(0)
            force = u.detach()[:, 0].contiguous()
            constants = self._constants(theta)
            _, theta_acc, (sin, cos, push, weight, sign, denominator) = self._accelerations(
                x_dot, theta, w, force, constants
            )
            w_sin, w_cos = w * sin, w * cos
            if sign is None:  # no cart friction: the terms below with μ s vanish
                w_lever_cos, w_lever_sin, pushed, lever_cos, lever_sin = w_cos, w_sin, push, cos, sin
            else:
                w_lever_cos = torch.addcmul(w_cos, sign, w_sin, value=-mu)  # θ̇ (cosθ − μ s sinθ)
                w_lever_sin = torch.addcmul(w_sin, sign, w_cos, value=mu)  # θ̇ (sinθ + μ s cosθ)
                pushed = torch.addcmul(push, sign, weight, value=-mu)  # F + m_p l θ̇² sinθ − μ s P
                lever_cos = torch.addcmul(cos, sign, sin, value=-mu)  # cosθ − μ s sinθ
                lever_sin = torch.addcmul(sin, sign, cos, value=mu)  # sinθ + μ s cosθ
            # θ̈ = A / D; the partials of A and D (∂P/∂θ = m_p l θ̇² sinθ, ∂P/∂θ̇ = −2 m_p l θ̇ cosθ):
            #   ∂A/∂θ = g cosθ + sinθ (F + m_p l θ̇² sinθ − μ s P)/M − (m_p l/M) θ̇ cosθ · θ̇ (cosθ − μ s sinθ)
            #   ∂A/∂θ̇ = −(2 m_p l/M) cosθ · θ̇ (sinθ + μ s cosθ) − μ_p/(m_p l),   ∂A/∂F = −cosθ/M
            #   ∂D/∂θ = (l m_p/M) sinθ (2 cosθ − μ s)
            n_theta = torch.addcmul(cos * p.gravity, sin, pushed, value=1.0 / M)
            n_theta.addcmul_(w_cos, w_lever_cos, value=-ml / M)
            n_w = (cos * w_lever_sin).mul_(-2.0 * ml / M)
            if p.pole_friction:
                n_w.sub_(p.pole_friction / ml)
            d_theta = cos * (2.0 * lm) if sign is None else torch.add(cos * (2.0 * lm), sign, alpha=-lm * mu)
            inv_d = denominator.reciprocal()
            acc_theta = n_theta.addcmul_(theta_acc, d_theta.mul_(sin), value=-1.0).mul_(inv_d)  # ∂θ̈/∂θ
            acc_w = n_w.mul_(inv_d)  # ∂θ̈/∂θ̇
            acc_force = (cos * inv_d).mul_(-1.0 / M)  # ∂θ̈/∂F
            # M ẍ = F + m_p l θ̇² sinθ − μ s P − m_p l θ̈ (cosθ − μ s sinθ):
            #   M ∂ẍ/∂θ = m_p l [θ̇² (cosθ − μ s sinθ) + θ̈ (sinθ + μ s cosθ) − (cosθ − μ s sinθ) ∂θ̈/∂θ]
            #   M ∂ẍ/∂θ̇ = m_p l [2 θ̇ (sinθ + μ s cosθ) − (cosθ − μ s sinθ) ∂θ̈/∂θ̇]
            #   M ∂ẍ/∂F = 1 − m_p l (cosθ − μ s sinθ) ∂θ̈/∂F
            mx_theta = (w * w_lever_cos).addcmul_(theta_acc, lever_sin).addcmul_(lever_cos, acc_theta, value=-1.0)
            mx_w = torch.addcmul(w_lever_sin * 2.0, lever_cos, acc_w, value=-1.0)
            mx_force = torch.addcmul(constants["one"], lever_cos, acc_force, value=-ml)
            n = x.shape[0]
            jac_x = self._jacobian_template(x).expand(n, 4, 4).contiguous()
            jac_u = torch.zeros((n, 4, 1), dtype=x.dtype, device=x.device)
            # rows 1 and 3, the velocities (the same under both integrators): ẋ' = ẋ + dt ẍ, θ̇' = θ̇ + dt θ̈
            torch.mul(mx_theta, ml * dt_over_mass, out=jac_x[:, 1, 2])
            torch.mul(mx_w, ml * dt_over_mass, out=jac_x[:, 1, 3])
            torch.mul(acc_theta, dt, out=jac_x[:, 3, 2])
            torch.add(constants["one"], acc_w, alpha=dt, out=jac_x[:, 3, 3])
            torch.mul(mx_force, dt_over_mass, out=jac_u[:, 1, 0])
            torch.mul(acc_force, dt, out=jac_u[:, 3, 0])
            # rows 0 and 2, the positions: x' = x + dt ẋ (explicit Euler, in the template) or x + dt ẋ'
            if p.integrator != "euler":
                jac_x[:, 0].add_(jac_x[:, 1], alpha=dt)
                jac_x[:, 2].add_(jac_x[:, 3], alpha=dt)
                jac_u[:, 0].add_(jac_u[:, 1], alpha=dt)
                jac_u[:, 2].add_(jac_u[:, 3], alpha=dt)
        return jac_x, jac_u

    def _jacobian_template(self, like: Tensor) -> Tensor:
        # ∂f/∂x's constant entries [4, 4]: the identity, and dt from the velocities into the positions under explicit
        # Euler (semi-implicit Euler adds its position rows from the velocity rows)
        key = (like.dtype, like.device)
        if key not in self._template_cache:
            template = torch.eye(4, dtype=like.dtype, device=like.device)
            if self.params.integrator == "euler":
                template[0, 1] = template[2, 3] = self.params.dt
            self._template_cache[key] = template
        return self._template_cache[key]

    def rollout(self, x0: Tensor, actions: Tensor) -> Tensor:
        """States after each action. Shapes: ``x0`` [K, 4], ``actions`` [K, H, 1] -> [K, H, 4].

        Bit-for-bit equal to stepping with :meth:`step`; not meant for autograd (uses ``out=``).
        """
        K, H, _ = actions.shape
        buffer = torch.empty((H, 4, K), dtype=actions.dtype, device=actions.device)
        rows = buffer.view(H * 4, K).unbind(0)
        forces = actions.reshape(K, H).T.contiguous().unbind(0)
        state = x0.T.unbind(0)
        constants = self._constants(actions)
        for t in range(H):
            state = self._advance(*state, forces[t], out=rows[4 * t : 4 * t + 4], constants=constants)
        return buffer.permute(2, 0, 1)
