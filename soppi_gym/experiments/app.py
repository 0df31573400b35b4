"""One experiment run from a resolved config: build the env and agent, run the episode, write
``result.json`` atomically. The Hydra entry point (``python -m soppi_gym``) calls :func:`run_experiment`.

The config is the app's (``soppi_gym/hydra_configs/config.yaml``): ``agent`` (``name``, ``label`` and the
planner's hyperparameters, ``null`` meaning the env's tuned value or the planner's default), ``env``
(``name``, ``id``, ``kwargs``, ``metrics``), ``seed``, ``episode_steps``, ``overwrite``, ``progress``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from omegaconf import OmegaConf

import soppi_gym  # registers the envs
from soppi_gym.agents import AGENTS
from soppi_gym.agents.sb3 import SB3Agent
from soppi_gym.experiments.metrics import cartpole_metrics
from soppi_gym.experiments.push_metrics import distance_errors, push_metrics
from soppi_gym.experiments.results import RESULT_FILE, load_result, write_json_atomic
from soppi_gym.experiments.runner import EpisodeResult, run_episode
from soppi_gym.experiments.walker_metrics import torso_heights, walker_metrics

__all__ = ["DISPLAY_NAMES", "TASK_METRICS", "agent_label", "build_agent", "make_env", "run_experiment"]

log = logging.getLogger(__name__)

ASSETS = Path(soppi_gym.__file__).resolve().parent / "assets"
"""The package's shipped files (reference gaits, learned models)."""


def _asset_path(relative: str) -> str:
    path = ASSETS / relative
    if not path.exists():
        raise ValueError(f"${{soppi_asset:{relative}}}: {path} is not in the package")
    return str(path)


OmegaConf.register_new_resolver("soppi_asset", _asset_path, replace=True)  # ${soppi_asset:reference/...}

DISPLAY_NAMES = {"mppi": "MPPI", "soppi": "SOPPI", "stein_mpc": "Stein MPC", "svg_mppi": "SVG-MPPI", "sb3": "SB3"}
"""How reports name each agent."""

_NOT_HYPERPARAMETERS = ("name", "label")
_AGENT_KEYS = ("gradients", "gradient_weights", "nthread", "reference", "reference_weight")  # not planner fields
_SB3_KEYS = ("path", "algo", "vecnormalize", "deterministic", "device", "seed")
_FIRST_ACTION_STEPS = (0, 25, 50, 100)  # t = 0, 0.5, 1, 2 s at dt = 0.02
_FIRST_ACTION_SAMPLES = 1000


def _cartpole_task_metrics(episode: EpisodeResult, env: Any = None) -> dict[str, float | None]:
    m = cartpole_metrics(episode.states, episode.dt)
    return {
        "mse_x": m["mse_x"],
        "mse_theta": m["mse_theta"],
        "ts_x_0.25": m["t_settle_x_0.25m"],
        "ts_x_0.5": m["t_settle_x_0.5m"],
        "ts_theta_2": m["t_settle_theta_2pct"],
        "ts_theta_5": m["t_settle_theta_5pct"],
        "ts_theta_10": m["t_settle_theta_10pct"],
    }


def _return_metrics(episode: EpisodeResult, env: Any = None) -> dict[str, float | None]:
    return {"return": episode.total_reward, "length": float(len(episode.actions))}


def _pendulum_metrics(episode: EpisodeResult, env: Any = None) -> dict[str, float | None]:
    # InvertedPendulum-v5: states are [slider, hinge, slider_vel, hinge_vel]; the env ends at |hinge| > 0.2
    slider, hinge = episode.states[1:, 0], episode.states[1:, 1]
    return {**_return_metrics(episode), "rms_angle": float(np.sqrt(np.mean(hinge**2))),
            "max_angle": float(np.max(np.abs(hinge))), "rms_slider": float(np.sqrt(np.mean(slider**2)))}


def _walker_task_metrics(episode: EpisodeResult, env: Any = None) -> dict[str, float | None]:
    # Walker2d(-Stairs): walking time (the paper's), distance, stairs climbed; heights above the terrain
    terrain = getattr(getattr(env, "unwrapped", None), "terrain", None)
    return {**_return_metrics(episode),
            **walker_metrics(episode.states, episode.dt, terrain, terminated=episode.terminated)}


def _push_target(env: Any) -> np.ndarray:
    return np.asarray(getattr(getattr(env, "unwrapped", None), "target", (0.8, 0.0, 0.0)), dtype=np.float64)


def _push_task_metrics(episode: EpisodeResult, env: Any = None) -> dict[str, float | None]:
    # PandaPush: the states are the block poses [x, y, θ]; errors at the end, against the env's target
    return {**push_metrics(episode.states, _push_target(env)), **_return_metrics(episode)}


TASK_METRICS: dict[str, Callable[..., dict[str, float | None]]] = {
    "cartpole": _cartpole_task_metrics,
    "return": _return_metrics,
    "pendulum": _pendulum_metrics,
    "walker": _walker_task_metrics,
    "push": _push_task_metrics,
}
"""The env config's ``metrics`` names one of these, ``metrics(episode, env)``; every run also gets
``ms_per_step``."""


def _planner_fields(name: str) -> list[str]:
    return [f.name for f in dataclasses.fields(AGENTS[name].config_class)]


def _plain(value: Any) -> Any:
    # OmegaConf containers to Python; lists to tuples (the configs take sequences)
    if hasattr(value, "items"):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)) or type(value).__name__ == "ListConfig":
        return tuple(_plain(v) for v in value)
    return value


def build_agent(agent_config: Mapping[str, Any], env: Any) -> Any:
    """The agent an ``agent`` config describes, for ``env``.

    Planner agents take every non-null key except ``name``, ``label`` and the agent keywords
    (``gradients``, ``gradient_weights``, ``nthread``) as a hyperparameter; an unknown key raises
    ``ValueError`` listing the valid ones. ``name: sb3`` loads a saved SB3 model.
    """
    agent_config = _plain(dict(agent_config))
    name = agent_config.get("name")
    valid = sorted([*AGENTS, "sb3"])
    if name not in valid:
        raise ValueError(f"unknown agent {name!r}; expected one of {valid}")
    if name == "sb3":
        unknown = sorted(set(agent_config) - {*_NOT_HYPERPARAMETERS, *_SB3_KEYS})
        if unknown:
            raise ValueError(f"unknown key(s) {unknown} for agent sb3; valid: {sorted(_SB3_KEYS)}")
        return SB3Agent.load(agent_config["path"], algo=agent_config.get("algo"),
                             vecnormalize=agent_config.get("vecnormalize"),
                             device=agent_config.get("device") or "cpu",
                             deterministic=bool(agent_config.get("deterministic", True)))
    fields = _planner_fields(name)
    agent_keywords = {k: agent_config[k] for k in _AGENT_KEYS if agent_config.get(k) is not None}
    hyperparameters = {k: v for k, v in agent_config.items()
                       if k not in (*_NOT_HYPERPARAMETERS, *_AGENT_KEYS) and v is not None}
    unknown = sorted(set(hyperparameters) - set(fields))
    if unknown:
        raise ValueError(f"unknown hyperparameter(s) {unknown} for agent {name}; valid: {fields}")
    return AGENTS[name](env, **agent_keywords, **hyperparameters)


def agent_label(agent_config: Mapping[str, Any], agent: Any) -> str:
    """The row name of a run in reports: ``agent.label`` if set, else e.g. ``"SOPPI H=80, K=500, update=noise"``
    (the planner's actual H and K, its update rule or gradient mode, and the gradient noise if any)."""
    if agent_config.get("label"):
        return str(agent_config["label"])
    name = agent_config["name"]
    if name == "sb3":
        return f"SB3 {type(agent.model).__name__}"
    config = agent.config
    parts = [f"H={config.horizon}", f"K={config.num_samples}"]
    if hasattr(config, "update"):
        parts.append(f"update={config.update}")
    if hasattr(config, "grad_mode"):
        parts.append(config.grad_mode)
    if getattr(config, "gradient_noise_std", 0.0):
        parts.append(f"gradient noise σ={config.gradient_noise_std:g}")
    return f"{DISPLAY_NAMES[name]} " + ", ".join(parts)


def _first_actions(agent: Any) -> dict[str, Any] | None:
    """The candidate first actions of the last step and their weights (at most 1000, heaviest first)."""
    diagnostics = getattr(agent, "last_diagnostics", None)
    if diagnostics is None:
        return None
    values = diagnostics.samples[:, 0].detach().cpu().double().numpy()
    weights = diagnostics.weights.detach().cpu().double().numpy().reshape(-1)
    if weights.shape[0] != values.shape[0]:
        return None
    keep = np.argsort(-weights)[:_FIRST_ACTION_SAMPLES]
    return {"actions": values[keep], "weights": weights[keep]}


class _RecordingAgent:
    """Passes ``predict`` through and keeps the candidate first actions at the chosen steps."""

    def __init__(self, agent: Any, steps: tuple[int, ...]) -> None:
        self.agent = agent
        self.steps = steps
        self.count = 0
        self.first_actions: dict[str, Any] = {}

    @property
    def last_diagnostics(self) -> Any:
        return getattr(self.agent, "last_diagnostics", None)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = False):
        result = self.agent.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)
        if self.count in self.steps:
            record = _first_actions(self.agent)
            if record is not None:
                self.first_actions[str(self.count)] = record
        self.count += 1
        return result


def _resolved(cfg: Any) -> dict[str, Any]:
    try:
        from omegaconf import OmegaConf

        if OmegaConf.is_config(cfg):
            return OmegaConf.to_container(cfg, resolve=True)
    except ImportError:  # pragma: no cover - hydra is a dependency
        pass
    return dict(cfg)


def make_env(env_config: Mapping[str, Any]) -> gym.Env:
    """``gym.make(env.id, **env.kwargs)``; kwargs may hold Hydra ``_target_`` nodes, instantiated first
    (e.g. ``env.kwargs.params={_target_: soppi_gym.models.cartpole.CartPoleParams, force_max: 5.0}``)."""
    from hydra.utils import instantiate

    kwargs = dict(env_config.get("kwargs") or {})
    kwargs = {k: instantiate(v) if isinstance(v, Mapping) and "_target_" in v else v for k, v in kwargs.items()}
    return gym.make(env_config["id"], **kwargs)


def _code_version() -> dict[str, str | None]:
    """The package version and, in a git checkout, the commit (with ``+dirty`` for local changes)."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    commit = None
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip() or None
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        if commit and dirty:
            commit += "+dirty"
    except (OSError, subprocess.SubprocessError):
        pass
    return {"soppi_gym": soppi_gym.__version__, "git": commit}


def run_experiment(cfg: Any, output_dir: str | Path) -> dict[str, Any]:
    """Run (or skip) one experiment and return its record.

    Skips the run when ``output_dir/result.json`` is a complete record and ``overwrite`` is false; an
    unreadable or partial one is reported and the run redone.
    """
    output_dir = Path(output_dir)
    config = _resolved(cfg)
    result_path = output_dir / RESULT_FILE
    if result_path.exists() and not config.get("overwrite", False):
        try:
            record = load_result(result_path)
            log.info("skipping %s: %s exists", output_dir, RESULT_FILE)
            return record
        except ValueError as error:
            log.warning("rerunning: %s", error)
    env_config, agent_config = config["env"], config["agent"]
    seed = int(config["seed"])
    env = make_env(env_config)
    metric_name = env_config.get("metrics") or "return"
    if metric_name not in TASK_METRICS:
        raise ValueError(f"env.metrics must be one of {sorted(TASK_METRICS)}, got {metric_name!r}")
    agent = build_agent(agent_config, env)
    label = agent_label(agent_config, agent)
    recorder = _RecordingAgent(agent, _FIRST_ACTION_STEPS)
    episode_steps = config.get("episode_steps")
    if episode_steps is not None and (not isinstance(episode_steps, int) or episode_steps <= 0):
        raise ValueError(f"episode_steps must be a positive integer or null, got {episode_steps!r}")
    started = time.time()
    episode = run_episode(recorder, env, max_steps=episode_steps, seed=seed,
                          progress=f"{label} seed={seed}" if config.get("progress", True) else False)
    metrics = TASK_METRICS[metric_name](episode, env)
    extra_series = {}
    if metric_name == "walker":  # the torso height above the terrain, for the report's figure
        extra_series["torso_height"] = torso_heights(episode.states[1:], getattr(env.unwrapped, "terrain", None))
    if metric_name == "push":  # the distance to the target (mm) at the start and after each push (Fig. 6)
        extra_series["distance_error_mm"] = distance_errors(episode.states, _push_target(env)) * 1e3
    env.close()
    metrics["ms_per_step"] = float(np.mean(episode.plan_seconds) * 1e3) if len(episode.plan_seconds) else math.nan
    record = {
        "status": "complete",
        "label": label,
        "agent": agent_config["name"],
        "env": env_config["name"],
        "seed": seed,
        "config": config,
        "metrics": metrics,
        "wall_seconds": time.time() - started,
        "code": _code_version(),
        "planner_config": dataclasses.asdict(agent.config) if dataclasses.is_dataclass(getattr(agent, "config", None))
        else None,  # every hyperparameter as the planner used it (the config's nulls resolved)
        "dt": episode.dt,
        "series": {
            "t": episode.times[1:],
            "state": episode.states[1:],
            "action": episode.actions,
            "cost": -episode.rewards,  # the envs' reward is minus the task cost
            "planner_ms": episode.plan_seconds * 1e3,
            **extra_series,
        },
        "initial_state": episode.states[0],
        "first_actions": recorder.first_actions,
    }
    write_json_atomic(result_path, record)
    log.info("%s seed=%d: %s", label, seed, {k: v for k, v in metrics.items()})
    return record
