"""RBF kernel, median-heuristic bandwidth and the SVGD direction (the paper's Eq. 6 and 8).

We use the standard RBF on the *squared* distance, ``k(v, v') = exp(-‖v - v'‖² / h)`` (the paper prints
``‖v - v'‖``; its ``2σ²`` is our h). Shapes: K particles of dimension d.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor

__all__ = [
    "binned_svgd_direction",
    "lower_median",
    "median_bandwidth",
    "pairwise_sq_distances",
    "rbf_kernel",
    "svgd_direction",
]


def pairwise_sq_distances(v: Tensor) -> Tensor:
    """``D_ij = ‖v_i - v_j‖²``. Shape: [K, d] -> [K, K]."""
    if v.shape[1] == 1:
        diff = v - v.T
        return diff.square_()
    sq = v.square().sum(1)
    dist = torch.addmm(sq.unsqueeze(0), v, v.T, alpha=-2.0).add_(sq.unsqueeze(1))
    return dist.clamp_min_(0.0)


def _lower_median_cpu(values: Tensor) -> Tensor:
    # NumPy's introselect; torch.median's NaN rule (NumPy sorts NaN last)
    array = values.detach().contiguous().numpy()
    k = (array.size - 1) // 2
    median = np.partition(array, k)[k]
    if np.isnan(median) or np.isnan(array).any():
        median = np.nan
    return torch.tensor(median, dtype=values.dtype)


# a registered operator (plain torch.library registration: ~2 µs of dispatch, where the
# torch.library.custom_op wrapper costs ~20 µs) that torch.compile calls without a graph break
_LIBRARY = torch.library.Library("soppi_gym", "DEF")
_LIBRARY.define("lower_median(Tensor values) -> Tensor")
_LIBRARY.impl("lower_median", _lower_median_cpu, "CPU")
_LIBRARY.impl("lower_median", lambda values: values.median(), "CompositeExplicitAutograd")
_LIBRARY.impl("lower_median", lambda values: values.new_empty(()), "Meta")


def lower_median(values: Tensor) -> Tensor:
    """``values.median()`` of a non-empty 1-D tensor (the lower median, as a 0-d tensor), bit for bit.

    On the CPU it is taken with NumPy's introselect (``np.partition``), several times faster than
    ``torch.median`` on the planners' particles (clamped actions give many tied distances; timings in
    ``results/benchmarks/``). A NaN anywhere gives NaN, as with ``torch.median``. It is
    the registered operator ``torch.ops.soppi_gym.lower_median``, so ``torch.compile`` calls it without a
    graph break; other devices use ``torch.median``. Not differentiable.
    """
    if values.dim() != 1 or values.numel() == 0:
        raise ValueError(f"lower_median needs a non-empty 1-D tensor, got shape {tuple(values.shape)}")
    return torch.ops.soppi_gym.lower_median(values)


def median_bandwidth(v: Tensor, subsample: int = 128) -> Tensor:
    """Median heuristic ``h = median_{i<j} ‖v_i - v_j‖² / log(K + 1)`` (Liu & Wang 2016).

    The median is estimated from the pairs of the first ``m = min(K, subsample)`` particles (the
    particles are exchangeable, so these are a random subset; exact when ``subsample >= K``); the log
    counts all K particles of the kernel sum. Returns a 0-d tensor (no host sync), never smaller than
    the dtype's eps.
    """
    K = v.shape[0]
    m = min(K, subsample)
    if m < 2:
        return torch.ones((), dtype=v.dtype, device=v.device)
    distances = torch.pdist(v[:m]).square_()
    return (lower_median(distances) / math.log(K + 1)).clamp_min_(torch.finfo(v.dtype).eps)


_MAX_EXPONENT = 80.0
"""Kernel exponents are clamped to ≥ −80: exp(−80) ≈ 2e-35 is zero for every sum here, while float32
exp of inputs below −87 (denormal results) runs far slower on CPUs."""


def rbf_kernel(v: Tensor, bandwidth: Tensor | float, out: Tensor | None = None) -> Tensor:
    """``k_ij = exp(-‖v_i - v_j‖² / h)``. Shape: [K, d] -> [K, K].

    ``out`` is an optional [K, K] buffer to write into; reusing one across calls avoids fresh page
    faults on every large allocation, which cost as much as the arithmetic at K ~ 1000.
    """
    h = bandwidth if isinstance(bandwidth, Tensor) else torch.tensor(float(bandwidth), dtype=v.dtype, device=v.device)
    w = (v - v.mean(0)) / h.sqrt()  # centred: distances unchanged, less cancellation in the GEMM below
    sq = (w * w).sum(1, keepdim=True)
    ones = torch.ones_like(sq)
    # -‖w_i - w_j‖² = [w_i, 1, -‖w_i‖²] · [2 w_j, -‖w_j‖², 1]: one GEMM with inner size d + 2 writes the
    # whole K×K exponent in a single pass; clamping to [-80, 0] removes rounding above 0 and denormals.
    left = torch.cat((w, ones, -sq), dim=1)
    right = torch.cat((2 * w, -sq, ones), dim=1)
    exponent = torch.mm(left, right.T, out=out) if out is not None else torch.mm(left, right.T)
    return exponent.clamp_(-_MAX_EXPONENT, 0.0).exp_()


def svgd_direction(
    v: Tensor,
    score: Tensor,
    bandwidth: Tensor | float,
    workspace: Tensor | None = None,
    parts: dict[str, Tensor] | None = None,
) -> Tensor:
    """The SVGD direction (Eq. 6) with an RBF kernel.

    ``φ(v_i) = (1/K) Σ_j [k(v_j, v_i) score_j + ∇_{v_j} k(v_j, v_i)]`` where
    ``∇_{v_j} k(v_j, v_i) = (2/h)(v_i - v_j) k_ij`` is the repulsive term: it pushes v_i away from
    nearby particles. Computed with one K×K kernel and one matrix product, no loop over particles.

    Args:
        v: particles, shape [K, d].
        score: ∇ log p at each particle (for SOPPI ``-α ∇_v L``), shape [K, d].
        bandwidth: h, a float or 0-d tensor.
        workspace: optional reusable [K, K] buffer for the kernel matrix.
        parts: if given, receives ``"driving"`` and ``"repulsive"`` ([K, d] each, already divided by K;
            they sum to φ), to measure the two terms.

    Returns:
        φ, shape [K, d].
    """
    K, d = v.shape
    kernel = rbf_kernel(v, bandwidth, out=workspace)
    ones = torch.ones((K, 1), dtype=v.dtype, device=v.device)
    sums = kernel @ torch.cat((score, v, ones), dim=1)  # [K, 2d + 1]: Σ_j k s_j, Σ_j k v_j, Σ_j k
    driving, kernel_v, kernel_sum = sums[:, :d], sums[:, d : 2 * d], sums[:, 2 * d :]
    h = bandwidth if isinstance(bandwidth, Tensor) else float(bandwidth)
    repulsive = (v * kernel_sum - kernel_v).mul_(2.0 / h)
    if parts is None:
        return (driving + repulsive).div_(K)
    parts["driving"], parts["repulsive"] = driving.div(K), repulsive.div_(K)
    return parts["driving"] + repulsive


def binned_svgd_direction(
    v: Tensor,
    score: Tensor,
    bandwidth: Tensor | float,
    bins: int = 512,
    parts: dict[str, Tensor] | None = None,
) -> Tensor:
    """The SVGD direction of :func:`svgd_direction` for 1-D particles in O(K + bins²) time and memory,
    without the K×K kernel.

    The particles are spread onto a uniform grid of ``bins`` points over ``[min v, max v]`` by linear
    binning (each particle's score and unit mass shared between its two neighbouring grid points), the
    grid is convolved with the kernel ``k(Δ) = exp(-Δ²/h)`` (driving term) and with its derivative
    ``(2/h) Δ k(Δ)`` (repulsive term, so no cancellation between two large sums), and the result is
    interpolated back to the particles linearly. The error is O((spacing)² / h) relative to each term
    (binned kernel density estimation); with the median heuristic it is below 1 % at 512 bins for
    K ≤ 16384 (``tests/test_kernels_binned.py`` measures it).

    Args:
        v: particles, shape [K, 1].
        score: shape [K, 1].
        bandwidth: h, a float or 0-d tensor.
        bins: grid points (>= 2).
        parts: as in :func:`svgd_direction`.

    Returns:
        φ, shape [K, 1].
    """
    K, d = v.shape
    if d != 1:
        raise ValueError(f"the binned kernel needs 1-D particles (one action dim), got {d} dims; use the exact kernel")
    if not isinstance(bins, int) or bins < 2:
        raise ValueError(f"bins must be an integer >= 2, got {bins!r}")
    h = bandwidth if isinstance(bandwidth, Tensor) else torch.tensor(float(bandwidth), dtype=v.dtype, device=v.device)
    x = v[:, 0]
    low = x.min()
    spacing = ((x.max() - low) / (bins - 1)).clamp_min(torch.finfo(v.dtype).eps)
    position = (x - low) / spacing
    index = position.floor().clamp_(0, bins - 2)
    upper_weight = (position - index).clamp_(0.0, 1.0)
    lower_weight = 1.0 - upper_weight
    index = index.long()
    # linear binning of [score, 1] onto the grid: [bins, 2]
    values = torch.stack((score[:, 0], torch.ones_like(x)), dim=1)
    grid = torch.zeros((bins, 2), dtype=v.dtype, device=v.device)
    grid.index_add_(0, index, values * lower_weight[:, None])
    grid.index_add_(0, index + 1, values * upper_weight[:, None])
    # the kernel and its derivative at the 2·bins − 1 grid offsets g_m − g_n = (m − n)·spacing, and the
    # sums S[m] = Σ_n f(m − n) g[n] as one circular convolution of length 2·bins (long enough that no
    # wrapped term reaches an output m < bins): 2·bins exponentials and three real FFTs, O(bins log bins),
    # instead of a bins × bins Toeplitz product (at 512 bins the product's 2 MB operand cost ~130 µs)
    offsets = torch.arange(-(bins - 1), bins, dtype=v.dtype, device=v.device) * spacing
    kernel = (offsets.square() / h).clamp_(max=_MAX_EXPONENT).neg_().exp_()
    both = torch.stack((kernel, (offsets * kernel).mul_(2.0 / h)))  # [2, 2·bins − 1]: k and (2/h) Δ k
    # circular order: offset 0 first, the positive offsets, then the negative ones at the end
    filters = torch.cat((both[:, bins - 1 :], both.new_zeros((2, 1)), both[:, : bins - 1]), dim=1)  # [2, 2·bins]
    length = 2 * bins
    padded = torch.cat((grid.T, grid.new_zeros((2, bins))), dim=1)  # [2, 2·bins]: score, mass
    signals = torch.cat((filters, padded))  # [4, 2·bins]: k, k', score, mass
    spectra = torch.fft.rfft(signals.view(2, 2, length), dim=-1)  # one FFT call for the four signals
    sums = torch.fft.irfft(spectra[0] * spectra[1], n=length)[:, :bins].T  # [bins, 2]: k ⊛ score, k' ⊛ mass
    at_particles = sums[index] * lower_weight[:, None] + sums[index + 1] * upper_weight[:, None]
    driving, repulsive = at_particles[:, :1].div(K), at_particles[:, 1:].div(K)
    if parts is not None:
        parts["driving"], parts["repulsive"] = driving, repulsive
    return driving + repulsive
