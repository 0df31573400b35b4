"""Milliseconds per control step on a GPU (or any torch device) for K up to 65536: MPPI, SOPPI M=1 with
the exact kernel and with the binned 1-D kernel, on the cart-pole swing-up (H=80, float32); opt-in
``--cases mppi_compiled soppi_m1_binned_compiled`` with ``compile=True`` (compiling in the warm-up).

Each case runs on ``--device`` (default ``cuda``), after two warm-up steps; every timed step ends with
``torch.cuda.synchronize()`` on CUDA, so the times include the whole step. SOPPI's exact kernel is
skipped where its K×K float32 buffer would not fit ``--max-kernel-gb`` (default 8 GB). Peak device
memory is reported on CUDA.

    python benchmarks/gpu.py                                   # K in {1024, 4096, 16384, 65536}, cuda
    python benchmarks/gpu.py --device cpu --sizes 64 --repeats 2   # a smoke run without a GPU

Prints a table and one JSON line per case.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from soppi_gym.core import MPPIConfig, MPPIPlanner, SOPPIConfig, SOPPIPlanner
from soppi_gym.envs.cartpole_swingup import cartpole_swingup_cost
from soppi_gym.models.cartpole import CartPoleDynamics

CASES = ("mppi", "soppi_m1", "soppi_m1_binned", "mppi_compiled", "soppi_m1_binned_compiled")
DEFAULT_CASES = CASES[:3]  # the *_compiled cases compile for ~1 min per K first (opt-in)


def build(name: str, K: int, horizon: int, device: str):
    """The planner of case ``name`` and its initial plan state."""
    common = dict(num_samples=K, horizon=horizon, noise_sigma=3.0, temperature=10.0, action_low=-10.0,
                  action_high=10.0, dtype="float32", device=device)
    dynamics, cost = CartPoleDynamics(), cartpole_swingup_cost()
    compile = name.endswith("_compiled")
    if name.startswith("mppi"):
        planner = MPPIPlanner(MPPIConfig(**common, compile=compile), dynamics, cost)
    else:
        kernel = "binned" if "binned" in name else "exact"
        planner = SOPPIPlanner(SOPPIConfig(**common, svgd_steps=1, kernel=kernel, compile=compile), dynamics, cost)
    return planner, planner.initial_state()


def main() -> None:
    """Run the benchmark (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda")
    parser.add_argument("--sizes", type=int, nargs="*", default=[1024, 4096, 16384, 65536])
    parser.add_argument("--horizon", type=int, default=80)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--cases", nargs="*", default=list(DEFAULT_CASES), choices=CASES,
                        help="the *_compiled cases (torch.compile; the first step of each K compiles) are opt-in")
    parser.add_argument("--max-kernel-gb", type=float, default=8.0, help="skip the exact kernel above this size")
    args = parser.parse_args()
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit("no CUDA device here; pass --device cpu for a smoke run")
    cuda = device.type == "cuda"
    print(f"device {device} ({torch.cuda.get_device_name(device) if cuda else 'cpu'}), H={args.horizon}")
    print(f"{'case':<18}{'K':>7}{'ms/step':>10}{'peak MB':>10}")
    x0 = torch.tensor([0.1, 0.5, 2.0, 1.0], device=device)
    for K in args.sizes:
        for name in args.cases:
            kernel_gb = K * K * 4 / 1e9
            if name == "soppi_m1" and kernel_gb > args.max_kernel_gb:
                print(f"{name:<18}{K:>7}{'skipped':>10}  (K×K kernel {kernel_gb:.0f} GB)")
                continue
            planner, state = build(name, K, args.horizon, args.device)
            if cuda:
                torch.cuda.reset_peak_memory_stats(device)
            times = []
            for i in range(args.repeats + 2):
                start = time.perf_counter()
                _, state = planner.plan(x0, state)
                if cuda:
                    torch.cuda.synchronize(device)
                if i >= 2:
                    times.append(time.perf_counter() - start)
            ms = 1000 * statistics.median(times)
            peak = torch.cuda.max_memory_allocated(device) / 2**20 if cuda else None
            print(f"{name:<18}{K:>7}{ms:>10.2f}{'-' if peak is None else f'{peak:.0f}':>10}", flush=True)
            compile_s = sum(getattr(planner, "compile_seconds", {}).values()) or None
            print(json.dumps({"case": name, "K": K, "horizon": args.horizon, "device": str(device), "ms": ms,
                              "peak_mb": peak, "compile_s": compile_s}))
            del planner, state
            if cuda:
                torch.cuda.empty_cache()


if __name__ == "__main__":
    main()
