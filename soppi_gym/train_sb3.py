"""``python -m soppi_gym.train_sb3 env=cartpole_swingup algo=ppo total_timesteps=…``: train a
Stable-Baselines3 policy on an env of the experiments app and save it with its normalisation statistics.

Writes into the run folder (``logs/train_sb3/<algo>/<env>_<seed>/``):

- the pickle-free export ``policy.json``, ``policy.pt`` and ``vecnormalize.npz`` (with ``normalize=true``),
  which ``python -m soppi_gym agent=sb3 agent.path=<run folder>`` and ``reference=<run folder>`` load without
  running code from the files (see :mod:`soppi_gym.agents.sb3`);
- SB3's own ``model.zip`` and ``model_vecnormalize.pkl`` (pickled: they load only with ``trust_pickle``);
- ``train_result.json``: the config, training seconds, and the mean return and length of ``eval_episodes``
  deterministic episodes of the exported policy.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import soppi_gym  # noqa: F401  (registers the envs)
from soppi_gym.agents.sb3 import SB3Agent
from soppi_gym.agents.sb3_files import algorithm_class, export_safe, vecnormalize_path
from soppi_gym.experiments.results import write_json_atomic
from soppi_gym.experiments.runner import run_episode

__all__ = ["main", "train"]


def train(cfg: Any, output_dir: str | Path) -> dict[str, Any]:
    """Train, save, export and evaluate as ``cfg`` says (see the module docstring); returns the summary, whose
    ``policy`` is the export folder (``output_dir``) and ``model`` SB3's zip."""
    config = OmegaConf.to_container(cfg, resolve=True) if OmegaConf.is_config(cfg) else dict(cfg)
    if not isinstance(config["total_timesteps"], int) or config["total_timesteps"] <= 0:
        raise ValueError(f"total_timesteps must be a positive integer, got {config['total_timesteps']!r}")
    algorithm = algorithm_class(config["algo"])
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    env_config = config["env"]
    torch.manual_seed(config["seed"])
    venv = make_vec_env(env_config["id"], n_envs=config["n_envs"], seed=config["seed"],
                        env_kwargs=env_config.get("kwargs") or {})
    if config["normalize"]:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True)
    model = algorithm(config["policy"], venv, seed=config["seed"], device=config["device"], verbose=0,
                      **(config.get("algo_kwargs") or {}))
    started = time.time()
    model.learn(total_timesteps=config["total_timesteps"], progress_bar=bool(config.get("progress", True)))
    seconds = time.time() - started
    model_path = output_dir / "model.zip"
    model.save(model_path)
    if config["normalize"]:
        venv.save(vecnormalize_path(model_path))
    export_safe(model, output_dir, venv if config["normalize"] else None, algo=config["algo"])
    agent = SB3Agent.load(output_dir, device=config["device"])  # the export, as users load it
    returns, lengths = [], []
    for episode in range(config["eval_episodes"]):
        env = gym.make(env_config["id"], **(env_config.get("kwargs") or {}))
        result = run_episode(agent, env, seed=10_000 + episode)
        returns.append(result.total_reward)
        lengths.append(len(result.actions))
        env.close()
    summary = {"config": config, "train_seconds": seconds, "policy": str(output_dir), "model": str(model_path),
               "eval_mean_return": float(np.mean(returns)) if returns else None,
               "eval_mean_length": float(np.mean(lengths)) if lengths else None,
               "eval_returns": returns}
    write_json_atomic(output_dir / "train_result.json", summary)
    return summary


@hydra.main(version_base="1.3", config_path="hydra_configs", config_name="train_sb3")
def main(cfg: DictConfig) -> None:
    """Hydra entry point."""
    summary = train(cfg, HydraConfig.get().runtime.output_dir)
    print(f"saved {summary['policy']} (pickle-free: agent.path={summary['policy']}) and SB3's {summary['model']}: "
          f"eval mean return {summary['eval_mean_return']:.2f}, mean length {summary['eval_mean_length']:.0f} "
          f"({summary['train_seconds']:.0f} s of training)")


if __name__ == "__main__":
    main()
