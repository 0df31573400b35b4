"""The walker at 10-s episodes: the summary table of results/walker_10s/README.md, from the ledger of finished runs.

Reads ``finished_runs.jsonl`` (``ledger.py``: one line per finished run, committed, so the tables cover every
session's runs; ``run.sh report`` adds the records under ``$RUNS`` to it first) and prints markdown: per terrain
and row, the seeds done, walking time, falls, distance, stairs climbed and ms per step; then each comparison over
the seeds both rows ran (paired: seed s gives both planners the same start), with the mean difference Δ, its
95 % CI, the one-tailed paired-t p in each direction and the minimum detectable difference
MDD = (t₀.₉₅ + t₀.₈₀) · SE (the true difference a one-tailed paired t-test at α = 0.05 detects with 80 % power
at this n and spread), and the falls compared by an exact sign test on the seeds where exactly one of the two
fell. Last, every run's numbers, seed by seed.

    .venv/bin/python results/walker_10s/summary.py > results/walker_10s/summary.md   # run.sh report
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ledger import LEDGER, read_ledger  # this page's ledger.py, beside this file

TERRAINS = {"walker2d_stairs": "unseen stairs", "walker2d": "flat ground"}
ROWS = {
    "MPPI H=50, K=64, update=noise": "MPPI K=64",
    "MPPI H=50, K=192, update=noise": "MPPI K=192 (≈ their time)",
    "SOPPI H=50, K=64, update=noise": "SOPPI K=64",
    "Posterior SOPPI (ext.) H=50, K=64, update=noise": "Posterior SOPPI (ext.) K=64",
}
COMPARISONS = [
    ("SOPPI K=64", "MPPI K=64"),
    ("Posterior SOPPI (ext.) K=64", "MPPI K=64"),
    ("SOPPI K=64", "MPPI K=192 (≈ their time)"),
    ("Posterior SOPPI (ext.) K=64", "MPPI K=192 (≈ their time)"),
]
METRICS = ("walking_time", "distance")
EPISODE_SECONDS = 10.0


def load(terrain: str) -> dict[str, dict[int, dict]]:
    """``{row name: {seed: metrics}}`` of the ledger's runs of one terrain (its rows of this page)."""
    rows: dict[str, dict[int, dict]] = {}
    for (env, label, seed), entry in sorted(read_ledger(LEDGER).items()):
        if env == terrain and label in ROWS:
            rows.setdefault(ROWS[label], {})[seed] = entry["metrics"]
    return rows


def fmt(value: float, digits: int = 3) -> str:
    if value is None or not math.isfinite(value):
        return "–"
    return f"{value:.{digits}g}"


def pval(p: float) -> str:
    if not math.isfinite(p):
        return "–"
    text = f"{p:.2g}"
    return f"**{text}**" if p < 0.05 else text


def spread(values: np.ndarray) -> str:
    return f" ± {fmt(values.std(ddof=1), 2)}" if len(values) > 1 else ""


def table(rows: dict[str, dict[int, dict]]) -> list[str]:
    out = ["| row | seeds done | walking time (s) | reached 10 s | fell | distance (m) | stairs climbed | ms/step |",
           "|---|---|---|---|---|---|---|---|"]
    for name in ROWS.values():
        runs = rows.get(name, {})
        if not runs:
            continue
        seeds = sorted(runs)
        column = {m: np.array([runs[s].get(m, math.nan) for s in seeds], dtype=float)
                  for m in ("walking_time", "distance", "fell", "stairs_climbed", "ms_per_step")}
        walking, distance = column["walking_time"], column["distance"]
        reached = int((walking >= EPISODE_SECONDS - 1e-6).sum())
        fell = int(column["fell"].sum())
        out.append(f"| {name} | {len(seeds)} ({', '.join(map(str, seeds))}) | {fmt(walking.mean())}{spread(walking)} | "
                   f"{reached}/{len(seeds)} | {fell}/{len(seeds)} | {fmt(distance.mean())}{spread(distance)} | "
                   f"{fmt(column['stairs_climbed'].mean())} | {fmt(np.median(column['ms_per_step']))} |")
    return out


def comparisons(rows: dict[str, dict[int, dict]]) -> list[str]:
    out = ["| comparison | metric | n | Δ = row − baseline | 95 % CI | p (row better) | p (baseline better) "
           "| MDD (80 %) |", "|---|---|---|---|---|---|---|---|"]
    for a, b in COMPARISONS:
        if a not in rows or b not in rows:
            continue
        seeds = sorted(set(rows[a]) & set(rows[b]))
        for metric in METRICS:
            x = np.array([rows[a][s].get(metric, math.nan) for s in seeds], dtype=float)
            y = np.array([rows[b][s].get(metric, math.nan) for s in seeds], dtype=float)
            n, d = len(seeds), x - y
            if n < 3 or not np.all(np.isfinite(d)) or d.std(ddof=1) == 0:
                # too few seeds, a missing metric, or one difference on every seed: no t-test to report
                out.append(f"| {a} vs {b} | {metric} ↑ | {n} | {fmt(d.mean()) if n else '–'} | – | – | – | – |")
                continue
            se = d.std(ddof=1) / math.sqrt(n)
            ci = stats.t.ppf(0.975, n - 1) * se
            mdd = (stats.t.ppf(0.95, n - 1) + stats.t.ppf(0.80, n - 1)) * se
            better = float(stats.ttest_rel(x, y, alternative="greater").pvalue)
            worse = float(stats.ttest_rel(x, y, alternative="less").pvalue)
            interval = f"[{fmt(d.mean() - ci)}, {fmt(d.mean() + ci)}]"
            out.append(f"| {a} vs {b} | {metric} ↑ | {n} | {fmt(d.mean())} | {interval} | {pval(better)} | "
                       f"{pval(worse)} | {fmt(mdd)} |")
        fell_a = np.array([rows[a][s].get("fell", 0) for s in seeds]) > 0
        fell_b = np.array([rows[b][s].get("fell", 0) for s in seeds]) > 0
        only_a, only_b = int((fell_a & ~fell_b).sum()), int((fell_b & ~fell_a).sum())
        discordant = only_a + only_b
        p_fewer = (float(stats.binomtest(only_b, discordant, 0.5, alternative="greater").pvalue) if discordant
                   else math.nan)
        out.append(f"| {a} vs {b} | falls: only the row fell / only the baseline fell | {len(seeds)} | "
                   f"{only_a} / {only_b} | – | {pval(p_fewer)} (sign test) | – | – |")
    return out


def per_seed(rows: dict[str, dict[int, dict]]) -> list[str]:
    out = ["| row | seed | walking time (s) | fell | distance (m) | stairs climbed | ms/step |",
           "|---|---|---|---|---|---|---|"]
    for name in ROWS.values():
        for seed, metrics in sorted(rows.get(name, {}).items()):
            value = {m: metrics.get(m, math.nan) for m in
                     ("walking_time", "fell", "distance", "stairs_climbed", "ms_per_step")}
            out.append(f"| {name} | {seed} | {fmt(value['walking_time'])} | {fmt(value['fell'], 1)} | "
                       f"{fmt(value['distance'])} | {fmt(value['stairs_climbed'])} | {fmt(value['ms_per_step'])} |")
    return out


def main() -> None:
    print("<!-- generated by results/walker_10s/summary.py from finished_runs.jsonl; do not edit -->")
    for terrain, title in TERRAINS.items():
        rows = load(terrain)
        print(f"\n### {title} (`env={terrain}`)\n")
        if not rows:
            print("No records yet.")
            continue
        print("\n".join(table(rows)))
        print()
        print("\n".join(comparisons(rows)))
    for terrain, title in TERRAINS.items():
        rows = load(terrain)
        if rows:
            print(f"\n#### Every run: {title}\n")
            print("\n".join(per_seed(rows)))


if __name__ == "__main__":
    main()
