"""Episode runner, the paper's metrics and plots."""

from soppi_gym.experiments.metrics import cartpole_metrics, mse, settling_time
from soppi_gym.experiments.runner import EpisodeResult, evaluate_agent, run_episode

__all__ = ["EpisodeResult", "cartpole_metrics", "evaluate_agent", "mse", "run_episode", "settling_time"]
