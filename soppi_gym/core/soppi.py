"""SOPPI (the paper's Algorithm 1): MPPI whose samples are refined by SVGD, one timestep at a time.

While the K samples are rolled out, the actions of each timestep t are moved by M SVGD steps before
the step is taken:

    for i in 1..M:
        g_k   = ∇_v L(f(x_t^k, v), v) at v = v_t^k        (one autograd pass for all K; x_t^k constant)
        φ(v)  = (1/K) Σ_j [k(v_j, v) (-α g_j) + ∇_{v_j} k(v_j, v)]        (Eq. 6, RBF kernel Eq. 8)
        v_t  ← clamp(v_t + ε φ(v_t))
    x_{t+1} = f(x_t, v_t)

The kernel is over the K particles' actions at that timestep only. Costs, weights, the update and the
shift are MPPI's. With ``svgd_step_size = 0`` (or ``svgd_steps = 0``) SOPPI reproduces MPPI exactly
for the same seed. ``config.update`` chooses between ``u* = U + Σ w ε`` (the original noise: the SVGD
moves then only decide the weights) and ``u* = Σ w v`` (the moved samples).
"""

from __future__ import annotations

import logging
import time
import warnings

import torch
from torch import Tensor

from soppi_gym.core.gradients import AutogradGradient
from soppi_gym.core.kernels import binned_svgd_direction, median_bandwidth, svgd_direction
from soppi_gym.core.planner import SamplingPlanner
from soppi_gym.core.sampling import clamp_actions
from soppi_gym.core.types import Cost, Dynamics, GradientSource, SOPPIConfig

__all__ = ["SOPPIPlanner"]


class SOPPIPlanner(SamplingPlanner):
    """SOPPI. See :class:`~soppi_gym.core.planner.SamplingPlanner` for the planning API.

    Args:
        config: a :class:`SOPPIConfig`.
        dynamics: the model used for the rollout.
        cost: the task cost.
        gradient: source of ``∇_v L(f(x, v), v)``; default: autograd through ``gradient_model``.
        gradient_model: the differentiable model of the default gradient source (default: ``dynamics``).
    """

    config: SOPPIConfig
    config_class = SOPPIConfig

    def __init__(
        self,
        config: SOPPIConfig,
        dynamics: Dynamics,
        cost: Cost,
        gradient: GradientSource | None = None,
        gradient_model: Dynamics | None = None,
    ) -> None:
        super().__init__(config, dynamics, cost, gradient_model)
        if config.kernel == "binned" and self.nu != 1:
            raise ValueError(f"kernel='binned' needs one action dim, this model has nu={self.nu}; use kernel='exact'")
        self._refines = config.svgd_steps > 0 and config.svgd_step_size > 0
        if gradient is None and self._refines:
            gradient = AutogradGradient(self.gradient_model, cost, config.horizon)
        self.gradient = gradient
        self._workspace: Tensor | None = None  # the K×K kernel buffer, reused across timesteps
        self._term_sums: list[Tensor] = []  # Σ_k |driving_k|, Σ_k |repulsive_k| of each SVGD step
        self.compile_seconds: dict[tuple[int, ...], float] = {}
        self._refine_compiled = None
        self._timestep_compiled = None
        if config.compile and self._refines:
            # dynamo keeps its compiled graphs per code object and gives up (runs eager) after
            # recompile_limit (8) variants; every SOPPI planner and shape adds a few, so allow more
            dynamo_config = torch._dynamo.config
            dynamo_config.recompile_limit = max(dynamo_config.recompile_limit, 64)
            self._refine_compiled = torch.compile(self._refine)
            # inductor's C++ wrapper: the generated program's buffer and extern-call bookkeeping runs in C++,
            # not Python (~50 µs less per call on the cart-pole; it compiles longer)
            self._timestep_compiled = torch.compile(self._timestep, options={"cpp_wrapper": True})
        # compiled with the default autograd source: torch.func.grad, so whole timesteps (M SVGD steps
        # and the dynamics step) are one program
        self._functional_gradient = self._refine_compiled is not None and isinstance(gradient, AutogradGradient)

    def buffer_elements(self) -> int:
        """MPPI's buffers, the moved copy of the samples and, with the exact kernel, its K×K kernel and
        distances."""
        cfg = self.config
        refines = cfg.svgd_steps > 0 and cfg.svgd_step_size > 0
        kernel = 2 * cfg.num_samples**2 if refines and cfg.kernel == "exact" else 4 * cfg.kernel_bins
        return super().buffer_elements() + cfg.num_samples * cfg.horizon * self.nu + kernel

    def rollout(self, x0: Tensor, samples: Tensor) -> tuple[Tensor, Tensor]:
        """Roll out with per-timestep SVGD. Returns ``(states [K, H, nx], moved actions [K, H, nu])``.

        With ``compile=True`` the rollout runs as ``torch.compile``d code. With the default autograd
        gradient (taken with ``torch.func.grad``) each ``config.compile_timesteps`` consecutive timesteps
        are one program: per timestep the M SVGD steps (gradient, bandwidth, kernel, update) and the
        dynamics step, with the noise drawn outside in the eager order. For other gradient sources and
        for models that step outside torch (MuJoCo's finite differences, learned-model surrogates) the
        SVGD step is compiled with a graph break at the gradient, and the dynamics step runs eager. The first rollout
        of a sample shape (K, H, nu) compiles (a few graphs: the timestep index becomes dynamic after its
        first change) and its seconds are kept in ``compile_seconds``.
        """
        shape = tuple(samples.shape)
        if self._refine_compiled is not None and shape not in self.compile_seconds:
            if self._functional_gradient:
                x, v = x0.expand(shape[0], -1), samples[:, 0]
                self.gradient.warm_up(x, v)
                try:  # a model that steps outside torch (MuJoCo's finite differences) cannot run under
                    self.gradient.functional(x, v, 0)  # torch.func.grad: take its gradient with autograd.grad
                except (RuntimeError, NotImplementedError, TypeError):
                    self._functional_gradient = False
            start = time.perf_counter()
            # while compiling, inductor says that it leaves the binned kernel's complex FFT to aten (a warning)
            # and that the C++ wrapper calls some aten ops through its proxy executor (a log line per op and
            # program): both as intended, so both are kept quiet here
            inductor_log = logging.getLogger("torch._inductor.ir")
            level = inductor_log.level
            inductor_log.setLevel(logging.ERROR)
            try:
                with warnings.catch_warnings():
                    warnings.filterwarnings("ignore", message="Torchinductor does not support .*complex")
                    result = self._rollout(x0, samples)
            finally:
                inductor_log.setLevel(level)
            self.compile_seconds[shape] = time.perf_counter() - start
            return result
        return self._rollout(x0, samples)

    def _rollout(self, x0: Tensor, samples: Tensor) -> tuple[Tensor, Tensor]:
        cfg = self.config
        K, H, _ = samples.shape
        self._term_sums = []
        moved = samples.clone()
        states = torch.empty((K, H, self.nx), dtype=samples.dtype, device=samples.device)
        x = x0.expand(K, -1)
        if self._timestep_compiled is not None and self._functional_gradient:
            chunk = cfg.compile_timesteps
            for start in range(0, H, chunk):
                stop = min(start + chunk, H)
                # each SVGD step's noise is drawn here, in the eager path's order, from the plan's generator
                noises = [self._gradient_noise(moved[:, 0], self._step_generator)
                          for _ in range((stop - start) * cfg.svgd_steps)]
                x, moved[:, start:stop], states[:, start:stop], sums = self._timestep_compiled(
                    x, moved[:, start:stop], start, noises)
                self._term_sums.append(sums)
            return states, moved
        for t in range(H):
            v = moved[:, t]
            if self._refines:
                for _ in range(cfg.svgd_steps):
                    v = self.svgd_step(x, v, t)
                moved[:, t] = v
            x = self.dynamics.step(x, v)
            states[:, t] = x
        return states, moved

    def _timestep(
        self, x: Tensor, actions: Tensor, start: int, noises: list[Tensor | None]
    ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        # the compiled program of timesteps start .. start + C - 1 (actions [K, C, nu]): for each, M SVGD
        # steps, then the dynamics step; returns (x after the last, moved actions [K, C, nu], states
        # [K, C, nx], [Σ|driving|, Σ|repulsive|] of each SVGD step, flattened)
        sums, moved, states = [], [], []
        noise_of = iter(noises)
        for offset in range(actions.shape[1]):
            v = actions[:, offset]
            for _ in range(self.config.svgd_steps):
                v, driving, repulsive = self._refine(x, v, start + offset, next(noise_of))
                sums += [driving, repulsive]
            x = self.dynamics.step(x, v)
            moved.append(v)
            states.append(x)
        return x, torch.stack(moved, dim=1), torch.stack(states, dim=1), torch.stack(sums)

    def pop_extras(self) -> dict[str, Tensor]:
        """Mean absolute action change per SVGD step from the driving and the repulsive term."""
        if not self._term_sums:
            return {}
        sums = torch.cat([term.reshape(-1) for term in self._term_sums]).view(-1, 2)  # [H * M, 2]
        mean = sums.mean(0) * (self.config.svgd_step_size / (self.config.num_samples * self.nu))
        self._term_sums = []
        return {"driving_step": mean[0], "repulsive_step": mean[1]}

    def svgd_step(self, x: Tensor, v: Tensor, t: int) -> Tensor:
        """One SVGD update of the K actions of timestep t. Shapes: x [K, nx], v [K, nu] -> [K, nu]."""
        noise = self._gradient_noise(v, self._step_generator)  # drawn outside compiled code, from the plan's generator
        refine = self._refine_compiled if self._refine_compiled is not None else self._refine
        moved, driving, repulsive = refine(x, v, t, noise)
        self._term_sums.append(driving)
        self._term_sums.append(repulsive)
        return moved

    def _refine(self, x: Tensor, v: Tensor, t: int, noise: Tensor | None) -> tuple[Tensor, Tensor, Tensor]:
        # the update and Σ_k |driving_k|, Σ_k |repulsive_k| (pure: the compiled path runs this same code)
        cfg = self.config
        # a particle whose state blew up (inf/NaN gradient) gets no driving term, instead of spreading
        # NaN to every particle through the kernel sum
        gradient = self.gradient.functional(x, v, t) if self._functional_gradient else self.gradient(x, v, t)
        score = torch.nan_to_num(gradient, nan=0.0, posinf=0.0, neginf=0.0)
        if noise is not None:
            score = score + noise
        score = score * (-cfg.likelihood_scale)
        bandwidth = cfg.bandwidth if cfg.bandwidth is not None else median_bandwidth(v, cfg.median_subsample)
        parts: dict[str, Tensor] = {}
        if cfg.kernel == "binned":
            phi = binned_svgd_direction(v, score, bandwidth, cfg.kernel_bins, parts)
        else:
            if self._workspace is None or self._workspace.shape[0] != v.shape[0]:
                self._workspace = torch.empty((v.shape[0], v.shape[0]), dtype=v.dtype, device=v.device)
            phi = svgd_direction(v, score, bandwidth, self._workspace, parts)
        moved = clamp_actions(torch.add(v, phi, alpha=cfg.svgd_step_size), self.action_low, self.action_high)
        moved = torch.where(torch.isfinite(moved), moved, v)  # overflow (inf - inf) keeps the old action
        return (moved, torch.linalg.vector_norm(parts["driving"], 1),  # Σ |driving| over particles
                torch.linalg.vector_norm(parts["repulsive"], 1))
