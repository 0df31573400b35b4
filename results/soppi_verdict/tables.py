"""The tables of results/soppi_verdict/README.md, assembled from committed reports and run records.

Reads the generated ``report.md`` files of the committed results folders (their "Results" and
"Significance" tables), the committed run records of ``results/out_of_the_box/runs/``, the reports of this
folder's own sweeps (``cartpole_8s/``, ``push/``) and the records of its ``scaled`` sweep under ``$RUNS``
(default /work/runs/verdict: ``run.sh scaled`` makes them; without them those rows are left out), and prints
markdown:

    .venv/bin/python results/soppi_verdict/tables.py > results/soppi_verdict/tables.md   # run.sh tables

Significance and power. Paired rows: the mean difference Δ = SOPPI − MPPI over common seeds, the report's
one-tailed paired-t p for "SOPPI better", and the standard error of Δ backed out of (Δ, p, n) as
|Δ| / |t_{n−1}^{-1}(p)| (the reports round Δ and p to 3 figures, so these are approximate; "–" where
p is missing or Δ = 0). From it the 95 % confidence interval and the minimum detectable difference
MDD = (t_{0.95} + t_{0.80}) · SE: the true difference a one-tailed paired t-test at α = 0.05 detects with
80 % power at this n and this spread. Rows across K (different noise streams, no pairing) use Welch's
test on the means, standard deviations and n of the "Results" tables, and the Welch MDD likewise.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
from pathlib import Path

import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
RUNS = Path(os.environ.get("RUNS", "/work/runs/verdict"))
"""Where run.sh writes this folder's new runs (their records are not committed)."""
HIGHER = {"return", "length", "walking_time", "distance", "mean_speed", "stairs_climbed", "success",
          "min_clearance"}
"""The report's metrics where larger is better (soppi_gym.experiments.significance.HIGHER_IS_BETTER)."""

CELL = re.compile(r"^(?P<d>[-+0-9.e–]+|–) \(p (?:\*\*)?(?P<p>[-+0-9.e]+|–)(?:\*\*)?, n=(?P<n>\d+)\)$")
VALUE = re.compile(r"^(?P<m>[-+0-9.e]+)(?: ± (?P<s>[-+0-9.e]+))?")


def read_report(path: Path) -> tuple[dict, dict]:
    """``(rows, comparisons)`` of a generated report: ``rows[label][metric] = (mean, std, n)``;
    ``comparisons[(row, baseline)][metric] = {"welch": p, "paired": (Δ, p, n)}``."""
    rows: dict[str, dict] = {}
    comparisons: dict[tuple[str, str], dict] = {}
    section, header = None, None
    for line in (ROOT / path).read_text().splitlines():
        if line.startswith("## "):
            section, header = line[3:].strip(), None
            continue
        if not line.startswith("| "):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if set(cells[0]) <= {"-"}:
            continue
        if header is None:
            header = cells
            continue
        if section and section.startswith("Results") and header[:2] == ["Run", "n"]:
            n = int(cells[1])
            entry = {}
            for name, cell in zip(header[2:], cells[2:], strict=False):
                m = VALUE.match(cell)
                if m:
                    entry[name] = (float(m["m"]), float(m["s"]) if m["s"] else math.nan, n)
            rows[cells[0]] = entry
        elif section == "Significance" and " vs " in cells[0]:
            row, baseline = cells[0].split(" vs ")
            target = comparisons.setdefault((row, baseline), {})
            for name, cell in zip(header[2:], cells[2:], strict=False):
                slot = target.setdefault(name, {})
                if cells[1] == "Welch p":
                    slot["welch"] = float(cell.strip("*")) if cell not in ("–", "") else math.nan
                elif cells[1] == "paired Δ":
                    m = CELL.match(cell)
                    if m:
                        num = lambda s: math.nan if s == "–" else float(s)  # noqa: E731
                        slot["paired"] = (num(m["d"]), num(m["p"]), int(m["n"]))
    return rows, comparisons


def paired_power(delta: float, p: float, n: int, metric: str) -> tuple[float, float, float]:
    """``(SE, CI half-width, MDD)`` of a paired difference from the report's rounded (Δ, p, n)."""
    if not (math.isfinite(delta) and math.isfinite(p)) or n < 3 or delta == 0 or p in (0.0, 1.0) \
            or abs(p - 0.5) < 1e-3:
        return math.nan, math.nan, math.nan
    t = stats.t.ppf(p, n - 1)  # the report's p = P(T < t) on the metric oriented "lower is better"
    se = abs(delta) / abs(t)
    return se, stats.t.ppf(0.975, n - 1) * se, (stats.t.ppf(0.95, n - 1) + stats.t.ppf(0.80, n - 1)) * se


def welch(a: tuple, b: tuple, metric: str) -> tuple[float, float]:
    """One-tailed Welch p for "a better than b" and the Welch MDD, from (mean, std, n) of each."""
    (ma, sa, na), (mb, sb, nb) = a, b
    if not (math.isfinite(sa) and math.isfinite(sb)) or sa == sb == 0:
        return math.nan, math.nan
    alternative = "greater" if metric in HIGHER else "less"
    p = stats.ttest_ind_from_stats(ma, sa, na, mb, sb, nb, equal_var=False, alternative=alternative).pvalue
    va, vb = sa**2 / na, sb**2 / nb
    df = (va + vb) ** 2 / (va**2 / (na - 1) + vb**2 / (nb - 1))
    return float(p), float((stats.t.ppf(0.95, df) + stats.t.ppf(0.80, df)) * math.sqrt(va + vb))


def fmt(x: float, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "–"
    if x == 0:
        return "0"
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.{digits}g}"


def ms(row: dict, metric: str) -> str:
    if metric not in row:
        return "–"
    m, s, _ = row[metric]
    return f"{fmt(m)} ± {fmt(s, 2)}" if math.isfinite(s) else fmt(m)


def pval(p: float) -> str:
    if not math.isfinite(p):
        return "–"
    text = f"{p:.2g}" if p >= 1e-3 else f"{p:.1e}"
    return f"**{text}**" if p < 0.05 else text


def complement(p: float) -> str:
    """The other direction's one-tailed p (1 − p) of a report's p rounded to 3 figures."""
    if math.isfinite(p) and p >= 0.9995:
        return "**< 0.001**"
    return pval(1 - p)


def paired_row(task, k, metric, report, soppi, mppi, note="") -> str:
    rows, comps = read_report(report)
    slot = comps[(soppi, mppi)][metric]
    delta, p, n = slot.get("paired", (math.nan, math.nan, 0))  # "–": no seed where both settled
    _se, ci, mdd = paired_power(delta, p, n, metric)
    ci_text = f"[{fmt(delta - ci)}, {fmt(delta + ci)}]" if math.isfinite(ci) else "–"
    return (f"| {task} | {k} | {metric}{' ↑' if metric in HIGHER else ''} | {ms(rows[mppi], metric)} | "
            f"{ms(rows[soppi], metric)} | {fmt(delta)} | {ci_text} | {pval(p)} | {complement(p)} | {n} | {fmt(mdd)} | "
            f"{note} |")


def run_records(folder: Path) -> dict[str, dict[int, dict]]:
    """The metrics of a sweep's run records, by run folder name without its seed: ``{group: {seed: metrics}}``."""
    groups: dict[str, dict[int, dict]] = {}
    for path in sorted(folder.glob("*/result.json")):
        record = json.loads(path.read_text())
        if record.get("status", "complete") not in ("complete", "ok", "done", None) and "metrics" not in record:
            continue
        group = re.sub(r"(^|,)seed=\d+", "", path.parent.name).strip(",")
        groups.setdefault(group, {})[int(record["seed"])] = record["metrics"]
    return groups


def paired_from_records(task, k, metric, soppi: dict[int, dict], mppi: dict[int, dict], note="") -> str:
    """A PAIRED_HEADER row computed from run records (exact p, SE and MDD; seeds where either run has no
    value, e.g. never settled, are left out of Δ and counted in the note)."""
    def summary(runs):
        values = np.array([r[metric] for r in runs.values() if r.get(metric) is not None], dtype=float)
        missing = len(runs) - len(values)
        text = f"{fmt(values.mean())} ± {fmt(values.std(ddof=1), 2)}" if len(values) > 1 else "–"
        return text + (f" ({missing} never)" if missing else "")
    seeds = [s for s in sorted(set(soppi) & set(mppi))
             if soppi[s].get(metric) is not None and mppi[s].get(metric) is not None]
    a = np.array([soppi[s][metric] for s in seeds], dtype=float)
    b = np.array([mppi[s][metric] for s in seeds], dtype=float)
    n = len(seeds)
    if n >= 3 and not np.allclose(a, b):
        d = a - b
        higher = metric in HIGHER
        p = float(stats.ttest_rel(a, b, alternative="greater" if higher else "less").pvalue)
        q = float(stats.ttest_rel(a, b, alternative="less" if higher else "greater").pvalue)
        se = d.std(ddof=1) / math.sqrt(n)
        ci = stats.t.ppf(0.975, n - 1) * se
        mdd = (stats.t.ppf(0.95, n - 1) + stats.t.ppf(0.80, n - 1)) * se
        delta, ci_text = float(d.mean()), f"[{fmt(d.mean() - ci)}, {fmt(d.mean() + ci)}]"
    else:
        p = q = mdd = delta = math.nan
        ci_text = "–"
    return (f"| {task} | {k} | {metric}{' ↑' if metric in HIGHER else ''} | {summary(mppi)} | {summary(soppi)} | "
            f"{fmt(delta)} | {ci_text} | {pval(p)} | {pval(q)} | {n} | {fmt(mdd)} | {note} |")


PAIRED_HEADER = ("| task | K | metric | MPPI | SOPPI | Δ = SOPPI − MPPI | 95 % CI | p (SOPPI better) | "
                 "p (MPPI better) | n | "
                 "MDD (80 %) | note |\n|---|---|---|---|---|---|---|---|---|---|---|---|")


def cp(k: int, h: int = 80) -> tuple[str, str]:
    return f"SOPPI H={h}, K={k}, update=noise", f"MPPI H={h}, K={k}, update=noise"


def equal_k() -> str:
    out = ["### SOPPI vs MPPI at equal K (paired seeds, update rule `noise` for both)", "", PAIRED_HEADER]
    pe = "results/particle_efficiency/report.md"
    for k in (16, 32, 64, 128, 256):
        out.append(paired_row("cart-pole, 8 s", k, "mse_theta", pe, *cp(k), "particle_efficiency"))
    for k in (500, 1000):
        out.append(paired_row("cart-pole, 8 s", k, "mse_theta", "results/paper_cartpole/report.md", *cp(k),
                              "paper_cartpole (Table I)"))
        out.append(paired_row("cart-pole, 8 s", k, "ts_theta_10", "results/paper_cartpole/report.md", *cp(k), ""))
    push = "SOPPI H=10, K=1000, update=noise", "MPPI H=10, K=1000, update=noise"
    out.append(paired_row("push (Table II)", 1000, "distance_error_mm", "results/paper_push/report.md", *push,
                          "20 pushes"))
    walker = "SOPPI H=50, K=64, update=noise", "MPPI H=50, K=64, update=noise"
    out.append(paired_row("Walker2d flat (Table III, reduced)", 64, "distance", "results/paper_walker/report.md",
                          *walker, "4-s episodes"))
    out.append(paired_row("Walker2d flat", 64, "walking_time", "results/paper_walker/report.md", *walker,
                          "censored at 4 s"))
    out.append(paired_row("Walker2d stairs (unseen)", 64, "distance", "results/paper_walker/stairs/report.md",
                          *walker, ""))
    pend = "SOPPI H=30, K=256, update=noise", "MPPI H=30, K=256, update=noise"
    out.append(paired_row("InvertedPendulum-v5", 256, "rms_angle", "results/mujoco_pendulum/report.md", *pend,
                          "1000 steps"))
    for course, report in (("point mass, obstacle", "results/point_mass_obstacle/report.md"),
                           ("point mass, gap", "results/point_mass_obstacle/gap/report.md")):
        for k in (8, 16):
            out.append(paired_row(course, k, "success", report, *cp(k, 20), "σ tuned per planner"))
    out += ["", out_of_the_box(), ""]
    return "\n".join(out)


def out_of_the_box() -> str:
    """SOPPI vs MPPI on the stock MuJoCo envs, paired over the seeds both ran (committed records)."""
    base = ROOT / "results/out_of_the_box/runs"
    lines = ["Stock MuJoCo envs with costs written for them (`results/out_of_the_box`, K = 256, H = 32, SOPPI with "
             "finite-difference gradients; paired over the seeds both planners ran, from the committed records):",
             "", "| env | setting | metric | MPPI (same seeds) | SOPPI | Δ = SOPPI − MPPI | p (SOPPI better) | "
             "p (MPPI better) | n | MDD (80 %) | ms/step MPPI / SOPPI |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for env in ("half_cheetah", "reacher", "inverted_double_pendulum"):
        for setting in ("default", "tuned"):
            soppi = {}
            for f in sorted((base / env / "soppi" / setting).glob("seed*.json")):
                r = json.loads(f.read_text())
                soppi[r["seed"]] = r
            mppi = {}
            for f in sorted((base / env / "mppi" / setting).glob("seed*.json")):
                r = json.loads(f.read_text())
                mppi[r["seed"]] = r
            seeds = sorted(set(soppi) & set(mppi))
            if len(seeds) < 2:
                continue
            metric = soppi[seeds[0]]["primary"]
            higher = soppi[seeds[0]]["higher_is_better"]
            a = np.array([soppi[s]["metrics"][metric] for s in seeds])
            b = np.array([mppi[s]["metrics"][metric] for s in seeds])
            d = a - b
            p = stats.ttest_rel(a, b, alternative="greater" if higher else "less").pvalue
            q = stats.ttest_rel(a, b, alternative="less" if higher else "greater").pvalue
            n = len(seeds)
            se = d.std(ddof=1) / math.sqrt(n)
            mdd = (stats.t.ppf(0.95, n - 1) + stats.t.ppf(0.80, n - 1)) * se
            t_m = np.mean([mppi[s]["ms_per_step"] for s in seeds])
            t_s = np.mean([soppi[s]["ms_per_step"] for s in seeds])
            lines.append(f"| {env} | {setting} | {metric}{' ↑' if higher else ''} | "
                         f"{fmt(b.mean())} ± {fmt(b.std(ddof=1), 2)} | "
                         f"{fmt(a.mean())} ± {fmt(a.std(ddof=1), 2)} | {fmt(d.mean())} | "
                         f"{pval(p)} | {pval(q)} | {n} | {fmt(mdd)} | "
                         f"{t_m:.0f} / {t_s:.0f} |")
    return "\n".join(lines)


def welch_row(task, metric, soppi, mppi, note) -> str:
    """``soppi`` and ``mppi``: (label, (mean, std, n), ms per step)."""
    p, mdd = welch(soppi[1], mppi[1], metric)
    return (f"| {task} | {soppi[0]} ({soppi[2]}) | {mppi[0]} ({mppi[2]}) | "
            f"{metric}{' ↑' if metric in HIGHER else ''} | "
            f"{fmt(soppi[1][0])} ± {fmt(soppi[1][1], 2)} | {fmt(mppi[1][0])} ± {fmt(mppi[1][1], 2)} | "
            f"{fmt(soppi[1][0] - mppi[1][0])} | {pval(p)} | {complement(p)} | "
            f"{soppi[1][2]}, {mppi[1][2]} | {fmt(mdd)} | {note} |")


def equal_time() -> str:
    out = ["### SOPPI vs MPPI given about SOPPI's time per step (Welch: different K, no pairing)", "",
           "ms/step in brackets: the benchmark's interleaved one-thread medians where the benchmark has the row, "
           "else the sweep's wall time per `predict` on the loaded machine.", "",
           "| task | SOPPI (ms/step) | MPPI (ms/step) | metric | SOPPI | MPPI | Δ | p (SOPPI better) | "
           "p (MPPI better) | "
           "n | MDD (80 %) | note |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    pe, _ = read_report("results/particle_efficiency/report.md")
    big_path = HERE / "cartpole_8s/report.md"
    if big_path.exists():
        big, _ = read_report(big_path.relative_to(ROOT))
        mppi_big = next((row for label, row in big.items() if "K=16384" in label and label.startswith("MPPI")), None)
    else:
        mppi_big = None
    for k, t in ((64, "≈54, the benchmark's K=100"), (500, "94–105"), (1000, "163–166")):
        soppi = pe[cp(k)[0]]
        if mppi_big is not None:
            out.append(welch_row("cart-pole, 8 s", "mse_theta", (f"K={k}", soppi["mse_theta"], t),
                                 ("K=16384", mppi_big["mse_theta"], "43–44"),
                                 "MPPI ≈ SOPPI's time at K=64–100; ≤ ½ of it at K ≥ 500"))
    out.append(welch_row("cart-pole, 8 s", "mse_theta", ("K=500", pe[cp(500)[0]]["mse_theta"], "94–105"),
                         ("K=1000", pe[cp(1000)[1]]["mse_theta"], "6.0"),
                         "the paper's comparison; MPPI at 1/16 of SOPPI's time"))
    push, _ = read_report("results/paper_push/report.md")
    soppi_push = push["SOPPI H=10, K=1000, update=noise"]["distance_error_mm"]
    push_new = HERE / "push/report.md"
    if push_new.exists():
        rows, _ = read_report(push_new.relative_to(ROOT))
        for label, row in rows.items():
            if label.startswith("MPPI"):
                k = re.search(r"K=(\d+)", label)[1]
                out.append(welch_row("push", "distance_error_mm", ("K=1000", soppi_push, "83 sweep"),
                                     (f"K={k}", row["distance_error_mm"], f"{row['ms_per_step'][0]:.0f} sweep"),
                                     "MPPI K chosen by the sweep times: 23 ms at 1000, 500 at 16000"))
    out.append(welch_row("push", "distance_error_mm", ("K=1000", soppi_push, "83 sweep"),
                         ("K=16000", push["MPPI H=10, K=16000, update=noise"]["distance_error_mm"], "500 sweep"),
                         "MPPI at 6× SOPPI's time"))
    walker, _wcomp = read_report("results/paper_walker/report.md")
    out.append(welch_row("Walker2d flat, 4 s", "distance",
                         ("K=64", walker["SOPPI H=50, K=64, update=noise"]["distance"],
                                                             "719 sweep"),
                         ("K=160", walker["MPPI H=50, K=160, update=noise"]["distance"], "690 sweep"),
                         "committed row made for this"))
    pm, _ = read_report("results/point_mass_obstacle/report.md")
    gap, _ = read_report("results/point_mass_obstacle/gap/report.md")
    for name, rows in (("point mass, obstacle", pm), ("point mass, gap", gap)):
        out.append(welch_row(name, "success", ("K=8", rows[cp(8, 20)[0]]["success"], "27 sweep"),
                             ("K=256", rows[cp(256, 20)[1]]["success"], "2.5 sweep"),
                             "MPPI at 1/10 of SOPPI's time"))
    return "\n".join(out)


def scaled() -> str:
    out = ["### Larger SVGD moves (cart-pole, K = 64, paired seeds, same update rule for both)", "", PAIRED_HEADER]
    inv = "results/soppi_investigation/report.md"
    base = "MPPI H=80, K=64, update=noise"
    for label, note in (("SOPPI H=80, K=64, update=noise", "defaults ε=0.5"),
                        ("SOPPI H=80, K=64, update=noise, svgd_step_size=2.0", "ε=2"),
                        ("SOPPI H=80, K=64, update=noise, svgd_step_size=8.0", "ε=8"),
                        ("SOPPI H=80, K=64, update=noise, svgd_steps=3", "M=3"),
                        ("SOPPI H=80, K=64, update=noise, likelihood_scale=5.0", "α=5"),
                        ("SOPPI H=80, K=64, update=noise, bandwidth=1.0", "h=1")):
        out.append(paired_row("cart-pole, 8 s (committed)", 64, "mse_theta", inv, label, base, note))
    runs = RUNS / "scaled"
    if runs.is_dir():  # the sweep's own records (run.sh makes them): exact paired statistics
        groups = run_records(runs)
        pick = lambda *parts: next(v for g, v in groups.items() if all(p in g.split(",") for p in parts))  # noqa: E731
        mppi = {rule: pick("agent=mppi", f"agent.update={rule}") for rule in ("noise", "samples")}
        cases = ((pick("agent=soppi", "agent.svgd_step_size=50.0", "agent.update=noise"), "noise",
                  "ε=50, both `noise`"),
                 (pick("agent=soppi", "agent.svgd_step_size=50.0", "agent.update=samples"), "samples",
                  "ε=50, both `samples`"),
                 (pick("agent=soppi", "agent.likelihood_scale=300.0"), "noise", "α=300 (εα=150), both `noise`"))
        for soppi, rule, note in cases:
            for metric in ("mse_theta", "ts_theta_10", "mse_x"):
                out.append(paired_from_records("cart-pole, 4 s (new)", 64, metric, soppi, mppi[rule], note))
        out.append(paired_from_records("cart-pole, 4 s (new)", 64, "mse_theta", mppi["noise"], mppi["samples"],
                                       "(MPPI `noise` as \"SOPPI\" against MPPI `samples`: the rule alone)"))
    else:
        out.append(f"| (the new rows need the records of `{runs}`: `bash results/soppi_verdict/run.sh scaled`) "
                   "| | | | | | | | | | | |")
    return "\n".join(out)


def sigma_grid() -> str:
    path = HERE / "cartpole_8s/report.md"
    if not path.exists():
        return ""
    rows, _ = read_report(path.relative_to(ROOT))
    inv, _ = read_report("results/soppi_investigation/report.md")
    out = ["### MPPI's σ at K = 64 against SOPPI's own settings at σ = 3 N (cart-pole, 8 s, seeds 0–9)", "",
           "| planner and setting | MSE(θ) | t_s θ 10 % (s) | MSE(x) | ms/step (sweep) |", "|---|---|---|---|---|"]
    for label, row in sorted(rows.items(), key=lambda kv: kv[0]):
        if "K=64" in label:
            out.append(f"| {label} | {ms(row, 'mse_theta')} | {ms(row, 'ts_theta_10')} | {ms(row, 'mse_x')} | "
                       f"{ms(row, 'ms_per_step')} |")
    for label, row in inv.items():
        if label.startswith("SOPPI") and "env.kwargs" not in label:
            out.append(f"| {label} (committed) | {ms(row, 'mse_theta')} | {ms(row, 'ts_theta_10')} | "
                       f"{ms(row, 'mse_x')} | {ms(row, 'ms_per_step')} |")
    rerun = rows["MPPI H=80, K=64, update=noise, noise_sigma=3.0"]["mse_theta"]
    committed = inv["MPPI H=80, K=64, update=noise"]["mse_theta"]
    p, _ = welch(rerun, committed, "mse_theta")
    out += ["", f"The σ = 3 N row reruns the committed MPPI K = 64 row (soppi_investigation, particle_efficiency) with "
            f"today's code: MSE(θ) {fmt(rerun[0])} ± {fmt(rerun[1], 2)} against {fmt(committed[0])} ± "
            f"{fmt(committed[1], 2)}: not bit for bit (the model and planner code changed after those runs of "
            f"2026-12-13, e.g. 3596f13's column-major cart-pole step, and the swing-up amplifies float32 "
            f"rounding) but within noise (two-tailed Welch p = {2 * min(p, 1 - p):.2f}); so "
            "the new rows are compared with the committed ones by Welch's test only, never paired."]
    return "\n".join(out)


def update_rule() -> str:
    _rows, comps = read_report("results/update_rules/report.md")
    out = ["### The update rule (cart-pole, K = 500, 8 s, paired seeds; `results/update_rules`)", "", PAIRED_HEADER]
    report = "results/update_rules/report.md"
    for row, base, note in (
        ("SOPPI H=80, K=500, update=noise", "MPPI H=80, K=500, update=noise", "same rule: `noise`"),
        ("SOPPI H=80, K=500, update=samples", "MPPI H=80, K=500, update=samples", "same rule: `samples`"),
        ("SOPPI H=80, K=500, update=noise", "MPPI H=80, K=500, update=samples", "**confound**: rules differ"),
    ):
        out.append(paired_row("cart-pole", 500, "mse_theta", report, row, base, note))
    out.append("")
    out.append("| same planner, `noise` − `samples` | Δ MSE(θ) | p (`noise` better) | n |")
    out.append("|---|---|---|---|")
    for planner in ("MPPI", "SOPPI"):
        pair = (f"{planner} H=80, K=500, update=noise", f"{planner} H=80, K=500, update=samples")
        d, p, n = comps[pair]["mse_theta"]["paired"]
        out.append(f"| {planner} | {fmt(d)} | {pval(p)} | {n} |")
    return "\n".join(out)


PAPER_I = {  # arXiv 2511.02015, Table I (tab:single-cart-results): MSE(x), t_s x 0.25, MSE(θ), t_s θ 5 %, t_s θ 10 %
    ("MPPI", 500): (0.58, 6.77, 1.36, 2.68, 1.97), ("Stein MPC", 500): (1.26, 5.53, 1.72, 4.22, 3.90),
    ("SVG-MPPI", 500): (0.78, 4.34, 1.40, 2.99, 2.89), ("SOPPI", 500): (0.53, 5.20, 1.29, 2.65, 1.87),
    ("MPPI", 1000): (0.56, 6.64, 1.36, 2.69, 1.98), ("Stein MPC", 1000): (1.32, 5.56, 1.73, 4.07, 3.90),
    ("SVG-MPPI", 1000): (0.79, 4.28, 1.41, 2.97, 2.89), ("SOPPI", 1000): (0.53, 5.66, 1.30, 2.65, 1.87),
}
PAPER_II = {"MPPI": (8.02, 5.15), "Stein MPC": (19.36, 16.06), "Noisy Stein MPC": (37.43, 20.94),
            "SVG-MPPI": (12.08, 5.61), "Noisy SVG-MPPI": (62.12, 8.47), "SOPPI": (4.48, 4.96),
            "Noisy SOPPI": (5.26, 4.31)}
"""arXiv 2511.02015, Table II (tab:pushing-tab): mean and std of the end distance error, mm."""
PAPER_III = {"MPPI": (20.37, 13.33, 15.20), "Stein MPC": (3.15, 3.02, 1.50), "SVG-MPPI": (9.81, 15.51, 3.41),
             "SOPPI": (44.41, 24.83, 39.49)}
"""arXiv 2511.02015, Table III (tab:walker-tab): mean, std, median walking time, s."""


def paper_tables() -> str:
    rows, comps = read_report("results/paper_cartpole/report.md")
    labels = {"MPPI": "MPPI H=80, K={k}, update=noise", "Stein MPC": "Stein MPC H=80, K={k}, autograd",
              "SVG-MPPI": "SVG-MPPI H=80, K={k}, update=noise, autograd", "SOPPI": "SOPPI H=80, K={k}, update=noise"}
    out = ["### Table I (cart-pole): the paper's numbers and ours", "",
           "Ours: `results/paper_cartpole/report.md` (10 seeds, 8 s, the gradient baselines at 10 Adam iterations, "
           "not 100); paper: n = 5 (its footnote).", "",
           "| trial | MSE(x) paper / ours | t_s x 0.25 m | MSE(θ) | t_s θ 5 % | t_s θ 10 % |",
           "|---|---|---|---|---|---|"]
    metrics = ("mse_x", "ts_x_0.25", "mse_theta", "ts_theta_5", "ts_theta_10")
    for k in (500, 1000):
        for name in ("MPPI", "Stein MPC", "SVG-MPPI", "SOPPI"):
            ours = rows[labels[name].format(k=k)]
            cells = [f"{PAPER_I[(name, k)][i]:.2f} / {fmt(ours[m][0])}" for i, m in enumerate(metrics)]
            out.append(f"| {name} K={k} | " + " | ".join(cells) + " |")
    cmp = comps[(labels["SOPPI"].format(k=500), labels["MPPI"].format(k=1000))]
    paper_p = (0.031, 0.003, 0.003, 0.029, 0.238)
    out.append("| p, SOPPI K=500 better than MPPI K=1000 (Welch) | " + " | ".join(
        f"{paper_p[i]} / {pval(cmp[m]['welch'])}" for i, m in enumerate(metrics)) + " |")
    push, _ = read_report("results/paper_push/report.md")
    plabels = {"MPPI": "MPPI H=10, K=1000, update=noise", "Stein MPC": "Stein MPC H=10, K=1000, autograd",
               "Noisy Stein MPC": "Stein MPC H=10, K=1000, autograd, gradient noise σ=1",
               "SVG-MPPI": "SVG-MPPI H=10, K=1000, update=noise, autograd",
               "Noisy SVG-MPPI": "SVG-MPPI H=10, K=1000, update=noise, autograd, gradient noise σ=1",
               "SOPPI": "SOPPI H=10, K=1000, update=noise",
               "Noisy SOPPI": "SOPPI H=10, K=1000, update=noise, gradient noise σ=1"}
    out += ["", "### Table II (pushing): end distance error, mm", "",
            "Ours: `results/paper_push/report.md`, n = 20, K = 1000, H = 10, noisy rows σ_g = 1 (the paper does not "
            "state its noise level); paper's n not stated.", "",
            "| algorithm | paper mean ± std | ours mean ± std | ours ms/step |", "|---|---|---|---|"]
    for name, (m, s) in PAPER_II.items():
        row = push[plabels[name]]
        out.append(f"| {name} | {m} ± {s} | {ms(row, 'distance_error_mm')} | {fmt(row['ms_per_step'][0])} |")
    walker, _ = read_report("results/paper_walker/report.md")
    wlabels = {"MPPI": "MPPI H=50, K=64, update=noise", "Stein MPC": "Stein MPC H=50, K=64, autograd",
               "SVG-MPPI": "SVG-MPPI H=50, K=64, update=noise, autograd", "SOPPI": "SOPPI H=50, K=64, update=noise"}
    out += ["", "### Table III (Walker2d): walking time, s", "",
            "Ours: `results/paper_walker/report.md`, reduced: K = 64 (paper 1000), 6 seeds (8), episodes censored "
            "at 4 s (the paper's walks last 3–44 s), baselines at 10 iterations (100).", "",
            "| algorithm | paper mean ± std (median) | ours mean ± std, ≤ 4 s | ours fell | ours distance (m) |",
            "|---|---|---|---|---|"]
    for name, (m, s, med) in PAPER_III.items():
        row = walker[wlabels[name]]
        fell = row["fell"][0] * row["fell"][2]
        out.append(f"| {name} | {m} ± {s} ({med}) | {ms(row, 'walking_time')} | {fell:.0f}/{row['fell'][2]} | "
                   f"{ms(row, 'distance')} |")
    return "\n".join(out)


def main() -> None:
    parts = [equal_k(), equal_time(), scaled(), sigma_grid(), update_rule(), paper_tables()]
    sys.stdout.write("\n\n".join(p for p in parts if p) + "\n")


if __name__ == "__main__":
    main()
