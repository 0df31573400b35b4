"""Gaussian action noise, action bounds, the non-finite guard and the warm-start shift of the nominal plan.

Shapes: K samples, H timesteps, nu action dims.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["clamp_actions", "clamp_or_keep", "sample_noise", "shift_plan"]


def sample_noise(generator: torch.Generator, num_samples: int, horizon: int, sigma: Tensor) -> Tensor:
    """Zero-mean Gaussian action noise ε ~ N(0, diag(σ²)).

    Args:
        generator: the planner's random generator (advanced in place).
        num_samples: K.
        horizon: H.
        sigma: standard deviations, shape [nu] (dtype and device of the result).

    Returns:
        ε, shape [K, H, nu].
    """
    shape = (num_samples, horizon, sigma.shape[0])
    noise = torch.randn(shape, generator=generator, dtype=sigma.dtype, device=sigma.device)
    return noise.mul_(sigma)


def clamp_actions(u: Tensor, low: Tensor | None, high: Tensor | None) -> Tensor:
    """Clamp actions elementwise to ``[low, high]`` (each [nu] or None for unbounded); any shape [..., nu]."""
    if low is None and high is None:
        return u
    return torch.clamp(u, min=low, max=high)


def clamp_or_keep(proposed: Tensor, previous: Tensor, low: Tensor | None, high: Tensor | None) -> Tensor:
    """A moved plan or particle clamped into ``[low, high]``, where every entry that is still not finite (NaN,
    or inf without a bound: an overflowed update) keeps its ``previous`` value, so that no planner ever
    returns or carries NaN. The one non-finite guard of every planner's updates. Shapes: any [..., nu],
    ``previous`` broadcastable to ``proposed``."""
    bounded = clamp_actions(proposed, low, high)
    return torch.where(torch.isfinite(bounded), bounded, previous)


def shift_plan(plan: Tensor, fill: Tensor | None = None) -> Tensor:
    """Warm start: drop the executed first action and append ``fill`` (zeros by default).

    Args:
        plan: u*, shape [H, nu], or several plans [..., H, nu] (Stein MPC's particles [N, H, nu]), each
            shifted along its time axis.
        fill: the new last action, shape [nu] (e.g. a reference policy's action); None means 0.

    Returns:
        ``[u*_1, …, u*_{H-1}, fill]``, shaped like ``plan`` (a new tensor).
    """
    shifted = torch.empty_like(plan)
    shifted[..., :-1, :] = plan[..., 1:, :]
    if fill is None:
        shifted[..., -1, :] = 0
    else:
        shifted[..., -1, :] = fill
    return shifted
