"""Plain functions as task costs: ``cost(x_next [K, nx], u [K, nu]) -> [K]``.

:func:`as_cost` accepts either a :class:`~soppi_gym.core.types.Cost` object (``running``/``terminal``) or
a batched callable; the callable is evaluated on the flattened ``[K·H, nx]`` states of a whole
trajectory at once, so it needs to handle one leading batch dimension only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from torch import Tensor

from soppi_gym.core import Cost

__all__ = ["CallableCost", "as_cost"]

CostFunction = Callable[[Tensor, Tensor], Tensor]


class CallableCost:
    """A batched cost function ``running(x_next [N, nx], u [N, nu]) -> [N]`` (and optionally
    ``terminal(x [K, nx]) -> [K]``) behind the :class:`~soppi_gym.core.types.Cost` contract.

    Args:
        running: the running cost of reaching ``x_next`` with action ``u``.
        terminal: the terminal cost of the last state (None: zero).
    """

    def __init__(self, running: CostFunction, terminal: Callable[[Tensor], Tensor] | None = None) -> None:
        if not callable(running):
            raise TypeError(f"running must be callable, got {type(running).__name__}")
        if terminal is not None and not callable(terminal):
            raise TypeError(f"terminal must be callable or None, got {type(terminal).__name__}")
        self.running_function = running
        self.terminal_function = terminal

    def running(self, x_next: Tensor, u: Tensor, t: int = 0) -> Tensor:
        """The function on ``[N, nx]``, ``[N, nu]`` rows; shapes [..., nx], [..., nu] -> [...]."""
        lead = x_next.shape[:-1]
        flat = self.running_function(x_next.reshape(-1, x_next.shape[-1]), u.reshape(-1, u.shape[-1]))
        if not isinstance(flat, Tensor) or flat.shape != (lead.numel(),):
            shape = tuple(flat.shape) if isinstance(flat, Tensor) else type(flat).__name__
            raise ValueError(
                f"the cost function must return a tensor of shape [N] for N = {lead.numel()} states, got {shape}"
            )
        return flat.reshape(lead)

    def terminal(self, x: Tensor) -> Tensor:
        """The terminal function, or zeros. Shape: [K, nx] -> [K]."""
        if self.terminal_function is None:
            return torch.zeros(x.shape[:-1], dtype=x.dtype, device=x.device)
        value = self.terminal_function(x)
        if not isinstance(value, Tensor) or value.shape != x.shape[:-1]:
            shape = tuple(value.shape) if isinstance(value, Tensor) else type(value).__name__
            raise ValueError(f"the terminal cost must return a tensor of shape {tuple(x.shape[:-1])}, got {shape}")
        return value


def as_cost(cost: Any, terminal_cost: Callable[[Tensor], Tensor] | None = None) -> Cost:
    """A :class:`~soppi_gym.core.types.Cost` from a cost object or a batched function.

    Args:
        cost: an object with ``running`` and ``terminal``, or a callable ``cost(x_next, u) -> [K]``.
        terminal_cost: with a callable ``cost``, an optional ``terminal_cost(x [K, nx]) -> [K]``.

    Raises:
        TypeError: when ``cost`` is neither; ValueError when a terminal cost is given with a cost object.
    """
    if hasattr(cost, "running") and hasattr(cost, "terminal"):
        if terminal_cost is not None:
            raise ValueError("terminal_cost= goes with a cost function; this cost object has its own terminal()")
        return cost
    if callable(cost):
        return CallableCost(cost, terminal_cost)
    raise TypeError(
        f"cost must be a Cost (with running() and terminal()) or a function cost(x_next, u) -> [K], "
        f"got {type(cost).__name__}"
    )
