"""MPPI weights and the plan update (the paper's Eqs. 4 and 5), and :func:`mppi_update`, the tail of every
MPPI-like control step (MPPI, SOPPI and SVG-MPPI): weights, update, clamp, non-finite guard and shift."""

from __future__ import annotations

import torch
from torch import Tensor

from soppi_gym.core.sampling import clamp_or_keep, shift_plan
from soppi_gym.core.types import UpdateRule

__all__ = ["finite_costs", "mppi_update", "mppi_weights", "weighted_update"]


def finite_costs(costs: Tensor) -> Tensor:
    """Costs with NaN and +inf replaced by the largest finite value (and -inf by the smallest): every
    planner's weights stay finite and bad samples get weight ~0. Any shape."""
    big = torch.finfo(costs.dtype).max
    return torch.nan_to_num(costs, nan=big, posinf=big, neginf=-big)


def mppi_weights(costs: Tensor, temperature: float) -> Tensor:
    """``w_k = exp(-(S_k - β)/λ) / Σ_j exp(-(S_j - β)/λ)`` with ``β = min_k S_k`` (Eq. 5).

    Robust to bad costs: NaN and +inf count as the largest finite cost (weight ~0 unless every cost is
    bad, in which case the weights are uniform), so the result is always finite and sums to 1.

    Args:
        costs: S, shape [K].
        temperature: λ > 0.

    Returns:
        w, shape [K].
    """
    if temperature <= 0:
        raise ValueError(f"temperature must be > 0, got {temperature!r}")
    safe = finite_costs(costs)
    shifted = safe - safe.min()  # β-shift; may overflow to +inf for -big costs, which softmax treats as 0
    return torch.softmax(shifted.div_(-temperature), dim=0)


def weighted_update(
    nominal: Tensor, noise: Tensor, samples: Tensor, weights: Tensor, rule: UpdateRule
) -> Tensor:
    """The new plan u* from the weights.

    Args:
        nominal: U, shape [H, nu].
        noise: the original noise ε, shape [K, H, nu].
        samples: the actions rolled out v (clamped, and moved by SVGD for SOPPI), shape [K, H, nu].
        weights: w, shape [K].
        rule: ``"noise"``: ``u* = U + Σ_k w_k ε^k`` (Eq. 4, Algorithm 1 literally);
            ``"samples"``: ``u* = Σ_k w_k v^k``.

    Returns:
        u*, shape [H, nu].
    """
    if rule == "noise":
        return nominal + torch.tensordot(weights, noise, dims=1)
    if rule == "samples":
        return torch.tensordot(weights, samples, dims=1)
    raise ValueError(f"update must be 'noise' or 'samples', got {rule!r}")


def mppi_update(
    nominal: Tensor,
    noise: Tensor,
    samples: Tensor,
    costs: Tensor,
    temperature: float,
    rule: UpdateRule,
    low: Tensor | None,
    high: Tensor | None,
) -> tuple[Tensor, Tensor, Tensor]:
    """The shared tail of an MPPI-like step: ``w`` (Eq. 5), ``u*`` (Eq. 4, by ``rule``) clamped into the bounds
    with every non-finite entry kept at ``U``'s, and the warm start ``shift(u*)``.

    Args:
        nominal: U, shape [H, nu].
        noise: the original noise ε, shape [K, H, nu].
        samples: the actions rolled out v, shape [K, H, nu].
        costs: S, shape [K].
        temperature: λ > 0.
        rule: the :data:`~soppi_gym.core.types.UpdateRule`.
        low, high: action bounds [nu] or None.

    Returns:
        ``(weights [K], u* [H, nu], next nominal [H, nu])``: execute ``u*[0]``, plan next from the shifted plan.
    """
    weights = mppi_weights(costs, temperature)  # Eq. 5
    plan = clamp_or_keep(weighted_update(nominal, noise, samples, weights, rule), nominal, low, high)  # Eq. 4
    return weights, plan, shift_plan(plan)
