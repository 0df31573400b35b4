"""The shared shells of the planners.

:class:`Planner` holds what every planner shares (config checks, device/dtype, σ and bounds as tensors,
plan-state creation); :class:`SamplingPlanner` is MPPI's step: sample, roll out (hook), weight, update,
shift. A planner step is a function of explicit state, ``plan(x0, plan_state) -> (action, plan_state)``;
the agent owns the plan state. MPPI-like planners override :meth:`SamplingPlanner.rollout` (SOPPI
refines the samples there) and nothing else; planners with another step (Stein MPC) derive from
:class:`Planner` and write their own ``plan``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor

from soppi_gym.core.rollout import rollout_costs, rollout_states, running_cost
from soppi_gym.core.sampling import clamp_actions, sample_noise, shift_plan
from soppi_gym.core.types import (
    Cost,
    Dynamics,
    MPPIConfig,
    PlanDiagnostics,
    PlannerConfig,
    PlanState,
    resolve_dtype,
)
from soppi_gym.core.weighting import mppi_weights, weighted_update

__all__ = ["Planner", "SamplingPlanner"]


def _per_dim(name: str, value: float | Sequence[float] | None, nu: int, **like) -> Tensor | None:
    if value is None:
        return None
    tensor = torch.as_tensor(value, **like).reshape(-1)
    if tensor.numel() == 1:
        tensor = tensor.expand(nu).clone()
    if tensor.numel() != nu:
        raise ValueError(f"{name} must be a scalar or have one value per action dim ({nu}), got {value!r}")
    return tensor


class Planner:
    """Base class of all planners: the shared setup and plan-state creation.

    Args:
        config: the hyperparameters (a :class:`PlannerConfig` subclass).
        dynamics: batched model, ``step(x [K, nx], u [K, nu]) -> [K, nx]``.
        cost: task cost with ``running`` and ``terminal``.
        gradient_model: the differentiable model that gradients are taken through (SOPPI's one-step
            gradients, the baselines' ``"autograd"`` mode); default: ``dynamics`` itself. Use it when the
            rollout model is not differentiable (MuJoCo): a learned model, or
            :class:`~soppi_gym.core.gradients.FiniteDifferenceDynamics` /
            :class:`~soppi_gym.core.gradients.SurrogateGradientDynamics` around the simulator.
    """

    config: PlannerConfig
    config_class: type[PlannerConfig] = PlannerConfig

    def __init__(
        self, config: PlannerConfig, dynamics: Dynamics, cost: Cost, gradient_model: Dynamics | None = None
    ) -> None:
        if not isinstance(config, self.config_class):
            raise ValueError(
                f"config must be a {self.config_class.__name__} (or subclass), got {type(config).__name__}"
            )
        for name in ("nx", "nu"):
            if not isinstance(getattr(dynamics, name, None), int):
                raise ValueError(f"dynamics must have an integer attribute {name!r} (see core.types.Dynamics)")
        self.config = config
        self.dynamics = dynamics
        self.cost = cost
        self.gradient_model = dynamics if gradient_model is None else gradient_model
        for name in ("nx", "nu"):
            if getattr(self.gradient_model, name, None) != getattr(dynamics, name):
                raise ValueError(
                    f"gradient_model.{name} = {getattr(self.gradient_model, name, None)!r} must equal "
                    f"dynamics.{name} = {getattr(dynamics, name)}"
                )
        self._step_generator: torch.Generator | None = None  # the generator of the step being planned
        self.nx, self.nu = dynamics.nx, dynamics.nu
        self.device = torch.device(config.device)
        self.dtype = resolve_dtype(config.dtype)
        like = {"dtype": self.dtype, "device": self.device}
        self.sigma = _per_dim("noise_sigma", config.noise_sigma, self.nu, **like)
        self.action_low = _per_dim("action_low", config.action_low, self.nu, **like)
        self.action_high = _per_dim("action_high", config.action_high, self.nu, **like)

    # -- plan state -----------------------------------------------------------------------------
    def initial_state(self, seed: int | None = None) -> PlanState:
        """A fresh plan: U = 0 (clamped into the bounds) and a generator seeded with ``seed``
        (default: ``config.seed``). :meth:`plan` never mutates a plan state it is given."""
        generator = torch.Generator(device=self.device)
        generator.manual_seed(self.config.seed if seed is None else seed)
        return PlanState(nominal=self._zero_plan(), generator=generator)

    def reset(self, plan_state: PlanState) -> PlanState:
        """Forget the warm start (U = 0) but keep the random generator's stream."""
        return PlanState(nominal=self._zero_plan(), generator=plan_state.generator)

    def _zero_plan(self) -> Tensor:
        zeros = torch.zeros((self.config.horizon, self.nu), dtype=self.dtype, device=self.device)
        return clamp_actions(zeros, self.action_low, self.action_high)

    def _as_state(self, x0: Tensor) -> Tensor:
        x0 = torch.as_tensor(x0, dtype=self.dtype, device=self.device)
        if x0.shape != (self.nx,):
            raise ValueError(f"x0 must have shape ({self.nx},), got {tuple(x0.shape)}")
        return x0

    def _copy_generator(self, generator: torch.Generator) -> torch.Generator:
        # a step is a function of explicit state: advance a copy, so the same plan state replays
        copy = torch.Generator(device=self.device)
        copy.set_state(generator.get_state())
        return copy

    def _require_differentiable(self) -> None:
        # for planners whose grad_mode="autograd" differentiates through the model
        autograd = getattr(self.config, "grad_mode", None) == "autograd"
        if autograd and not getattr(self.gradient_model, "differentiable", False):
            raise ValueError(
                "grad_mode='autograd' needs a differentiable model (dynamics.differentiable is False); pass "
                "gradient_model= (a learned model, or FiniteDifferenceDynamics around the simulator)"
            )

    def _gradient_noise(self, like: Tensor, generator: torch.Generator | None) -> Tensor | None:
        # the paper's noisy-gradient trials: N(0, gradient_noise_std²) shaped like a gradient; None without
        std = getattr(self.config, "gradient_noise_std", 0.0)
        if std <= 0:
            return None
        return torch.randn(like.shape, generator=generator, dtype=like.dtype, device=like.device).mul_(std)

    def _noisy(self, gradient: Tensor, generator: torch.Generator | None) -> Tensor:
        # a gradient with the noise of _gradient_noise added, in place
        noise = self._gradient_noise(gradient, generator)
        return gradient if noise is None else gradient.add_(noise)

    def _by_grad_mode(self, value: Any, score: Any, autograd: Any) -> Any:
        # a hyperparameter whose None default depends on grad_mode (the baselines' steps, iterations, optimizer)
        if value is not None:
            return value
        return score if getattr(self.config, "grad_mode", "score") == "score" else autograd

    def plan(self, x0: Tensor, plan_state: PlanState, fill: Tensor | None = None) -> tuple[Tensor, PlanState]:
        """One control step from state ``x0`` [nx]; returns ``(action [nu], new plan_state)``."""
        raise NotImplementedError


class SamplingPlanner(Planner):
    """MPPI's step: sample → rollout (hook) → weight → update → shift. See :class:`Planner`."""

    config: MPPIConfig
    config_class = MPPIConfig

    # -- one control step -----------------------------------------------------------------------
    def plan(self, x0: Tensor, plan_state: PlanState, fill: Tensor | None = None) -> tuple[Tensor, PlanState]:
        """One control step from state ``x0``.

        Args:
            x0: current state, shape [nx] (any float tensor or array; converted to the planner's dtype).
            plan_state: from :meth:`initial_state` or the previous call.
            fill: the action appended to the plan after the shift, shape [nu] (None: zeros).

        Returns:
            ``(action [nu], new plan_state)``; the action lies within the action bounds.
        """
        x0 = self._as_state(x0)
        cfg = self.config
        nominal = plan_state.nominal
        generator = self._copy_generator(plan_state.generator)
        with torch.no_grad():
            noise = sample_noise(generator, cfg.num_samples, cfg.horizon, self.sigma)
            samples = clamp_actions(nominal + noise, self.action_low, self.action_high)
            self._step_generator = generator
            if getattr(cfg, "compile", False) and type(self).rollout is SamplingPlanner.rollout:
                costs = self._compiled_costs(x0, samples)  # (a planner with its own rollout compiles that)
            else:
                states, samples = self.rollout(x0, samples)
                costs = rollout_costs(self.cost, states, samples, x0)
            self._step_generator = None
            weights = mppi_weights(costs, cfg.temperature)
            new_plan = weighted_update(nominal, noise, samples, weights, cfg.update)
            new_plan = clamp_actions(new_plan, self.action_low, self.action_high)
            new_plan = torch.where(torch.isfinite(new_plan), new_plan, nominal)  # never return NaN
            action = new_plan[0].clone()
            next_nominal = shift_plan(new_plan, fill)
        diagnostics = PlanDiagnostics(samples=samples, noise=noise, costs=costs, weights=weights, plan=new_plan,
                                      extras=self.pop_extras())
        return action, PlanState(next_nominal, generator, plan_state.step + 1, diagnostics)

    def pop_extras(self) -> dict[str, Tensor]:
        """Hook: planner-specific diagnostics of the step just planned (see :class:`PlanDiagnostics`)."""
        return {}

    compile_seconds: dict[tuple[int, ...], float]
    """With ``compile=True``: seconds of the first (compiling) call per sample shape (K, H, nu)."""

    def _compiled_costs(self, x0: Tensor, samples: Tensor) -> Tensor:
        # MPPI's rollout and costs as one compiled program, compiled once per shape
        if type(self).rollout is not SamplingPlanner.rollout:
            raise ValueError(f"compile=True is supported for MPPI only; {type(self).__name__} refines its rollout")
        if not hasattr(self, "_compiled"):
            def rollout_and_costs(x0: Tensor, samples: Tensor) -> Tensor:
                # a plain step loop (a model's fused rollout writes into buffers with out=, which compiles
                # badly) that adds each step's running cost as it goes: no [K, H, nx] state buffer is
                # realised, and each timestep's actions are one contiguous row, so inductor vectorises
                # the step (strided [K, H] reads compile to scalar loops)
                rows = samples.transpose(0, 1).contiguous()  # [H, K, nu]
                x = x0.expand(samples.shape[0], -1)
                total = torch.zeros(samples.shape[0], dtype=samples.dtype, device=samples.device)
                for t in range(samples.shape[1]):
                    x_next = self.dynamics.step(x, rows[t])
                    total = total + running_cost(self.cost, x_next, rows[t], t, x)
                    x = x_next
                return total + self.cost.terminal(x)

            self._compiled = torch.compile(rollout_and_costs, dynamic=False)
            self.compile_seconds = {}
        shape = tuple(samples.shape)
        if shape in self.compile_seconds:
            return self._compiled(x0, samples)
        start = time.perf_counter()
        costs = self._compiled(x0, samples)
        self.compile_seconds[shape] = time.perf_counter() - start
        return costs

    def rollout(self, x0: Tensor, samples: Tensor) -> tuple[Tensor, Tensor]:
        """Hook: roll the samples out. Returns ``(states [K, H, nx], actions rolled out [K, H, nu])``."""
        return rollout_states(self.dynamics, x0, samples), samples
