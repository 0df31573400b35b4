"""Stein MPC (Lambert, Fishman, Fox, Boots, Ramos, "Stein Variational Model Predictive Control", CoRL 2020).

N particles θ_i [H, nu], each the mean of a Gaussian N(θ_i, σ² I) over the *whole* control sequence,
approximate the posterior over control sequences ``p(θ | o) ∝ exp(-C(θ)/λ) p(θ)``. Each control step
runs L iterations of:

    samples   U_ij = clamp(θ_i + ε_ij),  ε_ij ~ N(0, σ² I),  j = 1..M  (M = K // N samples per particle)
    costs     C_ij = Σ_t L(x_{t+1}, U_ij,t) + φ(x_H)
    score     s_i = Σ_j softmax_j(-C_ij / λ) ε_ij / σ²  +  ∇ log p(θ_i)                 ("score" mode)
              s_i = -∇_θ C(θ_i) / λ  +  ∇ log p(θ_i)   (autograd through the dynamics)  ("autograd" mode)
    SVGD      φ_i = (1/N) Σ_j [k(θ_j, θ_i) s_j + ∇_{θ_j} k(θ_j, θ_i)]
              θ_i ← clamp(θ_i + ε φ_i)  ("sgd", score mode's default)  or an Adam step along φ
              with learning rate ε  ("adam", autograd mode's default; see soppi_gym.core.optim)

with the RBF kernel over whole flattened sequences, bandwidth ``median_{i<j} ‖θ_i − θ_j‖² / log(N + 1)``
(or fixed). The prior p is the Gaussian mixture ``(1/N) Σ_k N(μ_k, σ_p² I)`` centred on the particles
the step started from (the shifted particles of the previous step). The executed action is the first
action of the particle with the largest weight ``log w_i = logmeanexp_j(-C_ij / λ) + log p(θ_i)``
(in autograd mode ``-C(θ_i)/λ + log p(θ_i)``); then every particle shifts by one step (last action 0).

Choices the paper leaves open, made here (see the README): the score uses the unclamped noise ε, like
MPPI's ``update="noise"``; with ``step_size=None`` the score-mode step is ``N σ²``, so that a particle
far from the others (kernel ≈ identity) moves exactly as MPPI's update (per action dim); particle 0
starts at U = 0 and
the others are drawn from the prior, so ``N=1, L=1`` without prior (``prior_sigma=inf``) reproduces
MPPI exactly; autograd mode bounds actions with a straight-through clamp (forward clamped, gradient
passed through) so that clamping never zeroes gradients, its score is ``-∇C/λ``, and it iterates with
Adam at learning rate 0.05 (the paper's "learning rate 0.05 over 100 iterations", read as the public
SVMPC code's Adam; a plain step of 0.05 on ``∇C/λ`` barely moves the particles), ranking particles by
the cost of the sequences it returns. In the PlanDiagnostics of
autograd mode the "samples" are the N particles. With ``iterations > 1`` in score mode, a prior as
wide as the noise pulls each iteration back toward the step's start: raise ``prior_sigma`` with L.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from soppi_gym.core.checks import check_iterations, check_number, check_positive_int, is_real
from soppi_gym.core.gradients import add_gradient_noise, sequence_cost_gradient
from soppi_gym.core.kernels import median_bandwidth, svgd_direction
from soppi_gym.core.optim import AscentOptimizer
from soppi_gym.core.planner import Planner, check_plan_state
from soppi_gym.core.rollout import rollout_costs, rollout_states
from soppi_gym.core.sampling import clamp_actions, clamp_or_keep, sample_noise, shift_plan
from soppi_gym.core.types import BaselineConfig, Cost, Dynamics, PlanDiagnostics, PlannerConfig, PlanState
from soppi_gym.core.weighting import finite_costs

__all__ = ["SteinMPCConfig", "SteinMPCPlanner"]


@dataclass(frozen=True)
class SteinMPCConfig(BaselineConfig):
    """Hyperparameters of Stein MPC (Lambert et al. 2020). ``num_samples`` (K) is the total number of
    rollouts per iteration, shared by the particles (K // N each; the K mod N rest is unused), so budgets
    compare with MPPI's K. In ``"autograd"`` mode K is unused: the N particles are rolled out themselves."""

    num_particles: int = 4
    """N, the number of particles (Gaussians over whole control sequences)."""
    iterations: int | None = None
    """L, SVGD iterations per control step (1 to :data:`MAX_ITERATIONS`). None: 1 in ``"score"`` mode, 100 in
    ``"autograd"`` mode."""
    step_size: float | None = None
    """ε of ``θ ← θ + ε φ`` (or Adam's learning rate). None: ``N σ²`` in ``"score"`` mode (a lone particle
    moves as MPPI's update), 0.05 in ``"autograd"`` mode (the SOPPI paper's learning rate)."""
    prior_sigma: float | None = None
    """σ_p of each mixture component of the prior (and of the initial particles). None: ``noise_sigma``;
    ``math.inf``: no prior."""
    bandwidth: float | None = None
    """h of the RBF kernel over whole sequences. None: ``median_{i<j} ‖θ_i − θ_j‖² / log(N + 1)``."""
    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive_int("num_particles", self.num_particles)
        if self.iterations is not None:
            check_iterations("iterations", self.iterations, 1)
        if self.step_size is not None:
            check_number("step_size", self.step_size, positive=False)
        if self.prior_sigma is not None and not (is_real(self.prior_sigma) and self.prior_sigma > 0):
            raise ValueError(f"prior_sigma must be > 0 (math.inf for no prior) or None, got {self.prior_sigma!r}")
        if self.bandwidth is not None:
            check_number("bandwidth", self.bandwidth, positive=True)
        if self.num_samples < self.num_particles and self.grad_mode == "score":
            raise ValueError(
                f"num_samples must be >= num_particles in 'score' mode (each particle needs samples), "
                f"got {self.num_samples} < {self.num_particles}"
            )


class SteinMPCPlanner(Planner):
    """Stein MPC with the :class:`~soppi_gym.core.planner.Planner` interface.

    The plan state's ``nominal`` holds the N particles, shape [N, H, nu]: :meth:`warm_start` and
    :meth:`set_last_action` (the inherited ones) change every particle, :meth:`nominal_plan` is their mean.
    """

    config: SteinMPCConfig
    config_class = SteinMPCConfig

    def __init__(
        self, config: SteinMPCConfig, dynamics: Dynamics, cost: Cost, gradient_model: Dynamics | None = None
    ) -> None:
        super().__init__(config, dynamics, cost, gradient_model)
        self._require_differentiable()
        self.num_particles = config.num_particles
        self.samples_per_particle = max(1, config.num_samples // config.num_particles)
        sigma2 = float((self.sigma**2).mean())
        if config.step_size is not None:
            self.step_size = torch.full_like(self.sigma, config.step_size)
        elif config.grad_mode == "score":  # per action dim: the score divides by σ² per dim
            self.step_size = config.num_particles * self.sigma**2
        else:
            self.step_size = torch.full_like(self.sigma, 0.05)
        self.iterations = config.by_grad_mode(config.iterations, 1, 100)
        self.optimizer = config.by_grad_mode(config.optimizer, "sgd", "adam")
        prior = config.prior_sigma if config.prior_sigma is not None else math.sqrt(sigma2)
        self.prior_sigma = float(prior)

    @classmethod
    def config_uses_gradients(cls, config: PlannerConfig) -> bool:
        """Stein MPC takes gradients in ``grad_mode="autograd"``."""
        return config.grad_mode == "autograd"

    def buffer_elements(self) -> int:
        """The N·(K // N) samples' states, noise and samples (score mode) or the N particles' rollouts
        (autograd mode; its graph keeps a few copies), plus the particles' N×N kernel."""
        cfg = self.config
        N, H = cfg.num_particles, cfg.horizon
        rollouts = N * max(1, cfg.num_samples // N) if cfg.grad_mode == "score" else 4 * N
        return rollouts * H * (self.nx + 2 * self.nu + 1) + 4 * N * H * self.nu + 2 * N * N

    # -- plan state: the particles ----------------------------------------------------------------
    def plan_state_shapes(self) -> dict[str, tuple[int, ...]]:
        """The nominal holds the N particles: ``{"nominal": (N, H, nu)}``."""
        return {"nominal": (self.config.num_particles, self.config.horizon, self.nu)}

    def initial_state(self, seed: int | None = None) -> PlanState:
        """Particle 0 at U = 0, the others drawn from N(0, σ_p²) and clamped; generator seeded."""
        generator = self._seeded_generator(seed)
        return self._new_state(self._initial_particles(generator), generator)

    def reset(self, plan_state: PlanState) -> PlanState:
        """Fresh particles (drawn with a copy of the state's generator)."""
        generator = self._copy_generator(plan_state.generator)
        return self._new_state(self._initial_particles(generator), generator)

    def nominal_plan(self, plan_state: PlanState) -> Tensor:
        """The particles' mean [H, nu]."""
        return plan_state.nominal.mean(0)

    def _initial_particles(self, generator: torch.Generator) -> Tensor:
        N, H = self.num_particles, self.config.horizon
        spread = self.prior_sigma if math.isfinite(self.prior_sigma) else float(self.sigma.mean())
        others = torch.randn((N - 1, H, self.nu), generator=generator, dtype=self.dtype, device=self.device)
        zero = torch.zeros((1, H, self.nu), dtype=self.dtype, device=self.device)
        particles = torch.cat((zero, others.mul_(spread)))  # with N = 1 the generator is not advanced
        return clamp_actions(particles, self.action_low, self.action_high)

    # -- one control step -------------------------------------------------------------------------
    def plan(self, x0: Tensor, plan_state: PlanState) -> tuple[Tensor, PlanState]:
        """One control step. Returns ``(action [nu], plan_state)`` with the shifted particles."""
        check_plan_state(plan_state, self)
        x0 = self._as_state(x0)
        generator = self._copy_generator(plan_state.generator)
        centres = plan_state.nominal  # the prior's mixture centres: the particles the step starts from
        particles = centres.clone()
        N, H, nu = particles.shape
        optimizer = AscentOptimizer(self.optimizer, self.step_size)
        with torch.no_grad():
            for _ in range(self.iterations):
                if self.config.grad_mode == "score":
                    score, log_likelihood, record = self._sampled_score(x0, particles, generator)
                else:
                    score, log_likelihood, record = self._autograd_score(x0, particles, generator)
                score = score + self._prior_score(particles, centres)
                bandwidth = self.config.bandwidth if self.config.bandwidth is not None else median_bandwidth(
                    particles.reshape(N, -1), subsample=N
                )
                phi = svgd_direction(particles.reshape(N, -1), score.reshape(N, -1), bandwidth).view(N, H, nu)
                particles = clamp_or_keep(optimizer.step(particles, phi), particles, self.action_low, self.action_high)
            if self.config.grad_mode == "autograd":  # rank (and report) the particles actually returned
                raw = rollout_costs(self.cost, rollout_states(self.dynamics, x0, particles), particles, x0)
                final_costs = finite_costs(raw)  # particles are within the bounds
                temperature = self.gradient_temperature(raw)  # λ from the finite costs only
                log_likelihood = (final_costs - final_costs.min()).div_(-temperature)
                record = (particles, torch.zeros_like(particles), final_costs, None, temperature)
            log_weights = log_likelihood + self._log_prior(particles, centres)
            particle_weights = torch.softmax(torch.nan_to_num(log_weights, nan=-math.inf), dim=0)
            if not torch.isfinite(particle_weights).all():  # every weight -inf: uniform
                particle_weights = torch.full_like(particle_weights, 1.0 / N)
            best = torch.argmax(particle_weights)
            plan = particles[best]
            action = plan[0].clone()
            shifted = clamp_actions(shift_plan(particles), self.action_low, self.action_high)  # every particle
        samples, noise, costs, sample_weights, temperature = record
        weights = particle_weights if sample_weights is None else (sample_weights * particle_weights[:, None])
        diagnostics = PlanDiagnostics(
            samples=samples, noise=noise, costs=costs, weights=weights.reshape(-1), plan=plan,
            extras={"particles": particles, "particle_weights": particle_weights,
                    **self.weight_extras(temperature, weights.reshape(-1))},
        )
        return action, self._new_state(shifted, generator, plan_state.step + 1, diagnostics)

    def _sampled_score(self, x0: Tensor, particles: Tensor, generator: torch.Generator):
        """The sample-based score Σ_j softmax_j(-C_ij/λ) ε_ij / σ² and logmeanexp_j(-C_ij/λ)."""
        N, H, nu = particles.shape
        M = self.samples_per_particle
        noise = sample_noise(generator, N * M, H, self.sigma).view(N, M, H, nu)
        samples = clamp_actions(particles[:, None] + noise, self.action_low, self.action_high)
        flat = samples.reshape(N * M, H, nu)
        costs = finite_costs(rollout_costs(self.cost, rollout_states(self.dynamics, x0, flat), flat, x0)).view(N, M)
        # per-particle min-shift for its softmax (a particle whose samples all overflow would give NaN
        # with a global shift); the global shift for the log-likelihood that ranks the particles
        temperature = self.step_temperature(costs)  # fixed, or adaptive over all N·M costs
        weights = torch.softmax((costs - costs.min(1, keepdim=True).values).div_(-temperature), dim=1)
        scaled = (costs - costs.min()).div_(-temperature)
        score = torch.einsum("nm,nmhu->nhu", weights, noise) / self.sigma**2
        log_likelihood = torch.logsumexp(scaled, dim=1) - math.log(M)
        record = (flat, noise.reshape(N * M, H, nu), costs.reshape(-1), weights, temperature)
        return score, log_likelihood, record

    def _autograd_score(self, x0: Tensor, particles: Tensor, generator: torch.Generator):
        """``-∇_θ C(θ_i)/λ`` by autograd through the whole horizon, with a straight-through clamp."""
        costs, grad = sequence_cost_gradient(self.gradient_model, self.cost, x0, particles, self.action_low,
                                             self.action_high)
        temperature = self.gradient_temperature(costs)  # fixed, or the finite costs' own scale
        costs = finite_costs(costs)
        score = add_gradient_noise(grad, self.config.gradient_noise_std, generator).div_(-temperature)
        log_likelihood = (costs - costs.min()).div_(-temperature)  # ranks the N particles
        return score, log_likelihood, (particles, torch.zeros_like(particles), costs, None, temperature)

    def _prior_terms(self, particles: Tensor, centres: Tensor) -> tuple[Tensor, Tensor]:
        # squared distances [N, N] between particles i and mixture centres k, over whole sequences
        diff = centres.reshape(1, centres.shape[0], -1) - particles.reshape(particles.shape[0], 1, -1)
        return diff, diff.square().sum(-1).div_(-2.0 * self.prior_sigma**2)

    def _prior_score(self, particles: Tensor, centres: Tensor) -> Tensor:
        """∇ log p(θ_i) of the Gaussian mixture prior (zero without prior, ``prior_sigma = inf``)."""
        if not math.isfinite(self.prior_sigma):
            return torch.zeros_like(particles)
        diff, exponent = self._prior_terms(particles, centres)
        responsibilities = torch.softmax(exponent, dim=1)  # [N, N]
        grad = torch.einsum("nk,nkd->nd", responsibilities, diff) / self.prior_sigma**2
        return grad.view_as(particles)

    def _log_prior(self, particles: Tensor, centres: Tensor) -> Tensor:
        if not math.isfinite(self.prior_sigma):
            return torch.zeros(particles.shape[0], dtype=particles.dtype, device=particles.device)
        _, exponent = self._prior_terms(particles, centres)
        return torch.logsumexp(exponent, dim=1)
