"""The main demo: MPPI and SOPPI swing up the cart-pole; metrics side by side and a plot.

Run with ``make demo`` or ``python -m soppi_gym.demo [--num-samples 500 --horizon 80 --seed 0]``.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import soppi_gym  # noqa: F401  (registers the envs)
from soppi_gym.agents import make_agent
from soppi_gym.experiments.metrics import CARTPOLE_METRIC_NAMES, cartpole_metrics
from soppi_gym.experiments.plots import plot_cartpole_episodes
from soppi_gym.experiments.runner import run_episode

__all__ = ["main"]


def _format(value: float | None) -> str:
    return "never" if value is None else f"{value:.3f}"


def main(argv: Sequence[str] | None = None) -> dict[str, dict]:
    """Run the demo; returns ``{planner: {metric: value}}``."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--num-samples", type=int, default=500, help="K (default 500)")
    parser.add_argument("--horizon", type=int, default=80, help="H in steps of 0.02 s (default 80)")
    parser.add_argument("--seed", type=int, default=0, help="planner seed (default 0)")
    parser.add_argument("--seconds", type=float, default=10.0, help="episode length in seconds (default 10)")
    parser.add_argument("--output", type=Path, default=Path("outputs/demo"), help="folder for the plot")
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.error("--seconds must be > 0")
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))

    env = gym.make("soppi_gym/CartPoleSwingUp-v0", episode_seconds=args.seconds)
    steps = env.unwrapped.max_episode_steps
    episodes, metrics = {}, {}
    for name in ("mppi", "soppi"):
        agent = make_agent(name, env, num_samples=args.num_samples, horizon=args.horizon, seed=args.seed)
        episode = run_episode(agent, env, max_steps=steps, progress=f"{name.upper()} K={args.num_samples}")
        episodes[name.upper()] = episode
        metrics[name] = {
            **cartpole_metrics(episode.states, episode.dt),
            "ms_per_step": float(np.median(episode.plan_seconds) * 1e3),
            **{f"svgd_{key}_newton": float(np.mean(values)) for key, values in episode.extras.items()
               if key.endswith("_step")},  # SOPPI's driving_step/repulsive_step, not λ and ESS
        }
        sigma = agent.config.noise_sigma
    env.close()

    print(f"Cart-pole swing-up, K={args.num_samples}, H={args.horizon}, seed {args.seed}, {args.seconds:g} s")
    print(f"{'metric':<24}{'MPPI':>12}{'SOPPI':>12}")
    for key in (*CARTPOLE_METRIC_NAMES, "ms_per_step"):
        print(f"{key:<24}{_format(metrics['mppi'][key]):>12}{_format(metrics['soppi'][key]):>12}")
    soppi = metrics["soppi"]
    if "svgd_driving_step_newton" in soppi:
        print(f"SOPPI's SVGD moved actions by {soppi['svgd_driving_step_newton']:.4f} N (driving term) and "
              f"{soppi['svgd_repulsive_step_newton']:.4f} N (repulsive term) per step on average; σ = {sigma} N")
    figure = plot_cartpole_episodes(episodes, args.output / "cartpole_swingup.png")
    (args.output / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(f"plot: {figure}")
    return metrics


if __name__ == "__main__":
    main()
