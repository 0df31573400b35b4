"""The paper's cart-pole metrics: mean squared errors and settling times.

A signal has *settled* into a band at time t_s when from t_s on it stays inside the band until the end
of the episode; a signal that is outside the band at the last sample never settled (``None``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["CARTPOLE_METRIC_NAMES", "cartpole_metrics", "mse", "settling_time", "wrap_angle_np"]

CARTPOLE_METRIC_NAMES = (
    "mse_x",
    "ts_x_0.25",
    "ts_x_0.5",
    "mse_theta",
    "ts_theta_2",
    "ts_theta_5",
    "ts_theta_10",
)
"""The columns of the paper's cart-pole table, in its order: the names the demo prints and the app records
(``ts_x_0.25``: settling time of x into ±0.25 m; ``ts_theta_10``: of θ into ±10 % of π)."""


def wrap_angle_np(theta: np.ndarray) -> np.ndarray:
    """Wrap angles to [−π, π)."""
    return np.remainder(np.asarray(theta, dtype=np.float64) + math.pi, 2 * math.pi) - math.pi


def mse(signal: np.ndarray) -> float:
    """Mean of the squared signal (its error from a zero target)."""
    values = np.asarray(signal, dtype=np.float64)
    if values.size == 0:
        raise ValueError("signal must not be empty")
    return float(np.mean(values**2))


def settling_time(signal: np.ndarray, band: float, dt: float) -> float | None:
    """First time from which ``|signal| <= band`` holds until the end; None if it never settles.

    Args:
        signal: samples at times ``0, dt, 2 dt, …``, shape [N].
        band: half-width of the band around zero (> 0).
        dt: sample period in seconds (> 0).
    """
    if band <= 0 or dt <= 0:
        raise ValueError(f"band and dt must be > 0, got band={band!r}, dt={dt!r}")
    inside = np.abs(np.asarray(signal, dtype=np.float64)) <= band
    if inside.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    first = 0 if outside.size == 0 else int(outside[-1]) + 1
    return first * dt


def cartpole_metrics(states: np.ndarray, dt: float) -> dict[str, float | None]:
    """The paper's Table I metrics from a cart-pole trajectory.

    Args:
        states: ``[x, x_dot, theta, theta_dot]`` at times ``0, dt, …`` (the initial state included),
            shape [N, 4]; θ is wrapped to [−π, π) here.
        dt: the env's timestep.

    Returns:
        MSE(x), MSE(θ), settling times of x at 0.25 m and 0.5 m, of θ at 2 %, 5 % and 10 % of π
        (seconds, or None when the signal never settles).
    """
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or states.shape[1] != 4:
        raise ValueError(f"states must have shape (N, 4), got {states.shape}")
    x, theta = states[:, 0], wrap_angle_np(states[:, 2])
    return {
        "mse_x": mse(x),
        "ts_x_0.25": settling_time(x, 0.25, dt),
        "ts_x_0.5": settling_time(x, 0.5, dt),
        "mse_theta": mse(theta),
        "ts_theta_2": settling_time(theta, 0.02 * math.pi, dt),
        "ts_theta_5": settling_time(theta, 0.05 * math.pi, dt),
        "ts_theta_10": settling_time(theta, 0.10 * math.pi, dt),
    }
