"""Value checks shared by the planner configs: each raises ``ValueError`` naming the field and what it expects.

The configs call these in ``__post_init__``, so a bad hyperparameter fails where it is written, never mid-plan.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import torch

__all__ = [
    "MAX_ITERATIONS",
    "SEED_RANGE",
    "as_float_tuple",
    "check_device",
    "check_iterations",
    "check_number",
    "check_optimizer",
    "check_positive_int",
    "check_svgd_fields",
    "check_update",
    "is_int",
    "is_real",
    "resolve_dtype",
]

MAX_ITERATIONS = 10_000
"""Upper bound of the iteration counts (SOPPI's ``svgd_steps`` per timestep, Stein MPC's ``iterations``,
SVG-MPPI's ``guide_iterations`` per control step): larger values are rejected as typos rather than left to run
for hours."""

SEED_RANGE = (-(2**63), 2**64 - 1)
"""The seeds a torch generator accepts (``manual_seed`` takes a signed or unsigned 64-bit integer)."""


def is_int(value: object) -> bool:
    """Whether ``value`` is an integer (Python or NumPy), never a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_real(value: object) -> bool:
    """Whether ``value`` is a real number (Python, NumPy or a 0-d tensor's float), never bool, str or complex."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_positive_int(name: str, value: object) -> None:
    """``value`` must be an integer > 0."""
    if not is_int(value) or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


def check_number(name: str, value: object, *, positive: bool, minimum: float = 0.0) -> None:
    """``value`` must be a finite real number ``> minimum`` (``positive=True``) or ``>= minimum``."""
    ok = is_real(value) and math.isfinite(value)
    if not ok or (value <= minimum if positive else value < minimum):
        expected = f"a finite number > {minimum:g}" if positive else f"a finite number >= {minimum:g}"
        raise ValueError(f"{name} must be {expected}, got {value!r}")


def check_iterations(name: str, value: object, minimum: int) -> None:
    """``value`` must be an integer in ``[minimum, MAX_ITERATIONS]``."""
    if not is_int(value) or not minimum <= value <= MAX_ITERATIONS:
        raise ValueError(f"{name} must be an integer in [{minimum}, {MAX_ITERATIONS}], got {value!r}")


def check_update(value: object) -> None:
    """``value`` must be an update rule, ``"noise"`` or ``"samples"`` (see :data:`soppi_gym.core.types.UpdateRule`)."""
    if value not in ("noise", "samples"):
        raise ValueError(f"update must be 'noise' or 'samples', got {value!r}")


def check_optimizer(value: object) -> None:
    """``value`` must be ``"sgd"``, ``"adam"`` or None (see :data:`soppi_gym.core.types.Optimizer`)."""
    if value is not None and value not in ("sgd", "adam"):
        raise ValueError(f"optimizer must be 'sgd', 'adam' or None, got {value!r}")


def as_float_tuple(name: str, value: float | Sequence[float] | None) -> tuple[float, ...] | None:
    """A number or a sequence of numbers as a tuple of floats (None stays None); strings are refused."""
    if value is None:
        return None
    if isinstance(value, (str, bytes)):  # float("1") would accept a numeric string
        raise ValueError(f"{name} must be a number or a sequence of numbers, got the string {value!r}")
    try:
        values = (value,) if is_real(value) else tuple(value)
    except TypeError:
        values = None
    if values is None or not all(is_real(v) for v in values):
        raise ValueError(
            f"{name} must be a real number or a sequence of real numbers (not bool, str or complex), got {value!r}"
        )
    return tuple(float(v) for v in values)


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


def check_svgd_fields(config: object) -> None:
    """The SVGD fields SOPPI and Posterior SOPPI share: ``svgd_steps`` (an integer >= 0), ``svgd_step_size``,
    ``gradient_noise_std`` (>= 0), ``bandwidth`` (None or > 0), ``median_subsample`` (> 0), ``kernel``
    (``"exact"`` or ``"binned"``) and ``kernel_bins`` (an integer >= 2)."""
    check_iterations("svgd_steps", config.svgd_steps, 0)
    check_number("svgd_step_size", config.svgd_step_size, positive=False)
    if config.bandwidth is not None:
        check_number("bandwidth", config.bandwidth, positive=True)
    check_positive_int("median_subsample", config.median_subsample)
    check_number("gradient_noise_std", config.gradient_noise_std, positive=False)
    if config.kernel not in ("exact", "binned"):
        raise ValueError(f"kernel must be 'exact' or 'binned', got {config.kernel!r}")
    if not is_int(config.kernel_bins) or config.kernel_bins < 2:
        raise ValueError(f"kernel_bins must be an integer >= 2, got {config.kernel_bins!r}")
