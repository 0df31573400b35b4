"""Where a compiled binned SOPPI control step spends its time: ``torch.profiler``'s self CPU time per
timestep of the top entries (cart-pole swing-up, H=80, float32, one thread, after warm-up).

    python benchmarks/profile_compiled_soppi.py              # K=1000
    python benchmarks/profile_compiled_soppi.py --K 500 --steps 5

The first control steps compile (a minute without PyTorch's on-disk cache). Prints ``#``-prefixed lines.
"""

from __future__ import annotations

import argparse

import torch
from torch.profiler import profile

from soppi_gym.core import SOPPIConfig, SOPPIPlanner
from soppi_gym.envs.cartpole_swingup import cartpole_swingup_cost
from soppi_gym.models.cartpole import CartPoleDynamics


def main() -> None:
    """Profile (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--K", type=int, default=1000)
    parser.add_argument("--horizon", type=int, default=80)
    parser.add_argument("--steps", type=int, default=10, help="profiled control steps")
    parser.add_argument("--rows", type=int, default=12)
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = SOPPIConfig(num_samples=args.K, horizon=args.horizon, noise_sigma=3.0, temperature=10.0,
                         action_low=-10.0, action_high=10.0, kernel="binned", compile=True)
    planner = SOPPIPlanner(config, CartPoleDynamics(), cartpole_swingup_cost())
    x0, state = torch.tensor((0.1, 0.5, 2.0, 1.0)), planner.initial_state()
    for _ in range(6):  # compile and warm up
        _, state = planner.plan(x0, state)
    with profile() as prof:
        for _ in range(args.steps):
            _, state = planner.plan(x0, state)
    rows = sorted(((e.self_cpu_time_total, e.key, e.count) for e in prof.key_averages()), reverse=True)
    total, timesteps = sum(r[0] for r in rows), args.steps * args.horizon
    print(f"# torch.profiler of compiled binned SOPPI (compile_timesteps={config.compile_timesteps}), K={args.K}, "
          f"H={args.horizon}, {args.steps} control steps after warm-up:")
    print(f"#   total self CPU {total / args.steps / 1000:.1f} ms per control step (profiled), "
          f"{total / timesteps:.0f} us per timestep")
    for time_us, key, count in rows[: args.rows]:
        print(f"#   {key[:48]:<48} {time_us / timesteps:7.1f} us per timestep  ({count / args.steps:.0f} calls per "
              f"step, {100 * time_us / total:4.1f} %)")


if __name__ == "__main__":
    main()
