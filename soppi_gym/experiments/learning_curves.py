"""``python -m soppi_gym.experiments.learning_curves RUN_DIR [RUN_DIR ...] --out curves.png``: the learning
curves of ``python -m soppi_gym.train_sb3`` runs, return against env steps and against wall-clock seconds.

Each run folder's ``learning_curve.csv`` (the periodic evaluations on a separate env) gives the lines; its
``monitor/*.monitor.csv`` (the training episodes, SB3's ``Monitor``) gives the faint points behind them. A
folder is read as data only (CSV and JSON); nothing in it runs.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

__all__ = ["learning_curve_figure", "main", "read_evaluations", "read_training_episodes"]

_EVALUATIONS = "learning_curve.csv"


def read_evaluations(run_dir: str | Path) -> dict[str, np.ndarray]:
    """The evaluations of a run folder: arrays ``env_steps``, ``wall_seconds``, ``mean_return``, ``mean_length``.

    Raises:
        ValueError: naming the file when it is missing or its header is not train_sb3's.
    """
    path = Path(run_dir) / _EVALUATIONS
    if not path.is_file():
        raise ValueError(f"run_dir {str(run_dir)!r} has no {_EVALUATIONS} (a python -m soppi_gym.train_sb3 run "
                         "folder with eval_freq > 0)")
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    columns = ("env_steps", "wall_seconds", "mean_return", "mean_length")
    if rows and set(columns) - set(rows[0]):
        raise ValueError(f"{path}: expected the columns {columns}, got {sorted(rows[0])}")
    return {c: np.array([float(row[c]) for row in rows]) for c in columns}


def read_training_episodes(run_dir: str | Path) -> dict[str, np.ndarray]:
    """The training episodes of a run folder's Monitor CSVs, in the order they ended: ``env_steps`` (all envs
    together, at each episode's end), ``wall_seconds`` and ``episode_return``. Empty arrays without them."""
    episodes = []
    for path in sorted((Path(run_dir) / "monitor").glob("*.monitor.csv")):
        with open(path, newline="") as handle:
            lines = [line for line in handle if not line.startswith("#")]
        episodes += [(float(row["t"]), float(row["l"]), float(row["r"])) for row in csv.DictReader(lines)]
    episodes.sort()
    seconds = np.array([e[0] for e in episodes])
    return {"env_steps": np.cumsum([e[1] for e in episodes]), "wall_seconds": seconds,
            "episode_return": np.array([e[2] for e in episodes])}


def _label(run_dir: Path) -> str:
    path = run_dir / "train_result.json"
    try:
        summary: Any = json.loads(path.read_text())
        algo = str(summary["config"]["algo"]).upper()
        return f"SB3 {algo} (seed {summary['config']['seed']})"
    except (OSError, ValueError, KeyError, TypeError):
        return run_dir.name


def learning_curve_figure(run_dirs: list[str | Path], out: str | Path, title: str | None = None) -> Path:
    """Draw the runs' evaluation returns against env steps (left) and wall seconds (right) into ``out``."""
    figure, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for i, run_dir in enumerate(Path(d) for d in run_dirs):
        evaluations = read_evaluations(run_dir)
        training = read_training_episodes(run_dir)
        color = f"C{i}"
        for axis, x in zip(axes, ("env_steps", "wall_seconds"), strict=True):
            if len(training["episode_return"]):
                axis.plot(training[x], training["episode_return"], ".", color=color, alpha=0.15, markersize=3)
            axis.plot(evaluations[x], evaluations["mean_return"], "-o", color=color, markersize=3,
                      label=_label(run_dir))
    axes[0].set_xlabel("env steps")
    axes[1].set_xlabel("wall-clock seconds of training")
    axes[0].set_ylabel("episode return")
    figure.text(0.5, 0.005, "lines: periodic evaluations on a separate env; dots: training episodes (Monitor)",
                ha="center", fontsize=8)
    axes[0].set_yscale("symlog", linthresh=100.0)
    for axis in axes:
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    if title:
        figure.suptitle(title)
    figure.tight_layout(rect=(0, 0.03, 1, 1))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=120)
    plt.close(figure)
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line: the figure of the given run folders."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dirs", nargs="+", help="train_sb3 run folders (logs/train_sb3/<algo>/<env>_<seed>)")
    parser.add_argument("--out", required=True, help="the PNG to write")
    parser.add_argument("--title", default=None)
    args = parser.parse_args(argv)
    print(learning_curve_figure(args.run_dirs, args.out, args.title))


if __name__ == "__main__":
    main()
