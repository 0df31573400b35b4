"""MPPI (Williams et al. 2016), the paper's baseline and SOPPI's skeleton.

Per control step:

    ε ~ N(0, σ²)                       [K, H, nu]
    v = clamp(U + ε)                   the samples
    roll out; S_k = Σ_t L(x_{t+1}, v_t) + φ(x_H)                          (Eq. 3)
    w = softmax(-(S - min S) / λ)                                          (Eq. 5)
    u* = U + Σ_k w_k ε^k  (update="noise")  or  Σ_k w_k v^k  ("samples")   (Eq. 4)
    execute u*_0;  U ← [u*_{1:H}, 0]

:class:`MPPIPlanner` writes these steps once; a planner that refines the samples while rolling them out
(SOPPI) overrides the :meth:`MPPIPlanner.rollout` hook only. ``compile=True`` runs the rollout and costs as
compiled code (:mod:`soppi_gym.core.compiled`).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from soppi_gym.core.checks import check_update
from soppi_gym.core.compiled import CompiledMPPI, CompiledSOPPI
from soppi_gym.core.planner import Planner, check_plan_state
from soppi_gym.core.rollout import rollout_costs, rollout_states
from soppi_gym.core.sampling import clamp_actions, sample_noise
from soppi_gym.core.types import Cost, Dynamics, PlanDiagnostics, PlannerConfig, PlanState, UpdateRule
from soppi_gym.core.weighting import mppi_update

__all__ = ["MPPIConfig", "MPPIPlanner"]


@dataclass(frozen=True)
class MPPIConfig(PlannerConfig):
    """Hyperparameters of MPPI (Williams et al. 2016; the paper's Eqs. 4-5)."""

    update: UpdateRule = "noise"
    """The update rule: ``"noise"`` (``u* = U + Σ w ε``, Algorithm 1 literally) or ``"samples"``
    (``u* = Σ w v``, the weighted mean of the clamped/moved samples). See :data:`UpdateRule`."""
    compile: bool = False
    """``torch.compile`` the planner's hot loop; off by default, results equal eager to float rounding, and
    the first step of each new (K, H, nu) shape compiles (its seconds in ``planner.compile_seconds``;
    PyTorch caches compiled code on disk, so another process compiles the same program in seconds).
    MPPI: the rollout and costs of the whole horizon as one program. SOPPI: programs of
    ``compile_timesteps`` timesteps (M SVGD steps with the gradient through ``torch.func.grad``, then the
    dynamics step). The measured gains and compile times are on the docs' speed page and in
    ``results/benchmarks/``."""
    def __post_init__(self) -> None:
        super().__post_init__()
        check_update(self.update)
        if not isinstance(self.compile, bool):
            raise ValueError(f"compile must be True or False, got {self.compile!r}")


class MPPIPlanner(Planner):
    """MPPI: sample → roll out (:meth:`rollout`) → weight → update → shift. See :class:`Planner` for the API.

    Args:
        config: an :class:`MPPIConfig`.
        dynamics: batched model, ``step(x [K, nx], u [K, nu]) -> [K, nx]``.
        cost: task cost with ``running`` and ``terminal``.
        gradient_model: see :class:`Planner` (MPPI itself takes no gradients).
    """

    config: MPPIConfig
    config_class = MPPIConfig

    def __init__(
        self, config: MPPIConfig, dynamics: Dynamics, cost: Cost, gradient_model: Dynamics | None = None
    ) -> None:
        super().__init__(config, dynamics, cost, gradient_model)
        self.compiled: CompiledMPPI | CompiledSOPPI | None = CompiledMPPI(self) if config.compile else None
        """With ``compile=True``: the compiled execution of :meth:`evaluate` (it compiles on first use); None:
        eager."""

    @property
    def compile_seconds(self) -> dict[tuple[int, ...], float]:
        """With ``compile=True``: seconds of the first (compiling) call per sample shape (K, H, nu); else empty."""
        return {} if self.compiled is None else self.compiled.seconds

    # -- one control step -----------------------------------------------------------------------
    def plan(self, x0: Tensor, plan_state: PlanState) -> tuple[Tensor, PlanState]:
        """One control step from state ``x0``.

        Args:
            x0: current state, shape [nx] (any float tensor or array; converted to the planner's dtype).
            plan_state: from :meth:`initial_state` or the previous call (never mutated).

        Returns:
            ``(action [nu], new plan_state)``; the action lies within the action bounds.
        """
        check_plan_state(plan_state, self)
        x0 = self._as_state(x0)
        cfg = self.config
        nominal = plan_state.nominal
        generator = self._copy_generator(plan_state.generator)
        with torch.no_grad():
            noise = sample_noise(generator, cfg.num_samples, cfg.horizon, self.sigma)  # ε ~ N(0, σ²)
            samples = clamp_actions(nominal + noise, self.action_low, self.action_high)  # v = clamp(U + ε)
            costs, samples, extras = self.evaluate(x0, samples, generator)  # S (Eq. 3)
            temperature = self.step_temperature(costs)  # λ: fixed, or adaptive (the weights' ESS is target_ess · K)
            weights, new_plan, next_nominal = mppi_update(  # w (Eq. 5), u* (Eq. 4), U ← shift(u*)
                nominal, noise, samples, costs, temperature, cfg.update, self.action_low, self.action_high
            )
            action = new_plan[0].clone()
            extras = {**extras, **self.weight_extras(temperature, weights)}
        diagnostics = PlanDiagnostics(samples=samples, noise=noise, costs=costs, weights=weights, plan=new_plan,
                                      extras=extras)
        return action, self._new_state(next_nominal, generator, plan_state.step + 1, diagnostics)

    def evaluate(self, x0: Tensor, samples: Tensor, generator: torch.Generator) -> tuple[Tensor, Tensor, dict]:
        """The costs of the samples: ``(S [K] (Eq. 3), the actions rolled out [K, H, nu], the step's extras)``,
        by :attr:`compiled` with ``compile=True``, else by :meth:`rollout` and :func:`rollout_costs`."""
        if self.compiled is not None:
            return self.compiled.evaluate(x0, samples, generator)
        states, samples, extras = self.rollout(x0, samples, generator)
        return rollout_costs(self.cost, states, samples, x0), samples, extras

    def rollout(
        self, x0: Tensor, samples: Tensor, generator: torch.Generator | None
    ) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
        """Hook: roll the samples [K, H, nu] out from ``x0`` [nx]. Returns ``(states [K, H, nx], the actions
        rolled out [K, H, nu], extras)`` (the extras become :attr:`PlanDiagnostics.extras`). MPPI rolls the
        samples out as they are; ``generator`` (the step's, for a rollout that draws noise) is unused."""
        return rollout_states(self.dynamics, x0, samples), samples, {}
