"""The report's figures: response bands of x and θ (the paper's Fig. 4), the distributions of the
candidate first actions (Fig. 2) and metrics against the sample count K with 95 % confidence bands."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from soppi_gym.experiments.metrics import wrap_angle_np

__all__ = [
    "draw_figures",
    "plot_first_actions",
    "plot_metric_vs_samples",
    "plot_pendulum_bands",
    "plot_push_distance",
    "plot_response_bands",
    "plot_walker_heights",
    "sample_count_families",
]

_VS_K_METRICS = ("mse_theta", "ts_theta_5", "ts_theta_10", "mse_x", "return", "walking_time")


def _pyplot() -> Any:
    import matplotlib  # deferred: slow to import, and only the figures need it

    matplotlib.use("Agg")  # headless; the backend must be chosen before pyplot is imported
    import matplotlib.pyplot as plt

    return plt


def _save(plt: Any, fig: Any, path: Path, dpi: int) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _band(ax: Any, t: np.ndarray, values: np.ndarray, label: str, color: str, style: str = "-",
          alpha: float = 0.08, lw: float = 1.2) -> None:
    # mean over seeds (axis 0) and a ± std band, floored at 0 (the series are magnitudes)
    mean, std = values.mean(0), values.std(0)
    ax.plot(t, mean, label=label, lw=lw, color=color, ls=style)
    ax.fill_between(t, np.maximum(mean - std, 0), mean + std, color=color, alpha=alpha, lw=0)


def _cartpole_states(run: dict[str, Any]) -> np.ndarray | None:
    # only the cart-pole task's states are [x, x_dot, θ, θ_dot] (InvertedPendulum's 4 are [x, θ, ...])
    if (run.get("config", {}).get("env") or {}).get("metrics") != "cartpole":
        return None
    states = np.asarray(run.get("series", {}).get("state", []), dtype=np.float64)
    if states.ndim != 2 or states.shape[1] != 4:
        return None
    initial = np.asarray(run.get("initial_state", states[0]), dtype=np.float64)[None]
    return np.concatenate([initial, states])


def plot_response_bands(rows: Sequence[Any], path: Path) -> Path | None:
    """x(t) and θ(t) (wrapped) per row: mean over seeds and a ± std band. None if no cart-pole runs."""
    data = []
    for row in rows:
        trajectories = [s for s in (_cartpole_states(run) for run in row.runs) if s is not None]
        if trajectories:
            n = min(len(s) for s in trajectories)
            data.append((row, np.stack([s[:n] for s in trajectories]), float(row.runs[0].get("dt", 0.02))))
    if not data:
        return None
    plt = _pyplot()
    agents = list(dict.fromkeys(row.agent for row, _, _ in data))
    ks = sorted({row.num_samples or 0 for row, _, _ in data})
    styles = ["-", "--", ":", "-."]
    fig, (ax_x, ax_theta) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for row, stack, dt in data:
        t = np.arange(stack.shape[1]) * dt
        color = f"C{agents.index(row.agent) % 10}"
        style = styles[ks.index(row.num_samples or 0) % len(styles)]
        # |x| and |θ|, so that runs to either side average instead of cancelling
        for ax, series in ((ax_x, np.abs(stack[:, :, 0])), (ax_theta, np.abs(wrap_angle_np(stack[:, :, 2])))):
            _band(ax, t, series, f"{row.label} (n={len(stack)})", color, style)
    ax_theta.axhline(0.1 * math.pi, color="grey", lw=0.8, ls="--")
    ax_x.set_ylabel("|x| (m)")
    ax_theta.set_ylabel("|θ| (rad, 0 = upright)")
    ax_theta.set_xlabel("time (s)")
    ax_x.legend(fontsize=7)
    for ax in (ax_x, ax_theta):
        ax.grid(alpha=0.3)
    fig.suptitle("Mean ± std over seeds")
    return _save(plt, fig, path, dpi=110)


def _weighted_density(values: np.ndarray, weights: np.ndarray, grid: np.ndarray, bandwidth: float) -> np.ndarray:
    # a Gaussian kernel density of weighted points (weights summing to 1 give a density)
    z = (grid[:, None] - values[None, :]) / bandwidth
    return (np.exp(-0.5 * z**2) @ weights) / (bandwidth * math.sqrt(2 * math.pi))


def _first_actions_1d(run: dict[str, Any]) -> dict[str, Any]:
    # the recorded candidate first actions of a run with a 1-D action (the cart-pole's force); {} otherwise
    records = run.get("first_actions") or {}
    one_dim = all(np.asarray(r["actions"]).ndim == 1 or np.asarray(r["actions"]).shape[-1] == 1
                  for r in records.values())
    return records if one_dim else {}


def plot_first_actions(rows: Sequence[Any], path: Path) -> Path | None:
    """Weighted densities of the candidate first actions at each recorded step, pooled over seeds, one
    panel row per K, for runs with a 1-D action. Step 0 is the same state for every planner; later steps
    are matched times."""
    steps = sorted({int(k) for row in rows for run in row.runs for k in _first_actions_1d(run)})
    if not steps:
        return None
    ks = sorted({row.num_samples for row in rows if row.num_samples is not None}) or [None]
    plt = _pyplot()
    fig, axes = plt.subplots(len(ks), len(steps), figsize=(3.6 * len(steps), 2.6 * len(ks)), squeeze=False)
    dt = float(rows[0].runs[0].get("dt", 0.02))
    for r, k in enumerate(ks):
        for c, step in enumerate(steps):
            ax = axes[r][c]
            pooled = []
            for row in rows:
                if k is not None and row.num_samples != k:
                    continue
                values, weights = [], []
                for run in row.runs:
                    record = _first_actions_1d(run).get(str(step))
                    if record and record["weights"]:
                        w = np.asarray(record["weights"], dtype=np.float64)
                        values.append(np.asarray(record["actions"], dtype=np.float64).reshape(len(w), -1)[:, 0])
                        weights.append(w / max(w.sum(), 1e-300))
                if values:
                    pooled.append((row.label, np.concatenate(values), np.concatenate(weights) / len(values)))
            if pooled:
                everything = np.concatenate([v for _, v, _ in pooled])
                low, high = float(everything.min()), float(everything.max())
                span = max(high - low, 1e-6)
                grid = np.linspace(low - 0.05 * span, high + 0.05 * span, 400)
                for label, v, w in pooled:
                    ax.plot(grid, _weighted_density(v, w, grid, 0.03 * span + 1e-9), lw=1.1, label=label)
            if r == 0:
                ax.set_title(f"t = {step * dt:.2f} s" + (" (same state)" if step == 0 else ""))
            if c == 0:
                ax.set_ylabel("weighted density" + (f"\nK = {k}" if k is not None else ""))
            if r == len(ks) - 1:
                ax.set_xlabel("first action")
            if c == len(steps) - 1 and pooled:
                ax.legend(fontsize=6)
    fig.suptitle("Candidate first actions weighted by the planner's weights, pooled over seeds")
    return _save(plt, fig, path, dpi=100)


def _family(row: Any) -> str:
    agent = row.runs[0]["config"]["agent"]
    bits = [row.agent]
    for key in ("update", "grad_mode"):
        if agent.get(key):
            bits.append(f"{key}={agent[key]}")
    if agent.get("horizon"):
        bits.append(f"H={agent['horizon']}")
    return ", ".join(bits)


def sample_count_families(rows: Sequence[Any]) -> dict[str, list[Any]]:
    """The lines of the metric-vs-K figure: rows with a K grouped by planner family (agent, update rule, H)
    within one task (env settings and configured episode length, ``row.task``), so rows of different episode
    lengths are never one line; a family's name says its length when the rows have several. Only families
    with two or more K."""
    grouped: dict[tuple[str, str], list[Any]] = defaultdict(list)
    for row in rows:
        if row.num_samples is not None:
            grouped[(row.task, _family(row))].append(row)
    lengths: dict[str, int | None] = {}  # task -> its configured episode length, in order of appearance
    for (task, _), members in grouped.items():
        lengths.setdefault(task, members[0].episode_steps)
    tasks = list(lengths)
    distinct = len(set(lengths.values())) == len(tasks)  # the lengths alone tell the tasks apart
    families = {}
    for (task, family), members in grouped.items():
        if len({r.num_samples for r in members}) < 2:
            continue
        name = family
        if len(tasks) > 1:
            length = lengths[task]
            name += f", {length} steps" if length is not None else ""
            name += "" if distinct else f" (env settings {tasks.index(task) + 1})"
        families[name] = members
    return families


def plot_metric_vs_samples(rows: Sequence[Any], path: Path) -> Path | None:
    """Each metric against K per planner family (:func:`sample_count_families`), mean and 95 % t-interval.
    None unless some family has runs at two or more K."""
    from scipy import stats  # deferred: slow to import, and only the intervals need it

    families = sample_count_families(rows)
    if not families:
        return None
    metrics = [m for m in _VS_K_METRICS if any(row.values(m) for rs in families.values() for row in rs)][:3]
    if not metrics:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.6 * len(metrics), 3.6), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        for family, members in families.items():
            ks, means, lows, highs = [], [], [], []
            for row in sorted(members, key=lambda r: r.num_samples):
                values = np.array(list(row.values(metric).values()))
                if len(values) == 0:
                    continue
                mean = values.mean()
                half = (stats.t.ppf(0.975, len(values) - 1) * values.std(ddof=1) / math.sqrt(len(values))
                        if len(values) > 1 else 0.0)
                ks.append(row.num_samples)
                means.append(mean)
                lows.append(mean - half)
                highs.append(mean + half)
            (line,) = ax.plot(ks, means, marker="o", label=family, lw=1.2)
            ax.fill_between(ks, lows, highs, color=line.get_color(), alpha=0.15, lw=0)
        ax.set_xscale("log")
        ax.set_xlabel("K (samples)")
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.suptitle("Mean and 95 % confidence interval over seeds (settled runs only for settling times)")
    return _save(plt, fig, path, dpi=110)


def plot_pendulum_bands(rows: Sequence[Any], path: Path) -> Path | None:
    """InvertedPendulum-v5 runs (``metrics: pendulum``): |hinge angle| and |slider| over time per row, mean
    ± std over seeds, with the env's 0.2 rad termination bound. None if there are no such runs."""
    data = []
    for row in rows:
        runs = [r for r in row.runs if (r.get("config", {}).get("env") or {}).get("metrics") == "pendulum"]
        series = [np.asarray(r.get("series", {}).get("state", []), dtype=np.float64) for r in runs]
        series = [s for s in series if s.ndim == 2 and s.shape[1] >= 2]
        if series:
            n = min(len(s) for s in series)
            data.append((row, np.stack([s[:n] for s in series]), float(runs[0].get("dt", 0.04))))
    if not data:
        return None
    plt = _pyplot()
    fig, (ax_theta, ax_x) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for index, (row, stack, dt) in enumerate(data):
        t = np.arange(1, stack.shape[1] + 1) * dt
        for ax, values in ((ax_theta, np.abs(stack[:, :, 1])), (ax_x, np.abs(stack[:, :, 0]))):
            _band(ax, t, values, f"{row.label} (n={len(stack)})", f"C{index % 10}", alpha=0.12, lw=1.0)
    ax_theta.axhline(0.2, color="grey", lw=0.8, ls="--")
    ax_theta.set_ylabel("|hinge angle| (rad)")
    ax_x.set_ylabel("|slider| (m)")
    ax_x.set_xlabel("time (s)")
    ax_theta.legend(fontsize=7)
    for ax in (ax_theta, ax_x):
        ax.grid(alpha=0.3)
    fig.suptitle("InvertedPendulum-v5: mean ± std over seeds (dashed: the env's termination bound)")
    return _save(plt, fig, path, dpi=110)


def plot_walker_heights(rows: Sequence[Any], path: Path) -> Path | None:
    """Walker runs (``metrics: walker``): torso height above the terrain over time, one panel per row, one
    line per seed, with the 1 m fall height of the walking-time metric. None if there are no such runs."""
    data = []
    for row in rows:
        runs = [r for r in row.runs if (r.get("config", {}).get("env") or {}).get("metrics") == "walker"]
        series = [(np.asarray(r["series"]["torso_height"], dtype=np.float64), float(r.get("dt", 0.008)), r)
                  for r in runs if "torso_height" in r.get("series", {})]
        if series:
            data.append((row, series))
    if not data:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(len(data), 1, figsize=(9, 1.9 * len(data) + 0.6), sharex=True, sharey=True,
                             squeeze=False)
    for ax, (row, series) in zip(axes[:, 0], data, strict=True):
        for index, (height, dt, run) in enumerate(series):
            ax.plot(np.arange(1, len(height) + 1) * dt, height, lw=0.8, color=f"C{index % 10}",
                    label=f"seed {run.get('seed')}")
        ax.axhline(1.0, color="grey", lw=0.8, ls="--")
        ax.set_ylabel("torso (m)")
        ax.set_title(row.label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle("Walker: torso height above the terrain (dashed: the 1 m fall height of walking time)", fontsize=9)
    fig.tight_layout()
    return _save(plt, fig, path, dpi=100)


def plot_push_distance(rows: Sequence[Any], path: Path) -> Path | None:
    """Pushing runs (``metrics: push``): the median over seeds of the distance to the target after each push,
    with the interquartile range (the paper's Fig. 6), one line per row. None if there are no such runs."""
    data = []
    for row in rows:
        series = [np.asarray(r["series"]["distance_error_mm"], dtype=np.float64) for r in row.runs
                  if (r.get("config", {}).get("env") or {}).get("metrics") == "push"
                  and "distance_error_mm" in r.get("series", {})]
        if series:  # each series starts with the initial distance; episodes that ended early hold their last value
            length = max(len(s) for s in series)
            data.append((row, np.array([np.concatenate([s, np.full(length - len(s), s[-1])]) for s in series])))
    if not data:
        return None
    plt = _pyplot()
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(10, 3.6))
    colors = plt.get_cmap("tab10" if len(data) <= 10 else "tab20")
    for index, (row, values) in enumerate(data):
        pushes = np.arange(values.shape[1])
        median = np.median(values, axis=0)
        low, high = np.percentile(values, 25, axis=0), np.percentile(values, 75, axis=0)
        style = "--" if "gradient noise" in row.label else "-"
        color = colors(index % colors.N)
        for axis in (ax, zoom):
            axis.plot(pushes, median, label=f"{row.label} (n={len(values)})", color=color, ls=style, lw=1.3)
            axis.fill_between(pushes, low, high, color=color, alpha=0.1, lw=0)
    for axis in (ax, zoom):
        axis.set_xlabel("push")
        axis.grid(alpha=0.3)
    ax.set_ylabel("distance to target (mm)")
    zoom.set_ylim(0, 60)
    zoom.set_title("zoom: 0–60 mm", fontsize=9)
    ax.legend(fontsize=6)
    fig.suptitle("Pushing: median distance error over pushes (band: interquartile range over seeds)", fontsize=9)
    return _save(plt, fig, path, dpi=110)


def draw_figures(rows: Sequence[Any], root: Path) -> list[Path]:
    """Every figure that applies to these rows, written into ``root``; returns their paths."""
    written = []
    for name, draw in (("response.png", plot_response_bands), ("first_actions.png", plot_first_actions),
                       ("metrics_vs_K.png", plot_metric_vs_samples), ("pendulum.png", plot_pendulum_bands),
                       ("walker_height.png", plot_walker_heights), ("push_distance.png", plot_push_distance)):
        path = draw(rows, root / name)
        if path is not None:
            written.append(path)
    return written
