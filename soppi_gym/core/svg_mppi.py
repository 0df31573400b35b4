"""SVG-MPPI (Honda, Akai, Suzuki, "Stein Variational Guided Model Predictive Path Integral Control",
ICRA 2024).

One guide particle g [H, nu], kept (and shifted) across control steps, seeks a mode of the optimal
distribution; MPPI then samples around the previous solution with a covariance fitted to the guide's
path. Each control step:

    guide     for l = 1..L:  g ← clamp(g + η s(g))      ("SVGD" with one particle: no kernel, no repulsion;
                             autograd mode: an Adam step along s with learning rate η instead)
              s(g) = Σ_j softmax_j(-C_j / λ) ε_j / σ_g²,  ε_j ~ N(0, σ_g²)   (sampled score, "score" mode)
              s(g) = -∇_g C(g) / λ                       (autograd through the dynamics, "autograd" mode)
    nominal   μ = the lowest-cost iterate g_l (l = 0..L)
    sigma     σ_t = clamp(sqrt(Σ_l ω_l (g_l,t − ḡ_t)²), lo σ, hi σ) with ω = softmax(-(C(g_l) − min)/λ)
    MPPI      ε_k ~ N(0, diag σ_t²), v_k = clamp(U + ε_k),
              S_k = C(v_k) + λ (1 − α) Σ_t (U_t − μ_t) ε_k,t / σ_t²     (the nominal as a prior term)
              w = softmax(-(S − min S)/λ), u* by ``config.update`` (as MPPI), execute u*_0
    shift     U ← [u*_{1:H}, 0],  g ← [g_{1:H}, 0]

Choices the paper leaves open, made here (see the README): the guide shifts with the plan (a fixed,
unshifted guide would describe an ever staler horizon); the guide's own cost is evaluated as sample 0
of each iteration (zero noise), plus one rollout for the final guide; the nominal is the lowest-cost
of all iterates, the start included (the reference code takes the final guide); the fitted σ_t is a
cost-weighted standard deviation of the iterates with the planner's λ (the reference code has a
separate fitting temperature); the guide's gradient samples are not pulled toward the previous
solution; in autograd mode the score is ``-∇C/λ`` and the guide iterates with Adam at learning rate
0.05 (the SOPPI paper's setting, read as in :mod:`soppi_gym.core.optim`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from soppi_gym.core.checks import check_iterations, check_number, check_positive_int, check_update, is_real
from soppi_gym.core.gradients import add_gradient_noise, sequence_cost_gradient
from soppi_gym.core.optim import AscentOptimizer
from soppi_gym.core.planner import Planner, check_plan_state
from soppi_gym.core.rollout import rollout_costs, rollout_states
from soppi_gym.core.sampling import clamp_actions, clamp_or_keep, sample_noise, shift_plan
from soppi_gym.core.types import (
    BaselineConfig,
    Cost,
    Dynamics,
    PlanDiagnostics,
    PlannerConfig,
    PlanState,
    UpdateRule,
)
from soppi_gym.core.weighting import finite_costs, mppi_update, mppi_weights

__all__ = ["SVGMPPIConfig", "SVGMPPIPlanner"]


@dataclass(frozen=True)
class SVGMPPIConfig(BaselineConfig):
    """Hyperparameters of SVG-MPPI (Honda, Akai, Suzuki, ICRA 2024). ``num_samples`` (K) is the final
    MPPI step's sample count; the guide's iterations add ``guide_samples`` rollouts each."""

    update: UpdateRule = "noise"
    """The final MPPI step's update rule, as MPPI's (:class:`~soppi_gym.core.mppi.MPPIConfig`): ``"noise"``
    (``u* = U + Σ w ε``) or ``"samples"`` (``u* = Σ w v``). See :data:`UpdateRule`."""
    guide_samples: int = 100
    """Samples around the guide per iteration, to estimate its gradient (``"score"`` mode)."""
    guide_iterations: int | None = None
    """L, guide updates per control step (1 to :data:`MAX_ITERATIONS`). None: 10 (``"score"``) or 100
    (``"autograd"``)."""
    guide_step_size: float | None = None
    """η of ``g ← g + η s`` (or Adam's learning rate). None: ``σ_g² / 2`` (``"score"``: a damped MPPI step)
    or 0.05 (``"autograd"``)."""
    guide_noise_sigma: float | None = None
    """σ_g of the guide's gradient samples. None: ``noise_sigma``."""
    sigma_range: tuple[float, float] = (1.0, 3.0)
    """The fitted per-timestep sampling std is clamped to ``[lo·σ, hi·σ]``. The fit almost never decides
    (the cost-weighted std of ~L nearly equal iterates is tiny), so ``lo`` is in effect the sampling std.
    Default ``lo = 1``: never narrower than MPPI's σ. The reference code's ratio (0.3, its steering
    task's min/default covariance) made the autograd mode drift the cart-pole's cart by 1.5–2.6 m."""
    prior_weight: float = 0.1
    """α of the prior term ``λ (1 − α) Σ_t (U_t − μ_t) ε_t / σ_t²`` pulling the MPPI step toward the nominal."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_update(self.update)
        check_positive_int("guide_samples", self.guide_samples)
        if self.guide_iterations is not None:
            check_iterations("guide_iterations", self.guide_iterations, 1)
        if self.guide_step_size is not None:
            check_number("guide_step_size", self.guide_step_size, positive=False)
        if self.guide_noise_sigma is not None:
            check_number("guide_noise_sigma", self.guide_noise_sigma, positive=True)
        try:
            low_high = tuple(self.sigma_range)
        except TypeError:
            low_high = ()
        numeric = all(is_real(v) and math.isfinite(v) for v in low_high)
        if len(low_high) != 2 or not numeric or not 0 < low_high[0] <= low_high[1]:
            raise ValueError(f"sigma_range must be (lo, hi) with 0 < lo <= hi, got {self.sigma_range!r}")
        check_number("prior_weight", self.prior_weight, positive=False)
        if self.prior_weight > 1:
            raise ValueError(f"prior_weight must be in [0, 1], got {self.prior_weight!r}")


class SVGMPPIPlanner(Planner):
    """SVG-MPPI with the :class:`~soppi_gym.core.planner.Planner` interface; the guide travels in
    ``plan_state.carry["guide"]``."""

    config: SVGMPPIConfig
    config_class = SVGMPPIConfig

    def __init__(
        self, config: SVGMPPIConfig, dynamics: Dynamics, cost: Cost, gradient_model: Dynamics | None = None
    ) -> None:
        super().__init__(config, dynamics, cost, gradient_model)
        self._require_differentiable()
        guide_sigma = config.guide_noise_sigma
        self.guide_sigma = self.sigma.clone() if guide_sigma is None else torch.full_like(self.sigma, guide_sigma)
        if config.guide_step_size is not None:
            self.guide_step = torch.full_like(self.sigma, config.guide_step_size)
        elif config.grad_mode == "score":  # per action dim, as the score divides by σ_g² per dim
            self.guide_step = 0.5 * self.guide_sigma**2
        else:
            self.guide_step = torch.full_like(self.sigma, 0.05)
        self.iterations = config.by_grad_mode(config.guide_iterations, 10, 100)
        self.optimizer = config.by_grad_mode(config.optimizer, "sgd", "adam")

    @classmethod
    def config_uses_gradients(cls, config: PlannerConfig) -> bool:
        """SVG-MPPI takes gradients in ``grad_mode="autograd"``."""
        return config.grad_mode == "autograd"

    def buffer_elements(self) -> int:
        """The K samples' and the guide's ``guide_samples + 1`` samples' states, noise and samples, and the
        guide's iterates [L + 1, H, nu]."""
        cfg = self.config
        rollouts = cfg.num_samples + (cfg.guide_samples + 1 if cfg.grad_mode == "score" else 4)
        iterations = cfg.by_grad_mode(cfg.guide_iterations, 10, 100)
        return rollouts * cfg.horizon * (self.nx + 2 * self.nu + 1) + (iterations + 2) * cfg.horizon * self.nu

    def plan_state_shapes(self) -> dict[str, tuple[int, ...]]:
        """The nominal U and the carried guide, both [H, nu]."""
        shape = (self.config.horizon, self.nu)
        return {"nominal": shape, "guide": shape}

    def initial_state(self, seed: int | None = None) -> PlanState:
        """U = 0 and guide = 0 (clamped into the bounds); generator seeded with ``seed``."""
        state = super().initial_state(seed)
        state.carry = {"guide": self._zero_plan()}
        return state

    def reset(self, plan_state: PlanState) -> PlanState:
        """Forget the plan and the guide; keep the generator's stream."""
        state = super().reset(plan_state)
        state.carry = {"guide": self._zero_plan()}
        return state

    def warm_start(self, plan_state: PlanState, actions: Tensor) -> PlanState:
        """The nominal and the carried guide, both shifted by ``actions`` [H, nu]."""
        state = super().warm_start(plan_state, actions)
        if "guide" in state.carry:
            state.carry = {**state.carry, "guide": state.carry["guide"] + actions}
        return state

    def plan(self, x0: Tensor, plan_state: PlanState) -> tuple[Tensor, PlanState]:
        """One control step. Returns ``(action [nu], plan_state)``."""
        check_plan_state(plan_state, self)
        x0 = self._as_state(x0)
        cfg = self.config
        generator = self._copy_generator(plan_state.generator)
        nominal = plan_state.nominal
        guide = plan_state.carry.get("guide", self._zero_plan())
        optimizer = AscentOptimizer(self.optimizer, self.guide_step)
        with torch.no_grad():
            iterates, iterate_costs = [], []
            for _ in range(self.iterations):
                score, guide_cost = self._guide_score(x0, guide, generator)
                iterates.append(guide)
                iterate_costs.append(guide_cost)
                guide = clamp_or_keep(optimizer.step(guide, score), guide, self.action_low, self.action_high)
            iterates.append(guide)
            iterate_costs.append(self._sequence_cost(x0, guide))
            path, path_costs = torch.stack(iterates), finite_costs(torch.stack(iterate_costs))  # [L+1, H, nu], [L+1]
            prior_mean = path[torch.argmin(path_costs)]
            sigma = self._fitted_sigma(path, path_costs)  # [H, nu]

            noise = sample_noise(generator, cfg.num_samples, cfg.horizon, torch.ones_like(self.sigma)).mul_(sigma)
            samples = clamp_actions(nominal + noise, self.action_low, self.action_high)
            costs = rollout_costs(self.cost, rollout_states(self.dynamics, x0, samples), samples, x0)
            temperature = self.step_temperature(costs)  # fixed, or adaptive from the samples' task costs
            pull = (nominal - prior_mean) / sigma**2  # [H, nu]
            costs = costs + temperature * (1 - cfg.prior_weight) * torch.einsum("hu,khu->k", pull, noise)
            weights, new_plan, next_nominal = mppi_update(  # MPPI's tail: weights, update, shift
                nominal, noise, samples, costs, temperature, cfg.update, self.action_low, self.action_high
            )
            action = new_plan[0].clone()
            next_guide = clamp_actions(shift_plan(guide), self.action_low, self.action_high)
        diagnostics = PlanDiagnostics(samples=samples, noise=noise, costs=costs, weights=weights, plan=new_plan,
                                      extras={"guide": guide, "prior_mean": prior_mean, "sampling_sigma": sigma,
                                              **self.weight_extras(temperature, weights)})
        return action, self._new_state(next_nominal, generator, plan_state.step + 1, diagnostics,
                                       carry={"guide": next_guide})

    def _sequence_cost(self, x0: Tensor, sequence: Tensor) -> Tensor:
        seq = sequence[None]
        return rollout_costs(self.cost, rollout_states(self.dynamics, x0, seq), seq, x0)[0]

    def _guide_score(self, x0: Tensor, guide: Tensor, generator: torch.Generator) -> tuple[Tensor, Tensor]:
        """The guide's score and its own cost (0-d)."""
        cfg = self.config
        if cfg.grad_mode == "score":
            noise = sample_noise(generator, cfg.guide_samples + 1, cfg.horizon, self.guide_sigma)
            noise[0] = 0.0  # sample 0 is the guide itself: its cost picks the nominal
            samples = clamp_actions(guide + noise, self.action_low, self.action_high)
            costs = finite_costs(rollout_costs(self.cost, rollout_states(self.dynamics, x0, samples), samples, x0))
            weights = mppi_weights(costs, self.step_temperature(costs))
            return torch.tensordot(weights, noise, dims=1) / self.guide_sigma**2, costs[0]
        costs, grad = sequence_cost_gradient(self.gradient_model, self.cost, x0, guide[None], self.action_low,
                                             self.action_high)
        score = add_gradient_noise(grad[0], cfg.gradient_noise_std, generator).div_(-self.gradient_temperature(costs))
        return score, costs[0]

    def _fitted_sigma(self, path: Tensor, path_costs: Tensor) -> Tensor:
        """Cost-weighted std of the guide's iterates per timestep, clamped to ``sigma_range`` × σ."""
        omega = mppi_weights(path_costs, self.step_temperature(path_costs))  # [L+1]
        mean = torch.tensordot(omega, path, dims=1)
        var = torch.tensordot(omega, (path - mean) ** 2, dims=1)
        low, high = self.config.sigma_range
        return torch.clamp(var.sqrt(), min=low * self.sigma, max=high * self.sigma)
