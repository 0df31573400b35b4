"""Paired-seed comparison on the cart-pole swing-up: MPPI vs SOPPI under both update rules.

    python results/cartpole_foundation/run.py --seeds 10 --workers 2     # runs (resumable)
    python results/cartpole_foundation/run.py --report                   # writes report.md

One JSON file per run (written atomically; a rerun skips finished runs: delete runs/ to refresh them
after a code change; each run records the commit it ran on) under runs/ (not committed). Every planner
uses the same cost, K=500, H=80, σ=3, λ=10, bounds ±10 N and the same seeds (common random numbers:
the same seed gives the same noise stream to every planner). Episodes are 6 s (300 steps).
"""

from __future__ import annotations

import argparse
import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
RUNS = HERE / "runs"
SETTINGS = [("mppi", "noise"), ("mppi", "samples"), ("soppi", "noise"), ("soppi", "samples")]
METRICS = ("mse_theta", "mse_x", "ts_theta_5", "ts_theta_10", "ts_x_0.5")


def run_one(name: str, update: str, seed: int, steps: int) -> Path:
    path = RUNS / f"{name}_{update}_seed{seed}.json"
    if path.exists():
        return path
    import gymnasium as gym
    import torch

    torch.set_num_threads(1)
    import soppi_gym  # noqa: F401
    from soppi_gym.agents import make_agent
    from soppi_gym.experiments import cartpole_metrics, run_episode

    env = gym.make("soppi_gym/CartPoleSwingUp-v0")
    agent = make_agent(name, env, seed=seed, update=update)
    episode = run_episode(agent, env, max_steps=steps)
    import subprocess

    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=HERE).stdout.strip()
    record = {"planner": name, "update": update, "seed": seed, "steps": steps, "commit": commit,
              "config": {k: v for k, v in vars(agent.config).items()},
              "metrics": cartpole_metrics(episode.states, episode.dt),
              "ms_per_step_median": float(1e3 * sorted(episode.plan_seconds)[len(episode.plan_seconds) // 2])}
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=1))
    os.replace(tmp, path)
    return path


def report() -> str:
    import numpy as np
    from scipy import stats

    records = [json.loads(p.read_text()) for p in sorted(RUNS.glob("*.json"))]
    table = {}
    for r in records:
        table.setdefault((r["planner"], r["update"]), {})[r["seed"]] = r["metrics"]
    commits = sorted({r.get("commit", "?") for r in records})
    lines = ["# Cart-pole swing-up: MPPI vs SOPPI, both update rules (paired seeds)", "",
             f"Runs made at commit(s) {', '.join(commits)}.", "",
             "K=500, H=80, σ=3 N, λ=10, ±10 N, explicit Euler, 6 s episodes; SOPPI M=1, ε=0.5, α=1, median",
             "bandwidth. Command: `python results/cartpole_foundation/run.py --seeds 10 --workers 2` then",
             "`--report`. Mean ± std over seeds; settling times over the seeds that settled.", "",
             "| planner | update | seeds | " + " | ".join(METRICS) + " |",
             "|---|---|---|" + "---|" * len(METRICS)]
    for key in SETTINGS:
        runs = table.get(key, {})
        if not runs:
            continue
        cells = []
        for m in METRICS:
            values = [r[m] for r in runs.values() if r[m] is not None]
            never = len(runs) - len(values)
            cell = f"{np.mean(values):.3f} ± {np.std(values, ddof=1) if len(values) > 1 else 0:.3f}" if values else "—"
            cells.append(cell + (f" ({never} never)" if never else ""))
        lines.append(f"| {key[0]} | {key[1]} | {len(runs)} | " + " | ".join(cells) + " |")
    lines += ["", "Paired differences of MSE(θ) (first minus second) over common seeds; paired t-test and Welch:", "",
              "| comparison | n | mean diff | 95% CI | paired p | Welch p |", "|---|---|---|---|---|---|"]
    pairs = [(("soppi", "noise"), ("mppi", "noise")), (("soppi", "samples"), ("mppi", "samples")),
             (("mppi", "noise"), ("mppi", "samples")), (("soppi", "noise"), ("soppi", "samples"))]
    for a, b in pairs:
        seeds = sorted(set(table.get(a, {})) & set(table.get(b, {})))
        if len(seeds) < 2:
            continue
        x = np.array([table[a][s]["mse_theta"] for s in seeds])
        y = np.array([table[b][s]["mse_theta"] for s in seeds])
        d = x - y
        half = stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d)) if d.std() > 0 else 0.0
        paired = stats.ttest_rel(x, y).pvalue if d.std() > 0 else 1.0
        welch = stats.ttest_ind(x, y, equal_var=False).pvalue
        lines.append(f"| {a[0]}/{a[1]} − {b[0]}/{b[1]} | {len(d)} | {d.mean():+.4f} | "
                     f"[{d.mean() - half:+.4f}, {d.mean() + half:+.4f}] | {paired:.3g} | {welch:.3g} |")
    text = "\n".join(lines) + "\n"
    (HERE / "report.md").write_text(text)
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--report", action="store_true")
    args = parser.parse_args()
    if args.report:
        print(report())
        return
    RUNS.mkdir(exist_ok=True)
    jobs = [(n, u, s, args.steps) for s in range(args.seeds) for n, u in SETTINGS]
    with ProcessPoolExecutor(args.workers) as pool:
        for path in pool.map(run_one, *zip(*jobs, strict=True)):
            print(path.name, flush=True)


if __name__ == "__main__":
    main()
