"""The paper's metrics: MSE and settling times."""

import math

import numpy as np
import pytest

from soppi_gym.experiments import cartpole_metrics, mse, settling_time
from soppi_gym.experiments.metrics import CARTPOLE_METRIC_NAMES


def test_settling_time_is_the_start_of_the_final_stay_inside():
    signal = np.array([3.0, 0.1, 2.0, 0.2, 0.1, 0.0])
    assert settling_time(signal, 0.5, 0.1) == pytest.approx(0.3)
    assert settling_time(np.zeros(4), 0.5, 0.1) == 0.0
    assert settling_time(np.array([0.0, 0.0, 1.0]), 0.5, 0.1) is None  # leaves the band at the end
    assert settling_time(np.array([-0.5, 0.5]), 0.5, 1.0) == 0.0  # the band is closed
    with pytest.raises(ValueError, match="band"):
        settling_time(signal, 0.0, 0.1)


def test_mse():
    assert mse(np.array([1.0, -3.0])) == 5.0
    with pytest.raises(ValueError, match="empty"):
        mse(np.array([]))


def test_cartpole_metrics_wrap_theta_and_cover_the_table():
    t = np.arange(0, 5.0, 0.02)
    theta = np.where(t < 1.0, math.pi, 2 * math.pi + 0.01)  # one full turn ends upright: wraps to 0.01
    x = np.where(t < 2.0, 1.0, 0.1)
    states = np.stack([x, np.zeros_like(t), theta, np.zeros_like(t)], axis=1)
    metrics = cartpole_metrics(states, 0.02)
    assert tuple(metrics) == CARTPOLE_METRIC_NAMES
    assert metrics["ts_theta_2"] == pytest.approx(1.0)
    assert metrics["ts_x_0.25"] == pytest.approx(2.0) and metrics["ts_x_0.5"] == pytest.approx(2.0)
    assert metrics["mse_theta"] == pytest.approx((50 * math.pi**2 + 200 * 0.01**2) / 250)
    never = cartpole_metrics(np.tile([[3.0, 0.0, math.pi, 0.0]], (10, 1)), 0.02)
    assert never["ts_x_0.5"] is None and never["ts_theta_10"] is None
    with pytest.raises(ValueError, match="states"):
        cartpole_metrics(np.zeros((5, 3)), 0.02)


def test_the_demo_and_the_app_name_the_cartpole_metrics_alike():
    """Issue 18: the demo printed t_settle_x_0.25m where the app's records say ts_x_0.25."""
    from soppi_gym.experiments.app import TASK_METRICS
    from soppi_gym.experiments.metrics import CARTPOLE_METRIC_NAMES
    from soppi_gym.experiments.runner import EpisodeResult

    states = np.zeros((5, 4))
    episode = EpisodeResult(states, np.zeros((4, 1)), np.zeros(4), np.zeros(4), 0.02)
    assert set(TASK_METRICS["cartpole"](episode)) == set(CARTPOLE_METRIC_NAMES) == set(cartpole_metrics(states, 0.02))
    assert "ts_x_0.25" in CARTPOLE_METRIC_NAMES and "ts_theta_10" in CARTPOLE_METRIC_NAMES
