"""The planner contract: :class:`Planner`, :func:`check_plan_state` and the setup every planner shares.

A planner step is a function of explicit state, ``plan(x0, plan_state) -> (action, plan_state)``: a planner
holds its hyperparameters, models and caches (compiled programs) but nothing of the step it plans, so one
planner plans any number of plan states in any order and the same plan state replays; the agent owns them.
The algorithms live in their own modules: MPPI in :mod:`soppi_gym.core.mppi` (SOPPI derives from it in
:mod:`soppi_gym.core.soppi`), Stein MPC and SVG-MPPI in theirs.

Besides ``plan``, a planner answers the agent layer through hooks, so that no agent needs its internals:
:meth:`Planner.config_uses_gradients` (before a planner exists) and :attr:`Planner.uses_gradients`,
:meth:`Planner.warm_start`, :meth:`Planner.set_last_action` and :meth:`Planner.nominal_plan`.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence

import torch
from torch import Tensor

from soppi_gym.core.sampling import clamp_actions
from soppi_gym.core.types import (
    SEED_RANGE,
    Cost,
    Dynamics,
    PlanDiagnostics,
    PlannerConfig,
    PlanState,
    resolve_dtype,
)
from soppi_gym.core.weighting import adaptive_temperature, cost_spread, effective_sample_size

__all__ = ["Planner", "check_plan_state", "memory_limit_bytes"]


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
    """Base class of all planners: the contract (``plan`` and the hooks), the shared setup and plan-state creation.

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
        self.nx, self.nu = dynamics.nx, dynamics.nu
        self.device = torch.device(config.device)
        self.dtype = resolve_dtype(config.dtype)
        like = {"dtype": self.dtype, "device": self.device}
        self.sigma = _per_dim("noise_sigma", config.resolved_noise_sigma(), self.nu, **like)
        """σ per action dim [nu]: ``noise_sigma``, or ``sigma_fraction`` × the bounds' half-range."""
        self.action_low = _per_dim("action_low", config.action_low, self.nu, **like)
        self.action_high = _per_dim("action_high", config.action_high, self.nu, **like)
        self._check_memory()

    # -- the temperature ----------------------------------------------------------------------------
    def step_temperature(self, costs: Tensor) -> float | Tensor:
        """The λ that weights ``costs`` (any shape, all weighted together) this step: the config's fixed
        ``temperature``, or with ``temperature=None`` the adaptive λ whose weights reach the ESS
        ``config.ess_fraction × costs.numel()`` (:func:`~soppi_gym.core.weighting.adaptive_temperature`:
        32 vectorised bisection steps, no host sync; always finite and positive, whatever the costs)."""
        if self.config.temperature is not None:
            return self.config.temperature
        return adaptive_temperature(costs.reshape(-1), self.config.ess_fraction)

    def gradient_temperature(self, costs: Tensor) -> float | Tensor:
        """The λ of a gradient score ``−∇C / λ`` and of ranking a few sequences by ``−C / λ`` (the baselines'
        ``"autograd"`` modes): the fixed ``temperature``, or with ``temperature=None`` the costs' own scale
        (:func:`~soppi_gym.core.weighting.cost_spread`: the mean of ``C − min C`` over the finite costs, or
        their mean ``|C|`` for one sequence), so the score is free of the cost's units like the adaptive weights
        (an ESS target has nothing to go on for one or a few sequences), and of NaN costs. Adam, those modes'
        default optimizer, is scale-free anyway."""
        if self.config.temperature is not None:
            return self.config.temperature
        return cost_spread(costs)

    @staticmethod
    def weight_extras(temperature: float | Tensor, weights: Tensor) -> dict[str, Tensor]:
        """The diagnostics of a weighting: ``"temperature"`` (0-d λ) and ``"ess"`` (0-d, ``(Σ w)² / Σ w²``)."""
        return {"temperature": torch.as_tensor(temperature, dtype=weights.dtype, device=weights.device),
                "ess": effective_sample_size(weights)}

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

    # -- what the agent layer asks ------------------------------------------------------------------
    @classmethod
    def config_uses_gradients(cls, config: PlannerConfig) -> bool:
        """Hook: whether a planner of this class built with ``config`` takes cost gradients through a
        differentiable model (the agent asks before building the planner, to build the gradient model)."""
        return False

    @property
    def uses_gradients(self) -> bool:
        """Whether this planner takes cost gradients: :meth:`config_uses_gradients` of its config."""
        return type(self).config_uses_gradients(self.config)

    def nominal_plan(self, plan_state: PlanState) -> Tensor:
        """Hook: the plan's mean nominal action sequence [H, nu] (a view of the state's; do not modify it)."""
        return plan_state.nominal

    def warm_start(self, plan_state: PlanState, actions: Tensor) -> PlanState:
        """Hook: a new plan state whose nominal is shifted by ``actions`` [H, nu] (e.g. a reference policy's
        plan at an episode's first step): ``U + actions``. ``plan_state`` is not modified."""
        self._check_actions("actions", actions, (self.config.horizon, self.nu))
        nominal = plan_state.nominal.clone()
        nominal += actions  # (a nominal with leading particle dims: every particle shifts)
        return dataclasses.replace(plan_state, nominal=nominal)

    def set_last_action(self, plan_state: PlanState, action: Tensor) -> PlanState:
        """Hook: a new plan state whose nominal's last action is ``action`` [nu] (a reference policy's action
        at the plan's end, the paper's ``U_init``). ``plan_state`` is not modified."""
        self._check_actions("action", action, (self.nu,))
        nominal = plan_state.nominal.clone()
        nominal[..., -1, :] = action
        return dataclasses.replace(plan_state, nominal=nominal)

    @staticmethod
    def _check_actions(name: str, actions: object, shape: tuple[int, ...]) -> None:
        if not isinstance(actions, torch.Tensor) or tuple(actions.shape) != shape:
            got = tuple(actions.shape) if isinstance(actions, torch.Tensor) else type(actions).__name__
            raise ValueError(f"{name} must be a tensor of shape {shape}, got {got}")

    def _require_differentiable(self) -> None:
        # for the planners whose gradients differentiate through gradient_model (the baselines' "autograd" mode)
        if self.uses_gradients and not getattr(self.gradient_model, "differentiable", False):
            raise ValueError(
                "grad_mode='autograd' needs a differentiable model (dynamics.differentiable is False); pass "
                "gradient_model= (a learned model, or FiniteDifferenceDynamics around the simulator)"
            )

    # -- one control step -----------------------------------------------------------------------
    def plan(self, x0: Tensor, plan_state: PlanState) -> tuple[Tensor, PlanState]:
        """One control step from state ``x0`` [nx]: ``(action [nu], new plan_state)``. A pure function of
        ``x0`` and ``plan_state`` (which it never mutates): the same arguments give the same results."""
        raise NotImplementedError
