"""Update rules for the baselines' particle iterations: plain steps (``"sgd"``) and Adam (``"adam"``).

The SOPPI paper ran Stein MPC and SVG-MPPI with model gradients at "a learning rate of 0.05 over 100
iterations". The public SVMPC code (lubaroli/dust, ``SVGD``: ``optim.Adam``, ``n_steps=100``) and the
SVMPC baseline of UM-ARM-Lab/ccai (Adam, 100 iterations) both iterate with Adam, whose steps are about
the learning rate per coordinate whatever the gradient's scale; read that way the paper's setting is
well defined, while a plain step of 0.05 on ``∇C / λ`` depends on the cost's units. So autograd mode
uses Adam by default. A fresh Adam state starts every control step: moment estimates carried across
steps would refer to timesteps before the shift.
"""

from __future__ import annotations

import torch
from torch import Tensor

from soppi_gym.core.types import Optimizer

__all__ = ["AscentOptimizer"]


class AscentOptimizer:
    """Ascends a direction ``d`` (an SVGD direction or a score), one call of :meth:`step` per iteration.

    Args:
        kind: ``"sgd"`` or ``"adam"``.
        step_size: ε, a tensor broadcastable to the parameters (per action dim).
        betas, eps: Adam's constants (PyTorch's defaults).
    """

    def __init__(self, kind: Optimizer, step_size: Tensor, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8) -> None:
        if kind not in ("sgd", "adam"):
            raise ValueError(f"optimizer must be 'sgd' or 'adam', got {kind!r}")
        self.kind = kind
        self.step_size = step_size
        self.betas = betas
        self.eps = eps
        self._first: Tensor | None = None
        self._second: Tensor | None = None
        self._count = 0

    def step(self, params: Tensor, direction: Tensor) -> Tensor:
        """The moved parameters (a new tensor); ``params`` is not modified. Non-finite entries of the
        direction count as 0."""
        direction = torch.nan_to_num(direction, nan=0.0, posinf=0.0, neginf=0.0)
        if self.kind == "sgd":
            return torch.addcmul(params, direction, self.step_size)
        beta1, beta2 = self.betas
        if self._first is None:
            self._first = torch.zeros_like(direction)
            self._second = torch.zeros_like(direction)
        self._count += 1
        self._first.mul_(beta1).add_(direction, alpha=1 - beta1)
        self._second.mul_(beta2).addcmul_(direction, direction, value=1 - beta2)
        first_hat = self._first / (1 - beta1**self._count)
        denominator = (self._second / (1 - beta2**self._count)).sqrt_().add_(self.eps)
        return torch.addcmul(params, first_hat / denominator, self.step_size)
