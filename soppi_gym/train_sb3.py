"""``python -m soppi_gym.train_sb3 algo=sac env=cartpole_swingup``: train a Stable-Baselines3 policy on an env
of the experiments app, with rl-zoo's conventions, and save it with its normalisation statistics.

The hyperparameters come from one file per algorithm, one entry per env config name
(``hydra_configs/sb3_hyperparams/<algo>.yaml``, rl-zoo's layout). Each entry says where its values come from
(``source``: rl-zoo3's published values where the env is theirs, a tuning run here with its budget where
it is ours). An entry holds ``n_timesteps``, ``n_envs``, ``normalize`` (``VecNormalize``: observations and
rewards; the reward of the cart-pole is minus an unbounded quadratic cost, so it must be normalised),
``env_wrapper`` (only ``{angle_features: [dims]}``: :class:`~soppi_gym.envs.observation_features.AngleFeatures`)
and the algorithm's arguments (``policy_kwargs`` as plain values).

Writes into the run folder (``logs/train_sb3/<algo>/<env>_<seed>/``):

- the pickle-free export ``policy.json``, ``policy.pt`` and ``vecnormalize.npz`` of the final policy, which
  ``python -m soppi_gym agent=sb3 agent.path=<run folder>`` and ``reference=<run folder>`` load without running
  code from the files (see :mod:`soppi_gym.agents.sb3`), and ``best/``: the same export of the policy with the
  best periodic evaluation;
- SB3's own ``model.zip`` and ``model_vecnormalize.pkl`` (pickled: they load only with ``trust_pickle``) and
  ``checkpoints/`` (``CheckpointCallback``, with the ``VecNormalize`` statistics);
- ``monitor/`` (a ``Monitor`` CSV per training env), ``eval/`` (``EvalCallback``'s ``evaluations.npz`` and
  the evaluation env's Monitor CSV), ``tensorboard/`` (SB3's TensorBoard logs);
- ``learning_curve.csv``: per evaluation, the env steps, wall seconds since the start and mean return
  (:mod:`soppi_gym.experiments.learning_curves` draws it);
- ``train_result.json``: the config, the resolved hyperparameters and their source, the training env steps,
  wall-clock seconds and CPU seconds of this process (the wall clock grows on a shared machine), every
  evaluation, and the mean return of ``final_eval_episodes`` episodes of the exported policy.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import hydra
import numpy as np
import torch
import yaml
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

import soppi_gym  # noqa: F401  (registers the envs)
from soppi_gym.agents.sb3 import SB3Agent
from soppi_gym.agents.sb3_files import algorithm_class, export_safe, vecnormalize_path
from soppi_gym.envs.observation_features import AngleFeatures
from soppi_gym.experiments.results import write_json_atomic
from soppi_gym.experiments.runner import evaluate_agent

__all__ = ["ENV_WRAPPERS", "HYPERPARAMS_DIR", "LEARNING_CURVE_FILE", "hyperparameters", "main", "train"]

HYPERPARAMS_DIR = Path(__file__).parent / "hydra_configs" / "sb3_hyperparams"
"""The per-algorithm hyperparameter files (``<algo>.yaml``, one entry per env config name)."""

ENV_WRAPPERS = {"angle_features": AngleFeatures, "clip_reward": gym.wrappers.ClipReward}
"""The wrappers an entry's ``env_wrapper`` may name (an allow-list: nothing else is imported), with their
argument: ``angle_features: [dims]`` (θ as cos, sin: recorded in the export and applied when the policy runs) and
``clip_reward: {min_reward: .., max_reward: ..}`` (Gymnasium's ``ClipReward``, training only: the Monitor CSVs,
the evaluations and every metric see the env's own reward)."""

LEARNING_CURVE_FILE = "learning_curve.csv"
"""Per evaluation: ``env_steps,wall_seconds,mean_return,mean_length``."""

_ENTRY_KEYS = {"source", "n_timesteps", "n_envs", "normalize", "env_wrapper", "policy"}


def hyperparameters(algo: str, env_name: str, directory: str | Path = HYPERPARAMS_DIR) -> dict[str, Any]:
    """The entry for ``env_name`` in ``<directory>/<algo>.yaml`` (a deep copy).

    Raises:
        ValueError: naming ``algo`` when the file does not exist and ``env`` when it has no such entry, with
            the names it has.
    """
    path = Path(directory) / f"{algo}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in Path(directory).glob("*.yaml"))
        raise ValueError(f"algo={algo!r} has no hyperparameter file {path} (files for: {known}); pass "
                         "hyperparams={...} to give the whole entry")
    entries = yaml.safe_load(path.read_text()) or {}
    if env_name not in entries:
        raise ValueError(f"{path} has no entry for env {env_name!r} (entries: {sorted(entries)}); pass "
                         "hyperparams={...} to give the whole entry, or add one with its source")
    return copy.deepcopy(entries[env_name])


def _resolve(config: Mapping[str, Any]) -> dict[str, Any]:
    # the entry, with the command line's overrides applied; checked
    entry = config.get("hyperparams")
    entry = dict(entry) if entry is not None else hyperparameters(config["algo"], config["env"]["name"])
    if not isinstance(entry, dict):
        raise ValueError(f"hyperparams must be a mapping (an entry of sb3_hyperparams/<algo>.yaml), got {entry!r}")
    for key in ("total_timesteps", "n_envs", "normalize"):
        if config.get(key) is not None:
            entry["n_timesteps" if key == "total_timesteps" else key] = config[key]
    overrides = config.get("algo_kwargs") or {}
    if not isinstance(overrides, Mapping):
        raise ValueError(f"algo_kwargs must be a mapping of algorithm arguments, got {overrides!r}")
    entry.update(overrides)
    steps = entry.get("n_timesteps")
    if isinstance(steps, float) and steps.is_integer():
        steps = int(steps)
    if not isinstance(steps, int) or isinstance(steps, bool) or steps <= 0:
        raise ValueError(f"total_timesteps (the entry's n_timesteps) must be a positive integer, got {steps!r}")
    entry["n_timesteps"] = steps
    n_envs = entry.get("n_envs", 1)
    if not isinstance(n_envs, int) or isinstance(n_envs, bool) or n_envs <= 0:
        raise ValueError(f"n_envs must be a positive integer, got {n_envs!r}")
    entry["n_envs"] = n_envs
    normalize = entry.get("normalize", False)
    if not isinstance(normalize, (bool, Mapping)):
        raise ValueError(f"normalize must be true, false or {{norm_obs: .., norm_reward: ..}}, got {normalize!r}")
    wrapper = entry.get("env_wrapper")
    if wrapper is not None and (not isinstance(wrapper, Mapping) or set(wrapper) - set(ENV_WRAPPERS)):
        raise ValueError(f"env_wrapper must be null or one of {sorted(ENV_WRAPPERS)} with its argument, "
                         f"got {wrapper!r}")
    for key in ("eval_freq", "checkpoint_freq"):
        value = config.get(key, 0)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise ValueError(f"{key} must be a non-negative integer (env steps; 0: none), got {value!r}")
    if config.get("vec_env", "dummy") not in ("dummy", "subproc"):
        raise ValueError(f"vec_env must be 'dummy' or 'subproc', got {config.get('vec_env')!r}")
    if config["env"].get("cost") is not None:
        raise ValueError("env.cost is the planners' cost; an SB3 policy learns the env's own reward (leave it null)")
    return entry


def _wrapper(entry: Mapping[str, Any], training: bool) -> tuple[Any, list[int] | None]:
    # (wrapper_class for make_vec_env, angle_dims); the reward clip only on the training envs
    spec = entry.get("env_wrapper") or {}
    dims = list(spec["angle_features"]) if "angle_features" in spec else None
    clip = spec.get("clip_reward") if training else None
    if clip is not None and (not isinstance(clip, Mapping) or set(clip) - {"min_reward", "max_reward"}):
        raise ValueError(f"env_wrapper.clip_reward must be {{min_reward: .., max_reward: ..}}, got {clip!r}")
    if dims is None and clip is None:
        return None, None

    def wrap(env: gym.Env) -> gym.Env:
        if dims is not None:
            env = AngleFeatures(env, dims)
        if clip is not None:
            env = gym.wrappers.ClipReward(env, **clip)
        return env

    return wrap, dims


def _normalize_kwargs(entry: Mapping[str, Any], gamma: float) -> dict[str, Any] | None:
    normalize = entry.get("normalize", False)
    if normalize is False:
        return None
    kwargs = {"norm_obs": True, "norm_reward": True, "gamma": gamma}
    if isinstance(normalize, Mapping):
        kwargs.update(normalize)
    return kwargs


class _EvaluationLog(BaseCallback):
    """EvalCallback's ``callback_after_eval``: appends each evaluation to ``learning_curve.csv`` (with the wall
    seconds since training started) and exports the policy of a new best evaluation into ``best/``."""

    def __init__(self, output_dir: Path, angle_dims: list[int] | None, algo: str, started: float) -> None:
        super().__init__()
        self.output_dir, self.angle_dims, self.algo, self.started = output_dir, angle_dims, algo, started
        self.best = -math.inf
        self.rows: list[dict[str, float]] = []
        (output_dir / LEARNING_CURVE_FILE).write_text("env_steps,wall_seconds,mean_return,mean_length\n")

    def _on_step(self) -> bool:
        evaluation = self.parent
        row = {"env_steps": int(self.num_timesteps), "wall_seconds": time.time() - self.started,
               "mean_return": float(evaluation.last_mean_reward),
               "mean_length": float(np.mean(evaluation.evaluations_length[-1]))}
        self.rows.append(row)
        with open(self.output_dir / LEARNING_CURVE_FILE, "a") as handle:
            handle.write(f"{row['env_steps']},{row['wall_seconds']:.2f},{row['mean_return']:.6g},"
                         f"{row['mean_length']:.1f}\n")
        if row["mean_return"] > self.best:
            self.best = row["mean_return"]
            venv = self.model.get_vec_normalize_env()
            export_safe(self.model, self.output_dir / "best", venv, algo=self.algo, angle_dims=self.angle_dims)
        return True


def train(cfg: Any, output_dir: str | Path) -> dict[str, Any]:
    """Train, save, export and evaluate as ``cfg`` says (see the module docstring); returns the summary, whose
    ``policy`` is the export folder (``output_dir``) and ``model`` SB3's zip."""
    config = OmegaConf.to_container(cfg, resolve=True) if OmegaConf.is_config(cfg) else copy.deepcopy(dict(cfg))
    entry = _resolve(config)
    algo = config["algo"]
    algorithm = algorithm_class(algo)
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    if config.get("torch_threads"):
        torch.set_num_threads(int(config["torch_threads"]))
    env_config = config["env"]
    env_kwargs = env_config.get("kwargs") or {}
    seed = int(config["seed"])
    torch.manual_seed(seed)
    wrapper_class, angle_dims = _wrapper(entry, training=True)
    eval_wrapper_class, _ = _wrapper(entry, training=False)
    vec_env_cls = SubprocVecEnv if config.get("vec_env") == "subproc" else DummyVecEnv
    venv = make_vec_env(env_config["id"], n_envs=entry["n_envs"], seed=seed, env_kwargs=env_kwargs,
                        monitor_dir=str(output_dir / "monitor"), wrapper_class=wrapper_class,
                        vec_env_cls=vec_env_cls)
    algo_kwargs = {k: v for k, v in entry.items() if k not in _ENTRY_KEYS}
    gamma = float(algo_kwargs.get("gamma", 0.99))
    normalize = _normalize_kwargs(entry, gamma)
    if normalize is not None:
        venv = VecNormalize(venv, **normalize)
    callbacks: list[BaseCallback] = []
    started, cpu_started = time.time(), time.process_time()
    log = None
    if config.get("eval_freq"):
        eval_env = make_vec_env(env_config["id"], n_envs=1, seed=seed + 10_000, env_kwargs=env_kwargs,
                                monitor_dir=str(output_dir / "eval"), wrapper_class=eval_wrapper_class)
        if normalize is not None:  # EvalCallback copies the training statistics into it before each evaluation
            eval_env = VecNormalize(eval_env, training=False, norm_obs=normalize.get("norm_obs", True),
                                    norm_reward=False, gamma=gamma)
        log = _EvaluationLog(output_dir, angle_dims, algo, started)
        callbacks.append(EvalCallback(eval_env, eval_freq=max(config["eval_freq"] // entry["n_envs"], 1),
                                      n_eval_episodes=int(config.get("eval_episodes", 1)),
                                      deterministic=bool(config.get("eval_deterministic", True)),
                                      log_path=str(output_dir / "eval"), callback_after_eval=log, verbose=0))
    if config.get("checkpoint_freq"):
        callbacks.append(CheckpointCallback(max(config["checkpoint_freq"] // entry["n_envs"], 1),
                                            str(output_dir / "checkpoints"), name_prefix="model",
                                            save_vecnormalize=normalize is not None))
    model = algorithm(entry.get("policy", "MlpPolicy"), venv, seed=seed, device=config["device"], verbose=0,
                      tensorboard_log=str(output_dir / "tensorboard") if config.get("tensorboard") else None,
                      **algo_kwargs)
    model.learn(total_timesteps=entry["n_timesteps"], callback=CallbackList(callbacks),
                progress_bar=bool(config.get("progress", True)), tb_log_name=algo)
    seconds, cpu_seconds = time.time() - started, time.process_time() - cpu_started
    model_path = output_dir / "model.zip"
    model.save(model_path)
    if normalize is not None:
        venv.save(vecnormalize_path(model_path))
    export_safe(model, output_dir, venv if normalize is not None else None, algo=algo, angle_dims=angle_dims)
    agent = SB3Agent.load(output_dir, device=config["device"])  # the export, as users load it
    returns, lengths = [], []
    episodes = int(config.get("final_eval_episodes", 5))
    if episodes > 0:
        env = gym.make(env_config["id"], **env_kwargs)
        returns, lengths = evaluate_agent(agent, env, episodes, seed=10_000, progress=False,
                                          return_episode_rewards=True)
        env.close()
    venv.close()
    summary = {"config": config, "hyperparameters": entry, "source": entry.get("source"),
               "train_env_steps": int(model.num_timesteps), "train_seconds": seconds,
               "train_cpu_seconds": cpu_seconds,
               "policy": str(output_dir), "best_policy": str(output_dir / "best") if log and log.rows else None,
               "model": str(model_path), "evaluations": log.rows if log else [],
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
          f"{summary['train_env_steps']} env steps in {summary['train_seconds']:.0f} s; exported policy: mean return "
          f"{summary['eval_mean_return']:.2f}, mean length {summary['eval_mean_length']:.0f}")


if __name__ == "__main__":
    main()
