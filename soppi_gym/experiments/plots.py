"""Figures: θ(t) and x(t) of cart-pole episodes, one line per planner."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from soppi_gym.experiments.metrics import wrap_angle_np
from soppi_gym.experiments.runner import EpisodeResult

__all__ = ["plot_cartpole_episodes"]


def plot_cartpole_episodes(episodes: Mapping[str, EpisodeResult], path: str | Path) -> Path:
    """Write a PNG with θ(t) (wrapped, with the 10 % band) and x(t) for each named episode."""
    import matplotlib  # deferred: slow to import, and only the figures need it

    matplotlib.use("Agg")  # headless; the backend must be chosen before pyplot is imported
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (ax_theta, ax_x) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for name, episode in episodes.items():
        theta = wrap_angle_np(episode.states[:, 2])
        theta[1:][np.abs(np.diff(theta)) > math.pi] = np.nan  # break the line where θ wraps at ±π
        ax_theta.plot(episode.times, theta, label=name)
        ax_x.plot(episode.times, episode.states[:, 0], label=name)
    for sign in (-1, 1):
        ax_theta.axhline(sign * 0.1 * math.pi, color="grey", lw=0.8, ls="--")
    ax_theta.set_ylabel("θ (rad, 0 = upright)")
    ax_theta.set_yticks(np.array([-1, -0.5, 0, 0.5, 1]) * math.pi, ["−π", "−π/2", "0", "π/2", "π"])
    ax_x.set_ylabel("x (m)")
    ax_x.set_xlabel("time (s)")
    ax_theta.legend()
    ax_theta.grid(alpha=0.3)
    ax_x.grid(alpha=0.3)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)
    return path
