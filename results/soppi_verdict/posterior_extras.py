"""The Posterior SOPPI (extension) numbers of results/soppi_verdict/README.md that no report prints, from the run
records: the mean SVGD move per step against σ (the records' ``move`` series: the mean |Δ| over samples, timesteps
and action dims) and the paired p-values the reports round to 1 (run.sh posterior ends with it):

    .venv/bin/python results/soppi_verdict/posterior_extras.py > results/soppi_verdict/posterior_extras.md

Reads ``$RUNS/cartpole_8s`` (default results/soppi_verdict/runs) and the point mass's ε scan,
``multirun/pmo_eps_point_mass_obstacle`` (results/point_mass_obstacle/run.sh, step 2).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[2]
RUNS = Path(os.environ.get("RUNS", ROOT / "results" / "soppi_verdict" / "runs"))
CARTPOLE_SIGMA = 3.0  # N, the cart-pole's σ for every planner
POINT_MASS_SIGMA = 0.5  # the ε scan's σ


def records(folder: Path, pattern: str) -> dict[int, dict]:
    """``{seed: record}`` of the complete records in ``folder`` whose run folder matches ``pattern``."""
    out = {}
    for path in sorted(folder.glob(f"{pattern}/result.json")):
        record = json.loads(path.read_text())
        if record.get("status") == "complete":
            out[int(record["seed"])] = record
    return out


def mean_move(runs: dict[int, dict], sigma: float) -> float:
    moves = [m for r in runs.values() for m in r["series"]["move"] if m is not None]
    return float(np.mean(moves)) / sigma


def paired_p_worse(row: dict[int, dict], baseline: dict[int, dict], metric: str) -> tuple[int, float, float]:
    """(n, mean Δ, one-tailed paired p for the row being worse: a larger ``metric``)."""
    seeds = sorted(set(row) & set(baseline))
    a = np.array([row[s]["metrics"][metric] for s in seeds], dtype=float)
    b = np.array([baseline[s]["metrics"][metric] for s in seeds], dtype=float)
    return len(seeds), float((a - b).mean()), float(stats.ttest_rel(a, b, alternative="greater").pvalue)


def main() -> None:
    cart = RUNS / "cartpole_8s"
    print("| run | mean move / σ |\n|---|---|")
    for eps in ("0.03", "0.1", "0.3"):
        runs = records(cart, f"agent.num_samples=64,agent.svgd_step_size={eps},agent=posterior_soppi,*")
        print(f"| cart-pole, K = 64, ε = {eps} | {mean_move(runs, CARTPOLE_SIGMA):.4f} |")
    runs = records(cart, "agent.num_samples=500,agent=posterior_soppi,*")
    print(f"| cart-pole, K = 500, the task's ε | {mean_move(runs, CARTPOLE_SIGMA):.4f} |")
    scan = ROOT / "multirun" / "pmo_eps_point_mass_obstacle"
    runs = records(scan, "agent.noise_sigma=0.5,agent.num_samples=32,agent.svgd_step_size=0.03,agent=posterior_soppi,*")
    print(f"| point mass, K = 32, σ = 0.5, ε = 0.03 | {mean_move(runs, POINT_MASS_SIGMA):.4f} |")
    print("\n| comparison (MSE(θ)) | n | Δ | p (MPPI better) |\n|---|---|---|---|")
    mppi64 = records(cart, "agent.noise_sigma=3.0,agent.num_samples=64,agent=mppi,*")
    for eps in ("0.1", "0.3"):
        post = records(cart, f"agent.num_samples=64,agent.svgd_step_size={eps},agent=posterior_soppi,*")
        n, delta, p = paired_p_worse(post, mppi64, "mse_theta")
        print(f"| Posterior SOPPI K = 64, ε = {eps} vs MPPI K = 64 | {n} | {delta:+.3f} | {p:.2g} |")
    post = records(cart, "agent.num_samples=64,agent.svgd_step_size=0.03,agent=posterior_soppi,*")
    big = records(cart, "agent.num_samples=16384,agent=mppi,*")
    n, delta, p = paired_p_worse(post, big, "mse_theta")
    print(f"| Posterior SOPPI K = 64, ε = 0.03 vs MPPI K = 16384 | {n} | {delta:+.3f} | {p:.2g} |")
    mppi500 = records(cart, "agent.num_samples=500,agent=mppi,*")  # less time per step than the posterior's K = 64
    n, delta, p = paired_p_worse(post, mppi500, "mse_theta")
    print(f"| Posterior SOPPI K = 64, ε = 0.03 vs MPPI K = 500 | {n} | {delta:+.3f} | {p:.2g} |")


if __name__ == "__main__":
    main()
