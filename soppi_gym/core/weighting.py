"""MPPI weights and the plan update (the paper's Eqs. 4 and 5), and :func:`mppi_update`, the tail of every
MPPI-like control step (MPPI, SOPPI and SVG-MPPI): weights, update, clamp, non-finite guard and shift."""

from __future__ import annotations

import torch
from torch import Tensor

from soppi_gym.core.sampling import clamp_or_keep, shift_plan
from soppi_gym.core.types import UpdateRule

__all__ = [
    "MIN_TARGET_ESS",
    "TEMPERATURE_RANGE",
    "adaptive_temperature",
    "cost_spread",
    "effective_sample_size",
    "finite_costs",
    "mppi_update",
    "mppi_weights",
    "weighted_update",
]

TEMPERATURE_RANGE: tuple[float, float] = (1e-6, 1e6)
"""The range :func:`adaptive_temperature` searches, relative to the costs' spread (λ / spread; the spread is
the mean of ``S − min S`` over the finite costs): λ is clamped to it."""

MIN_TARGET_ESS: float = 5.0
"""The fewest effective samples the adaptive temperature aims at (or K, when K is smaller): a target fraction
of a small K (0.02 × 16 = 0.3 samples) would otherwise ask for the best sample alone, a greedy search."""

_GRID_POINTS = 16
_GRID_ROUNDS = 4


def finite_costs(costs: Tensor) -> Tensor:
    """Costs with NaN and +inf replaced by the largest finite value (and -inf by the smallest): every
    planner's weights stay finite and bad samples get weight ~0. Any shape."""
    big = torch.finfo(costs.dtype).max
    return torch.nan_to_num(costs, nan=big, posinf=big, neginf=-big)


def mppi_weights(costs: Tensor, temperature: float | Tensor) -> Tensor:
    """``w_k = exp(-(S_k - β)/λ) / Σ_j exp(-(S_j - β)/λ)`` with ``β = min_k S_k`` (Eq. 5).

    Robust to bad costs: NaN and +inf count as the largest finite cost (weight ~0 unless every cost is
    bad, in which case the weights are uniform), so the result is always finite and sums to 1.

    Args:
        costs: S, shape [K].
        temperature: λ > 0 (a number, or a 0-d tensor such as :func:`adaptive_temperature`'s, not checked).

    Returns:
        w, shape [K].
    """
    if not isinstance(temperature, Tensor) and temperature <= 0:
        raise ValueError(f"temperature must be > 0, got {temperature!r}")
    safe = finite_costs(costs)
    shifted = safe - safe.min()  # β-shift; may overflow to +inf for -big costs, which softmax treats as 0
    return torch.softmax(shifted.div_(-temperature), dim=0)


def effective_sample_size(weights: Tensor) -> Tensor:
    """Kish's effective sample size ``(Σ w)² / Σ w²`` of non-negative weights [K], a 0-d tensor in [1, K]
    (``1 / Σ w²`` for normalised weights). All-zero weights give NaN; MPPI's weights never are."""
    return weights.sum() ** 2 / (weights * weights).sum()


def cost_spread(costs: Tensor) -> Tensor:
    """The costs' own scale, a 0-d tensor > 0: the mean of ``S − min S`` over the finite costs; where that is 0
    (one cost, or all equal) the mean ``|S|`` of the finite costs; 1 when none is finite; at least 1e-30.
    Free of a constant offset (for two or more distinct costs) and of NaN."""
    flat = costs.detach().reshape(-1)
    finite = torch.isfinite(flat)
    count = finite.sum().clamp_min(1)
    values = torch.where(finite, flat, torch.zeros_like(flat))
    low = torch.where(finite, flat, torch.full_like(flat, torch.finfo(flat.dtype).max)).min()
    spread = torch.where(finite, values - low, torch.zeros_like(flat)).sum() / count
    magnitude = values.abs().sum() / count
    scale = torch.where(spread > 0, spread, magnitude)
    return torch.where(finite.any() & (scale > 0), scale, torch.ones_like(scale)).clamp_min(1e-30)


def _ess(shifted: Tensor, log_lambda: Tensor) -> Tensor:
    # (Σw)²/Σw² of w = exp(-shifted/λ) for each λ of a grid: shifted [K] (>= 0, min 0: no overflow, Σw >= 1),
    # log_lambda [G] -> [G]; one exp per element
    weights = torch.exp(shifted[None, :] * torch.exp(-log_lambda)[:, None]).reciprocal_()
    return weights.sum(1).square_() / weights.square_().sum(1)


def adaptive_temperature(
    costs: Tensor,
    target_ess_fraction: float,
    *,
    temperature_range: tuple[float, float] = TEMPERATURE_RANGE,
    min_ess: float = MIN_TARGET_ESS,
) -> Tensor:
    """The λ whose weights ``softmax(-(S - min S)/λ)`` (:func:`mppi_weights`) have the effective sample
    size ``target_ess_fraction · K``, at least ``min(min_ess, K)`` (:data:`MIN_TARGET_ESS`).

    The ESS grows monotonically with λ (from 1 as λ → 0 to K as λ → ∞). λ is searched relative to the
    costs' spread (:func:`cost_spread`, so the result scales with the costs and any cost units work) over
    ``temperature_range`` in log λ: a grid of 16 values in one batched [16, K] operation, refined three times
    around the first that reaches the target (4 rounds, ~30 small tensor operations, no host synchronisation;
    λ within ~6e-4 of the exact one in log). The smallest λ of the last grid that reaches the target is returned, so
    the ESS is at least the target unless the range clamps it. Non-finite costs count as
    :func:`mppi_weights` counts them (NaN and +inf as the largest finite cost). When any λ reaches the target
    (all-equal costs, K = 1), λ is the range's lower end: the result is always a finite positive λ, and the
    weights it gives are finite.

    Args:
        costs: S, shape [K].
        target_ess_fraction: the target ESS as a fraction of K, in (0, 1].
        temperature_range: ``(lo, hi)``, ``0 < lo <= hi``: λ / spread is searched in it (default
            :data:`TEMPERATURE_RANGE`).
        min_ess: the fewest effective samples aimed at (capped at K; default :data:`MIN_TARGET_ESS`).

    Returns:
        λ, a 0-d tensor of ``costs``' dtype and device.
    """
    if not 0 < target_ess_fraction <= 1:
        raise ValueError(f"target_ess_fraction must be in (0, 1], got {target_ess_fraction!r}")
    low, high = temperature_range
    if not 0 < low <= high:
        raise ValueError(f"temperature_range must be (lo, hi) with 0 < lo <= hi, got {temperature_range!r}")
    if not min_ess >= 1:
        raise ValueError(f"min_ess must be >= 1 (the ESS of one sample), got {min_ess!r}")
    k = costs.numel()
    like = {"dtype": costs.dtype, "device": costs.device}
    safe = finite_costs(costs.reshape(-1))
    spread = cost_spread(costs)
    shifted = (safe - safe.min()) / spread  # >= 0, O(1); +inf for samples infinitely worse (weight 0 at any λ)
    target = min(max(target_ess_fraction * k, min(min_ess, k)), k)
    goal = torch.tensor(target * (1 - 1e-6), **like)  # the ESS of uniform weights is K up to rounding
    lower = torch.tensor(low, **like).log()
    upper = torch.tensor(high, **like).log()
    for _ in range(_GRID_ROUNDS):
        grid = lower + (upper - lower) * torch.linspace(0, 1, _GRID_POINTS, **like)
        reached = _ess(shifted, grid) >= goal
        first = torch.where(reached.any(), reached.to(torch.int8).argmax(), torch.tensor(_GRID_POINTS - 1,
                                                                                         device=costs.device))
        upper = grid[first]
        lower = grid[(first - 1).clamp_min(0)]
    big = torch.finfo(costs.dtype).max
    return (spread * torch.exp(upper)).clamp(min=torch.finfo(costs.dtype).tiny, max=big)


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
    temperature: float | Tensor,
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
        temperature: λ > 0 (a number or a 0-d tensor, e.g. :func:`adaptive_temperature`'s).
        rule: the :data:`~soppi_gym.core.types.UpdateRule`.
        low, high: action bounds [nu] or None.

    Returns:
        ``(weights [K], u* [H, nu], next nominal [H, nu])``: execute ``u*[0]``, plan next from the shifted plan.
    """
    weights = mppi_weights(costs, temperature)  # Eq. 5
    plan = clamp_or_keep(weighted_update(nominal, noise, samples, weights, rule), nominal, low, high)  # Eq. 4
    return weights, plan, shift_plan(plan)
