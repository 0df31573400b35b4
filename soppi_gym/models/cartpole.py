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
from typing import Literal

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
            }
            self._constant_cache[key] = {
                k: torch.tensor(v, dtype=like.dtype, device=like.device) for k, v in values.items()
            }
        return self._constant_cache[key]

    def accelerations(self, x_dot: Tensor, theta: Tensor, theta_dot: Tensor, force: Tensor) -> tuple[Tensor, Tensor]:
        """``(ẍ, θ̈)`` for batches of the state components and force (each shape [K])."""
        mass_x_acc, theta_acc = self._accelerations(x_dot, theta, theta_dot, force, self._constants(theta))
        return mass_x_acc * self._constants(theta)["inv_mass"], theta_acc

    def _accelerations(
        self, x_dot: Tensor, theta: Tensor, theta_dot: Tensor, force: Tensor, c: dict[str, Tensor]
    ) -> tuple[Tensor, Tensor]:
        # (M ẍ, θ̈): the integrator folds 1/M into its step, one operation less per timestep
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
            theta_acc = torch.addcmul(numerator, sign, cos_weight, value=mu / M) / torch.addcmul(
                denominator, sign, friction_den
            )
            normal = torch.addcmul(weight, sin, theta_acc, value=-ml)
            x_force = torch.add(force, torch.addcmul(w2_sin, theta_acc, cos, value=-1.0), alpha=ml)
            return torch.addcmul(x_force, normal, sign, value=-mu), theta_acc
        theta_acc = numerator / denominator
        return torch.add(force, torch.addcmul(w2_sin, theta_acc, cos, value=-1.0), alpha=ml), theta_acc

    def _advance(self, x, x_dot, theta, theta_dot, force, out=None, constants=None):
        constants = constants if constants is not None else self._constants(theta)
        mass_x_acc, theta_acc = self._accelerations(x_dot, theta, theta_dot, force, constants)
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
