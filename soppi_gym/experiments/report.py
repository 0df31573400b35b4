"""Tables, Welch t-tests and figures from a folder of run records (``python -m soppi_gym.report DIR``).

Every record is checked against the schema (:class:`~soppi_gym.experiments.results.RunRecord`) first: a
damaged one is skipped, named with its field, and listed in the report. Runs are grouped into rows by their
label; runs with the same label whose agent configs differ in more than the seed are split, and the
differing keys appended to the label, so no two settings are ever pooled; a second record of the same row
and seed is listed as a duplicate and counted once. Runs of different configured episode lengths
(``episode_steps``, or the env's own step limit when it is null: :func:`configured_steps`) are always separate
rows, their labels saying the length, and never compared by default; runs the env ended early (a walker that
fell) belong to their row and are counted in its episode column; each row's compute (training env steps and
seconds, model steps and milliseconds per control step: :func:`run_compute`) has a table of its own. Settling
times of runs that never settled are left out of a row's mean and counted instead (the paper's "did not
converge" footnote). Every comparison is one-tailed: "row better than baseline" (a lower value for errors and
times, a higher one for returns), with Welch's t-test over the runs and, where both rows share seeds, a paired
t-test over the common seeds (common random numbers).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.envs.registration import registry

from soppi_gym.envs.defaults import TASK_MODULES, task_tuning
from soppi_gym.experiments.report_figures import draw_figures
from soppi_gym.experiments.results import RecordError, find_results, load_result
from soppi_gym.experiments.significance import better

__all__ = [
    "COMPUTE_FIELDS",
    "MEDIAN_METRICS",
    "Row",
    "check_comparisons",
    "compute_table",
    "configured_steps",
    "default_comparisons",
    "episode_cell",
    "group_runs",
    "load_runs",
    "run_compute",
    "run_steps",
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

COMPUTE_FIELDS = ("train_env_steps", "train_seconds", "model_steps_per_control_step")
"""The keys of a record's ``compute`` object, in the order of the report's compute table."""


def _positive_int(value: Any) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) and value > 0 else None


def _env_step_limit(env_config: Any) -> int | None:
    # Gymnasium's TimeLimit as gym.make sets it: the env config's kwargs.max_episode_steps, else the registered
    # max_episode_steps (a plain registry lookup: an unregistered "module:Env" id is not imported, so no code runs)
    if not isinstance(env_config, dict):
        return None
    kwargs = env_config.get("kwargs")
    given = _positive_int(kwargs.get("max_episode_steps")) if isinstance(kwargs, dict) else None
    if given is not None:
        return given
    env_id = env_config.get("id")
    spec = registry.get(env_id) if isinstance(env_id, str) else None
    return _positive_int(getattr(spec, "max_episode_steps", None))


def configured_steps(run: dict[str, Any]) -> int | None:
    """The episode length a run was configured to, in env steps: its ``episode_steps``, cut to the env's step
    limit (Gymnasium's ``TimeLimit``: ``env.kwargs.max_episode_steps``, else the registered
    ``max_episode_steps``) when that is shorter; the env's limit when ``episode_steps`` is null; None when the
    record sets no length and the env has no known limit (the env alone ends the episode). A run that took
    fewer steps was ended early by the env (a fall, a collision), which does not change its configured length."""
    config = run.get("config") or {}
    steps = _positive_int(config.get("episode_steps"))
    limit = _env_step_limit(config.get("env"))
    if steps is None:
        return limit
    return steps if limit is None else min(steps, limit)


def run_steps(run: dict[str, Any]) -> int | None:
    """The env steps a run took: the length of its per-step series (else its ``length`` metric); None when
    the record has neither."""
    series = run.get("series") or {}
    for name in ("t", "action", "cost", "planner_ms"):
        if isinstance(series.get(name), list):
            return len(series[name])
    length = (run.get("metrics") or {}).get("length")
    if isinstance(length, (int, float)) and not isinstance(length, bool) and math.isfinite(length):
        return int(length)
    return None


def run_compute(run: dict[str, Any]) -> dict[str, float | None]:
    """What a run's controller cost, keyed by :data:`COMPUTE_FIELDS` (None: unknown): the record's ``compute``
    object where it has one; else, for a record written before it existed, 0 training steps and seconds and
    K·H model steps for a planner (``planner_config``'s ``num_samples`` × ``horizon``), and unknown training
    with 0 model steps for an SB3 policy (which rolls out no model)."""
    compute = run.get("compute")
    if isinstance(compute, dict):
        out: dict[str, float | None] = {}
        for key in COMPUTE_FIELDS:
            value = compute.get(key)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            out[key] = value if ok else None
        return out
    planner = run.get("planner_config")
    if isinstance(planner, dict):
        k, h = _positive_int(planner.get("num_samples")), _positive_int(planner.get("horizon"))
        return {"train_env_steps": 0, "train_seconds": 0.0,
                "model_steps_per_control_step": k * h if k is not None and h is not None else None}
    agent = run.get("agent") or ((run.get("config") or {}).get("agent") or {}).get("name")
    return {"train_env_steps": None, "train_seconds": None,
            "model_steps_per_control_step": 0 if agent == "sb3" else None}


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
    def episode_steps(self) -> int | None:
        """The configured episode length of the row's runs (:func:`configured_steps`; all its runs share it)."""
        return configured_steps(self.runs[0])

    @property
    def dt(self) -> float | None:
        """Seconds per env step (None when the records do not say)."""
        dt = self.runs[0].get("dt")
        return float(dt) if isinstance(dt, (int, float)) and not isinstance(dt, bool) and dt > 0 else None

    @property
    def task(self) -> str:
        """The env settings and configured episode length: rows are only compared within one task."""
        config = self.runs[0]["config"]
        return repr((config.get("env"), self.episode_steps))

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


_LENGTH_KEY = "episode_steps"
"""The settings key of a run's configured episode length (:func:`configured_steps`, not the raw config value:
``episode_steps=null`` and ``episode_steps=500`` on an env limited to 500 steps are one length, one row)."""


def _settings(run: dict[str, Any]) -> dict[str, Any]:
    # everything that defines a row, flattened to dotted keys: the agent's settings but its seed and label,
    # the env, the configured episode length, and what the identity adds (the resolved planner config, the
    # package version, the contents of the files named and of the task-default ones loaded), so a rerun under
    # changed defaults or a retrained shipped model is a row of its own, never a duplicate
    config = run["config"]
    agent = {k: v for k, v in config.get("agent", {}).items() if k not in ("seed", "label")}
    planner = {k: v for k, v in (run.get("planner_config") or {}).items() if k != "seed"}
    identity = run.get("identity") or {}
    extra = {"planner": planner, "version": identity.get("soppi_gym"), "files": identity.get("files"),
             "assets": identity.get("assets")}
    return {**_flatten({**agent, "env": config.get("env") or {}, **{k: v for k, v in extra.items() if v}}),
            _LENGTH_KEY: configured_steps(run)}


def _suffix_part(key: str, value: Any) -> str:
    # how a split label names a differing setting; the episode length always says its steps
    if key == _LENGTH_KEY:
        return f"{value} steps" if value is not None else "the env's own episode length"
    return f"{key}={value}"


def group_runs(runs: Iterable[dict[str, Any]]) -> list[Row]:
    """Rows of runs sharing a label and settings (agent but its seed, env, configured episode length:
    :func:`configured_steps`), ordered by task, K and planner (the paper's table order); a label whose runs
    differ is split, the differing keys appended (a differing length as ``"…, 100 steps"``), so runs of
    different lengths are never averaged. Runs that the env ended early keep their row."""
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
            shown = [k for k in varying if (s.get(k) is not None or k == _LENGTH_KEY) and not k.endswith("_target_")
                     and not (k.startswith("planner.") and k[len("planner."):] in varying)]  # said once
            suffix = ", ".join(_suffix_part(k, s.get(k)) for k in shown)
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


def _seconds(steps: int, dt: float | None) -> str:
    return f" ({steps * dt:.4g} s)" if dt is not None else ""


def episode_cell(row: Row) -> str:
    """The summary's episode column for ``row``: its configured length in steps and seconds, and how many of
    its runs the env ended early (fewer steps than configured: a fall, a collision) with their mean length;
    without a known length, the range of lengths the runs took."""
    configured, n = row.episode_steps, len(row.runs)
    taken = [run_steps(run) for run in row.runs]
    known = [t for t in taken if t is not None]
    if configured is None or any(t > configured for t in known):
        if not known:
            return "–"
        low, high = min(known), max(known)
        text = f"{low} steps{_seconds(low, row.dt)}" if low == high else f"{low}–{high} steps"
        return f"ran {text}, " + ("no step limit known" if configured is None else
                                  f"more than the {configured} configured (the env's own limit differs)")
    text = f"{configured} steps{_seconds(configured, row.dt)}"
    early = [t for t in known if t < configured]
    if early:
        text += f"; {len(early)} of {n} ended early (mean {np.mean(early):.4g} steps)"
    if len(known) < n:
        text += f"; {n - len(known)} of {n} without per-step records"
    return text


def summary_table(rows: Sequence[Row], metrics: Sequence[str]) -> list[str]:
    """Markdown lines: one row per setting, ``mean ± std`` per metric, n, runs that never settled, and the
    episode (:func:`episode_cell`: configured length, runs ended early)."""
    # the "did not settle" column: settling times, or any metric missing from some runs
    settling = any(m.startswith("ts_") for m in metrics) or any(
        len(row.values(m)) < len(row.runs) for row in rows for m in metrics)
    lines = ["| Run | n | " + " | ".join(metrics) + (" | did not settle |" if settling else " |") + " episode |",
             "|---|---|" + "---|" * len(metrics) + ("---|" if settling else "") + "---|"]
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
        lines.append(f"| {row.label} | {len(row.runs)} | " + " | ".join(cells) + tail + f" {episode_cell(row)} |")
    return lines


def _length_notes(rows: Sequence[Row]) -> list[str]:
    # runs whose episode_steps asked for more steps than the env's limit allows (they ran the env's limit)
    lines = []
    for row in rows:
        asked = sorted({run["config"].get("episode_steps") for run in row.runs
                        if _positive_int(run["config"].get("episode_steps")) is not None
                        and row.episode_steps is not None and run["config"]["episode_steps"] > row.episode_steps})
        if asked:
            lines.append(f"- {row.label}: episode_steps={', '.join(map(str, asked))} is longer than the env's step "
                         f"limit, so those runs ran {row.episode_steps} steps (a longer episode also needs "
                         "env.kwargs.max_episode_steps)")
    return lines


def _compute_cell(values: Sequence[float | None], integer: bool) -> str:
    known = [float(v) for v in values if v is not None]
    if not known:
        return "–"
    if len(set(known)) == 1:
        cell = f"{int(known[0]):,}" if integer or known[0] == 0 else _format(known[0])
    else:
        cell = f"{_format(float(np.mean(known)))} ± {_format(float(np.std(known, ddof=1)))}"
    return cell + (f" ({len(known)} of {len(values)} runs)" if len(known) < len(values) else "")


def compute_table(rows: Sequence[Row]) -> list[str]:
    """Markdown lines: what each row's controller cost (:func:`run_compute`): training env steps and seconds,
    model steps per control step (one value when the runs agree, else mean ± std; ``–`` unknown), and the mean
    ± std over runs of ``ms_per_step``."""
    lines = ["| Run | training env steps | training s | model steps / control step | ms / control step |",
             "|---|---|---|---|---|"]
    for row in rows:
        compute = [run_compute(run) for run in row.runs]
        cells = [_compute_cell([c[key] for c in compute], integer=key != "train_seconds") for key in COMPUTE_FIELDS]
        ms = list(row.values("ms_per_step").values())
        cells.append("–" if not ms else _format(ms[0]) if len(ms) == 1 else
                     f"{_format(float(np.mean(ms)))} ± {_format(float(np.std(ms, ddof=1)))}")
        lines.append(f"| {row.label} | " + " | ".join(cells) + " |")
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
    difference and p-value over common seeds (a pair naming a missing row gets a line that says so; a pair of
    rows with different configured episode lengths says so in its name)."""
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
        lengths = by_label[a].episode_steps, by_label[b].episode_steps
        name = f"{a} vs {b}" + ("" if lengths[0] == lengths[1] else
                                f" (episode lengths differ: {lengths[0]} vs {lengths[1]} steps)")
        lines.append(f"| {name} | Welch p | " + " | ".join(welch) + " |")
        lines.append(f"| {name} | paired Δ | " + " | ".join(paired) + " |")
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
    settling_note = ("Settling times of runs that did not settle are left out of the mean and counted in the "
                     "\"did not settle\" column. " if any(m.startswith("ts_") for m in metrics) else "")
    lines += ["", settling_note + "`ms_per_step` is the wall time of each `predict` during the sweep, on "
              "whatever load the machine had (the benchmarks in `benchmarks/` time planners fairly, interleaved in "
              "one process).",
              "", "Episode: each row's configured length (`episode_steps`, or the env's own step limit when it is "
              "null) in env steps and seconds. Runs of different configured lengths are separate rows (the label "
              "says the length) and are never averaged or compared by default; runs the env ended early (a fall, a "
              "collision: fewer steps than configured) are averaged with their row and counted here.",
              *(["", *length_notes] if (length_notes := _length_notes(rows)) else []),
              "", "## Compute per row", "", *compute_table(rows), "",
              "Training: the env steps and wall-clock seconds spent training the controller (an SB3 policy's "
              "training budget; 0 for a planner, which trains nothing; learned dynamics models and reference "
              "policies that some planner rows use were trained once, offline, and are not counted; – unknown: a "
              "record written before records carried `compute`). Model steps: the dynamics-model steps one control "
              "step rolls out for its samples, K samples × H steps for a planner and 0 for a policy; the gradient "
              "passes and extra rollouts of the iterative planners (SOPPI's SVGD steps, Stein MPC's iterations, "
              "SVG-MPPI's guide, the autograd baselines' gradient iterations) are not counted, so for them it is a "
              "lower bound. ms / control step: mean ± std over runs of `ms_per_step`.",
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
