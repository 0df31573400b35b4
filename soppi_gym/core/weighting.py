"""MPPI weights and the plan update (the paper's Eqs. 4 and 5), and :func:`mppi_update`, the tail of every
MPPI-like control step (MPPI, SOPPI and SVG-MPPI): weights, update, clamp, non-finite guard and shift."""

from __future__ import annotations

import torch
from torch import Tensor

from soppi_gym.core.sampling import clamp_or_keep, shift_plan
from soppi_gym.core.types import UpdateRule

__all__ = [
    "TEMPERATURE_RANGE",
    "adaptive_temperature",
    "effective_sample_size",
    "finite_costs",
    "mppi_update",
    "mppi_weights",
    "weighted_update",
]

TEMPERATURE_RANGE: tuple[float, float] = (1e-6, 1e6)
"""The range :func:`adaptive_temperature` searches (and so clamps λ to) by default."""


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


def adaptive_temperature(
    costs: Tensor,
    target_ess_fraction: float,
    *,
    temperature_range: tuple[float, float] = TEMPERATURE_RANGE,
    iterations: int = 32,
) -> Tensor:
    """The λ whose weights ``softmax(-(S - min S)/λ)`` (:func:`mppi_weights`) have the effective sample
    size ``target_ess_fraction · K``, found by bisection in ``log λ``.

    The ESS grows monotonically with λ (from 1 as λ → 0 to K as λ → ∞), so ``iterations`` halvings of the
    log-range (fixed, no host synchronisation) bracket it; the upper end is returned, whose ESS is at least
    the target unless the range clamps it. Non-finite costs count as :func:`mppi_weights` counts them
    (NaN and +inf as the largest finite cost). When no λ in the range reaches the target (all-equal costs,
    K = 1, or every finite sample tied), λ is clamped to ``temperature_range``: the result is always a
    finite positive λ, and the weights it gives are finite.

    Args:
        costs: S, shape [K].
        target_ess_fraction: the target ESS as a fraction of K, in (0, 1].
        temperature_range: ``(λ_min, λ_max)``, ``0 < λ_min <= λ_max`` (default :data:`TEMPERATURE_RANGE`).
        iterations: bisection steps (32: the log-range's bracket is ~1e-8 wide).

    Returns:
        λ, a 0-d tensor of ``costs``' dtype and device.
    """
    if not 0 < target_ess_fraction <= 1:
        raise ValueError(f"target_ess_fraction must be in (0, 1], got {target_ess_fraction!r}")
    low, high = temperature_range
    if not 0 < low <= high:
        raise ValueError(f"temperature_range must be (lo, hi) with 0 < lo <= hi, got {temperature_range!r}")
    safe = finite_costs(costs)
    shifted = safe - safe.min()  # >= 0; +inf for samples infinitely worse than the best (weight 0 at any λ)
    log_target = torch.log(torch.tensor(target_ess_fraction * costs.numel(), dtype=costs.dtype, device=costs.device))
    log_low = torch.tensor(low, dtype=costs.dtype, device=costs.device).log()
    log_high = torch.tensor(high, dtype=costs.dtype, device=costs.device).log()
    for _ in range(iterations):
        log_mid = 0.5 * (log_low + log_high)
        scaled = shifted * torch.exp(-log_mid)  # (S - min S) / λ
        log_ess = 2 * torch.logsumexp(-scaled, 0) - torch.logsumexp(-2 * scaled, 0)  # log((Σw)²/Σw²)
        short = log_ess < log_target  # λ too small: raise the lower end, else lower the upper end
        log_low = torch.where(short, log_mid, log_low)
        log_high = torch.where(short, log_high, log_mid)
    return torch.exp(log_high).clamp(low, high)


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
