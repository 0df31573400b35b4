"""Contracts shared by every planner: dynamics, costs, gradient sources, the shared base configs and the plan state.

Each planner's own config lives beside it (:class:`~soppi_gym.core.mppi.MPPIConfig` in ``mppi.py``, and so on).
Shapes use K (number of sampled action sequences, "particles"), H or T (horizon), nx (state size) and
nu (action size). This module, like all of :mod:`soppi_gym.core`, depends on torch only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, TypeVar, runtime_checkable

import torch
from torch import Tensor

from soppi_gym.core.checks import (
    MAX_ITERATIONS,
    SEED_RANGE,
    as_float_tuple,
    check_device,
    check_number,
    check_optimizer,
    check_positive_int,
    is_int,
    is_real,
    resolve_dtype,
)

__all__ = [
    "DEFAULT_SIGMA_FRACTION",
    "DEFAULT_TARGET_ESS",
    "MAX_ITERATIONS",
    "SEED_RANGE",
    "UNBOUNDED",
    "BaselineConfig",
    "Cost",
    "Dynamics",
    "GradMode",
    "GradientSource",
    "Optimizer",
    "PlanDiagnostics",
    "PlanState",
    "PlannerConfig",
    "UpdateRule",
    "check_device",
    "resolve_dtype",
]

GradMode = Literal["score", "autograd"]
"""How a baseline estimates its gradients: ``"score"`` by sampling (the original papers; no
differentiable model needed) or ``"autograd"`` through the dynamics (as the SOPPI paper ran them)."""

UpdateRule = Literal["noise", "samples"]
"""How the weights update the plan.

``"noise"``: Algorithm 1 read literally, ``u* = U + Σ_k w_k ε^k`` with the original, unclamped noise ε.
``"samples"``: the weighted mean of the samples actually rolled out (clamped and, for SOPPI, moved by
SVGD), ``u* = Σ_k w_k v^k``.
"""

Optimizer = Literal["sgd", "adam"]
"""How the baselines' iterations move their particles along a direction d (SVGD direction or score):
``"sgd"``: ``θ ← θ + ε d``; ``"adam"``: Adam (Kingma and Ba 2015) ascending d with learning rate ε,
a fresh Adam state every control step. See :mod:`soppi_gym.core.optim`."""

_T = TypeVar("_T")

DEFAULT_SIGMA_FRACTION: float = 0.5
"""The σ of a config with ``noise_sigma=None`` and ``sigma_fraction=None``, as a fraction of each action
dimension's half-range ``(high − low) / 2``: σ = 0.5 × half-range (a [−1, 1] box gets σ = 0.5). Chosen by
measurement on stock MuJoCo envs with costs nobody tuned (``results/out_of_the_box/README.md``)."""

DEFAULT_TARGET_ESS: float = 0.02
"""The target effective sample size of the adaptive temperature (a config with ``temperature=None`` and
``target_ess=None``), as a fraction of the weighted samples: λ is chosen each step so that the weights'
ESS ``(Σ w)² / Σ w²`` is 0.02 K (about 5 of K = 256), and never fewer than
:data:`~soppi_gym.core.weighting.MIN_TARGET_ESS` = 5 samples (or K), so a small K is not a greedy search.
Chosen by measurement (``results/out_of_the_box/README.md``)."""

UNBOUNDED: float = 1e30
"""An action bound at or beyond ±1e30 (e.g. ``Box(-np.finfo(np.float32).max, ...)``) gives no scale for σ: it
counts as unbounded for ``noise_sigma=None``."""


@runtime_checkable
class Dynamics(Protocol):
    """A batched discrete-time model ``x_{t+1} = f(x_t, u_t)``.

    Attributes:
        nx: state size.
        nu: action size.
        differentiable: whether ``step`` can be differentiated by autograd with respect to ``u``.

    Optional methods (not part of the protocol's check): a fused ``rollout(x0 [K, nx], actions [K, H, nu]) ->
    [K, H, nx]`` equal to repeated steps, and ``step_jacobians(x [N, nx], u [N, nu]) -> (∂f/∂x [N, nx, nx],
    ∂f/∂u [N, nx, nu])``, the one-step Jacobians :func:`~soppi_gym.core.gradients.step_jacobians` takes
    instead of ``nx`` autograd backward passes.
    """

    nx: int
    nu: int
    differentiable: bool

    def step(self, x: Tensor, u: Tensor) -> Tensor:
        """One step. Shapes: ``x`` [K, nx], ``u`` [K, nu] -> [K, nx]."""
        ...


@runtime_checkable
class Cost(Protocol):
    """A task cost evaluated on the state reached by each action.

    ``running`` must broadcast over leading dimensions, so a planner can evaluate a whole trajectory
    ``x_next`` [K, T, nx], ``u`` [K, T, nu] -> [K, T] in one call, or one step [K, nx], [K, nu] -> [K].
    ``t`` is the index within the horizon of the first step given (0 for a whole trajectory).

    A cost whose running term also depends on the state *before* the step (a transition cost
    ``L(x_t, x_{t+1}, u_t)``, e.g. forward progress ``(x_{t+1} − x_t) / dt`` as in Gymnasium's MuJoCo
    rewards) sets the attribute ``uses_previous_state = True``; planners then call
    ``running(x_next, u, t, previous=x)`` with ``previous`` shaped like ``x_next``. Use
    :func:`soppi_gym.core.rollout.running_cost` to call a cost either way.
    """

    def running(self, x_next: Tensor, u: Tensor, t: int = 0) -> Tensor:
        """Running cost L(x_{t+1}, u_t). Shapes: [..., nx], [..., nu] -> [...]."""
        ...

    def terminal(self, x: Tensor) -> Tensor:
        """Terminal cost φ(x_H). Shape: [K, nx] -> [K]."""
        ...


@runtime_checkable
class GradientSource(Protocol):
    """The gradient of the one-step cost with respect to the action, ``∇_u L(f(x, u), u)``."""

    def __call__(self, x: Tensor, u: Tensor, t: int) -> Tensor:
        """Shapes: ``x`` [K, nx] (treated as a constant), ``u`` [K, nu] -> gradient [K, nu]."""
        ...


@dataclass(frozen=True)
class PlannerConfig:
    """Hyperparameters every sampling planner shares (one frozen dataclass per planner extends it).

    The same fields are the agent's keyword arguments, the Hydra schema and the record stored with
    results.
    """

    num_samples: int = 256
    """K, the number of sampled action sequences per control step. Default 256: a moderate budget for one CPU
    core, no task's tuning; a task's tuned value (:mod:`soppi_gym.envs.defaults`) replaces it."""
    horizon: int = 32
    """H, the number of timesteps each sequence is rolled out for. Default 32: a neutral middle, no task's
    tuning (a good H covers the task's time scale, e.g. the cart-pole's 80 steps = 1.6 s)."""
    noise_sigma: float | tuple[float, ...] | None = None
    """σ, the standard deviation of the Gaussian action noise ε (one value, or one per action dim). None
    (default): ``sigma_fraction`` × each dimension's half-range ``(action_high − action_low) / 2``, so the
    noise suits the env's action box (an agent takes the bounds from a ``Box`` action space); unbounded
    actions need an explicit σ. See :meth:`resolved_noise_sigma`."""
    sigma_fraction: float | None = None
    """With ``noise_sigma=None``: σ as a fraction (> 0) of each action dimension's half-range. None:
    :data:`DEFAULT_SIGMA_FRACTION` (0.5). Setting it together with ``noise_sigma`` is an error."""
    temperature: float | None = None
    """λ (>= 1e-30), a fixed temperature of the weights ``w = softmax(-(S - min S) / λ)``, in cost units.
    None (default): an adaptive λ, chosen at every control step from the step's own costs so that the
    weights' effective sample size is ``target_ess`` of the samples
    (:func:`~soppi_gym.core.weighting.adaptive_temperature`): no cost scale to guess. The tasks' tuned
    values (:mod:`soppi_gym.envs.defaults`; the cart-pole's λ = 10) are fixed."""
    target_ess: float | None = None
    """With ``temperature=None``: the target effective sample size ``(Σ w)² / Σ w²`` of the adaptive
    temperature as a fraction in (0, 1] of the samples weighted (never fewer than 5 samples, or K). None:
    :data:`DEFAULT_TARGET_ESS` (0.02).
    Setting it together with a fixed ``temperature`` is an error. Either way each step's λ and ESS are in
    the diagnostics' extras ``"temperature"`` and ``"ess"``."""
    action_low: float | tuple[float, ...] | None = None
    """Lower action bound (scalar or per dim); samples and the plan are clamped to it. None: unbounded."""
    action_high: float | tuple[float, ...] | None = None
    """Upper action bound (scalar or per dim). None: unbounded."""
    device: str = "cpu"
    """Torch device the planner computes on: ``"cpu"``, ``"cuda"``, ``"cuda:<index>"`` or ``"mps"`` (checked
    against what this machine offers when the config is built)."""
    dtype: str = "float32"
    """Floating dtype of the planner's tensors: ``"float32"`` (default) or ``"float64"``."""
    seed: int = 0
    """Seed of the planner's own random generator (the noise ε): an integer in [−2⁶³, 2⁶⁴ − 1] (a torch
    generator seed; NumPy integers are stored as ``int``). Env i of a batch uses ``(seed + i) mod 2⁶⁴``."""

    def __post_init__(self) -> None:
        check_positive_int("num_samples", self.num_samples)
        check_positive_int("horizon", self.horizon)
        sigma = as_float_tuple("noise_sigma", self.noise_sigma)
        if sigma is not None and (not sigma or any(not math.isfinite(s) or s <= 0 for s in sigma)):
            raise ValueError(
                f"noise_sigma must be None (from the action bounds) or > 0 (a number or one per action dim), "
                f"got {self.noise_sigma!r}"
            )
        if self.sigma_fraction is not None:
            check_number("sigma_fraction", self.sigma_fraction, positive=True)
            if sigma is not None:
                raise ValueError(
                    f"pass noise_sigma={self.noise_sigma!r} or sigma_fraction={self.sigma_fraction!r}, not both "
                    "(sigma_fraction scales the action bounds when noise_sigma is None)"
                )
        if self.temperature is not None:
            check_number("temperature", self.temperature, positive=True, minimum=1e-30)
        value = self.target_ess
        if value is not None:
            if not (is_real(value) and math.isfinite(value) and 0 < value <= 1):
                raise ValueError(f"target_ess must be None or a number in (0, 1], got {value!r}")
            if self.temperature is not None:
                raise ValueError(
                    f"pass temperature={self.temperature!r} (a fixed λ) or target_ess={value!r} (an adaptive λ), "
                    "not both; temperature=None with target_ess chooses λ each step"
                )
        low = as_float_tuple("action_low", self.action_low)
        high = as_float_tuple("action_high", self.action_high)
        for name, bound in (("action_low", low), ("action_high", high)):
            if bound is not None and any(math.isnan(b) for b in bound):
                raise ValueError(f"{name} must not contain NaN (use ±inf or None for no bound), got {bound}")
        if low is not None and high is not None and len(low) != len(high) and 1 not in (len(low), len(high)):
            raise ValueError(f"action_low and action_high must have the same length, got {low} and {high}")
        if low is not None and high is not None and len(low) == len(high) and any(
            lo > hi for lo, hi in zip(low, high, strict=True)
        ):
            raise ValueError(f"action_low must be <= action_high, got {self.action_low} and {self.action_high}")
        resolve_dtype(self.dtype)
        object.__setattr__(self, "device", check_device(self.device))
        low_seed, high_seed = SEED_RANGE
        if not is_int(self.seed) or not low_seed <= self.seed <= high_seed:
            raise ValueError(
                f"seed must be an integer in [-2**63, 2**64 - 1] (a torch generator seed), got {self.seed!r}"
            )
        object.__setattr__(self, "seed", int(self.seed))  # np.int64(3) -> 3 (JSON records, hashing)

    @property
    def adaptive(self) -> bool:
        """Whether λ is chosen each step (``temperature=None``) rather than fixed."""
        return self.temperature is None

    @property
    def ess_fraction(self) -> float:
        """The adaptive temperature's target ESS fraction: ``target_ess``, or :data:`DEFAULT_TARGET_ESS`."""
        return DEFAULT_TARGET_ESS if self.target_ess is None else float(self.target_ess)

    def resolved_noise_sigma(self) -> tuple[float, ...]:
        """σ per action dim (one value for all when given as one): ``noise_sigma``, or ``sigma_fraction``
        (default :data:`DEFAULT_SIGMA_FRACTION`) × the half-range ``(action_high − action_low) / 2``.

        Raises:
            ValueError: naming ``noise_sigma`` when it is None and a bound is missing or infinite (unbounded
                actions give no scale: pass ``noise_sigma=``), or the bounds give a zero half-range.
        """
        sigma = as_float_tuple("noise_sigma", self.noise_sigma)
        if sigma is not None:
            return sigma
        low = as_float_tuple("action_low", self.action_low)
        high = as_float_tuple("action_high", self.action_high)
        if low is None or high is None or not all(abs(b) < UNBOUNDED for b in (*low, *high)):
            raise ValueError(
                "noise_sigma=None takes σ from the action bounds, but the actions are unbounded "
                f"(action_low={self.action_low!r}, action_high={self.action_high!r}): pass noise_sigma= "
                "(a number or one per action dim), or finite action_low/action_high (a Box action space)"
            )
        if len(low) == 1 and len(high) > 1:
            low = low * len(high)
        if len(high) == 1 and len(low) > 1:
            high = high * len(low)
        fraction = DEFAULT_SIGMA_FRACTION if self.sigma_fraction is None else float(self.sigma_fraction)
        resolved = tuple(fraction * (hi - lo) / 2 for lo, hi in zip(low, high, strict=True))
        if any(s <= 0 for s in resolved):
            raise ValueError(
                f"noise_sigma=None takes σ from the action bounds, but a dimension has no range (action_low="
                f"{self.action_low!r}, action_high={self.action_high!r}): pass noise_sigma="
            )
        return resolved



@dataclass(frozen=True)
class BaselineConfig(PlannerConfig):
    """Hyperparameters the baselines Stein MPC and SVG-MPPI share: how they take their gradients and how their
    iterations move (their ``None`` defaults depend on ``grad_mode``, see :meth:`by_grad_mode`)."""

    grad_mode: GradMode = "score"
    """``"score"``: a sampled score (the original papers); ``"autograd"``: the cost gradient through the dynamics."""
    optimizer: Optimizer | None = None
    """How an iteration moves the particles (Stein MPC) or the guide (SVG-MPPI) along its direction. None:
    ``"sgd"`` in ``"score"`` mode (the original), ``"adam"`` in ``"autograd"`` mode (as the public SVMPC code;
    see :mod:`soppi_gym.core.optim`)."""
    gradient_noise_std: float = 0.0
    """Standard deviation of Gaussian noise added to every cost gradient the planner computes (the
    paper's noisy-gradient trials), drawn from the plan's own generator. 0: exact gradients.
    Needs ``grad_mode="autograd"``
    (score modes compute no gradient)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_optimizer(self.optimizer)
        if self.grad_mode not in ("score", "autograd"):
            raise ValueError(f"grad_mode must be 'score' or 'autograd', got {self.grad_mode!r}")
        check_number("gradient_noise_std", self.gradient_noise_std, positive=False)
        if self.gradient_noise_std > 0 and self.grad_mode != "autograd":
            raise ValueError(
                f"gradient_noise_std={self.gradient_noise_std!r} needs grad_mode='autograd' (the score mode "
                "computes no cost gradient to add noise to)"
            )

    def by_grad_mode(self, value: _T | None, score: Any, autograd: Any) -> _T | Any:
        """``value``, or where it is None the default of this ``grad_mode``: ``score`` or ``autograd`` (the
        baselines' step sizes, iteration counts and optimizer)."""
        if value is not None:
            return value
        return score if self.grad_mode == "score" else autograd


@dataclass
class PlanDiagnostics:
    """What the last control step computed, for plots and tests.

    Shapes: ``samples`` [K, H, nu] (the actions rolled out, after clamping and SVGD), ``noise``
    [K, H, nu] (the original ε), ``costs`` [K], ``weights`` [K], ``plan`` [H, nu] (u* before the shift).
    ``extras`` holds planner-specific tensors. SOPPI: ``"driving_step"`` and ``"repulsive_step"`` (0-d),
    the mean absolute action change per SVGD step from each term, ``ε |φ_driving|`` and
    ``ε |φ_repulsive|``, averaged over particles, timesteps and SVGD steps. Stein MPC: ``"particles"``
    [N, H, nu] and ``"particle_weights"`` [N] (the candidate first actions are ``particles[:, 0]``).
    MPPI, SOPPI and SVG-MPPI: ``"temperature"`` (0-d, the λ of the weights, fixed or adaptive) and ``"ess"``
    (0-d, their effective sample size ``(Σ w)² / Σ w²``).
    """

    samples: Tensor
    noise: Tensor
    costs: Tensor
    weights: Tensor
    plan: Tensor
    extras: dict[str, Tensor] = field(default_factory=dict)


@dataclass
class PlanState:
    """Everything a planner carries from one control step to the next.

    Attributes:
        nominal: U, the warm-started nominal action sequence [H, nu] (Stein MPC: its particles
            [N, H, nu]).
        generator: the random generator of the noise (each step returns an advanced copy).
        step: the number of control steps taken since the last reset.
        last: diagnostics of the last step (None before the first).
        carry: other planner-specific tensors carried across steps (SVG-MPPI: ``"guide"`` [H, nu]).
        planner: the class name of the planner that made the state (a planner refuses another's state, see
            :func:`soppi_gym.core.planner.check_plan_state`); None for a state made by hand, which is then
            checked by its shapes, dtype and device only.
    """

    nominal: Tensor
    generator: torch.Generator
    step: int = 0
    last: PlanDiagnostics | None = field(default=None, repr=False)
    carry: dict[str, Tensor] = field(default_factory=dict)
    planner: str | None = None
