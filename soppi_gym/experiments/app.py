"""One experiment run from a resolved config: build the env and agent, run the episode, write
``result.json`` atomically. The Hydra entry point (``python -m soppi_gym``) calls :func:`run_experiment`.

The config is the app's (``soppi_gym/hydra_configs/config.yaml``): ``agent`` (``name``, ``label`` and the
planner's hyperparameters, ``null`` meaning the env's tuned value or the planner's default), ``env``
(``name``, ``id``, ``kwargs``, ``metrics``, ``cost``: the planning cost, null for the task's own; see
:func:`build_cost`), ``agents`` (per-agent settings, merged into the chosen agent:
:func:`~soppi_gym.experiments.overrides.merge_agent_options`), ``seed``, ``episode_steps``, ``overwrite``,
``progress``.

Importing this module registers the app's resolvers (``${soppi_asset:…}``, and ``${soppi_run_dir:…}`` /
``${soppi_sweep_subdir:…}`` through :mod:`~soppi_gym.experiments.identity`) and its stored configs: every
registered Gymnasium id as an ``env`` choice (:func:`~soppi_gym.experiments.env_ids.register_env_ids`) and the
open ``agents`` mapping (:func:`~soppi_gym.experiments.overrides.register_agent_options`).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import logging
import math
import shutil
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from hydra.utils import instantiate
from omegaconf import OmegaConf
from stable_baselines3.common.logger import configure as configure_logger

import soppi_gym  # registers the envs
from soppi_gym.agents import AGENTS
from soppi_gym.agents.sb3 import SB3Agent
from soppi_gym.core import PlannerConfig
from soppi_gym.experiments.env_ids import register_env_ids
from soppi_gym.experiments.identity import code_version, identity_hash, run_identity, select_run_dir, tag_nonfinite
from soppi_gym.experiments.metrics import cartpole_metrics
from soppi_gym.experiments.obstacle_metrics import obstacle_task_metrics
from soppi_gym.experiments.overrides import merge_agent_options, register_agent_options
from soppi_gym.experiments.push_metrics import distance_errors, push_metrics
from soppi_gym.experiments.results import RESULT_FILE, SCHEMA_VERSION, RecordError, load_result, write_result
from soppi_gym.experiments.runner import EpisodeResult, run_episode
from soppi_gym.experiments.walker_metrics import torso_heights, walker_metrics

__all__ = [
    "DISPLAY_NAMES",
    "LOGGER_FORMATS",
    "LOG_DIR",
    "SCALAR_DIAGNOSTICS",
    "TASK_METRICS",
    "RunOutcome",
    "agent_label",
    "build_agent",
    "build_cost",
    "check_untrusted_env_config",
    "compute_fields",
    "execute_run",
    "logger_formats",
    "make_env",
    "resolved_planner_config",
    "run_experiment",
    "run_fingerprint",
]

log = logging.getLogger(__name__)

ASSETS = Path(soppi_gym.__file__).resolve().parent / "assets"
"""The package's shipped files (reference gaits, learned models)."""


def _asset_path(relative: str) -> str:
    path = ASSETS / relative
    if not path.exists():
        raise ValueError(f"${{soppi_asset:{relative}}}: {path} is not in the package (this install ships no such "
                         "file: name your own instead, e.g. agents.sb3.path=<export folder> for an SB3 policy)")
    return str(path)


OmegaConf.register_new_resolver("soppi_asset", _asset_path, replace=True)  # ${soppi_asset:reference/...}
register_env_ids()  # env=<Gymnasium id>
register_agent_options()  # agents.<name>.<key>=value

DISPLAY_NAMES = {"mppi": "MPPI", "soppi": "SOPPI", "posterior_soppi": "Posterior SOPPI (ext.)",
                 "stein_mpc": "Stein MPC", "svg_mppi": "SVG-MPPI", "sb3": "SB3"}
"""How reports name each agent."""

_NOT_HYPERPARAMETERS = ("name", "label")
_AGENT_KEYS = ("gradient_model", "gradient_weights", "nthread", "reference", "reference_weight",
               "trust_pickle")  # agent keywords, not planner fields
_SB3_KEYS = ("path", "algo", "vecnormalize", "deterministic", "device", "seed", "trust_pickle")
_FIRST_ACTION_STEPS = (0, 25, 50, 100)  # t = 0, 0.5, 1, 2 s at dt = 0.02
_FIRST_ACTION_SAMPLES = 1000


def _cartpole_task_metrics(episode: EpisodeResult, env: Any = None) -> dict[str, float | None]:
    return cartpole_metrics(episode.states, episode.dt)  # the same names as the demo's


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
    "obstacle": obstacle_task_metrics,
}
"""The env config's ``metrics`` names one of these, ``metrics(episode, env)``; every run also gets
``ms_per_step``."""


SCALAR_DIAGNOSTICS = ("temperature", "ess", "driving_step", "repulsive_step", "move")
"""The planners' 0-d diagnostics a record keeps as per-step series (``PlanDiagnostics.extras``): λ and the ESS
of the weights, SOPPI's SVGD move sizes, the posterior variant's move."""


def _planner_fields(name: str) -> list[str]:
    return [f.name for f in dataclasses.fields(AGENTS[name].config_class)]


def _plain(value: Any) -> Any:
    # OmegaConf containers to Python; lists to tuples (the configs take sequences)
    if hasattr(value, "items"):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)) or type(value).__name__ == "ListConfig":
        return tuple(_plain(v) for v in value)
    return value


def build_agent(agent_config: Mapping[str, Any], env: Any, cost: Any = None) -> Any:
    """The agent an ``agent`` config describes, for ``env``.

    Planner agents take every non-null key except ``name``, ``label`` and the agent keywords
    (``gradients``, ``gradient_weights``, ``nthread``, ``reference``, ``reference_weight``, ``trust_pickle``)
    as a hyperparameter; an unknown key raises ``ValueError`` listing the valid ones. ``cost`` (a
    :class:`~soppi_gym.core.types.Cost` or a batched function, e.g. from :func:`build_cost`) replaces the
    task's cost (the agents' ``cost=``). ``name: sb3`` loads a saved SB3 policy (a Stable-Baselines3 ``.zip``
    only with ``trust_pickle: true``); it plans nothing, so it takes no cost.
    """
    agent_config = _plain(dict(agent_config))
    name = agent_config.get("name")
    valid = sorted([*AGENTS, "sb3"])
    if name not in valid:
        raise ValueError(f"unknown agent {name!r}; expected one of {valid}")
    if name == "sb3":
        if cost is not None:
            raise ValueError("env.cost is the planning cost of the planner agents; agent sb3 plans nothing")
        unknown = sorted(set(agent_config) - {*_NOT_HYPERPARAMETERS, *_SB3_KEYS})
        if unknown:
            raise ValueError(f"unknown key(s) {unknown} for agent sb3; valid: {sorted(_SB3_KEYS)}")
        if agent_config.get("path") in (None, "", "???"):
            raise ValueError("agent sb3 needs its policy: agents.sb3.path=<a pickle-free export folder (train_sb3's "
                             "run folder)> (agent.path= when sb3 is the only agent), or an SB3 .zip with "
                             "trust_pickle=true")
        return SB3Agent.load(agent_config["path"], algo=agent_config.get("algo"),
                             vecnormalize=agent_config.get("vecnormalize"),
                             device=agent_config.get("device") or "cpu",
                             deterministic=bool(agent_config.get("deterministic", True)),
                             trust_pickle=bool(agent_config.get("trust_pickle") or False),
                             seed=agent_config.get("seed"))
    fields = _planner_fields(name)
    agent_keywords = {k: agent_config[k] for k in _AGENT_KEYS if agent_config.get(k) is not None}
    hyperparameters = {k: v for k, v in agent_config.items()
                       if k not in (*_NOT_HYPERPARAMETERS, *_AGENT_KEYS) and v is not None}
    unknown = sorted(set(hyperparameters) - set(fields))
    if unknown:
        raise ValueError(f"unknown hyperparameter(s) {unknown} for agent {name}; valid: {fields}")
    if cost is not None:
        agent_keywords["cost"] = cost
    return AGENTS[name](env, **agent_keywords, **hyperparameters)


def _required_positional(function: Any) -> int | None:
    # how many positional parameters a callable takes, with or without defaults (None: it takes *args, or its
    # signature is unknown): a cost function takes (x_next, u), so two or more; a factory takes (env) or ()
    try:
        parameters = inspect.signature(function).parameters.values()
    except (TypeError, ValueError):
        return None
    if any(p.kind is p.VAR_POSITIONAL for p in parameters):
        return None
    return sum(1 for p in parameters if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD))


def _is_cost_object(value: Any) -> bool:
    return hasattr(value, "running") and hasattr(value, "terminal")


def _import_attribute(spec: str) -> Any:
    # "package.module:attribute" (the attribute may be dotted) -> the object
    module_name, _, attribute = spec.partition(":")
    if not module_name or not attribute:
        raise ValueError(f"env.cost must be 'package.module:attribute' (or a _target_ node), got {spec!r}")
    try:
        value: Any = importlib.import_module(module_name)
    except ImportError as error:
        raise ValueError(f"env.cost={spec!r}: cannot import {module_name!r} ({error}); is its folder on sys.path? "
                         "(python -m puts the current folder there; else set PYTHONPATH)") from error
    for part in attribute.split("."):
        if not hasattr(value, part):
            raise ValueError(f"env.cost={spec!r}: {module_name} has no attribute {attribute!r}")
        value = getattr(value, part)
    return value


def build_cost(spec: Any, env: Any) -> Any:
    """The planning cost an env config's ``cost`` names, for ``env``; None for ``null`` (the task's own cost).

    ``spec`` is a string ``"package.module:attribute"`` (imported; the module's folder must be on
    ``sys.path``) or a Hydra ``_target_`` node (instantiated, e.g. ``{_target_: mycosts.ReacherCost,
    weight: 0.1}``). What it names or builds is used as follows: a :class:`~soppi_gym.core.types.Cost`
    object (``running``/``terminal``) as it is; a class, or a function of one positional parameter
    (``factory(env)``) or of none (``factory()``), is a factory, called to make the cost; any other callable
    is the batched cost function ``cost(x_next [N, nx], u [N, nu]) -> [N]`` itself (the agents wrap it with
    :func:`soppi_gym.costs.as_cost`). A spec runs code when it is built: records from elsewhere refuse it
    (:func:`check_untrusted_env_config`).
    """
    if spec is None:
        return None
    if isinstance(spec, str):
        value = _import_attribute(spec)
    elif isinstance(spec, Mapping) and "_target_" in spec:
        value = instantiate(spec)
    else:
        raise ValueError(f"env.cost must be null, 'package.module:attribute' or a _target_ node, got {spec!r}")
    if not _is_cost_object(value) and callable(value):
        required = _required_positional(value)
        if inspect.isclass(value) or required in (0, 1):
            if required not in (0, 1):
                raise ValueError(f"env.cost={spec!r}: the class {value.__name__} must take the env or nothing")
            value = value(env) if required == 1 else value()
    if not (_is_cost_object(value) or callable(value)):
        raise TypeError(f"env.cost={spec!r} gave a {type(value).__name__}: expected a Cost (running() and "
                        "terminal()), a function cost(x_next, u) -> [N], or a factory of one")
    return value


def agent_label(agent_config: Mapping[str, Any], agent: Any) -> str:
    """The row name of a run in reports: ``agent.label`` if set, else e.g. ``"SOPPI H=80, K=500, update=noise"``
    (the planner's actual H and K, its update rule or gradient mode, and the gradient noise if any), or
    ``"SB3 PPO"`` (``"SB3 PPO (sampled actions)"`` with ``deterministic: false``)."""
    if agent_config.get("label"):
        return str(agent_config["label"])
    name = agent_config["name"]
    if name == "sb3":
        sampled = "" if getattr(agent, "deterministic", True) else " (sampled actions)"
        return f"SB3 {getattr(agent, 'algorithm', None) or type(agent.model).__name__}{sampled}"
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

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool | None = None):
        # None: the agent's own setting (the sb3 agent's `deterministic`), never an override of it
        result = self.agent.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)
        if self.count in self.steps:
            record = _first_actions(self.agent)
            if record is not None:
                self.first_actions[str(self.count)] = record
        self.count += 1
        return result


def _resolved(cfg: Any) -> dict[str, Any]:
    if OmegaConf.is_config(cfg):
        return OmegaConf.to_container(cfg, resolve=True)
    return dict(cfg)


def _has_target(value: Any) -> bool:
    if isinstance(value, Mapping):
        return "_target_" in value or any(_has_target(v) for v in value.values())
    return isinstance(value, (list, tuple)) and any(_has_target(v) for v in value)


def check_untrusted_env_config(env_config: Mapping[str, Any]) -> None:
    """Refuse an env config read from a file from elsewhere (a ``result.json``) that would run code when built:
    a ``_target_`` node calls any Python function, an id of the form ``module:Env`` imports any module, and
    ``env.cost`` imports or builds the user's cost, so only ids registered with Gymnasium, plain keyword values
    and no ``cost`` pass (``ValueError`` otherwise)."""
    env_id = env_config.get("id")
    if not isinstance(env_id, str) or env_id not in gym.registry:
        raise ValueError(f"env.id {env_id!r} is not a registered Gymnasium env; a record from elsewhere may only "
                         "name registered envs (pass --trust if you trust the file)")
    if _has_target(env_config.get("kwargs") or {}):
        raise ValueError("env.kwargs holds a _target_ node, which calls arbitrary code when built; a record from "
                         "elsewhere may not (pass --trust if you trust the file)")
    if env_config.get("cost") is not None:
        raise ValueError(f"env.cost is {env_config['cost']!r}, which imports and runs code when built; a record "
                         "from elsewhere may not name one (pass --trust if you trust the file)")


def make_env(env_config: Mapping[str, Any], *, trusted: bool = True) -> gym.Env:
    """``gym.make(env.id, **env.kwargs)``; kwargs may hold Hydra ``_target_`` nodes, instantiated first
    (e.g. ``env.kwargs.params={_target_: soppi_gym.models.cartpole.CartPoleParams, force_max: 5.0}``).
    ``trusted=False`` first applies :func:`check_untrusted_env_config` (an env config read from a file)."""
    if not trusted:
        check_untrusted_env_config(env_config)
    kwargs = dict(env_config.get("kwargs") or {})
    kwargs = {k: instantiate(v) if isinstance(v, Mapping) and "_target_" in v else v for k, v in kwargs.items()}
    return gym.make(env_config["id"], **kwargs)


@dataclasses.dataclass(frozen=True)
class RunOutcome:
    """What :func:`execute_run` did: the run's record, the folder that holds it, and whether it was skipped."""

    record: dict[str, Any]
    """The record (as ``result.json`` holds it)."""
    run_dir: Path
    """The folder of ``result.json`` (the one asked for, or ``<folder>_<n>`` when that held other settings)."""
    skipped: bool
    """True when a finished record of the same run was found and nothing was run."""


def _check_run_config(config: Mapping[str, Any]) -> str:
    # the run-level keys, checked before anything is built; returns the metrics' name
    for key in ("agent", "env"):
        if not isinstance(config.get(key), Mapping):
            raise ValueError(f"{key} must be a config object (e.g. {key}=mppi), got {config.get(key)!r}")
    seed = config.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**63:
        raise ValueError(f"seed must be an integer in [0, 2**63), got {seed!r}")
    episode_steps = config.get("episode_steps")
    if episode_steps is not None and (not isinstance(episode_steps, int) or isinstance(episode_steps, bool)
                                      or episode_steps <= 0):
        raise ValueError(f"episode_steps must be a positive integer or null, got {episode_steps!r}")
    logger_formats(config.get("logger"))
    metric_name = config["env"].get("metrics") or "return"
    if metric_name not in TASK_METRICS:
        raise ValueError(f"env.metrics must be one of {sorted(TASK_METRICS)}, got {metric_name!r}")
    return metric_name


LOGGER_FORMATS = ("stdout", "csv", "tensorboard", "json", "log")
"""The formats of the app's ``logger=`` (SB3's ``configure`` formats)."""


def logger_formats(value: Any) -> list[str]:
    """The SB3 logger formats ``logger=`` asks for: null or false for none, one format, a list
    (``logger=[csv,tensorboard]`` on the command line) or a comma-separated string.

    Raises:
        ValueError: naming ``logger`` and the valid formats for anything else.
    """
    if value is None or value is False:
        return []
    names = value.split(",") if isinstance(value, str) else value
    if not isinstance(names, (list, tuple)) or not names or any(n not in LOGGER_FORMATS for n in names):
        raise ValueError(f"logger must be null or one or more of {list(LOGGER_FORMATS)} (e.g. logger=tensorboard or "
                         f"logger=[csv,tensorboard]), got {value!r}")
    return list(dict.fromkeys(names))


def resolved_planner_config(agent: Any) -> dict[str, Any] | None:
    """Every hyperparameter of a planner agent as its planner uses it, the library's defaults filled in: the
    config's fields, with ``noise_sigma`` the σ per action dim when the config left it to the action box and
    ``target_ess`` the ESS fraction the adaptive λ aims at when ``temperature`` is None; so a changed library
    default (:data:`~soppi_gym.core.types.DEFAULT_SIGMA_FRACTION`, ``DEFAULT_TARGET_ESS``) is another run. None
    for agents without a planner config (SB3)."""
    config = getattr(agent, "config", None)
    if not dataclasses.is_dataclass(config):
        return None
    values = dataclasses.asdict(config)
    if isinstance(config, PlannerConfig):
        if config.noise_sigma is None:
            values["noise_sigma"] = [float(s) for s in agent.planner.sigma.tolist()]
        if config.temperature is None:
            values["target_ess"] = config.ess_fraction
    return values


def compute_fields(agent: Any) -> dict[str, Any]:
    """The record's ``compute``: what the agent cost to make and what it costs per control step.

    ``train_env_steps`` and ``train_seconds``: the env steps and seconds of the agent's training (a planner: 0 and
    0.0; an SB3 policy: :attr:`~soppi_gym.agents.sb3.SB3Agent.training`, read from its export's
    ``train_result.json``, None where that file does not say); ``model_steps_per_control_step``: the model steps
    one control step rolls out (a planner: K·H, its ``num_samples`` × ``horizon`` as it uses them; an SB3
    policy: 0; None for an agent of neither kind)."""
    if isinstance(agent, SB3Agent):
        training = agent.training or {}
        return {"train_env_steps": training.get("train_env_steps"), "train_seconds": training.get("train_seconds"),
                "model_steps_per_control_step": 0}
    config = getattr(agent, "config", None)
    samples, horizon = getattr(config, "num_samples", None), getattr(config, "horizon", None)
    steps = int(samples) * int(horizon) if isinstance(samples, int) and isinstance(horizon, int) else None
    return {"train_env_steps": 0, "train_seconds": 0.0, "model_steps_per_control_step": steps}


def run_fingerprint(cfg: Any) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """``(identity, resolved planner config)`` of the run the app config ``cfg`` starts, without running it: what
    :func:`execute_run` compares with a record before it skips the run (the env and agent are built, so the task's
    Python-filled values, e.g. a tuned σ in ``soppi_gym/envs/defaults``, are in the planner config; the planner
    config is None for an SB3 policy). For a sweep's own ledger of finished runs (``results/walker_10s``)."""
    config = _resolved(merge_agent_options(cfg))
    _check_run_config(config)
    env_config = config["env"]
    env = make_env(env_config)
    try:
        agent = build_agent(config["agent"], env, cost=build_cost(env_config.get("cost"), env))
        return run_identity(config, assets=getattr(agent, "asset_files", None)), resolved_planner_config(agent)
    finally:
        env.close()


def execute_run(cfg: Any, output_dir: str | Path) -> RunOutcome:
    """Run one experiment, or skip it when its record exists: the Hydra app's job.

    ``cfg`` is the app's config; its per-agent settings (``agents.<agent.name>``) are merged into ``agent`` first
    (:func:`~soppi_gym.experiments.overrides.merge_agent_options`), and the record holds the merged config. The
    whole config is built first (env, agent, reference and weights files), so a bad path fails the run
    even when an old record exists. The run is then identified (:func:`~soppi_gym.experiments.identity.run_identity`
    and the resolved planner config): when ``output_dir`` holds a complete record of the same run and
    ``overwrite`` is false, nothing runs; a record of other settings is never reused, the run goes to
    ``output_dir_<n>`` instead (:func:`~soppi_gym.experiments.identity.select_run_dir`); a damaged or
    incomplete record is redone. ``overwrite`` reruns and replaces this run's record (still never one of
    other settings). The record is checked against the schema and written atomically; non-finite config
    values are stored as ``"inf"``/``"-inf"``/``"nan"`` (never as ``null``, which means "the default").
    """
    output_dir = Path(output_dir)
    config = _resolved(merge_agent_options(cfg))
    metric_name = _check_run_config(config)
    env_config, agent_config = config["env"], config["agent"]
    seed = int(config["seed"])
    env = make_env(env_config)
    try:
        agent = build_agent(agent_config, env, cost=build_cost(env_config.get("cost"), env))
        planner_config = resolved_planner_config(agent)
        identity = run_identity(config, assets=getattr(agent, "asset_files", None))
        run_dir = select_run_dir(output_dir, identity, planner_config, check_planner=True)
        if run_dir != output_dir:
            log.warning("%s holds a record of other settings: this run goes to %s", output_dir, run_dir)
            _copy_hydra_files(output_dir, run_dir)
        if not config.get("overwrite", False):
            result_path = run_dir / RESULT_FILE
            if result_path.exists():
                try:
                    record = load_result(result_path)
                    log.info("skipping %s: its %s is this run's (identity %s)", run_dir, RESULT_FILE,
                             identity_hash(identity))
                    return RunOutcome(record, run_dir, skipped=True)
                except RecordError as error:
                    log.warning("rerunning: %s", error)
        record = _run(config, env, agent, seed, metric_name, run_dir / LOG_DIR)
    finally:
        env.close()
    record.update(identity=identity, identity_hash=identity_hash(identity),
                  planner_config=tag_nonfinite(planner_config), config=tag_nonfinite(config))
    write_result(run_dir / RESULT_FILE, record)
    return RunOutcome(load_result(run_dir / RESULT_FILE), run_dir, skipped=False)


def _copy_hydra_files(hydra_dir: Path, run_dir: Path) -> None:
    # Hydra wrote its .hydra/ (this run's composed config) into the folder it chose; the record goes elsewhere
    # (the resolved planner config differs from that folder's record), so the config goes with it
    source = hydra_dir / ".hydra"
    if source.is_dir() and not (run_dir / ".hydra").exists():
        shutil.copytree(source, run_dir / ".hydra")


def run_experiment(cfg: Any, output_dir: str | Path) -> dict[str, Any]:
    """:func:`execute_run`, returning only the record."""
    return execute_run(cfg, output_dir).record


LOG_DIR = "logs"
"""The folder of a run's SB3 logger files (``logger=``) inside its run folder."""


def _run(config: dict[str, Any], env: gym.Env, agent: Any, seed: int, metric_name: str,
         log_dir: Path | None = None) -> dict[str, Any]:
    # the episode and its record (without the identity)
    agent_config = config["agent"]
    label = agent_label(agent_config, agent)
    recorder = _RecordingAgent(agent, _FIRST_ACTION_STEPS)
    formats = logger_formats(config.get("logger"))
    logger = configure_logger(str(log_dir), formats) if formats and log_dir is not None else None
    on_step = None
    if logger is not None:
        if callable(getattr(agent, "set_logger", None)):  # planners: λ, ESS, SVGD moves, plan ms
            agent.set_logger(logger, dump_every_step=False)

        def on_step(step: int, reward: float, plan_seconds: float) -> None:
            logger.record("env/cost", -reward)  # the envs' reward is minus the task cost
            logger.record("time/ms_per_step", plan_seconds * 1e3)
            logger.dump(step)

    started = time.time()
    try:
        episode = run_episode(recorder, env, max_steps=config.get("episode_steps"), seed=seed,
                              progress=f"{label} seed={seed}" if config.get("progress", True) else False,
                              on_step=on_step)
    finally:
        if logger is not None:
            if callable(getattr(agent, "set_logger", None)):
                agent.set_logger(None)
            logger.close()
    metrics = TASK_METRICS[metric_name](episode, env)
    extra_series = {}
    if metric_name == "walker":  # the torso height above the terrain, for the report's figure
        extra_series["torso_height"] = torso_heights(episode.states[1:], getattr(env.unwrapped, "terrain", None))
    if metric_name == "push":  # the distance to the target (mm) at the start and after each push (Fig. 6)
        extra_series["distance_error_mm"] = distance_errors(episode.states, _push_target(env)) * 1e3
    metrics["ms_per_step"] = float(np.mean(episode.plan_seconds) * 1e3) if len(episode.plan_seconds) else math.nan
    log.info("%s seed=%d: %s", label, seed, dict(metrics))
    return {
        "schema_version": SCHEMA_VERSION,
        "status": "complete",
        "label": label,
        "agent": agent_config["name"],
        "env": config["env"]["name"],
        "seed": seed,
        "config": config,
        "metrics": metrics,
        "wall_seconds": time.time() - started,
        "code": code_version(),
        "dt": episode.dt,
        "series": {
            "t": episode.times[1:],
            "state": episode.states[1:],
            "action": episode.actions,
            "cost": -episode.rewards,  # the envs' reward is minus the task cost
            "planner_ms": episode.plan_seconds * 1e3,
            # the planner's scalar diagnostics per step: λ and ESS of the weights, SOPPI's SVGD move sizes
            **{name: values for name, values in episode.extras.items()
               if name in SCALAR_DIAGNOSTICS and len(values) == len(episode.actions)},
            **extra_series,
        },
        "initial_state": episode.states[0],
        "first_actions": recorder.first_actions,
        "compute": compute_fields(agent),
    }
