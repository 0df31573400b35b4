"""Posterior SOPPI, **an extension** (not the paper's algorithm; issue 20 §3): MPPI whose K sampled action
sequences are moved by SVGD towards the MPPI posterior of each whole sequence, all timesteps at once.

The paper's SOPPI (:mod:`soppi_gym.core.soppi`, the default ``SOPPIAgent``) moves each timestep's actions by
SVGD on the one-step likelihood ``exp(-α L(f(x_t, v), v))``, with no prior, timestep after timestep. This
variant targets, for the samples ``v^k`` [H, nu] drawn around the nominal U, the MPPI posterior

    p(v) ∝ exp(-S(v) / λ) · N(v; U, σ²)

whose score at particle k and timestep t is

    s_{k,t} = -(1/λ) ∇_{v_t} S_k  -  (v_{k,t} - U_t) / σ²

(the cost-to-go gradient of the whole sequence, from one adjoint pass over the horizon for all K:
:func:`~soppi_gym.core.gradients.sequence_cost_gradient` through the gradient model). Per control step:

    ε ~ N(0, σ²);  v = v⁰ = clamp(U + ε)                                      [K, H, nu]
    M times:
        (S, ∇_v S) = one batched forward + adjoint pass;  λ_s = the step's λ of S
        φ_t(v_i)  = (1/K) Σ_j [k_t(v_j, v_i) s_{j,t} + ∇_{v_j} k_t(v_j, v_i)]   for every t at once
                    (k_t the RBF kernel over the K particles' actions at timestep t: [H, K, K] kernels)
        v ← clamp(v + ε·σ² φ)
    S = the costs of the moved samples (one more rollout);  w = softmax(-(S - min S)/λ)
    Δ = v - v⁰;  u* = U + Σ_k w_k (ε_k + Δ_k)   (update="noise")   or   Σ_k w_k v_k   ("samples")

(``repulsion`` weighs φ's second term, ``∇_{v_j} k_t``: 0 is an ablation that keeps the kernel-smoothed score.)

There is no Python loop over the horizon in the SVGD step (the exact kernel is computed in blocks of
timesteps that fit ``kernel_elements``; the binned kernel for all H at once). The step size is
``svgd_step_size · σ²`` (per action dim): the score is in 1/action units and the SVGD direction in
1/action, so ``ε σ²`` moves actions by a fraction ``ε`` of a σ-sized move (with ε = 1 the prior term alone
would pull a lone particle all the way back to U). With ``svgd_step_size = 0`` or ``svgd_steps = 0`` the
planner is MPPI, bit for bit under the same seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np  # the CPU's row-wise selection (np.partition), as kernels.lower_median: ~4x torch.kthvalue
import torch
from torch import Tensor

from soppi_gym.core.checks import check_number, check_positive_int, check_svgd_fields, is_int
from soppi_gym.core.gradients import gradient_noise, sequence_cost_gradient
from soppi_gym.core.mppi import MPPIConfig, MPPIPlanner
from soppi_gym.core.planner import check_plan_state
from soppi_gym.core.sampling import clamp_actions, clamp_or_keep, sample_noise
from soppi_gym.core.types import Cost, Dynamics, PlanDiagnostics, PlannerConfig, PlanState
from soppi_gym.core.weighting import mppi_update

__all__ = [
    "PosteriorSOPPIConfig",
    "PosteriorSOPPIPlanner",
    "batched_binned_svgd_directions",
    "batched_median_bandwidth",
    "batched_svgd_directions",
]

_MAX_EXPONENT = 80.0
"""Kernel exponents are clamped to ≥ −80, as in :func:`soppi_gym.core.kernels.rbf_kernel` (exp(−80) is zero for
every sum here; float32 exp of denormal results is slow on CPUs)."""


@dataclass(frozen=True)
class PosteriorSOPPIConfig(MPPIConfig):
    """Hyperparameters of Posterior SOPPI (**an extension**, not the paper's SOPPI): MPPI plus M SVGD
    iterations that move the K sampled sequences towards the MPPI posterior, all timesteps at once.

    The fields of :class:`~soppi_gym.core.mppi.MPPIConfig` (K, H, σ, λ, bounds, ``update``, ``compile``) keep
    their meaning, so a task's values for every planner apply. ``compile=True`` compiles the final rollout and
    costs (MPPI's program); the gradient and the kernel run eagerly.
    """

    svgd_steps: int = 1
    """M, the number of SVGD iterations per control step (0 to :data:`~soppi_gym.core.checks.MAX_ITERATIONS`);
    each takes one forward + adjoint pass over the whole horizon for all K sequences. 0: MPPI."""
    svgd_step_size: float = 0.3
    """ε (>= 0), dimensionless: the SVGD update is ``v ← clamp(v + ε σ² φ(v))`` with σ² per action dim, so a
    step moves actions by a fraction ε of a σ-sized move (the score, ``-∇S/λ - (v - U)/σ²``, is in 1/action
    units). 0: MPPI. Default 0.3: the middle of the range that swung the cart-pole up for seeds 0–2 (K = 500,
    300 steps: 0.1, 0.3 and 0.5 each 3 of 3, θ settled at 1.5–1.7 s as MPPI's 1.54–1.60 s; 1.0 only 1 of 3),
    not tuned further."""
    bandwidth: float | None = None
    """h (> 0) of the per-timestep RBF kernel ``k_t(v, v') = exp(-‖v_t - v'_t‖² / h)``, in action² units. None:
    the median heuristic ``h_t = median_{i<j} ‖v_{i,t} - v_{j,t}‖² / log(K + 1)`` of each timestep and
    iteration, batched over the horizon (the median over the pairs of the first ``median_subsample``
    particles)."""
    median_subsample: int = 128
    """The median heuristic looks at the pairs of this many particles (> 0; exact when >= K)."""
    repulsion: float = 1.0
    """The weight (>= 0) of SVGD's repulsive term ``∇_{v_j} k_t(v_j, v_i)`` in φ: 1 is SVGD; 0 keeps only the
    kernel-smoothed score, each particle moved by its neighbours' average score (an ablation: what the repulsion
    adds to the gradient's pull)."""
    gradient_noise_std: float = 0.0
    """Standard deviation (>= 0) of Gaussian noise added to every cost gradient ``∇_v S`` (the paper's
    noisy-gradient trials), drawn from the plan's own generator. 0: exact gradients."""
    kernel: Literal["exact", "binned"] = "exact"
    """How the SVGD directions are computed: ``"exact"`` (dense [B, K, K] kernels, B timesteps at a time,
    :func:`batched_svgd_directions`) or ``"binned"`` (1-D actions only: linear binning onto ``kernel_bins``
    grid points per timestep, O(H (K + bins)) memory, all H at once, :func:`batched_binned_svgd_directions`;
    ~1e-3 relative error at 512 bins, as SOPPI's binned kernel)."""
    kernel_bins: int = 512
    """Grid points (>= 2) of the binned kernel."""
    kernel_elements: int = 2**22
    """The exact kernel's buffer size in elements (> 0): ``B = max(1, kernel_elements // K²)`` timesteps share
    one batched [B, K, K] kernel (a buffer reused across blocks and iterations). 2²² (16 MB in float32: 16
    timesteps at K = 500, 4 at K = 1000) was the fastest block measured at K = 1000 (a whole [H, K, K] batch
    at once was ~3× slower: page faults on a fresh 320 MB buffer); set it >= H·K² for a single [H, K, K]
    batch."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_svgd_fields(self)
        check_number("repulsion", self.repulsion, positive=False)
        check_positive_int("kernel_elements", self.kernel_elements)


# -- the batched kernel maths ---------------------------------------------------------------------------------
def batched_median_bandwidth(rows: Tensor, subsample: int = 128) -> Tensor:
    """The median heuristic of :func:`~soppi_gym.core.kernels.median_bandwidth` for B sets of particles at
    once: ``h_b = median_{i<j} ‖v_{b,i} - v_{b,j}‖² / log(K + 1)`` over the pairs of the first
    ``m = min(K, subsample)`` particles of each set (the lower median, as ``torch.median``), never below the
    dtype's eps. Shape: [B, K, d] -> [B]. No host sync and no loop over B: the [B, m(m-1)/2] pair distances
    in one gather, the row-wise lower median by NumPy's introselect on the CPU (~4× faster than
    ``torch.kthvalue`` there; CPU tensors share their memory with NumPy), ``torch.kthvalue`` elsewhere.
    """
    B, K, _ = rows.shape
    m = min(K, subsample)
    if m < 2:
        return torch.ones((B,), dtype=rows.dtype, device=rows.device)
    sub = rows[:, :m]
    if sub.shape[-1] == 1:
        distances = (sub - sub.transpose(1, 2)).square_()  # [B, m, m]
    else:
        distances = (sub.unsqueeze(2) - sub.unsqueeze(1)).square_().sum(-1)
    upper = torch.ones((m, m), dtype=torch.bool, device=rows.device).triu_(1).view(-1).nonzero().view(-1)
    pairs = distances.view(B, m * m).index_select(1, upper)  # [B, n], i < j
    median = _lower_median_rows(pairs, pairs.device.type == "cpu")
    return (median / math.log(K + 1)).clamp_min_(torch.finfo(rows.dtype).eps)


def _lower_median_rows(values: Tensor, introselect: bool) -> Tensor:
    # the lower median of each row of values [B, n] (torch.median's): NumPy's introselect (CPU tensors only) or
    # torch.kthvalue; the same element either way
    k = (values.shape[1] - 1) // 2
    if introselect:
        return torch.from_numpy(np.partition(values.detach().numpy(), k, axis=1)[:, k].copy())
    return values.kthvalue(k + 1, dim=1).values


def batched_svgd_directions(
    rows: Tensor, scores: Tensor, bandwidth: Tensor, workspace: Tensor | None = None, repulsion: float = 1.0
) -> Tensor:
    """The SVGD direction of :func:`~soppi_gym.core.kernels.svgd_direction` (Eq. 6, RBF kernel) for B sets
    of K particles at once: ``φ_b(v_i) = (1/K) Σ_j [k_b(v_j, v_i) s_{b,j} + (2/h_b)(v_i - v_j) k_b(v_j, v_i)]``.

    One batched GEMM (inner size d + 2, as :func:`~soppi_gym.core.kernels.rbf_kernel`) writes the [B, K, K]
    exponents, one more gives the three kernel sums. Shapes: ``rows`` and ``scores`` [B, K, d],
    ``bandwidth`` [B], ``workspace`` an optional [B, K, K] buffer for the kernels -> φ [B, K, d].
    ``repulsion`` weighs the second (repulsive) term: 1 is SVGD, 0 the kernel-smoothed score alone.
    """
    B, K, d = rows.shape
    w = (rows - rows.mean(1, keepdim=True)) / bandwidth.sqrt().view(B, 1, 1)  # centred: less cancellation
    sq = (w * w).sum(-1, keepdim=True)
    ones = torch.ones_like(sq)
    left = torch.cat((w, ones, -sq), dim=-1)
    right = torch.cat((2 * w, -sq, ones), dim=-1)
    kernel = torch.bmm(left, right.transpose(1, 2), out=workspace)  # -‖w_i - w_j‖², [B, K, K]
    kernel.clamp_(-_MAX_EXPONENT, 0.0).exp_()
    sums = torch.bmm(kernel, torch.cat((scores, rows, ones), dim=-1))  # Σ_j k s_j, Σ_j k v_j, Σ_j k
    driving, kernel_v, kernel_sum = sums[..., :d], sums[..., d : 2 * d], sums[..., 2 * d :]
    repulsive = (rows * kernel_sum - kernel_v).mul_((2.0 * repulsion / bandwidth).view(B, 1, 1))
    return (driving + repulsive).div_(K)


def batched_binned_svgd_directions(
    rows: Tensor, scores: Tensor, bandwidth: Tensor, bins: int = 512, repulsion: float = 1.0
) -> Tensor:
    """The binned SVGD direction of :func:`~soppi_gym.core.kernels.binned_svgd_direction` (1-D particles) for
    B sets at once: each set's scores and unit masses linearly binned onto its own ``bins``-point grid over
    ``[min v, max v]``, convolved with the kernel and its derivative by real FFTs of length 2·bins (one call
    for all sets), interpolated back. Shapes: ``rows`` and ``scores`` [B, K, 1], ``bandwidth`` [B] -> φ [B, K, 1].
    ``repulsion`` weighs the repulsive term, as in :func:`batched_svgd_directions`.
    """
    B, K, d = rows.shape
    if d != 1:
        raise ValueError(f"the binned kernel needs 1-D particles (one action dim), got {d} dims; use the exact kernel")
    if not is_int(bins) or bins < 2:
        raise ValueError(f"bins must be an integer >= 2, got {bins!r}")
    like = {"dtype": rows.dtype, "device": rows.device}
    x = rows[..., 0]  # [B, K]
    low = x.amin(1, keepdim=True)
    spacing = ((x.amax(1, keepdim=True) - low) / (bins - 1)).clamp_min_(torch.finfo(rows.dtype).eps)  # [B, 1]
    position = (x - low) / spacing
    index = position.floor().clamp_(0, bins - 2)
    upper = (position - index).clamp_(0.0, 1.0)
    lower = 1.0 - upper
    flat = index.long() + torch.arange(B, device=rows.device).unsqueeze(1) * bins  # into [B * bins]
    values = torch.stack((scores[..., 0], torch.ones_like(x)), dim=-1)  # [B, K, 2]: score, mass
    grid = torch.zeros((B * bins, 2), **like)
    grid.index_add_(0, flat.reshape(-1), (values * lower.unsqueeze(-1)).reshape(-1, 2))
    grid.index_add_(0, flat.reshape(-1) + 1, (values * upper.unsqueeze(-1)).reshape(-1, 2))
    h = bandwidth.view(B, 1)
    offsets = torch.arange(-(bins - 1), bins, **like) * spacing  # [B, 2·bins − 1]
    kernel = (offsets.square() / h).clamp_(max=_MAX_EXPONENT).neg_().exp_()
    # [B, 2, 2·bins − 1]: k and (2/h) Δ k, the latter weighed by the repulsion
    both = torch.stack((kernel, (offsets * kernel).mul_(2.0 * repulsion / h)), dim=1)
    filters = torch.cat((both[..., bins - 1 :], both.new_zeros((B, 2, 1)), both[..., : bins - 1]), dim=-1)
    padded = torch.cat((grid.view(B, bins, 2).transpose(1, 2), grid.new_zeros((B, 2, bins))), dim=-1)
    spectra = torch.fft.rfft(torch.stack((filters, padded)), dim=-1)  # [2, B, 2, bins + 1]
    sums = torch.fft.irfft(spectra[0] * spectra[1], n=2 * bins)[..., :bins]  # [B, 2, bins]: k ⊛ s, k' ⊛ mass
    total = sums.sum(1).reshape(B * bins)  # driving + repulsive on each grid point
    at_particles = total[flat] * lower + total[flat + 1] * upper  # [B, K]
    return at_particles.div_(K).unsqueeze(-1)


# -- the planner --------------------------------------------------------------------------------------------
class PosteriorSOPPIPlanner(MPPIPlanner):
    """Posterior SOPPI (**an extension**, not the paper's algorithm): MPPI whose samples are moved by M SVGD
    iterations on the MPPI posterior of whole sequences before they are weighted (see the module docstring).
    See :class:`~soppi_gym.core.mppi.MPPIPlanner` for the API.

    Args:
        config: a :class:`PosteriorSOPPIConfig`.
        dynamics: the model used for the rollouts (and the final costs).
        cost: the task cost.
        gradient_model: the differentiable model ``∇_v S`` is taken through (adjoint method; default:
            ``dynamics``); for a simulator (MuJoCo) a
            :class:`~soppi_gym.core.gradients.FiniteDifferenceDynamics` or a learned surrogate (the agents'
            ``gradient_model="finite_difference"`` / ``"learned"``).
    """

    config: PosteriorSOPPIConfig
    config_class = PosteriorSOPPIConfig

    def __init__(
        self, config: PosteriorSOPPIConfig, dynamics: Dynamics, cost: Cost, gradient_model: Dynamics | None = None
    ) -> None:
        super().__init__(config, dynamics, cost, gradient_model)
        if self.uses_gradients and config.kernel == "binned" and self.nu != 1:
            raise ValueError(f"kernel='binned' needs one action dim, this model has nu={self.nu}; use kernel='exact'")
        if self.uses_gradients and not getattr(self.gradient_model, "differentiable", False):
            raise ValueError(
                "PosteriorSOPPIPlanner takes ∇_v S through gradient_model, which must be differentiable "
                "(gradient_model.differentiable is False); pass gradient_model= (FiniteDifferenceDynamics around "
                "the simulator or a learned model; the agents' gradient_model='finite_difference' or 'learned')"
            )
        self.step_scale = self.sigma.square() * config.svgd_step_size
        """The SVGD step per action dim [nu]: ``svgd_step_size · σ²``."""

    @classmethod
    def config_uses_gradients(cls, config: PlannerConfig) -> bool:
        """Posterior SOPPI takes gradients when it moves its samples: ``svgd_steps > 0`` and ``svgd_step_size > 0``."""
        return config.svgd_steps > 0 and config.svgd_step_size > 0

    def kernel_block(self, num_samples: int) -> int:
        """The timesteps B that share one exact [B, K, K] kernel: ``max(1, kernel_elements // K²)``, at most H."""
        return max(1, min(self.config.horizon, self.config.kernel_elements // num_samples**2))

    def buffer_elements(self) -> int:
        """MPPI's buffers, the moved copy, gradient and score of the samples, the adjoint pass's one-step Jacobians,
        the median heuristic's [H, m, m] distances and the kernel (exact: one [B, K, K] block and its exponent;
        binned: [H, bins] grids and spectra)."""
        cfg = self.config
        K, H, nx, nu = cfg.num_samples, cfg.horizon, self.nx, self.nu
        elements = super().buffer_elements()
        if not self.uses_gradients:
            return elements
        m = min(K, cfg.median_subsample)
        kernel = 2 * self.kernel_block(K) * K**2 if cfg.kernel == "exact" else 12 * H * cfg.kernel_bins
        return elements + 3 * K * H * nu + K * H * nx * (nx + nu + 2) + H * m * m * (nu + 1) + kernel

    # -- one control step ------------------------------------------------------------------------------------
    def plan(self, x0: Tensor, plan_state: PlanState) -> tuple[Tensor, PlanState]:
        """One control step from ``x0`` [nx]: ``(action [nu], new plan_state)``; MPPI's (bit for bit) when the
        planner takes no SVGD steps (``svgd_steps = 0`` or ``svgd_step_size = 0``).

        The diagnostics' ``samples`` are the moved samples, ``noise`` the original ε, ``costs`` and ``weights``
        those of the moved samples; extras ``"temperature"``, ``"ess"`` and ``"move"`` (0-d: the mean
        ``|Δ|`` over samples, timesteps and action dims, in action units).
        """
        if not self.uses_gradients:
            return super().plan(x0, plan_state)
        check_plan_state(plan_state, self)
        x0 = self._as_state(x0)
        cfg = self.config
        nominal = plan_state.nominal
        generator = self._copy_generator(plan_state.generator)
        with torch.no_grad():
            noise = sample_noise(generator, cfg.num_samples, cfg.horizon, self.sigma)  # ε ~ N(0, σ²)
            start = clamp_actions(nominal + noise, self.action_low, self.action_high)  # v⁰ = clamp(U + ε)
            moved = self.transport(x0, nominal, start, generator)  # M SVGD iterations on the posterior
            costs, moved, extras = self.evaluate(x0, moved, generator)  # S of the moved samples (one rollout)
            temperature = self.step_temperature(costs)
            displacement = moved - start  # Δ
            weights, new_plan, next_nominal = mppi_update(  # u* = U + Σ w (ε + Δ)  ("noise")  or  Σ w v
                nominal, noise + displacement, moved, costs, temperature, cfg.update, self.action_low,
                self.action_high,
            )
            action = new_plan[0].clone()
            extras = {**extras, **self.weight_extras(temperature, weights), "move": displacement.abs().mean()}
        diagnostics = PlanDiagnostics(samples=moved, noise=noise, costs=costs, weights=weights, plan=new_plan,
                                      extras=extras)
        return action, self._new_state(next_nominal, generator, plan_state.step + 1, diagnostics)

    def transport(
        self, x0: Tensor, nominal: Tensor, samples: Tensor, generator: torch.Generator | None = None
    ) -> Tensor:
        """The samples [K, H, nu] after M SVGD iterations (:meth:`svgd_iteration`) towards the posterior around
        ``nominal`` U [H, nu], from ``x0`` [nx]. ``generator`` draws the gradient noise (None: torch's global one)."""
        K = samples.shape[0]
        workspace = None
        if self.config.kernel == "exact":
            block = self.kernel_block(K)
            workspace = torch.empty((block, K, K), dtype=samples.dtype, device=samples.device)
        for _ in range(self.config.svgd_steps):
            samples = self.svgd_iteration(x0, nominal, samples, generator, workspace)
        return samples

    def cost_gradient(self, x0: Tensor, samples: Tensor) -> tuple[Tensor, Tensor]:
        """``(S [K], ∇_v S [K, H, nu])`` of the sequences ``samples`` [K, H, nu] from ``x0`` [nx]: one graph-free
        rollout and one adjoint pass through ``gradient_model``
        (:func:`~soppi_gym.core.gradients.sequence_cost_gradient`; straight-through action bounds, non-finite
        gradients as 0)."""
        return sequence_cost_gradient(self.gradient_model, self.cost, x0, samples, self.action_low, self.action_high)

    def score(self, samples: Tensor, nominal: Tensor, costs: Tensor, gradient: Tensor) -> Tensor:
        """The posterior's score ``-(1/λ) ∇_v S - (v - U)/σ²`` [K, H, nu], with λ the step's temperature of
        ``costs`` (:meth:`~soppi_gym.core.planner.Planner.step_temperature`: fixed, or adaptive from these
        costs). Shapes: ``samples`` and ``gradient`` [K, H, nu], ``nominal`` [H, nu], ``costs`` [K]."""
        temperature = self.step_temperature(costs)
        return (samples - nominal).div_(self.sigma.square()).neg_().sub_(gradient / temperature)

    def svgd_iteration(
        self,
        x0: Tensor,
        nominal: Tensor,
        samples: Tensor,
        generator: torch.Generator | None = None,
        workspace: Tensor | None = None,
    ) -> Tensor:
        """One SVGD iteration of all K sequences, every timestep at once: the score (:meth:`cost_gradient`,
        :meth:`score`), the per-timestep RBF kernels' directions φ [H, K, nu], ``v ← clamp(v + ε σ² φ)`` (an
        overflowed entry keeps its old action). ``workspace``: a [B, K, K] buffer of the exact kernel (B =
        :meth:`kernel_block`). Shapes: ``samples`` [K, H, nu] -> [K, H, nu]."""
        cfg = self.config
        costs, gradient = self.cost_gradient(x0, samples)
        noise = gradient_noise(cfg.gradient_noise_std, gradient, generator)
        if noise is not None:
            gradient = gradient + noise
        score = self.score(samples, nominal, costs, gradient)
        rows = samples.transpose(0, 1).contiguous()  # [H, K, nu]: the particles of each timestep
        score_rows = score.transpose(0, 1).contiguous()
        H, K = rows.shape[:2]
        if cfg.bandwidth is not None:
            bandwidth = torch.full((H,), float(cfg.bandwidth), dtype=rows.dtype, device=rows.device)
        else:
            bandwidth = batched_median_bandwidth(rows, cfg.median_subsample)
        if cfg.kernel == "binned":
            phi = batched_binned_svgd_directions(rows, score_rows, bandwidth, cfg.kernel_bins, cfg.repulsion)
        else:
            block = workspace.shape[0] if workspace is not None else self.kernel_block(K)
            phi = torch.cat([
                batched_svgd_directions(rows[t : t + block], score_rows[t : t + block], bandwidth[t : t + block],
                                        None if workspace is None else workspace[: min(block, H - t)],
                                        cfg.repulsion)
                for t in range(0, H, block)  # blocks of timesteps, each one batched program
            ])
        proposed = torch.addcmul(samples, phi.transpose(0, 1), self.step_scale)  # v + ε σ² φ
        return clamp_or_keep(proposed, samples, self.action_low, self.action_high)
