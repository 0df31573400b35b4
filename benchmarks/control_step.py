"""Median milliseconds per control step: our MPPI and SOPPI (M=1, M=5; M=1 with the binned kernel) against
pytorch_mppi, and Posterior SOPPI (an extension; M=1, exact or binned kernel) against MPPI.

All planners get the same cart-pole dynamics (Florian, with friction), the same swing-up cost, K, H=80,
σ=3 N, λ=10, ±10 N bounds, float32 and one CPU thread. They are timed in one process, after warm-up,
**interleaved** (one control step of each planner per round), so that the machine's drifting load hits
every planner alike and the ratios are fair. SOPPI's time is split into rollout, gradient, kernel
(median bandwidth + SVGD direction) and weighting; Posterior SOPPI's into gradient (the forward + adjoint pass),
kernel (batched median + SVGD directions), weighting and rollout (the rest: the final rollout, noise,
score). Peak memory is measured per case in a subprocess
of its own (peak RSS is a per-process high-water mark).

    python benchmarks/control_step.py --quick      # K in {500, 1000}
    python benchmarks/control_step.py              # K in {100, 500, 1000, 4000}
    python benchmarks/control_step.py --planners mppi soppi_m1_binned --sizes 1000 4000 16384   # K^a fits
    python benchmarks/control_step.py --planners mppi soppi_m1_binned --sizes 1000 --horizons 20 40 80 160
    python benchmarks/control_step.py --planners mppi soppi_m1_binned soppi_m1_binned_compiled --sizes 500 1000
    python benchmarks/control_step.py --planners mppi posterior_soppi posterior_soppi_binned --sizes 1000 --no-memory

Prints a table, one JSON line per case and the issue's target ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable

PLANNERS = ("mppi", "mppi_compiled", "mppi_step_loop", "soppi_m1", "soppi_m5", "soppi_m1_full_median",
            "soppi_m1_binned", "soppi_m1_compiled", "soppi_m1_binned_compiled",
            "stein_mpc_score", "stein_mpc_autograd", "svg_mppi_score", "svg_mppi_autograd",
            "posterior_soppi", "posterior_soppi_binned", "pytorch_mppi")
DEFAULT_PLANNERS = ("mppi", "mppi_step_loop", "soppi_m1", "soppi_m5", "soppi_m1_binned", "stein_mpc_score",
                    "svg_mppi_score", "posterior_soppi", "pytorch_mppi")
X0 = (0.1, 0.5, 2.0, 1.0)  # mid-swing: pole 115° from upright, moving


def build(name: str, K: int, horizon: int, phases: dict[str, float]) -> Callable[[], None]:
    """A closure that runs one control step of planner ``name``; SOPPI and Posterior SOPPI add their phase
    times to ``phases``."""
    import torch

    from soppi_gym.core import (
        MPPIConfig,
        MPPIPlanner,
        PosteriorSOPPIConfig,
        PosteriorSOPPIPlanner,
        SOPPIConfig,
        SOPPIPlanner,
        SteinMPCConfig,
        SteinMPCPlanner,
        SVGMPPIConfig,
        SVGMPPIPlanner,
    )
    from soppi_gym.core import kernels as kernel_module
    from soppi_gym.envs.cartpole_swingup import cartpole_swingup_cost
    from soppi_gym.models.cartpole import CartPoleDynamics

    dynamics, cost = CartPoleDynamics(), cartpole_swingup_cost()
    common = dict(num_samples=K, horizon=horizon, noise_sigma=3.0, temperature=10.0,
                  action_low=-10.0, action_high=10.0, dtype="float32")
    x0 = torch.tensor(X0)

    if name == "pytorch_mppi":
        from pytorch_mppi import MPPI

        controller = MPPI(dynamics.step, lambda x, u: cost.running(x, u), 4, torch.tensor([[9.0]]),
                          num_samples=K, horizon=horizon, lambda_=10.0,
                          u_min=torch.tensor([-10.0]), u_max=torch.tensor([10.0]),
                          terminal_state_cost=lambda states, actions: cost.terminal(states[:, :, -1, :]))
        return lambda: controller.command(x0)

    def timed(fn, key):
        def wrapper(*args):
            tic = time.perf_counter()
            out = fn(*args)
            phases[key] += time.perf_counter() - tic
            return out
        return wrapper

    if name.startswith("posterior_soppi"):  # the extension: M=1, ε = 0.3, the exact or the binned kernel
        import soppi_gym.core.posterior_soppi as posterior_module

        kernel = "binned" if name.endswith("binned") else "exact"
        planner = PosteriorSOPPIPlanner(PosteriorSOPPIConfig(**common, kernel=kernel), dynamics, cost)
        planner.cost_gradient = timed(planner.cost_gradient, "gradient")
        original_iteration = planner.svgd_iteration
        kernel_functions = ("batched_median_bandwidth", "batched_svgd_directions", "batched_binned_svgd_directions")

        def svgd_iteration(*args):  # the kernel phase: this iteration's batched median and directions
            originals = {f: getattr(posterior_module, f) for f in kernel_functions}
            for f, fn in originals.items():
                setattr(posterior_module, f, timed(fn, "kernel"))
            try:
                return original_iteration(*args)
            finally:
                for f, fn in originals.items():
                    setattr(posterior_module, f, fn)

        planner.svgd_iteration = svgd_iteration
    elif name.startswith("stein_mpc"):  # defaults: N=4 particles sharing K; L=1 (score) or 100 (autograd)
        mode = name.removeprefix("stein_mpc_")
        planner = SteinMPCPlanner(SteinMPCConfig(**common, grad_mode=mode), dynamics, cost)
    elif name.startswith("svg_mppi"):  # defaults: 100 guide samples x L=10 (score) or L=100 (autograd)
        mode = name.removeprefix("svg_mppi_")
        planner = SVGMPPIPlanner(SVGMPPIConfig(**common, grad_mode=mode), dynamics, cost)
    elif name.startswith("soppi"):
        M = int(name.split("_m")[1][0])
        # soppi_m1_full_median: the median heuristic over all K² pairs at every step, to show its cost
        subsample = K if name.endswith("full_median") else 128
        kernel = "binned" if "binned" in name else "exact"  # soppi_m1_binned: the O(K + bins) kernel
        compiled = name.endswith("compiled")  # *_compiled: the SVGD step torch.compile'd (no phase split)
        planner = SOPPIPlanner(SOPPIConfig(**common, svgd_steps=M, median_subsample=subsample, kernel=kernel,
                                           compile=compiled), dynamics, cost)

        if compiled:
            state = planner.initial_state()

            def compiled_step() -> None:
                nonlocal state
                _, state = planner.plan(x0, state)

            return compiled_step
        gradient = planner.gradient_source
        planner.gradient_source = timed(gradient, "gradient")
        # time the kernel through this planner's own svgd_step: median + direction
        original_step = planner.svgd_step

        def svgd_step(x, v, t, *rest):  # rest: the rollout's generator, term sums, workspace, refine
            import soppi_gym.core.soppi as soppi_module

            soppi_module.svgd_direction = timed(kernel_module.svgd_direction, "kernel")
            soppi_module.binned_svgd_direction = timed(kernel_module.binned_svgd_direction, "kernel")
            soppi_module.median_bandwidth = timed(kernel_module.median_bandwidth, "kernel")
            try:
                return original_step(x, v, t, *rest)
            finally:
                soppi_module.svgd_direction = kernel_module.svgd_direction
                soppi_module.binned_svgd_direction = kernel_module.binned_svgd_direction
                soppi_module.median_bandwidth = kernel_module.median_bandwidth

        planner.svgd_step = svgd_step
    else:
        model = dynamics
        if name == "mppi_step_loop":  # the generic path: no fused model rollout
            class StepOnly:
                nx, nu, differentiable = 4, 1, True
                step = staticmethod(dynamics.step)
            model = StepOnly()
        # mppi_compiled: rollout and costs as one torch.compile'd program (compiles during the warm-up)
        planner = MPPIPlanner(MPPIConfig(**common, compile=name == "mppi_compiled"), model, cost)
    state = planner.initial_state()

    def step() -> None:
        nonlocal state
        _, state = planner.plan(x0, state)

    if name.startswith(("soppi", "posterior_soppi")):
        from soppi_gym.core.rollout import rollout_costs
        from soppi_gym.core.weighting import mppi_weights, weighted_update

        zeros = torch.zeros(K, horizon, 4)

        def weighting() -> None:  # costs, weights and update on the last step's tensors, outside the timing
            d = state.last
            tic = time.perf_counter()
            weights = mppi_weights(rollout_costs(cost, zeros, d.samples), 10.0)
            weighted_update(d.plan, d.noise, d.samples, weights, "noise")
            phases["weighting"] += time.perf_counter() - tic

        step.weighting = weighting
    return step


def time_interleaved(names, K, horizon, repeats, budget) -> list[dict]:
    """Round-robin timing of all planners at one K in this process.

    SOPPI's phases are recorded per step and reported as medians, like the total; ``rollout`` is the
    median of (step − gradient − kernel − weighting) over the same steps.
    """
    phases = {name: {"gradient": 0.0, "kernel": 0.0, "weighting": 0.0} for name in names}
    steps = {name: build(name, K, horizon, phases[name]) for name in names}
    for _ in range(2):  # warm-up
        for step in steps.values():
            step()
    times = {name: [] for name in names}
    per_step = {name: [] for name in names}
    start = time.perf_counter()
    while min(map(len, times.values())) < repeats and (
        min(map(len, times.values())) < 3 or time.perf_counter() - start < budget
    ):
        for name, step in steps.items():
            before = dict(phases[name])
            tic = time.perf_counter()
            step()
            times[name].append(time.perf_counter() - tic)
            if hasattr(step, "weighting"):
                step.weighting()
                per_step[name].append({k: phases[name][k] - before[k] for k in before})
    records = []
    for name in names:
        record = {"planner": name, "K": K, "horizon": horizon, "repeats": len(times[name]),
                  "ms_median": 1e3 * statistics.median(times[name])}
        if per_step[name]:
            split = {k: 1e3 * statistics.median(p[k] for p in per_step[name]) for k in ("gradient", "kernel")}
            split["weighting"] = 1e3 * statistics.median(p["weighting"] for p in per_step[name])
            rest = [t - p["gradient"] - p["kernel"] - p["weighting"] for t, p in zip(times[name], per_step[name],
                                                                                     strict=True)]
            record["split_ms"] = {"rollout": 1e3 * statistics.median(rest), **split}
        records.append(record)
    return records


def scaling_fits(records: list[dict]) -> list[str]:
    """Least-squares exponents of ``ms ∝ K^a`` (per planner and H, over K >= 1000 when there are two
    such sizes, else over all) and ``ms ∝ H^b`` (per planner and K), as printable lines."""
    import math

    def fit(points: list[tuple[float, float]]) -> float:
        xs, ys = [math.log(x) for x, _ in points], [math.log(y) for _, y in points]
        mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
        return sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sum((x - mx) ** 2 for x in xs)

    lines = []
    groups: dict[tuple, list[tuple[float, float]]] = {}
    for r in records:
        groups.setdefault(("K", r["planner"], r["horizon"]), []).append((r["K"], r["ms_median"]))
        groups.setdefault(("H", r["planner"], r["K"]), []).append((r["horizon"], r["ms_median"]))
    for (axis, planner, other), points in groups.items():
        if axis == "K":
            large = [p for p in points if p[0] >= 1000]
            points = large if len(large) >= 2 else points
        if len({x for x, _ in points}) < 2:
            continue
        low, high = min(x for x, _ in points), max(x for x, _ in points)
        fixed = f"H={other}" if axis == "K" else f"K={other}"
        lines.append(f"scaling {planner} ({fixed}): time ∝ {axis}^{fit(points):.2f} for {axis} in [{low}, {high}]")
    return lines


def peak_memory(name: str, K: int, horizon: int) -> float:
    """Peak RSS (MB) of a fresh process that builds planner ``name`` and runs three control steps."""
    cmd = [sys.executable, __file__, "--memory-case", name, str(K), "--horizon", str(horizon)]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True).stdout
    return float(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="K in {500, 1000} only")
    parser.add_argument("--sizes", type=int, nargs="*", help="override the list of K")
    parser.add_argument("--planners", nargs="*", default=list(DEFAULT_PLANNERS), choices=PLANNERS,
                        help="cases to run (soppi_m1_full_median and the *_autograd modes, seconds a step, "
                        "and the *_compiled cases, 10-50 s of compiling, are opt-in)")
    parser.add_argument("--horizon", type=int, default=80)
    parser.add_argument("--horizons", type=int, nargs="*", help="a sweep in H (overrides --horizon), e.g. 20 40 80 160")
    parser.add_argument("--repeats", type=int, default=30, help="timed control steps per planner (at most)")
    parser.add_argument("--budget", type=float, default=30.0, help="seconds per K before stopping early")
    parser.add_argument("--no-memory", action="store_true", help="skip the peak-memory subprocesses")
    parser.add_argument("--memory-case", nargs=2, metavar=("PLANNER", "K"), help=argparse.SUPPRESS)
    args = parser.parse_args()

    import torch

    torch.set_num_threads(1)
    if args.memory_case:
        name, K = args.memory_case[0], int(args.memory_case[1])
        step = build(name, K, args.horizon, {"gradient": 0.0, "kernel": 0.0, "weighting": 0.0})
        for _ in range(3):
            step()
        # VmHWM is this process's own high-water mark; ru_maxrss would include the parent's, since
        # Linux carries it across fork and exec
        with open("/proc/self/status") as status:
            peak_kb = next(int(line.split()[1]) for line in status if line.startswith("VmHWM:"))
        print(peak_kb / 1024)
        return

    sizes = args.sizes or ([500, 1000] if args.quick else [100, 500, 1000, 4000])
    horizons = args.horizons or [args.horizon]
    records = []
    print(f"{'planner':<22}{'K':>6}{'H':>5}{'ms/step':>10}{'peak MB':>10}  split (ms)")
    for horizon in horizons:
        for K in sizes:
            for record in time_interleaved(args.planners, K, horizon, args.repeats, args.budget):
                record["peak_rss_mb"] = None if args.no_memory else peak_memory(record["planner"], K, horizon)
                records.append(record)
                split = " ".join(f"{k}={v:.1f}" for k, v in record.get("split_ms", {}).items())
                peak = "-" if record["peak_rss_mb"] is None else f"{record['peak_rss_mb']:.0f}"
                print(f"{record['planner']:<22}{K:>6}{horizon:>5}{record['ms_median']:>10.2f}{peak:>10}  {split}",
                      flush=True)
    for record in records:
        print(json.dumps(record))
    by = {(r["planner"], r["K"]): r["ms_median"] for r in records if r["horizon"] == horizons[0]}
    for K in sizes:
        for mppi in ("mppi", "mppi_compiled"):
            if (mppi, K) in by and ("pytorch_mppi", K) in by:
                ratio = by[mppi, K] / by["pytorch_mppi", K]
                print(f"ratio {mppi} / pytorch_mppi at K={K}: {ratio:.2f} (target <= 0.5 at 1000; issue 8: <= 0.2)")
        for soppi in ("soppi_m1", "soppi_m1_binned", "soppi_m1_compiled", "soppi_m1_binned_compiled"):
            for mppi in ("mppi", "mppi_compiled"):  # against eager MPPI (the default) and compiled MPPI
                if (mppi, K) in by and (soppi, K) in by:
                    ratio = by[soppi, K] / by[mppi, K]
                    print(f"ratio {soppi} / {mppi} at K={K}: {ratio:.1f} (target <= 25 at 1000; issue 8: <= 1.5)")
            if K == 500 and (soppi, K) in by:
                print(f"{soppi} at K=500: {by[soppi, K]:.1f} ms per step (issue 8: <= 20 ms, real time at dt = 0.02 s)")
        for posterior in ("posterior_soppi", "posterior_soppi_binned"):
            if ("mppi", K) in by and (posterior, K) in by:
                ratio = by[posterior, K] / by["mppi", K]
                print(f"ratio {posterior} / mppi at K={K}: {ratio:.1f} (issue 20 target <= 4 at 1000, eager)")
    for line in scaling_fits(records):
        print(line)
    for r in records:
        if r["planner"].startswith("soppi") and r["K"] == 4000 and r["peak_rss_mb"] is not None:
            print(f"{r['planner']} at K=4000: peak RSS {r['peak_rss_mb']:.0f} MB (target < 1 GB)")
        if r["planner"].startswith("soppi") and r["K"] == 16384 and r["peak_rss_mb"] is not None:
            print(f"{r['planner']} at K=16384: peak RSS {r['peak_rss_mb']:.0f} MB (issue 8: <= 2 GB)")


if __name__ == "__main__":
    main()
