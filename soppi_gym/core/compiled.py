"""Compiled execution (``compile=True``): MPPI's and SOPPI's rollouts as ``torch.compile``d programs.

The algorithms stay in their modules; this one only decides how their arithmetic runs. Results equal eager
to float rounding (``tests/test_compile.py``). The first call of each sample shape (K, H, nu) compiles, and
its seconds are kept in ``seconds`` (the planner's ``compile_seconds``). While compiling, and only then,
:func:`compiling` raises dynamo's recompile limit and quiets inductor's expected messages; nothing here
changes a process-wide setting for longer than that.

- MPPI (:class:`CompiledMPPI`): the rollout and the costs of the whole horizon as one program.
- SOPPI (:class:`CompiledSOPPI`): with the default autograd gradient (taken with ``torch.func.grad``), each
  ``config.compile_timesteps`` consecutive timesteps are one program: per timestep the M SVGD steps
  (gradient, bandwidth, kernel, update) and the dynamics step, with the noise drawn outside in the eager
  order. For other gradient sources and for models that step outside torch (MuJoCo's finite differences,
  learned-model surrogates) the SVGD step is compiled with a graph break at the gradient, and the dynamics
  step runs eager.
"""

from __future__ import annotations

import contextlib
import logging
import time
import warnings
from collections.abc import Iterator

import torch
from torch import Tensor

from soppi_gym.core.gradients import AutogradGradient, gradient_noise
from soppi_gym.core.planner import Planner
from soppi_gym.core.rollout import rollout_costs, running_cost

__all__ = ["RECOMPILE_LIMIT", "CompiledMPPI", "CompiledSOPPI", "compiling"]

RECOMPILE_LIMIT = 64
"""The recompile limit while compiling: dynamo keeps its compiled graphs per code object and gives up (runs
eager) after ``torch._dynamo.config.recompile_limit`` (8) variants; every planner and shape adds a few."""


@contextlib.contextmanager
def compiling() -> Iterator[None]:
    """The scope of a compiling call: dynamo's ``recompile_limit`` at least :data:`RECOMPILE_LIMIT`, and quiet
    the two messages inductor gives as intended (it leaves the binned kernel's complex FFT to aten, a warning;
    its C++ wrapper calls some aten ops through its proxy executor, a log line per op and program). Every
    setting is restored on exit."""
    import torch._dynamo  # (loaded by torch.compile; imported here for a standalone use)

    inductor_log = logging.getLogger("torch._inductor.ir")
    level = inductor_log.level
    inductor_log.setLevel(logging.ERROR)
    try:
        limit = max(torch._dynamo.config.recompile_limit, RECOMPILE_LIMIT)
        with torch._dynamo.config.patch(recompile_limit=limit), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Torchinductor does not support .*complex")
            yield
    finally:
        inductor_log.setLevel(level)


class CompiledMPPI:
    """MPPI's rollout and costs as one compiled program, compiled on first use and once per sample shape.

    Args:
        planner: the MPPI planner (its dynamics and cost).
    """

    def __init__(self, planner: Planner) -> None:
        self.dynamics, self.cost = planner.dynamics, planner.cost
        self.seconds: dict[tuple[int, ...], float] = {}
        """Seconds of the first (compiling) call per sample shape (K, H, nu)."""
        self._program = None

    def evaluate(self, x0: Tensor, samples: Tensor, generator: torch.Generator) -> tuple[Tensor, Tensor, dict]:
        """``(S [K], samples, {})`` for samples [K, H, nu] from ``x0`` [nx], as :meth:`MPPIPlanner.evaluate`."""
        if self._program is None:
            self._program = torch.compile(self._rollout_and_costs, dynamic=False)
        shape = tuple(samples.shape)
        if shape in self.seconds:
            return self._program(x0, samples), samples, {}
        start = time.perf_counter()
        with compiling():
            costs = self._program(x0, samples)
        self.seconds[shape] = time.perf_counter() - start
        return costs, samples, {}

    def _rollout_and_costs(self, x0: Tensor, samples: Tensor) -> Tensor:
        # a plain step loop (a model's fused rollout writes into buffers with out=, which compiles badly) that
        # adds each step's running cost as it goes: no [K, H, nx] state buffer is realised, and each timestep's
        # actions are one contiguous row, so inductor vectorises the step (strided [K, H] reads compile to
        # scalar loops)
        rows = samples.transpose(0, 1).contiguous()  # [H, K, nu]
        x = x0.expand(samples.shape[0], -1)
        total = torch.zeros(samples.shape[0], dtype=samples.dtype, device=samples.device)
        for t in range(samples.shape[1]):
            x_next = self.dynamics.step(x, rows[t])
            total = total + running_cost(self.cost, x_next, rows[t], t, x)
            x = x_next
        return total + self.cost.terminal(x)


class CompiledSOPPI:
    """SOPPI's rollout with per-timestep SVGD as compiled code (see the module's docstring).

    Args:
        planner: the SOPPI planner; its :meth:`~soppi_gym.core.soppi.SOPPIPlanner.refine` is the arithmetic
            compiled.
    """

    def __init__(self, planner: Planner) -> None:
        self.planner = planner
        self.seconds: dict[tuple[int, ...], float] = {}
        """Seconds of the first (compiling) rollout per sample shape (K, H, nu)."""
        self.functional_gradient = isinstance(planner.gradient_source, AutogradGradient)
        """Whether whole timesteps are one program (the default autograd gradient, through ``torch.func.grad``;
        False after the first rollout found a model that steps outside torch)."""
        self._refine = torch.compile(planner.refine)
        # inductor's C++ wrapper: the generated program's buffer and extern-call bookkeeping runs in C++, not
        # Python (~50 µs less per call on the cart-pole; it compiles longer)
        self._timesteps = torch.compile(self._timesteps_program, options={"cpp_wrapper": True})

    def evaluate(self, x0: Tensor, samples: Tensor, generator: torch.Generator) -> tuple[Tensor, Tensor, dict]:
        """``(S [K], the moved samples [K, H, nu], extras)``, as :meth:`MPPIPlanner.evaluate`."""
        states, moved, extras = self.rollout(x0, samples, generator)
        return rollout_costs(self.planner.cost, states, moved, x0), moved, extras

    def rollout(
        self, x0: Tensor, samples: Tensor, generator: torch.Generator | None
    ) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
        """:meth:`~soppi_gym.core.soppi.SOPPIPlanner.rollout` compiled: ``(states [K, H, nx], moved actions
        [K, H, nu], extras)``."""
        shape = tuple(samples.shape)
        if shape in self.seconds:
            return self._rollout(x0, samples, generator)
        if self.functional_gradient:
            x, v = x0.expand(shape[0], -1), samples[:, 0]
            gradient = self.planner.gradient_source
            gradient.warm_up(x, v)
            try:  # a model that steps outside torch (MuJoCo's finite differences) cannot run under
                gradient.functional(x, v, 0)  # torch.func.grad: take its gradient with autograd.grad
            except (RuntimeError, NotImplementedError, TypeError):
                self.functional_gradient = False
        start = time.perf_counter()
        with compiling():
            result = self._rollout(x0, samples, generator)
        self.seconds[shape] = time.perf_counter() - start
        return result

    def _rollout(
        self, x0: Tensor, samples: Tensor, generator: torch.Generator | None
    ) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
        planner = self.planner
        if not self.functional_gradient:  # the eager loop, its SVGD step compiled
            return planner.rollout(x0, samples, generator, refine=self._refine)
        cfg = planner.config
        K, H, _ = samples.shape
        moved = samples.clone()
        states = torch.empty((K, H, planner.nx), dtype=samples.dtype, device=samples.device)
        workspace = planner.kernel_workspace(K)
        sums: list[Tensor] = []
        x = x0.expand(K, -1)
        for start in range(0, H, cfg.compile_timesteps):
            stop = min(start + cfg.compile_timesteps, H)
            # each SVGD step's noise is drawn here, in the eager path's order, from the plan's generator
            noises = [gradient_noise(cfg.gradient_noise_std, moved[:, 0], generator)
                      for _ in range((stop - start) * cfg.svgd_steps)]
            x, moved[:, start:stop], states[:, start:stop], chunk_sums = self._timesteps(
                x, moved[:, start:stop], start, noises, workspace)
            sums.append(chunk_sums)
        return states, moved, planner.svgd_extras(sums)

    def _timesteps_program(
        self, x: Tensor, actions: Tensor, start: int, noises: list[Tensor | None], workspace: Tensor | None
    ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        # the compiled program of timesteps start .. start + C - 1 (actions [K, C, nu]): for each, M SVGD steps,
        # then the dynamics step; returns (x after the last, moved actions [K, C, nu], states [K, C, nx],
        # [Σ|driving|, Σ|repulsive|] of each SVGD step, flattened)
        planner = self.planner
        sums, moved, states = [], [], []
        noise_of = iter(noises)
        for offset in range(actions.shape[1]):
            v = actions[:, offset]
            for _ in range(planner.config.svgd_steps):
                v, driving, repulsive = planner.refine(x, v, start + offset, next(noise_of), workspace,
                                                       functional=True)
                sums += [driving, repulsive]
            x = planner.dynamics.step(x, v)
            moved.append(v)
            states.append(x)
        return x, torch.stack(moved, dim=1), torch.stack(states, dim=1), torch.stack(sums)
