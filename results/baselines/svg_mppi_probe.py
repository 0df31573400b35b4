"""SVG-MPPI in autograd mode with 10 guide iterations on an 8 s swing-up: metrics, cart position and the
mean fitted sampling std. Usage: ``python results/baselines/svg_mppi_probe.py '{"sigma_range": [1.0, 3.0]}' 1``
(JSON hyperparameter overrides, then the seed)."""

import json
import sys

import gymnasium as gym
import numpy as np
import torch

from soppi_gym.agents import make_agent
from soppi_gym.experiments import cartpole_metrics, run_episode

torch.set_num_threads(1)
extra, seed = json.loads(sys.argv[1]), int(sys.argv[2])
env = gym.make("soppi_gym/CartPoleSwingUp-v0")
agent = make_agent("svg_mppi", env, seed=seed, grad_mode="autograd", guide_iterations=10, **extra)
sigmas = []


class Recorder:
    """Passes predict through and keeps the mean fitted sampling std of every step."""

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        out = agent.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        sigmas.append(float(agent.last_diagnostics.extras["sampling_sigma"].mean()))
        return out


episode = run_episode(Recorder(), env, max_steps=400, seed=seed)
metrics = cartpole_metrics(episode.states, 0.02)
positions = [round(float(episode.states[i, 0]), 2) for i in (100, 200, 300, 400)]
print(extra, seed, {k: (round(v, 3) if v else v) for k, v in metrics.items()}, "x@2,4,6,8", positions,
      "mean sigma", round(np.mean(sigmas), 2), round(np.mean(sigmas[150:]), 2), flush=True)
