"""SOPPI (the paper's Algorithm 1): MPPI whose samples are refined by SVGD, one timestep at a time.

While the K samples are rolled out, the actions of each timestep t are moved by M SVGD steps before
the step is taken:

    for i in 1..M:
        g_k   = ∇_v L(f(x_t^k, v), v) at v = v_t^k        (one autograd pass for all K; x_t^k constant)
        φ(v)  = (1/K) Σ_j [k(v_j, v) (-α g_j) + ∇_{v_j} k(v_j, v)]        (Eq. 6, RBF kernel Eq. 8)
        v_t  ← clamp(v_t + ε φ(v_t))
    x_{t+1} = f(x_t, v_t)

The kernel is over the K particles' actions at that timestep only. Costs, weights, the update and the
shift are MPPI's (:mod:`soppi_gym.core.mppi`). With ``svgd_step_size = 0`` (or ``svgd_steps = 0``) SOPPI
reproduces MPPI exactly for the same seed. ``config.update`` chooses between ``u* = U + Σ w ε`` (the original
noise: the SVGD moves then only decide the weights) and ``u* = Σ w v`` (the moved samples). ``compile=True``
runs this rollout as compiled code (:class:`soppi_gym.core.compiled.CompiledSOPPI`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import torch
from torch import Tensor

from soppi_gym.core.checks import check_number, check_positive_int, check_svgd_fields
from soppi_gym.core.compiled import CompiledSOPPI
from soppi_gym.core.gradients import AutogradGradient, gradient_noise
from soppi_gym.core.kernels import binned_svgd_direction, median_bandwidth, svgd_direction
from soppi_gym.core.mppi import MPPIConfig, MPPIPlanner
from soppi_gym.core.sampling import clamp_or_keep
from soppi_gym.core.types import Cost, Dynamics, GradientSource, PlannerConfig

__all__ = ["SOPPIConfig", "SOPPIPlanner"]

Refine = Callable[[Tensor, Tensor, int, "Tensor | None", "Tensor | None"], tuple[Tensor, Tensor, Tensor]]
"""The signature of :meth:`SOPPIPlanner.refine` (``x, v, t, noise, workspace``), or its compiled copy."""


@dataclass(frozen=True)
class SOPPIConfig(MPPIConfig):
    """Hyperparameters of SOPPI: MPPI plus per-timestep SVGD on the sampled actions (Algorithm 1)."""

    svgd_steps: int = 1
    """M, the number of SVGD updates of the K actions at each timestep of the rollout (0 to
    :data:`MAX_ITERATIONS`)."""
    svgd_step_size: float = 0.5
    """ε of the SVGD update ``v ← v + ε φ(v)`` (in action units: a step moves actions by ~ε·|φ|)."""
    likelihood_scale: float = 1.0
    """α of the likelihood ``exp(-α L)``: the SVGD score is ``-α ∇_v L(f(x_t, v), v)``."""
    bandwidth: float | None = None
    """h of the RBF kernel ``k(v, v') = exp(-‖v - v'‖² / h)`` (the paper's 2σ_k²). None: the median
    heuristic ``h = median(‖v_i - v_j‖²) / log(K + 1)`` per timestep and SVGD step (the median estimated
    on ``median_subsample`` particles)."""
    median_subsample: int = 128
    """Pairwise distances of this many particles give the median heuristic (exact when >= K); a full
    K² median at every timestep would cost more than the kernel itself."""
    gradient_noise_std: float = 0.0
    """Standard deviation of Gaussian noise added to every cost gradient the planner computes (the
    paper's noisy-gradient trials), drawn from the plan's own generator. 0: exact gradients."""
    kernel: Literal["exact", "binned"] = "exact"
    """How the SVGD direction is computed: ``"exact"`` (the dense K×K kernel) or ``"binned"`` (1-D actions
    only: linear binning onto ``kernel_bins`` grid points, O(K + bins) memory, ~1e-3 relative error at
    512 bins; see :func:`soppi_gym.core.kernels.binned_svgd_direction`)."""
    kernel_bins: int = 512
    """Grid points of the binned kernel."""
    compile_timesteps: int = 4
    """With ``compile=True`` (and the default autograd gradient): timesteps per compiled program. Each call
    of compiled code pays a fixed cost of guards and wrappers, so consecutive timesteps share one; the
    compile time grows with it (4 was measured as the knee: ``results/benchmarks/``)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_svgd_fields(self)
        check_number("likelihood_scale", self.likelihood_scale, positive=False)
        check_positive_int("compile_timesteps", self.compile_timesteps)


class SOPPIPlanner(MPPIPlanner):
    """SOPPI: MPPI whose :meth:`rollout` moves each timestep's samples by SVGD. See :class:`MPPIPlanner`.

    Args:
        config: a :class:`SOPPIConfig`.
        dynamics: the model used for the rollout.
        cost: the task cost.
        gradient_source: the source of ``∇_v L(f(x, v), v)`` (a :class:`GradientSource`); default: autograd
            through ``gradient_model``.
        gradient_model: the differentiable model of the default gradient source (default: ``dynamics``).
    """

    config: SOPPIConfig
    config_class = SOPPIConfig

    def __init__(
        self,
        config: SOPPIConfig,
        dynamics: Dynamics,
        cost: Cost,
        gradient_source: GradientSource | None = None,
        gradient_model: Dynamics | None = None,
    ) -> None:
        super().__init__(config, dynamics, cost, gradient_model)
        if config.kernel == "binned" and self.nu != 1:
            raise ValueError(f"kernel='binned' needs one action dim, this model has nu={self.nu}; use kernel='exact'")
        if gradient_source is None and self.uses_gradients:
            gradient_source = AutogradGradient(self.gradient_model, cost, config.horizon)
        self.gradient_source = gradient_source
        # compile=True: SOPPI's own compiled rollout replaces MPPI's (eager when nothing is refined)
        self.compiled = CompiledSOPPI(self) if config.compile and self.uses_gradients else None

    @classmethod
    def config_uses_gradients(cls, config: PlannerConfig) -> bool:
        """SOPPI takes gradients when it refines: ``svgd_steps > 0`` and ``svgd_step_size > 0``."""
        return config.svgd_steps > 0 and config.svgd_step_size > 0

    def buffer_elements(self) -> int:
        """MPPI's buffers, the moved copy of the samples and, with the exact kernel, its K×K kernel and
        distances."""
        cfg = self.config
        kernel = 2 * cfg.num_samples**2 if self.uses_gradients and cfg.kernel == "exact" else 4 * cfg.kernel_bins
        return super().buffer_elements() + cfg.num_samples * cfg.horizon * self.nu + kernel

    def kernel_workspace(self, num_samples: int) -> Tensor | None:
        """The [K, K] buffer one rollout's exact kernels are written into (reused across its timesteps and SVGD
        steps: no fresh page faults per kernel); None for the binned kernel or without refinement."""
        if not self.uses_gradients or self.config.kernel != "exact":
            return None
        return torch.empty((num_samples, num_samples), dtype=self.dtype, device=self.device)

    # -- Algorithm 1 ---------------------------------------------------------------------------------------
    def rollout(
        self, x0: Tensor, samples: Tensor, generator: torch.Generator | None, refine: Refine | None = None
    ) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
        """Roll out with M SVGD steps per timestep (Algorithm 1). Returns ``(states [K, H, nx], moved actions
        [K, H, nu], extras)``, the extras SOPPI's ``"driving_step"`` and ``"repulsive_step"``
        (see :meth:`svgd_extras`). ``generator``: the step's, for the gradient noise; ``refine``: the SVGD
        update (default :meth:`refine`; the compiled execution passes its compiled copy)."""
        cfg = self.config
        K, H, _ = samples.shape
        refines = self.uses_gradients
        workspace = self.kernel_workspace(K)
        sums: list[Tensor] = []  # Σ_k |driving_k|, Σ_k |repulsive_k| of each SVGD step
        moved = samples.clone()
        states = torch.empty((K, H, self.nx), dtype=samples.dtype, device=samples.device)
        x = x0.expand(K, -1)
        for t in range(H):
            v = moved[:, t]
            if refines:
                for _ in range(cfg.svgd_steps):
                    v = self.svgd_step(x, v, t, generator, sums, workspace, refine)
                moved[:, t] = v
            x = self.dynamics.step(x, v)  # x_{t+1} = f(x_t, v_t)
            states[:, t] = x
        return states, moved, self.svgd_extras(sums)

    def svgd_step(
        self,
        x: Tensor,
        v: Tensor,
        t: int,
        generator: torch.Generator | None = None,
        sums: list[Tensor] | None = None,
        workspace: Tensor | None = None,
        refine: Refine | None = None,
    ) -> Tensor:
        """One SVGD update of the K actions of timestep t. Shapes: x [K, nx], v [K, nu] -> [K, nu].

        ``generator`` gives the gradient noise (None: torch's global one), ``sums`` (if given) receives the
        step's Σ_k |driving_k| and Σ_k |repulsive_k|, ``workspace`` is a [K, K] buffer for the exact kernel and
        ``refine`` the update to apply (default :meth:`refine`).
        """
        noise = gradient_noise(self.config.gradient_noise_std, v, generator)  # drawn outside compiled code
        moved, driving, repulsive = (refine or self.refine)(x, v, t, noise, workspace)
        if sums is not None:
            sums += [driving, repulsive]
        return moved

    def refine(
        self, x: Tensor, v: Tensor, t: int, noise: Tensor | None, workspace: Tensor | None = None,
        functional: bool = False,
    ) -> tuple[Tensor, Tensor, Tensor]:
        """The arithmetic of one SVGD update: ``(moved v [K, nu], Σ_k |driving_k|, Σ_k |repulsive_k|)``.

        Pure (the compiled execution runs this same code): the gradient noise ``noise`` [K, nu] (or None) is
        drawn by the caller; ``functional`` takes the gradient with ``torch.func.grad`` (compiled whole
        timesteps) instead of ``autograd.grad``.
        """
        cfg = self.config
        # a particle whose state blew up (inf/NaN gradient) gets no driving term, instead of spreading
        # NaN to every particle through the kernel sum; g = ∇_v L
        source = self.gradient_source
        gradient = source.functional(x, v, t) if functional else source(x, v, t)
        score = torch.nan_to_num(gradient, nan=0.0, posinf=0.0, neginf=0.0)
        if noise is not None:
            score = score + noise
        score = score * (-cfg.likelihood_scale)  # -α g
        bandwidth = cfg.bandwidth if cfg.bandwidth is not None else median_bandwidth(v, cfg.median_subsample)
        parts: dict[str, Tensor] = {}
        if cfg.kernel == "binned":
            phi = binned_svgd_direction(v, score, bandwidth, cfg.kernel_bins, parts)
        else:
            phi = svgd_direction(v, score, bandwidth, workspace, parts)  # φ (Eq. 6), RBF kernel (Eq. 8)
        # v ← clamp(v + ε φ); an overflow (inf - inf) keeps the old action
        moved = clamp_or_keep(torch.add(v, phi, alpha=cfg.svgd_step_size), v, self.action_low, self.action_high)
        return (moved, torch.linalg.vector_norm(parts["driving"], 1),  # Σ |driving| over particles
                torch.linalg.vector_norm(parts["repulsive"], 1))

    def svgd_extras(self, sums: list[Tensor]) -> dict[str, Tensor]:
        """The step's extras from the term sums of its SVGD steps (0-d tensors, or flattened per program):
        the mean absolute action change per SVGD step from the driving and the repulsive term (empty without
        SVGD steps)."""
        if not sums:
            return {}
        flat = torch.cat([term.reshape(-1) for term in sums]).view(-1, 2)  # [H * M, 2]
        mean = flat.mean(0) * (self.config.svgd_step_size / (self.config.num_samples * self.nu))
        return {"driving_step": mean[0], "repulsive_step": mean[1]}
