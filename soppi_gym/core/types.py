"""Contracts shared by every planner: dynamics, costs, gradient sources and planner configs.

Shapes use K (number of sampled action sequences, "particles"), H or T (horizon), nx (state size) and
nu (action size). This module, like all of :mod:`soppi_gym.core`, depends on torch only.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import torch
from torch import Tensor

GradMode = Literal["score", "autograd"]
"""How a baseline estimates its gradients: ``"score"`` by sampling (the original papers; no
differentiable model needed) or ``"autograd"`` through the dynamics (as the SOPPI paper ran them)."""

__all__ = [
    "MAX_ITERATIONS",
    "SEED_RANGE",
    "Cost",
    "Dynamics",
    "GradMode",
    "GradientSource",
    "MPPIConfig",
    "Optimizer",
    "PlanDiagnostics",
    "PlanState",
    "SOPPIConfig",
    "SVGMPPIConfig",
    "SteinMPCConfig",
    "UpdateRule",
    "check_device",
    "resolve_dtype",
]

MAX_ITERATIONS = 10_000
"""Upper bound of the iteration counts (SOPPI's ``svgd_steps`` per timestep, Stein MPC's ``iterations``,
SVG-MPPI's ``guide_iterations`` per control step): larger values are rejected as typos rather than left to run
for hours."""

SEED_RANGE = (-(2**63), 2**64 - 1)
"""The seeds a torch generator accepts (``manual_seed`` takes a signed or unsigned 64-bit integer)."""

UpdateRule = Literal["noise", "samples"]

Optimizer = Literal["sgd", "adam"]
"""How the baselines' iterations move their particles along a direction d (SVGD direction or score):
``"sgd"``: ``θ ← θ + ε d``; ``"adam"``: Adam (Kingma and Ba 2015) ascending d with learning rate ε,
a fresh Adam state every control step. See :mod:`soppi_gym.core.optim`."""
"""How the weights update the plan.

``"noise"``: Algorithm 1 read literally, ``u* = U + Σ_k w_k ε^k`` with the original, unclamped noise ε.
``"samples"``: the weighted mean of the samples actually rolled out (clamped and, for SOPPI, moved by
SVGD), ``u* = Σ_k w_k v^k``.
"""


@runtime_checkable
class Dynamics(Protocol):
    """A batched discrete-time model ``x_{t+1} = f(x_t, u_t)``.

    Attributes:
        nx: state size.
        nu: action size.
        differentiable: whether ``step`` can be differentiated by autograd with respect to ``u``.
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


def resolve_dtype(dtype: str | torch.dtype) -> torch.dtype:
    """Turn ``"float32"``/``"float64"`` (or a torch floating dtype) into a ``torch.dtype``."""
    if isinstance(dtype, torch.dtype):
        resolved = dtype
    elif isinstance(dtype, str) and isinstance(getattr(torch, dtype, None), torch.dtype):
        resolved = getattr(torch, dtype)
    else:
        raise ValueError(f"dtype must be 'float32' or 'float64' (or a torch dtype), got {dtype!r}")
    if resolved not in (torch.float32, torch.float64):
        raise ValueError(f"dtype must be float32 or float64, got {resolved}")
    return resolved


def _is_int(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _check_positive_int(name: str, value: object) -> None:
    if not _is_int(value) or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


def _check_number(name: str, value: object, *, positive: bool, minimum: float = 0.0) -> None:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (value <= minimum if positive else value < minimum):
        expected = f"a finite number > {minimum:g}" if positive else f"a finite number >= {minimum:g}"
        raise ValueError(f"{name} must be {expected}, got {value!r}")


def _check_optimizer(value: object) -> None:
    if value is not None and value not in ("sgd", "adam"):
        raise ValueError(f"optimizer must be 'sgd', 'adam' or None, got {value!r}")


def _is_real(value: object) -> bool:
    # a real number (Python, NumPy or a 0-d tensor's float would pass float()); never bool, str or complex
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _as_float_tuple(name: str, value: float | Sequence[float] | None) -> tuple[float, ...] | None:
    if value is None:
        return None
    if isinstance(value, (str, bytes)):  # float("1") would accept a numeric string
        raise ValueError(f"{name} must be a number or a sequence of numbers, got the string {value!r}")
    try:
        values = (value,) if _is_real(value) else tuple(value)
    except TypeError:
        values = None
    if values is None or not all(_is_real(v) for v in values):
        raise ValueError(
            f"{name} must be a real number or a sequence of real numbers (not bool, str or complex), got {value!r}"
        )
    return tuple(float(v) for v in values)


def check_device(device: object) -> str:
    """The device string of a planner config: ``"cpu"``, ``"cuda"``, ``"cuda:<index>"`` or ``"mps"`` (a
    ``torch.device`` too), checked against what this torch build and machine offer.

    Raises:
        ValueError: for anything else, or a device that is not available here.
    """
    accepted = "'cpu', 'cuda', 'cuda:<index>' or 'mps' (a string or torch.device)"
    if not isinstance(device, (str, torch.device)):
        raise ValueError(f"device must be {accepted}, got {device!r}")
    try:
        resolved = torch.device(device)
    except (RuntimeError, ValueError):
        raise ValueError(f"device must be {accepted}, got {device!r}") from None
    if resolved.type == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0:
            raise ValueError(
                f"device={device!r} needs a CUDA GPU, but torch.cuda.is_available() is False here; use device='cpu'"
            )
        if resolved.index is not None and resolved.index >= count:
            raise ValueError(f"device={device!r}: this machine has {count} CUDA device(s), indices 0..{count - 1}")
    elif resolved.type == "mps":
        if not torch.backends.mps.is_available():
            raise ValueError(f"device={device!r} needs Apple's MPS backend, which is not available; use device='cpu'")
    elif resolved.type != "cpu":
        raise ValueError(f"device must be {accepted}, got {device!r}")
    return str(resolved) if isinstance(device, torch.device) else device


def _check_iterations(name: str, value: object, minimum: int) -> None:
    if not _is_int(value) or not minimum <= value <= MAX_ITERATIONS:
        raise ValueError(f"{name} must be an integer in [{minimum}, {MAX_ITERATIONS}], got {value!r}")


@dataclass(frozen=True)
class PlannerConfig:
    """Hyperparameters every sampling planner shares (one frozen dataclass per planner extends it).

    The same fields are the agent's keyword arguments, the Hydra schema and the record stored with
    results.
    """

    num_samples: int = 500
    """K, the number of sampled action sequences per control step."""
    horizon: int = 80
    """H, the number of timesteps each sequence is rolled out for."""
    noise_sigma: float | tuple[float, ...] = 3.0
    """σ, the standard deviation of the Gaussian action noise ε (one value, or one per action dim)."""
    temperature: float = 10.0
    """λ (>= 1e-30), the temperature of the weights ``w = softmax(-(S - min S) / λ)``."""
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
        _check_positive_int("num_samples", self.num_samples)
        _check_positive_int("horizon", self.horizon)
        sigma = _as_float_tuple("noise_sigma", self.noise_sigma)
        if not sigma or any(not math.isfinite(s) or s <= 0 for s in sigma):
            raise ValueError(f"noise_sigma must be > 0 (a number or one per action dim), got {self.noise_sigma!r}")
        _check_number("temperature", self.temperature, positive=True, minimum=1e-30)
        low = _as_float_tuple("action_low", self.action_low)
        high = _as_float_tuple("action_high", self.action_high)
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
        if not _is_int(self.seed) or not low_seed <= self.seed <= high_seed:
            raise ValueError(
                f"seed must be an integer in [-2**63, 2**64 - 1] (a torch generator seed), got {self.seed!r}"
            )
        object.__setattr__(self, "seed", int(self.seed))  # np.int64(3) -> 3 (JSON records, hashing)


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
    MPPI: the rollout and costs of the whole horizon as one program (cart-pole, K=1000, H=80: ~2 ms per
    control step against ~6 eager, after ~50 s of compiling). SOPPI: programs of ``compile_timesteps``
    timesteps (M SVGD steps with the gradient through ``torch.func.grad``, then the dynamics step);
    with ``kernel="binned"`` ~15 ms per control step at K=500 against ~93 eager, after ~60 s of
    compiling; with the exact kernel ~2.5x faster at K=500 and less at larger K (its K×K kernel is
    memory-bound either way)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.update not in ("noise", "samples"):
            raise ValueError(f"update must be 'noise' or 'samples', got {self.update!r}")
        if not isinstance(self.compile, bool):
            raise ValueError(f"compile must be True or False, got {self.compile!r}")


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
    of compiled code costs ~60-100 µs of guards and wrappers, so consecutive timesteps share one; the
    compile time grows with it (cart-pole, binned kernel, K=500, H=80: 1 / 2 / 4 / 8 timesteps gave
    21.3 / 18.9 / 15.1 / 15.8 ms per control step after 35 / 42 / 60 / 92 s of compiling)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_iterations("svgd_steps", self.svgd_steps, 0)
        _check_number("svgd_step_size", self.svgd_step_size, positive=False)
        _check_number("likelihood_scale", self.likelihood_scale, positive=False)
        if self.bandwidth is not None:
            _check_number("bandwidth", self.bandwidth, positive=True)
        _check_positive_int("median_subsample", self.median_subsample)
        _check_number("gradient_noise_std", self.gradient_noise_std, positive=False)
        if self.kernel not in ("exact", "binned"):
            raise ValueError(f"kernel must be 'exact' or 'binned', got {self.kernel!r}")
        if not _is_int(self.kernel_bins) or self.kernel_bins < 2:
            raise ValueError(f"kernel_bins must be an integer >= 2, got {self.kernel_bins!r}")
        _check_positive_int("compile_timesteps", self.compile_timesteps)


@dataclass(frozen=True)
class SteinMPCConfig(PlannerConfig):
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
    optimizer: Optimizer | None = None
    """How an iteration moves the particles along φ. None: ``"sgd"`` in ``"score"`` mode (the original),
    ``"adam"`` in ``"autograd"`` mode (as the public SVMPC code; see :mod:`soppi_gym.core.optim`)."""
    prior_sigma: float | None = None
    """σ_p of each mixture component of the prior (and of the initial particles). None: ``noise_sigma``;
    ``math.inf``: no prior."""
    bandwidth: float | None = None
    """h of the RBF kernel over whole sequences. None: ``median_{i<j} ‖θ_i − θ_j‖² / log(N + 1)``."""
    grad_mode: GradMode = "score"
    """``"score"``: sampled score (the original); ``"autograd"``: cost gradient through the dynamics."""
    gradient_noise_std: float = 0.0
    """Standard deviation of Gaussian noise added to every cost gradient the planner computes (the
    paper's noisy-gradient trials), drawn from the plan's own generator. 0: exact gradients.
    Needs ``grad_mode="autograd"``
    (score modes compute no gradient)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_positive_int("num_particles", self.num_particles)
        if self.iterations is not None:
            _check_iterations("iterations", self.iterations, 1)
        if self.step_size is not None:
            _check_number("step_size", self.step_size, positive=False)
        if self.prior_sigma is not None and not (
            isinstance(self.prior_sigma, numbers.Real) and not isinstance(self.prior_sigma, bool)
            and self.prior_sigma > 0
        ):
            raise ValueError(f"prior_sigma must be > 0 (math.inf for no prior) or None, got {self.prior_sigma!r}")
        if self.bandwidth is not None:
            _check_number("bandwidth", self.bandwidth, positive=True)
        _check_optimizer(self.optimizer)
        if self.grad_mode not in ("score", "autograd"):
            raise ValueError(f"grad_mode must be 'score' or 'autograd', got {self.grad_mode!r}")
        _check_number("gradient_noise_std", self.gradient_noise_std, positive=False)
        if self.gradient_noise_std > 0 and self.grad_mode != "autograd":
            raise ValueError(
                f"gradient_noise_std={self.gradient_noise_std!r} needs grad_mode='autograd' (the score mode "
                "computes no cost gradient to add noise to)"
            )
        if self.num_samples < self.num_particles and self.grad_mode == "score":
            raise ValueError(
                f"num_samples must be >= num_particles in 'score' mode (each particle needs samples), "
                f"got {self.num_samples} < {self.num_particles}"
            )


@dataclass(frozen=True)
class SVGMPPIConfig(MPPIConfig):
    """Hyperparameters of SVG-MPPI (Honda, Akai, Suzuki, ICRA 2024). ``num_samples`` (K) is the final
    MPPI step's sample count; the guide's iterations add ``guide_samples`` rollouts each."""

    guide_samples: int = 100
    """Samples around the guide per iteration, to estimate its gradient (``"score"`` mode)."""
    guide_iterations: int | None = None
    """L, guide updates per control step (1 to :data:`MAX_ITERATIONS`). None: 10 (``"score"``) or 100
    (``"autograd"``)."""
    guide_step_size: float | None = None
    """η of ``g ← g + η s`` (or Adam's learning rate). None: ``σ_g² / 2`` (``"score"``: a damped MPPI step)
    or 0.05 (``"autograd"``)."""
    optimizer: Optimizer | None = None
    """How an iteration moves the guide along s. None: ``"sgd"`` in ``"score"`` mode (the original),
    ``"adam"`` in ``"autograd"`` mode (see :mod:`soppi_gym.core.optim`)."""
    guide_noise_sigma: float | None = None
    """σ_g of the guide's gradient samples. None: ``noise_sigma``."""
    sigma_range: tuple[float, float] = (1.0, 3.0)
    """The fitted per-timestep sampling std is clamped to ``[lo·σ, hi·σ]``. The fit almost never decides
    (the cost-weighted std of ~L nearly equal iterates is tiny), so ``lo`` is in effect the sampling std.
    Default ``lo = 1``: never narrower than MPPI's σ. The reference code's ratio (0.3, its steering
    task's min/default covariance) made the autograd mode drift the cart-pole's cart by 1.5–2.6 m."""
    prior_weight: float = 0.1
    """α of the prior term ``λ (1 − α) Σ_t (U_t − μ_t) ε_t / σ_t²`` pulling the MPPI step toward the nominal."""
    grad_mode: GradMode = "score"
    """``"score"``: the guide's gradient from samples (the original); ``"autograd"``: through the dynamics."""
    gradient_noise_std: float = 0.0
    """Standard deviation of Gaussian noise added to every cost gradient the planner computes (the
    paper's noisy-gradient trials), drawn from the plan's own generator. 0: exact gradients.
    Needs ``grad_mode="autograd"``
    (score modes compute no gradient)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_positive_int("guide_samples", self.guide_samples)
        if self.guide_iterations is not None:
            _check_iterations("guide_iterations", self.guide_iterations, 1)
        if self.guide_step_size is not None:
            _check_number("guide_step_size", self.guide_step_size, positive=False)
        if self.guide_noise_sigma is not None:
            _check_number("guide_noise_sigma", self.guide_noise_sigma, positive=True)
        try:
            low_high = tuple(self.sigma_range)
        except TypeError:
            low_high = ()
        numeric = all(isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v) for v in low_high)
        if len(low_high) != 2 or not numeric or not 0 < low_high[0] <= low_high[1]:
            raise ValueError(f"sigma_range must be (lo, hi) with 0 < lo <= hi, got {self.sigma_range!r}")
        _check_optimizer(self.optimizer)
        _check_number("prior_weight", self.prior_weight, positive=False)
        if self.prior_weight > 1:
            raise ValueError(f"prior_weight must be in [0, 1], got {self.prior_weight!r}")
        if self.grad_mode not in ("score", "autograd"):
            raise ValueError(f"grad_mode must be 'score' or 'autograd', got {self.grad_mode!r}")
        _check_number("gradient_noise_std", self.gradient_noise_std, positive=False)
        if self.gradient_noise_std > 0 and self.grad_mode != "autograd":
            raise ValueError(
                f"gradient_noise_std={self.gradient_noise_std!r} needs grad_mode='autograd' (the score mode "
                "computes no cost gradient to add noise to)"
            )


@dataclass
class PlanDiagnostics:
    """What the last control step computed, for plots and tests.

    Shapes: ``samples`` [K, H, nu] (the actions rolled out, after clamping and SVGD), ``noise``
    [K, H, nu] (the original ε), ``costs`` [K], ``weights`` [K], ``plan`` [H, nu] (u* before the shift).
    ``extras`` holds planner-specific tensors. SOPPI: ``"driving_step"`` and ``"repulsive_step"`` (0-d),
    the mean absolute action change per SVGD step from each term, ``ε |φ_driving|`` and
    ``ε |φ_repulsive|``, averaged over particles, timesteps and SVGD steps. Stein MPC: ``"particles"``
    [N, H, nu] and ``"particle_weights"`` [N] (the candidate first actions are ``particles[:, 0]``).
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
