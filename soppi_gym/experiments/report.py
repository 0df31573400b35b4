"""Tables, Welch t-tests and figures from a folder of run records (``python -m soppi_gym.report DIR``).

Every record is checked against the schema (:class:`~soppi_gym.experiments.results.RunRecord`) first: a
damaged one is skipped, named with its field, and listed in the report. Runs are grouped into rows by their
label; runs with the same label whose agent configs differ in more than the seed are split, and the
differing keys appended to the label, so no two settings are ever pooled; a second record of the same row
and seed is listed as a duplicate and counted once. Settling times of runs that never settled are left out
of a row's mean and counted instead (the paper's "did not converge" footnote). Every comparison is
one-tailed: "row better than baseline" (a lower value for errors and times, a higher one for returns), with
Welch's t-test over the runs and, where both rows share seeds, a paired t-test over the common seeds
(common random numbers).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from soppi_gym.envs.defaults import TASK_MODULES, task_tuning
from soppi_gym.experiments.report_figures import draw_figures
from soppi_gym.experiments.results import RecordError, find_results, load_result
from soppi_gym.experiments.significance import better

__all__ = [
    "MEDIAN_METRICS",
    "Row",
    "check_comparisons",
    "default_comparisons",
    "group_runs",
    "load_runs",
    "tuning_lines",
    "weighting_table",
    "write_report",
]

MEDIAN_METRICS = frozenset({"walking_time"})
"""Metrics whose summary cell also gives the median (the paper's walker table)."""

_CARTPOLE_ORDER = ("mse_x", "ts_x_0.25", "ts_x_0.5", "mse_theta", "ts_theta_2", "ts_theta_5", "ts_theta_10",
                   "ms_per_step")
_PUSH_ORDER = ("distance_error_mm", "along_error_mm", "lateral_error_mm", "angle_error_deg", "overshoot_mm",
               "min_distance_error_mm", "pushes_to_tolerance", "return", "length")
_WALKER_ORDER = ("walking_time", "fell", "distance", "mean_speed", "stairs_climbed", "return", "length")


@dataclass
class Row:
    """One table row: the runs of one setting."""

    label: str
    runs: list[dict[str, Any]] = field(default_factory=list)
    duplicates: list[dict[str, Any]] = field(default_factory=list)
    """Further records of a seed the row already has (not counted: the first record by path is used)."""

    def __post_init__(self) -> None:
        # one run per seed: a second record of the same seed is a duplicate, never counted twice
        kept, seen = [], set()
        for run in sorted(self.runs, key=lambda r: str(r.get("_path", ""))):
            if run["seed"] in seen:
                self.duplicates.append(run)
            else:
                seen.add(run["seed"])
                kept.append(run)
        self.runs = kept

    @property
    def agent(self) -> str:
        """The agent's name (``mppi``, ``soppi``, …)."""
        return self.runs[0].get("agent", self.runs[0]["config"]["agent"].get("name", "?"))

    @property
    def num_samples(self) -> int | None:
        """K as configured (None for agents without one)."""
        return self.runs[0]["config"]["agent"].get("num_samples")

    @property
    def horizon(self) -> int | None:
        """H as configured (None for agents without one)."""
        return self.runs[0]["config"]["agent"].get("horizon")

    @property
    def task(self) -> str:
        """The env settings and episode length: rows are only compared within one task."""
        config = self.runs[0]["config"]
        return repr((config.get("env"), config.get("episode_steps")))

    def values(self, metric: str) -> dict[int, float]:
        """Seed -> value of the runs where ``metric`` is a finite number."""
        out = {}
        for run in self.runs:
            value = run["metrics"].get(metric)
            if isinstance(value, (int, float)) and math.isfinite(value):
                out[int(run["seed"])] = float(value)
        return out


def load_runs(root: str | Path) -> tuple[list[dict[str, Any]], list[str]]:
    """Every complete run record under ``root`` that follows the schema, and one message for each file that
    does not (naming the file and the field)."""
    runs, problems = [], []
    for path in find_results(root):
        try:
            record = load_result(path)
        except RecordError as error:
            problems.append(str(error))
            continue
        record["_path"] = str(path)
        runs.append(record)
    return runs, problems


def _flatten(values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out = {}
    for key, value in values.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _settings(run: dict[str, Any]) -> dict[str, Any]:
    # everything that defines a row, flattened to dotted keys: the agent's settings but its seed and label,
    # the env, the episode length, and what the identity adds (the resolved planner config, the package
    # version, the files' contents), so a rerun under changed defaults is a row of its own, never a duplicate
    config = run["config"]
    agent = {k: v for k, v in config.get("agent", {}).items() if k not in ("seed", "label")}
    planner = {k: v for k, v in (run.get("planner_config") or {}).items() if k != "seed"}
    identity = run.get("identity") or {}
    extra = {"planner": planner, "version": identity.get("soppi_gym"), "files": identity.get("files")}
    return _flatten({**agent, "env": config.get("env") or {}, "episode_steps": config.get("episode_steps"),
                     **{k: v for k, v in extra.items() if v}})


def group_runs(runs: Iterable[dict[str, Any]]) -> list[Row]:
    """Rows of runs sharing a label and settings (agent but its seed, env, episode length), ordered by
    task, K and planner (the paper's table order); a label whose runs differ is split, the differing keys
    appended."""
    by_label: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for run in runs:
        by_label[run["label"]].append(run)
    rows = []
    for label, members in by_label.items():
        settings = [_settings(run) for run in members]
        keys = sorted({k for s in settings for k in s})
        varying = [k for k in keys if len({repr(s.get(k)) for s in settings}) > 1]
        if not varying:
            rows.append(Row(label, members))
            continue
        split: dict[str, list[dict[str, Any]]] = defaultdict(list)
        for run, s in zip(members, settings, strict=True):
            # the keys this row sets (null means the default, left out), e.g. "svgd_step_size=2.0"
            shown = [k for k in varying if s.get(k) is not None and not k.endswith("_target_")
                     and not (k.startswith("planner.") and k[len("planner."):] in varying)]  # said once
            suffix = ", ".join(f"{k}={s[k]}" for k in shown)
            split[f"{label}, {suffix}" if suffix else label].append(run)
        rows.extend(Row(name, group) for name, group in split.items())
    return sorted(rows, key=_row_order)


_AGENT_ORDER = {"mppi": 0, "stein_mpc": 1, "svg_mppi": 2, "soppi": 3, "sb3": 4}  # the paper's table order


def _row_order(row: Row) -> tuple:
    # by task, then K (the paper's blocks), then planner in the paper's order, then label
    return (row.task, row.num_samples if isinstance(row.num_samples, int) else 0,
            _AGENT_ORDER.get(row.agent, 5), row.label)


def _gradient_noise(row: Row) -> float | None:
    # the std of the noise on a row's gradients; None for planners without gradients (MPPI, SB3)
    config = {**row.runs[0]["config"].get("agent", {}), **(row.runs[0].get("planner_config") or {})}
    if "gradient_noise_std" not in config:
        return None
    return float(config["gradient_noise_std"] or 0.0)


def _same_gradient_noise(a: Row, b: Row) -> bool:
    # rows with gradients are compared at equal gradient noise; a row without gradients matches any
    noise_a, noise_b = _gradient_noise(a), _gradient_noise(b)
    return noise_a is None or noise_b is None or noise_a == noise_b


def default_comparisons(rows: Sequence[Row], across_k: bool = True) -> list[tuple[str, str]]:
    """SOPPI vs every other planner at equal K and H (and equal gradient noise; MPPI matches any), and
    (``across_k``) SOPPI at its smallest K vs the others at their largest K (the paper's Table I tests),
    each within one task (env settings and episode length)."""
    pairs = []
    for task in dict.fromkeys(r.task for r in rows):
        soppi = [r for r in rows if r.agent == "soppi" and r.task == task]
        others = [r for r in rows if r.agent != "soppi" and r.task == task]
        for s in soppi:
            for o in others:
                if o.num_samples == s.num_samples and o.horizon == s.horizon and _same_gradient_noise(s, o):
                    pairs.append((s.label, o.label))
        if soppi and others and across_k:
            smallest = min(soppi, key=lambda r: r.num_samples or 0)
            largest_k = max(o.num_samples or 0 for o in others)
            for o in others:
                if (o.num_samples or 0) == largest_k and largest_k != smallest.num_samples \
                        and _same_gradient_noise(smallest, o):
                    pairs.append((smallest.label, o.label))
    return list(dict.fromkeys(pairs))


def _metric_names(rows: Sequence[Row]) -> list[str]:
    names = list(dict.fromkeys(k for r in rows for run in r.runs for k in run["metrics"]))
    if all(run["metrics"].get("stairs_climbed", 0) == 0 for r in rows for run in r.runs):
        names = [m for m in names if m != "stairs_climbed"]  # flat ground
    order = (_WALKER_ORDER if "walking_time" in names else _PUSH_ORDER if "distance_error_mm" in names
             else _CARTPOLE_ORDER)
    ordered = [m for m in order if m in names]
    return ordered + [m for m in names if m not in ordered]


def _format(value: float) -> str:
    if not math.isfinite(value):
        return "–"
    if value != 0 and (abs(value) >= 1e4 or abs(value) < 1e-3):
        return f"{value:.3g}"
    return f"{value:.3f}" if abs(value) < 10 else f"{value:.2f}"


def _format_p(p: float) -> str:
    if not math.isfinite(p):
        return "–"
    text = f"{p:.3g}"
    return f"**{text}**" if p < 0.05 else text


def summary_table(rows: Sequence[Row], metrics: Sequence[str]) -> list[str]:
    """Markdown lines: one row per setting, ``mean ± std`` per metric, n, and runs that never settled."""
    # the "did not settle" column: settling times, or any metric missing from some runs
    settling = any(m.startswith("ts_") for m in metrics) or any(
        len(row.values(m)) < len(row.runs) for row in rows for m in metrics)
    lines = ["| Run | n | " + " | ".join(metrics) + (" | did not settle |" if settling else " |"),
             "|---|---|" + "---|" * len(metrics) + ("---|" if settling else "")]
    for row in rows:
        cells, missing = [], []
        for metric in metrics:
            values = list(row.values(metric).values())
            if len(values) < len(row.runs):
                missing.append(f"{metric}: {len(row.runs) - len(values)}")
            cell = "–" if not values else (
                f"{_format(float(np.mean(values)))} ± {_format(float(np.std(values, ddof=1)))}" if len(values) > 1
                else _format(values[0]))
            if values and metric in MEDIAN_METRICS:
                cell += f" (median {_format(float(np.median(values)))})"
            cells.append(cell)
        tail = f" | {'; '.join(missing) or '0'} |" if settling else " |"
        lines.append(f"| {row.label} | {len(row.runs)} | " + " | ".join(cells) + tail)
    return lines


def check_comparisons(rows: Sequence[Row], comparisons: Sequence[Sequence[str]]) -> None:
    """Raise ``ValueError`` naming the available row labels when a comparison names a row that does not exist."""
    labels = [r.label for r in rows]
    for pair in comparisons:
        if isinstance(pair, str) or len(pair) != 2:
            raise ValueError(f"each comparison must be [row, baseline], got {pair!r}")
        missing = [label for label in pair if label not in labels]
        if missing:
            raise ValueError(f"comparison {list(pair)!r}: no row is labelled {missing[0]!r}; the rows are {labels}")


def comparison_tables(rows: Sequence[Row], metrics: Sequence[str], comparisons: Sequence[Sequence[str]]) -> list[str]:
    """Markdown lines: for each pair (row, baseline), the Welch p-value per metric, then the paired
    difference and p-value over common seeds (a pair naming a missing row gets a line that says so)."""
    by_label = {r.label: r for r in rows}
    lines = ["| Comparison (one-tailed: row better than baseline) | test | " + " | ".join(metrics) + " |",
             "|---|---|" + "---|" * len(metrics)]
    for pair in comparisons:
        if len(pair) != 2:
            raise ValueError(f"each comparison must be [row, baseline], got {pair!r}")
        a, b = pair
        if a not in by_label or b not in by_label:
            lines.append(f"| {a} vs {b} | (missing row: {a if a not in by_label else b}) |" + " |" * len(metrics))
            continue
        welch, paired = [], []
        for metric in metrics:
            p, (diff, pp, n) = better(metric, by_label[a].values(metric), by_label[b].values(metric))
            welch.append(_format_p(p))
            paired.append(f"{_format(diff)} (p {_format_p(pp)}, n={n})" if n else "–")
        lines.append(f"| {a} vs {b} | Welch p | " + " | ".join(welch) + " |")
        lines.append(f"| {a} vs {b} | paired Δ | " + " | ".join(paired) + " |")
    return lines


def _update_rules(rows: Sequence[Row]) -> list[str]:
    lines = []
    for row in rows:
        agent = {**row.runs[0]["config"]["agent"], **(row.runs[0].get("planner_config") or {})}  # as resolved
        rule = agent.get("update")
        mode = agent.get("grad_mode")
        if agent.get("name") == "sb3":
            lines.append(f"- {row.label}: a trained policy (no planning)")
            continue
        bits = [f"update rule: {rule}" if rule else "update rule: particle choice (no MPPI average)"]
        if mode:
            bits.append(f"gradients: {mode}")
        lines.append(f"- {row.label}: " + ", ".join(bits) + "; samples clamped to the action bounds")
    return lines


def _duplicates(rows: Sequence[Row]) -> list[str]:
    lines = []
    for row in rows:
        for dup in row.duplicates:
            first = next(r for r in row.runs if r["seed"] == dup["seed"])
            same = first["metrics"] == dup["metrics"]
            lines.append(f"- {row.label}, seed {dup['seed']}: `{dup.get('_path')}` duplicates `{first.get('_path')}`"
                         + ("" if same else " (with other metrics)"))
    return lines


def weighting_table(rows: Sequence[Row]) -> list[str]:
    """Markdown lines: per row whose runs recorded the per-step ``temperature`` and ``ess`` series (the
    MPPI-family planners), the median λ, its 5–95 % range over all steps and seeds, and the mean ESS as a
    number and as a fraction of K; empty when no run has them."""
    lines = []
    for row in rows:
        temperatures = [np.asarray(run["series"]["temperature"], dtype=float) for run in row.runs
                        if "temperature" in run.get("series", {})]
        ess = [np.asarray(run["series"]["ess"], dtype=float) for run in row.runs if "ess" in run.get("series", {})]
        if not temperatures or not ess:
            continue
        lam, ess_all = np.concatenate(temperatures), np.concatenate(ess)
        k = row.num_samples
        fraction = f"{ess_all.mean() / k:.3f}" if k else "–"
        adaptive = (row.runs[0].get("planner_config") or {}).get("temperature") is None
        lines.append(f"| {row.label} | {'adaptive' if adaptive else 'fixed'} | {_format(float(np.median(lam)))} | "
                     f"{_format(float(np.quantile(lam, 0.05)))} – {_format(float(np.quantile(lam, 0.95)))} | "
                     f"{_format(float(ess_all.mean()))} | {fraction} |")
    if not lines:
        return []
    return ["| Run | λ | median λ | λ 5–95 % | mean ESS | ESS / K |", "|---|---|---|---|---|---|", *lines]


def _task_name(env_id: Any) -> str:
    return str(env_id).split("/")[-1].rsplit("-v", 1)[0]


_TUNING_FIELDS = ("num_samples", "horizon", "noise_sigma", "sigma_fraction", "temperature", "target_ess")


def tuning_lines(rows: Sequence[Row]) -> list[str]:
    """Markdown lines stating where each row's values came from and the tuning budget behind them: for an env
    without task values, the library's untuned defaults (σ from the action box, λ adaptive or fixed, as
    resolved); else the task's values in ``soppi_gym/envs/defaults/<task>.py``, with the budget that
    ``python -m soppi_gym.tune … write=true`` recorded there (today's module: trials × tuning seeds × steps) or,
    without one, hand-set values or the sweeps their docstrings name; and the values the run itself set."""
    lines = []
    for row in rows:
        planner = row.runs[0].get("planner_config") or {}
        if not planner:
            continue
        config = row.runs[0].get("config") or {}
        agent = config.get("agent") or {}
        task = _task_name((config.get("env") or {}).get("id"))
        set_here = [f"{k}={agent[k]}" for k in _TUNING_FIELDS if agent.get(k) is not None]
        own = f"; set by the run: {', '.join(set_here)}" if set_here else ""
        weighting = (f"λ adaptive (ESS {planner.get('target_ess')} of K)" if planner.get("temperature") is None
                     else f"fixed λ = {planner.get('temperature')}")
        if task not in TASK_MODULES or (config.get("env") or {}).get("cost"):
            lines.append(f"- {row.label}: no tuning, the library's defaults for an untuned env (σ = "
                         f"{planner.get('noise_sigma')}, {weighting}){own}")
            continue
        budgets = task_tuning(task)
        key = row.agent + ("_autograd" if planner.get("grad_mode") == "autograd" else "")
        if planner.get("gradient_noise_std"):
            key = f"{key}_noisy" if f"{key}_noisy" in budgets else key
        entry = budgets.get(key)
        module = f"soppi_gym/envs/defaults/{TASK_MODULES[task].__name__.rsplit('.', 1)[-1]}.py"
        if entry:
            source = (f"tuned by the helper on {entry.get('trials')} trials × tuning seeds {entry.get('seeds')} × "
                      f"{entry.get('episode_steps')} steps ({entry.get('direction')} {entry.get('objective')})")
        else:
            source = "no helper budget recorded: hand-set, or the sweep each value's docstring names"
        lines.append(f"- {row.label}: the task's values in `{module}` ({source}; {weighting}){own}")
    return lines


def _provenance(runs: Sequence[dict[str, Any]]) -> str:
    # which code made the runs: version and commit, with counts
    counts: dict[str, int] = defaultdict(int)
    for run in runs:
        code = run.get("code") or {}
        commit = f" (git {code['git']})" if code.get("git") else ""
        counts[f"soppi_gym {code.get('soppi_gym', 'unknown version')}{commit}"] += 1
    return "; ".join(f"{name}: {n} run{'s' if n != 1 else ''}" for name, n in sorted(counts.items()))


def write_report(root: str | Path, comparisons: Sequence[Sequence[str]] | str | None = None,
                 figures: bool = True, out_dir: str | Path | None = None, strict: bool = False) -> Path:
    """Write ``report.md`` (and PNG figures next to it) from every run record under ``root``.

    Args:
        root: the sweep folder.
        out_dir: where to write (default: ``root``).
        comparisons: pairs ``[row label, baseline label]``, or ``"equal_k"`` (SOPPI vs the others at equal
            K only); None: what the runs' config lists (``report.comparisons``), else
            :func:`default_comparisons`.
        figures: also draw the figures (response bands, first-action distributions, metric vs K).
        strict: raise ``ValueError`` (naming the rows there are) when a comparison names a row that does not
            exist, instead of a table line that says so (the command line's ``--compare`` is strict).
    """
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"{root} is not a folder")
    out_dir = Path(out_dir) if out_dir is not None else root
    out_dir.mkdir(parents=True, exist_ok=True)
    runs, problems = load_runs(root)
    rows = group_runs(runs)
    names = sorted({str(run["config"].get("name")) for run in runs if run["config"].get("name")} - {"default"})
    title = names[0] if len(names) == 1 else root.name  # (rows added by plain runs are named "default")
    counted = sum(len(r.runs) for r in rows)
    lines = [f"# Report: {title}", "", f"{counted} complete runs in {len(rows)} rows, from `{root}`."]
    if runs:
        lines += ["", f"Code: {_provenance(runs)}."]
    if problems:
        lines += ["", f"Skipped {len(problems)} unusable record(s):", *[f"- {p}" for p in problems]]
    duplicates = _duplicates(rows)
    if duplicates:
        lines += ["", f"Ignored {len(duplicates)} duplicate record(s) (same row and seed; the first is used):",
                  *duplicates]
    if not rows:
        lines += ["", "No complete runs yet."]
        out = out_dir / "report.md"
        out.write_text("\n".join(lines) + "\n")
        return out
    if comparisons is None:
        listed = [run["config"].get("report", {}).get("comparisons") for run in runs]
        listed = [c for c in listed if c]
        comparisons = listed[0] if listed else None
    if comparisons is None or comparisons == "equal_k":
        comparisons = default_comparisons(rows, across_k=comparisons is None)
    elif strict:
        check_comparisons(rows, comparisons)
    metrics = _metric_names(rows)
    lines += ["", "## Results (mean ± std over seeds)", "", *summary_table(rows, metrics)]
    settling_note = ("Settling times of runs that did not settle are left out of the mean and counted in the last "
                     "column. " if any(m.startswith("ts_") for m in metrics) else "")
    lines += ["", settling_note + "`ms_per_step` is the wall time of each `predict` during the sweep, on "
              "whatever load the machine had (the benchmarks in `benchmarks/` time planners fairly, interleaved in "
              "one process).",
              "", "## Update rule and clamping per row", "", *_update_rules(rows)]
    tuning = tuning_lines(rows)
    if tuning:
        lines += ["", "## Tuning budget per row", "", "Where each row's σ, λ and other values came from, and "
                  "the tuning budget behind them (compare planners only at the same budget; "
                  "`python -m soppi_gym.tune`, docs/tuning.md).", "", *tuning]
    weighting = weighting_table(rows)
    if weighting:
        lines += ["", "## Temperature and effective sample size", "", "λ of each control step's weights (fixed, "
                  "or adaptive: chosen from the step's costs) and their ESS `(Σw)²/Σw²`, over all steps and seeds.",
                  "", *weighting]
    if comparisons:
        lines += ["", "## Significance", "", "Welch: one-tailed Welch t-test over runs; paired: mean difference "
                  "(row − baseline) over common seeds and its one-tailed paired t-test. Bold: p < 0.05.", "",
                  *comparison_tables(rows, metrics, comparisons)]
    if figures:
        written = draw_figures(rows, out_dir)
        if written:
            lines += ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in written]
    out = out_dir / "report.md"
    out.write_text("\n".join(lines) + "\n")
    return out
