"""The shared shells of the planners.

:class:`Planner` holds what every planner shares (config checks, device/dtype, σ and bounds as tensors,
plan-state creation); :class:`SamplingPlanner` is MPPI's step: sample, roll out (hook), weight, update,
shift. A planner step is a function of explicit state, ``plan(x0, plan_state) -> (action, plan_state)``;
the agent owns the plan state. MPPI-like planners override :meth:`SamplingPlanner.rollout` (SOPPI
refines the samples there) and nothing else; planners with another step (Stein MPC) derive from
:class:`Planner` and write their own ``plan``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor

from soppi_gym.core.rollout import rollout_costs, rollout_states, running_cost
from soppi_gym.core.sampling import clamp_actions, sample_noise, shift_plan
from soppi_gym.core.types import (
    SEED_RANGE,
    Cost,
    Dynamics,
    MPPIConfig,
    PlanDiagnostics,
    PlannerConfig,
    PlanState,
    resolve_dtype,
)
from soppi_gym.core.weighting import mppi_weights, weighted_update

__all__ = ["Planner", "SamplingPlanner", "check_plan_state", "memory_limit_bytes"]


def _per_dim(name: str, value: float | Sequence[float] | None, nu: int, **like) -> Tensor | None:
    if value is None:
        return None
    tensor = torch.as_tensor(value, **like).reshape(-1)
    if tensor.numel() == 1:
        tensor = tensor.expand(nu).clone()
    if tensor.numel() != nu:
        raise ValueError(f"{name} must be a scalar or have one value per action dim ({nu}), got {value!r}")
    return tensor


def memory_limit_bytes(device: torch.device) -> int | None:
    """The memory a planner's buffers must fit in: the GPU's total memory for a CUDA device, else this
    machine's physical memory (``os.sysconf``); None where it cannot be read (then nothing is checked)."""
    if device.type == "cuda":
        return int(torch.cuda.get_device_properties(device).total_memory)
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        return None


def _same_device(actual: torch.device, expected: torch.device) -> bool:
    # "cuda" (the current device) matches any index; an explicit index must match
    if actual.type != expected.type:
        return False
    return actual.index is None or expected.index is None or actual.index == expected.index


def check_plan_state(plan_state: object, planner: Planner, name: str = "plan_state") -> PlanState:
    """Check that ``plan_state`` can continue with ``planner``, and return it.

    A state must be a :class:`~soppi_gym.core.types.PlanState` made by a planner of the same class
    (``plan_state.planner``; a hand-made state with ``planner=None`` is checked by the rest only), its
    nominal (and carried tensors) must have the shapes of :meth:`Planner.plan_state_shapes`, the
    planner's dtype and device and finite values, its generator must be on the planner's device, and
    ``step`` a non-negative integer. Carried tensors the planner does not know are refused; missing ones
    take the planner's default. Cost: a few attribute comparisons and one ``torch.isfinite(...).all()``
    (one host sync) per call.

    Raises:
        ValueError: naming ``name`` and what was expected.
    """
    if not isinstance(plan_state, PlanState):
        raise ValueError(
            f"{name} must be a PlanState (from the planner's initial_state or plan, or the agent's predict), "
            f"got {type(plan_state).__name__}"
        )
    kind = type(planner).__name__
    if plan_state.planner is not None and plan_state.planner != kind:
        raise ValueError(
            f"{name} was made by a {plan_state.planner}, this planner is a {kind}: pass the states it returned "
            "(or None for fresh ones)"
        )
    shapes = planner.plan_state_shapes()
    carried = sorted(set(shapes) - {"nominal"})
    if not isinstance(plan_state.carry, dict):
        raise ValueError(f"{name}.carry must be a dict of tensors ({carried}), got {type(plan_state.carry).__name__}")
    unknown = sorted(set(plan_state.carry) - set(carried), key=str)
    if unknown:
        raise ValueError(f"{name}.carry has entries {unknown} that {kind} does not carry (it carries {carried})")
    tensors = {"nominal": plan_state.nominal, **plan_state.carry}
    for key, tensor in tensors.items():
        label = f"{name}.nominal" if key == "nominal" else f"{name}.carry[{key!r}]"
        if not isinstance(tensor, torch.Tensor):
            raise ValueError(f"{label} must be a torch.Tensor, got {type(tensor).__name__}")
        if tuple(tensor.shape) != shapes[key]:
            raise ValueError(
                f"{label} has shape {tuple(tensor.shape)}, this {kind} expects {shapes[key]} (a state from a planner "
                "with another horizon, action size or particle count?)"
            )
        if tensor.dtype != planner.dtype or not _same_device(tensor.device, planner.device):
            raise ValueError(
                f"{label} is {tensor.dtype} on {tensor.device}, this {kind} plans in {planner.dtype} on "
                f"{planner.device}"
            )
    generator = plan_state.generator
    if not isinstance(generator, torch.Generator) or not _same_device(generator.device, planner.device):
        where = generator.device if isinstance(generator, torch.Generator) else type(generator).__name__
        raise ValueError(f"{name}.generator must be a torch.Generator on {planner.device}, got {where}")
    step = plan_state.step
    if not isinstance(step, int) or isinstance(step, bool) or step < 0:
        raise ValueError(f"{name}.step must be an integer >= 0, got {step!r}")
    finite = [torch.isfinite(tensor).all() for tensor in tensors.values()]
    if not bool(finite[0] if len(finite) == 1 else torch.stack(finite).all()):  # one host sync
        raise ValueError(f"{name} holds NaN or inf actions (nominal or carried tensors); expected finite values")
    return plan_state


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
        self._check_memory()

    # -- memory -------------------------------------------------------------------------------------
    def buffer_elements(self) -> int:
        """Hook: the number of tensor elements of the largest buffers one control step holds at once (an
        estimate from the config and the model's sizes, never an allocation; called by ``Planner.__init__``
        before a subclass's own setup, so it reads the config only)."""
        cfg = self.config
        return cfg.num_samples * cfg.horizon * (self.nx + 2 * self.nu + 1)  # states, noise, samples, step costs

    def buffer_bytes(self) -> int:
        """The estimated bytes of :meth:`buffer_elements` in the planner's dtype."""
        return self.buffer_elements() * torch.finfo(self.dtype).bits // 8

    def _check_memory(self) -> None:
        # fail at construction, with the estimate, instead of an allocator error (or swapping) mid-plan
        limit = memory_limit_bytes(self.device)
        needed = self.buffer_bytes()
        if limit is not None and needed > limit:
            cfg = self.config
            raise ValueError(
                f"num_samples={cfg.num_samples}, horizon={cfg.horizon} (nx={self.nx}, nu={self.nu}, {cfg.dtype}) need "
                f"an estimated {needed} bytes ({needed / 2**30:.3g} GiB) of planner buffers, more than the "
                f"{limit} bytes ({limit / 2**30:.3g} GiB) of memory of {self.device}; reduce num_samples or horizon"
            )

    # -- plan state -----------------------------------------------------------------------------
    def plan_state_shapes(self) -> dict[str, tuple[int, ...]]:
        """The shapes of a plan state's tensors: ``"nominal"`` [H, nu] and each carried tensor by name."""
        return {"nominal": (self.config.horizon, self.nu)}

    def _new_state(self, nominal: Tensor, generator: torch.Generator, step: int = 0,
                   last: PlanDiagnostics | None = None, carry: dict[str, Tensor] | None = None) -> PlanState:
        # every state a planner makes names the planner class that made it (see check_plan_state)
        return PlanState(nominal, generator, step, last, carry or {}, planner=type(self).__name__)

    def initial_state(self, seed: int | None = None) -> PlanState:
        """A fresh plan: U = 0 (clamped into the bounds) and a generator seeded with ``seed``
        (default: ``config.seed``). :meth:`plan` never mutates a plan state it is given."""
        return self._new_state(self._zero_plan(), self._seeded_generator(seed))

    def reset(self, plan_state: PlanState) -> PlanState:
        """Forget the warm start (U = 0) but keep the random generator's stream."""
        return self._new_state(self._zero_plan(), plan_state.generator)

    def _seeded_generator(self, seed: int | None) -> torch.Generator:
        seed = self.config.seed if seed is None else seed
        low, high = SEED_RANGE
        if not isinstance(seed, int) or isinstance(seed, bool) or not low <= seed <= high:
            raise ValueError(f"seed must be an integer in [-2**63, 2**64 - 1] (a torch generator seed), got {seed!r}")
        generator = torch.Generator(device=self.device)
        generator.manual_seed(seed)
        return generator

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
        check_plan_state(plan_state, self)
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
        return action, self._new_state(next_nominal, generator, plan_state.step + 1, diagnostics)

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
