"""Tune a planner with a fixed budget on tuning seeds: ``python -m soppi_gym.tune agent=mppi env=cartpole_swingup``.

Every trial runs one episode per tuning seed (``seeds``, by default 100 and 101: held apart from the
evaluation seeds 0-99) through the experiments app (:func:`~soppi_gym.experiments.app.execute_run`) and
scores the mean of one metric (``objective``); Optuna's TPE sampler (or ``sampler=random|grid``) proposes the
next values of the search space (``params``: by default σ as a fraction of the action box and a fixed λ,
``agent.sigma_fraction`` and ``agent.temperature``). ``budget`` trials, the seeds and ``episode_steps`` are the
budget: give every planner compared the same one (``python -m soppi_gym.tune -m agent=mppi,soppi,stein_mpc,
svg_mppi env=…`` tunes the four alike), and state it with every comparison (``tuned.json`` and the written
module record it).

Outputs in ``out`` (default ``tune/<agent>/<env>``): one record per trial (``trials/trial_<n>.json``, written
atomically when it starts and when it ends), the runs' own records (``runs/trial_<n>/seed_<s>/result.json``)
and ``tuned.json`` (the best values, the objective, the budget, the search space, the code version and every
trial). Rerunning the same command resumes: finished trials are replayed into the study, an interrupted one
is redone with its values (its finished episodes are skipped), and a larger ``budget`` adds trials.

``write=true`` writes the best values into the one place a shipped task's hyperparameters live, the
generated block of ``soppi_gym/envs/defaults/<task>.py`` (:mod:`soppi_gym.envs.defaults.block`), with the
budget; for an env without a defaults module, or with the user's own ``env.cost``, it is refused and
``tuned.json`` is the result (pass its values as ``agent.<field>=…`` overrides or agent keywords). See
``docs/tuning.md``.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import logging
import math
import shlex
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, RangeSweep
from omegaconf import DictConfig, OmegaConf
from tqdm.auto import tqdm

from soppi_gym.__main__ import objective_value
from soppi_gym.agents import AGENTS
from soppi_gym.agents.reference import default_reference_path
from soppi_gym.core.task import get_planning_task
from soppi_gym.envs.defaults import TASK_DEFAULTS
from soppi_gym.envs.defaults.block import read_block, write_block
from soppi_gym.envs.defaults.common import tuned_keys
from soppi_gym.envs.mujoco_tasks import env_name
from soppi_gym.experiments.app import execute_run, make_env, run_fingerprint
from soppi_gym.experiments.identity import code_version, content_digest, identity_hash, package_version
from soppi_gym.experiments.overrides import AGENT_OPTIONS, OverrideError, check_command_line, merge_agent_options
from soppi_gym.experiments.results import write_json_atomic
from soppi_gym.experiments.significance import HIGHER_IS_BETTER

try:  # the extra `optuna` (hydra-optuna-sweeper pins optuna<3); the error names it when it is missing
    with warnings.catch_warnings():  # optuna 2's storage module warns about SQLAlchemy 2's moved names
        warnings.simplefilter("ignore")
        import optuna
except ImportError:  # pragma: no cover - exercised only without the extra
    optuna = None

__all__ = [
    "DEFAULT_OBJECTIVES",
    "EVALUATION_SEEDS",
    "TUNED_FILE",
    "SearchParam",
    "TuneError",
    "main",
    "parse_search_space",
    "tune",
]

log = logging.getLogger("soppi_gym.tune")  # (not __main__ under python -m)

TUNED_FILE = "tuned.json"
"""The tuning's result in its ``out`` folder."""

EVALUATION_SEEDS = range(100)
"""Seeds the experiments evaluate on; tuning on them is refused unless ``allow_eval_seeds=true``."""

DEFAULT_OBJECTIVES: dict[str, str] = {"cartpole": "mse_theta", "return": "return", "pendulum": "return",
                                      "walker": "distance", "push": "distance_error_mm", "obstacle": "success"}
"""The objective of each ``env.metrics`` kind when ``objective`` is null (its direction: maximize for the
metrics in :data:`~soppi_gym.experiments.significance.HIGHER_IS_BETTER`, minimize otherwise)."""

_SCHEMA = "soppi_gym.tune"
_VERSION = 1
_SAMPLERS = ("tpe", "random", "grid")
_SIGNIFICANT = 4  # significant digits of the values written and printed


class TuneError(ValueError):
    """A tuning that cannot run or cannot write as asked (a bad setting, seeds, search space or target)."""


@dataclasses.dataclass(frozen=True)
class SearchParam:
    """One dimension of the search space: ``agent.<field>`` and its Optuna sweeper string (``interval(a, b)``,
    ``tag(log, interval(a, b))``, ``tag(int, interval(a, b))``, ``range(a, b[, step])`` (Hydra's: ``b``
    excluded), ``choice(x, y, …)``) or a plain value (fixed in every trial)."""

    field: str
    """The planner config field (``temperature``)."""
    spec: Any
    """The sweeper string or the fixed value, as given."""
    distribution: Any = None
    """The Optuna distribution, None for a fixed value."""
    grid: tuple[Any, ...] | None = None
    """The values a grid visits (choices and ranges), None for intervals and fixed values."""

    @property
    def name(self) -> str:
        """The override key, ``agent.<field>`` (the Optuna parameter's name)."""
        return f"agent.{self.field}"

    @property
    def fixed(self) -> bool:
        """Whether the value is fixed (not searched)."""
        return self.distribution is None


def _flatten(params: Any, prefix: str = "") -> list[tuple[str, Any]]:
    # {agent: {temperature: spec}} or {"agent.temperature": spec} or ["agent.temperature=spec"] -> [(key, spec)]
    if params is None:
        return []
    if isinstance(params, Mapping):
        out = []
        for key, value in params.items():
            name = f"{prefix}{key}"
            out += _flatten(value, f"{name}.") if isinstance(value, Mapping) else [(name, value)]
        return out
    if isinstance(params, (list, tuple)) and not prefix:
        out = []
        for item in params:
            if not isinstance(item, str) or "=" not in item:
                raise TuneError(f"a params list holds 'agent.<field>=<spec>' strings, got {item!r}")
            key, _, value = item.partition("=")
            out.append((key.strip(), value.strip()))
        return out
    raise TuneError(f"params must map agent.<field> to a sweeper string (or list 'agent.<field>=<spec>'), got "
                    f"{params!r}")


def _distribution(key: str, spec: str) -> tuple[Any, tuple[Any, ...] | None] | None:
    # (Optuna distribution, grid values) of a sweeper string; None when it is a plain value
    try:
        override = OverridesParser.create().parse_override(f"{key}={spec}")
    except Exception as error:  # Hydra's grammar errors are of several types
        raise TuneError(f"params.{key}: cannot parse {spec!r}: {error}") from error
    value = override.value()
    dist = optuna.distributions
    if isinstance(value, IntervalSweep):
        low, high, tags = value.start, value.end, set(value.tags)
        if low is None or high is None or not low < high:
            raise TuneError(f"params.{key}: an interval needs low < high, got {spec!r}")
        if "log" in tags and low <= 0:
            raise TuneError(f"params.{key}: a log interval needs low > 0, got {spec!r}")
        if "int" in tags:
            cls = dist.IntLogUniformDistribution if "log" in tags else dist.IntUniformDistribution
            return cls(int(low), int(high)), None
        cls = dist.LogUniformDistribution if "log" in tags else dist.UniformDistribution
        return cls(float(low), float(high)), None
    if isinstance(value, RangeSweep):
        values = list(override.sweep_iterator())
        if not values:
            raise TuneError(f"params.{key}: the range {spec!r} is empty (Hydra's range excludes its end)")
        if all(isinstance(v, int) and not isinstance(v, bool) for v in values) and isinstance(value.step, int):
            return dist.IntUniformDistribution(values[0], values[-1], step=value.step), tuple(values)
        return dist.DiscreteUniformDistribution(float(values[0]), float(values[-1]), float(value.step)), tuple(values)
    if isinstance(value, ChoiceSweep):
        choices = tuple(override.sweep_iterator())
        if not choices or not all(v is None or isinstance(v, (str, int, float, bool)) for v in choices):
            raise TuneError(f"params.{key}: choice() takes numbers, strings, booleans or null, got {spec!r}")
        return dist.CategoricalDistribution(choices), choices
    return None


def parse_search_space(params: Any, config_class: type) -> dict[str, SearchParam]:
    """The search space ``params`` (a mapping ``{agent: {field: spec}}`` or ``{"agent.field": spec}``, or a list
    of ``"agent.field=spec"`` strings) for a planner config of ``config_class``: ``{"agent.<field>": param}``,
    sorted by name. Every key must be ``agent.<field>`` of a field of the class (``TuneError`` otherwise)."""
    fields = sorted(f.name for f in dataclasses.fields(config_class))
    space: dict[str, SearchParam] = {}
    for key, spec in _flatten(params):
        prefix, _, field = key.partition(".")
        if prefix != "agent" or field not in fields:
            raise TuneError(f"params: {key!r} is not agent.<field> of a {config_class.__name__} field; fields: "
                            f"{fields}")
        if key in space:
            raise TuneError(f"params: {key!r} is given twice")
        parsed = _distribution(key, spec) if isinstance(spec, str) else None
        distribution, grid = parsed if parsed is not None else (None, None)
        if parsed is None and isinstance(spec, str):
            spec = OverridesParser.create().parse_override(f"{key}={spec}").value()  # a plain value: 0.3, abc
        space[key] = SearchParam(field, spec, distribution, grid)
    if not any(not p.fixed for p in space.values()):
        raise TuneError("params holds no searched dimension (interval(), range() or choice()); nothing to tune")
    return dict(sorted(space.items()))


def _space_record(space: Mapping[str, SearchParam]) -> dict[str, Any]:
    return {p.name: p.spec for p in space.values()}


def _round(value: Any) -> Any:
    if isinstance(value, float) and math.isfinite(value):
        return float(f"{value:.{_SIGNIFICANT}g}")
    return value


def _check_seeds(seeds: Any, allow_eval_seeds: bool) -> list[int]:
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        seeds = [seeds]
    if (not isinstance(seeds, Sequence) or isinstance(seeds, str) or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63 for s in seeds)):
        raise TuneError(f"seeds must be a non-empty list of integers in [0, 2**63), got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise TuneError(f"seeds must be distinct, got {list(seeds)}")
    evaluation = sorted(s for s in seeds if s in EVALUATION_SEEDS)
    if evaluation and not allow_eval_seeds:
        raise TuneError(f"seeds {evaluation} are evaluation seeds (0-99): tune on seeds held apart from the ones "
                        "the comparison reports (e.g. seeds=[100,101]), or pass allow_eval_seeds=true")
    return [int(s) for s in seeds]


@dataclasses.dataclass(frozen=True)
class _Settings:
    # the checked settings of one tuning
    agent_choice: str
    planner: str
    env_name: str
    budget: int
    requested_budget: int
    seeds: list[int]
    episode_steps: int | None
    objective: str
    direction: str
    space: dict[str, SearchParam]
    sampler: str
    sampler_seed: int
    out: Path
    write: bool
    write_to: Path | None
    progress: bool
    command: str


def _positive_int(name: str, value: Any) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
        raise TuneError(f"{name} must be a positive integer, got {value!r}")
    return value


def _settings(cfg: DictConfig, agent_choice: str | None, command: str | None) -> _Settings:
    agent_name = cfg.agent.get("name")
    if agent_name not in AGENTS:
        raise TuneError(f"agent {agent_name!r} has no planner to tune; tune one of {sorted(AGENTS)}")
    agent_choice = agent_choice or agent_name
    env_label = str(cfg.env.get("name") or cfg.env.get("id"))
    budget = _positive_int("budget", cfg.get("budget"))
    seeds = _check_seeds(OmegaConf.to_container(cfg.seeds) if OmegaConf.is_config(cfg.get("seeds"))
                         else cfg.get("seeds"), bool(cfg.get("allow_eval_seeds", False)))
    episode_steps = cfg.get("episode_steps")
    if episode_steps is not None:
        _positive_int("episode_steps", episode_steps)
    metrics_kind = cfg.env.get("metrics") or "return"
    objective = cfg.get("objective") or DEFAULT_OBJECTIVES.get(metrics_kind, "return")
    direction = cfg.get("direction") or ("maximize" if objective in HIGHER_IS_BETTER else "minimize")
    if direction not in ("minimize", "maximize"):
        raise TuneError(f"direction must be minimize or maximize, got {direction!r}")
    params = cfg.get("params")
    space = parse_search_space(OmegaConf.to_container(params) if OmegaConf.is_config(params) else params,
                               AGENTS[agent_name].config_class)
    sampler = str(cfg.get("sampler") or "tpe")
    if sampler not in _SAMPLERS:
        raise TuneError(f"sampler must be one of {list(_SAMPLERS)}, got {sampler!r}")
    if sampler == "grid":
        intervals = [p.name for p in space.values() if not p.fixed and p.grid is None]
        if intervals:
            raise TuneError(f"sampler=grid visits choice() and range() values; {intervals} are intervals")
    sampler_seed = cfg.get("sampler_seed", 0)
    if not isinstance(sampler_seed, int) or isinstance(sampler_seed, bool) or sampler_seed < 0:
        raise TuneError(f"sampler_seed must be an integer >= 0, got {sampler_seed!r}")
    try:
        out = cfg.get("out")
    except Exception:  # ${hydra:...} outside a Hydra app
        out = None
    out = Path(out) if out else Path("tune") / agent_choice / env_label
    requested = budget
    if sampler == "grid":
        size = math.prod(len(p.grid) for p in space.values() if not p.fixed)
        if budget > size:
            log.warning("budget=%d exceeds the grid's %d points: tuning %d trials", budget, size, size)
            budget = size
    write_to = cfg.get("write_to")
    return _Settings(agent_choice, agent_name, env_label, budget, requested, seeds, episode_steps, objective,
                     direction, space, sampler, sampler_seed, out, bool(cfg.get("write", False)),
                     Path(write_to) if write_to else None, bool(cfg.get("progress", True)),
                     command or f"python -m soppi_gym.tune agent={agent_choice} env={env_label}")


def _run_config(cfg: DictConfig, seed: int, values: Mapping[str, Any], episode_steps: int | None) -> dict[str, Any]:
    # the experiments app's config of one episode: the tuning's agent and env, this seed and these values
    node = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
    OmegaConf.set_struct(node, False)
    node.seed = seed
    for name, value in values.items():
        OmegaConf.update(node, name, value, merge=False, force_add=True)
    return {"agent": OmegaConf.to_container(node.agent, resolve=True),
            "env": OmegaConf.to_container(node.env, resolve=True),
            "seed": seed, "episode_steps": episode_steps, "overwrite": False, "progress": False}


def _study_identity(cfg: DictConfig, settings: _Settings) -> dict[str, Any]:
    # what makes two tunings the same study (the budget is not part of it: a larger one resumes and adds trials)
    # with the contents of the files the agent config names (the base config with the fixed values) and of every
    # file the env's task offers by default, whether the base config loads it or not (a searched value may: grad_mode,
    # svgd_steps), so a retrained shipped model is another study, never replayed trials
    base = _run_config(cfg, settings.seeds[0], {}, settings.episode_steps)
    agent = {k: v for k, v in base["agent"].items() if k != "seed"}
    fixed = {p.name: p.spec for p in settings.space.values() if p.fixed}
    identity, _ = run_fingerprint(_run_config(cfg, settings.seeds[0], fixed, settings.episode_steps))
    files = {key: value for key, value in (("files", identity.get("files")), ("task_files", _task_files(base["env"])))
             if value}
    return {"agent": agent, "env": base["env"], **files, "seeds": settings.seeds,
            "episode_steps": settings.episode_steps,
            "objective": settings.objective, "direction": settings.direction,
            "space": _space_record(settings.space), "sampler": settings.sampler,
            "sampler_seed": settings.sampler_seed, "soppi_gym": package_version()}


def _task_files(env_config: Mapping[str, Any]) -> dict[str, str]:
    # digests of the files the env's planning task offers an agent by default (reference gait, learned models)
    env = make_env(env_config)
    try:
        try:
            task = get_planning_task(env)
        except TypeError:  # an env no planner can plan for: no task files
            return {}
        paths = {"dynamics": task.dynamics_file, "gradient_weights": task.gradient_weights,
                 "reference": default_reference_path(task.reference) if task.reference is not None else None}
        digests = {role: content_digest(path) for role, path in paths.items() if path is not None}
        return {role: digest for role, digest in digests.items() if digest is not None}
    finally:
        env.close()


def _trial_path(out: Path, number: int) -> Path:
    return out / "trials" / f"trial_{number:04d}.json"


def _load_trials(out: Path, study: Mapping[str, Any], study_hash: str) -> dict[int, dict[str, Any]]:
    # the trial records of this study in out/trials; a record of another study refuses the folder
    trials: dict[int, dict[str, Any]] = {}
    for path in sorted((out / "trials").glob("trial_*.json")):
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError):
            log.warning("%s is not a readable trial record: redoing that trial", path)
            continue
        if not isinstance(record, dict) or record.get("schema") != _SCHEMA or not isinstance(record.get("number"), int):
            log.warning("%s is not a trial record of soppi_gym.tune: redoing that trial", path)
            continue
        if record.get("study_hash") != study_hash:
            theirs = record.get("study") or {}
            changed = sorted(k for k in set(study) | set(theirs) if theirs.get(k) != study.get(k))
            raise TuneError(f"{out} holds trials of another tuning (it differs in {changed}); pass another out= "
                            "(or delete the folder) to start afresh")
        trials[record["number"]] = record
    return trials


def _sampler(settings: _Settings, number: int) -> Any:
    # a sampler seeded per trial, so a resumed tuning proposes what an uninterrupted one would
    seed = (settings.sampler_seed * 1_000_003 + number) % 2**31
    if settings.sampler == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    return optuna.samplers.TPESampler(seed=seed)


def _grid_point(settings: _Settings, number: int) -> dict[str, Any]:
    searched = [p for p in settings.space.values() if not p.fixed]
    point = next(itertools.islice(itertools.product(*(p.grid for p in searched)), number, None))
    return {p.name: v for p, v in zip(searched, point, strict=True)}


def _replay(study: Any, record: Mapping[str, Any], distributions: Mapping[str, Any]) -> None:
    state = optuna.trial.TrialState.COMPLETE if record["state"] == "complete" else optuna.trial.TrialState.FAIL
    study.add_trial(optuna.trial.create_trial(
        state=state, value=record.get("value") if state == optuna.trial.TrialState.COMPLETE else None,
        params=dict(record["params"]), distributions=dict(distributions)))


class _ObjectiveMissingError(TuneError):
    """The runs have no metric of the objective's name (a setting error: the tuning stops)."""


def _run_trial(cfg: DictConfig, settings: _Settings, number: int, params: dict[str, Any],
               study: Mapping[str, Any], study_hash: str) -> dict[str, Any]:
    fixed = {p.name: p.spec for p in settings.space.values() if p.fixed}
    record: dict[str, Any] = {"schema": _SCHEMA, "version": _VERSION, "number": number, "state": "running",
                              "params": params, "fixed": fixed, "study_hash": study_hash, "study": study}
    write_json_atomic(_trial_path(settings.out, number), record)
    started = time.time()
    per_seed: dict[str, float] = {}
    runs: dict[str, str] = {}
    ran = 0
    for seed in settings.seeds:
        config = _run_config(cfg, seed, {**fixed, **params}, settings.episode_steps)
        outcome = execute_run(config, settings.out / "runs" / f"trial_{number:04d}" / f"seed_{seed}")
        ran += 0 if outcome.skipped else 1
        metrics = outcome.record["metrics"]
        if settings.objective not in metrics:
            raise _ObjectiveMissingError(f"objective={settings.objective!r} is not a metric of env "
                                    f"{settings.env_name}; its metrics: {sorted(metrics)}")
        per_seed[str(seed)] = objective_value(outcome.record, settings.objective)
        runs[str(seed)] = str(outcome.run_dir.relative_to(settings.out))
        record.setdefault("planner_config", outcome.record.get("planner_config"))
    value = float(sum(per_seed.values()) / len(per_seed))
    if not math.isfinite(value):
        raise ValueError(f"the objective is not finite ({per_seed})")
    record.update(state="complete", value=value, per_seed=per_seed, runs=runs, episodes_run=ran,
                  seconds=time.time() - started)
    write_json_atomic(_trial_path(settings.out, number), record)
    return record


def _best(trials: Sequence[Mapping[str, Any]], direction: str) -> Mapping[str, Any] | None:
    complete = [t for t in trials if t["state"] == "complete"]
    if not complete:
        return None
    sign = 1.0 if direction == "minimize" else -1.0
    return min(complete, key=lambda t: (sign * t["value"], t["number"]))


def _write_target(settings: _Settings, env_config: Mapping[str, Any]) -> Path:
    # the module write=true rewrites, checked before anything runs
    if env_config.get("cost") is not None:
        raise TuneError(f"write=true: env.cost={env_config['cost']!r} is your own cost, and a shipped task's values "
                        f"are for its own cost; use the values in {settings.out / TUNED_FILE} (agent.<field>=... "
                        "overrides or agent keywords) instead")
    env = make_env(env_config)
    try:
        name = env_name(env)
    finally:
        env.close()
    if name not in TASK_DEFAULTS:
        raise TuneError(f"write=true: env {env_config.get('id')!r} has no defaults module in soppi_gym/envs/defaults "
                        f"(shipped tasks: {sorted(TASK_DEFAULTS)}); writing into the package is refused: use the "
                        f"values in {settings.out / TUNED_FILE} (agent.<field>=... overrides or agent keywords)")
    module = sys.modules[TASK_DEFAULTS[name].__module__]
    path = settings.write_to or Path(module.__file__)
    read_block(path.read_text(encoding="utf-8"), path)  # it has a well-formed generated block
    return path


def _summary(settings: _Settings, study: Mapping[str, Any], study_hash: str, trials: list[dict[str, Any]],
             best: Mapping[str, Any] | None, target: Path | None) -> dict[str, Any]:
    finished = [t for t in trials if t["state"] in ("complete", "failed")]
    values = {k.partition(".")[2]: _round(v) for k, v in {**(best or {}).get("fixed", {}),
                                                          **(best or {}).get("params", {})}.items()}
    agent_class = AGENTS[settings.planner].__name__
    keywords = ", ".join(f"{k}={v!r}" for k, v in values.items())
    return {
        "schema": _SCHEMA,
        "version": _VERSION,
        "complete": len(finished) >= settings.budget,
        "agent": settings.agent_choice,
        "planner": settings.planner,
        "env": settings.env_name,
        "env_id": study["env"].get("id"),
        "objective": settings.objective,
        "direction": settings.direction,
        "budget": {"trials": settings.budget, "requested_trials": settings.requested_budget,
                   "finished_trials": len(finished), "seeds": settings.seeds,
                   "episode_steps": settings.episode_steps, "episodes": settings.budget * len(settings.seeds),
                   "sampler": settings.sampler, "sampler_seed": settings.sampler_seed},
        "fairness": (f"{settings.budget} trials x seeds {settings.seeds} x "
                     f"{settings.episode_steps or 'full'} steps, objective {settings.objective} "
                     f"({settings.direction}): compare this planner only with planners tuned on the same budget"),
        "space": _space_record(settings.space),
        "best": None if best is None else {"trial": best["number"], "value": best["value"],
                                           "per_seed": best["per_seed"], "params": best["params"]},
        "values": values,
        "overrides": " ".join(f"agent.{k}={v!r}" if isinstance(v, str) else f"agent.{k}={json.dumps(v)}"
                              for k, v in values.items()),
        "keywords": f"{agent_class}(env, {keywords})",
        "defaults_module": None if target is None else str(target),
        "written": None,
        "command": settings.command,
        "study": study,
        "study_hash": study_hash,
        "code": code_version(),
        "trials": [{k: t.get(k) for k in ("number", "state", "params", "value", "per_seed", "error", "seconds")}
                   for t in trials],
    }


def tune(cfg: DictConfig | Mapping[str, Any], *, agent_choice: str | None = None,
         command: str | None = None) -> dict[str, Any]:
    """Run (or resume) a tuning from its config (``soppi_gym/hydra_configs/tune.yaml`` composed with the
    ``agent`` and ``env`` groups) and return what ``tuned.json`` holds.

    Args:
        cfg: the config (an OmegaConf config or a mapping; interpolations such as ``agent.seed: ${seed}`` are
            resolved per tuning seed).
        agent_choice: the agent config's name (``svg_mppi_autograd``; default: ``agent.name``), for the folder
            and the records.
        command: the command line recorded with the results (default: a reconstruction from the choices).

    Raises:
        TuneError: bad settings (seeds among the evaluation seeds, an empty or unknown search space, an
            objective the env has no metric of, ``write=true`` for an env without a defaults module or with
            ``env.cost``, an ``out`` folder holding another tuning).
    """
    if optuna is None:
        raise TuneError("python -m soppi_gym.tune needs Optuna: pip install hydra-optuna-sweeper (a dependency of "
                        "soppi-gym)")
    if not OmegaConf.is_config(cfg):
        cfg = OmegaConf.create(dict(cfg))
    if AGENT_OPTIONS in cfg:  # agents.<name>.<key>: the tuned agent's own settings
        cfg = merge_agent_options(cfg)
    settings = _settings(cfg, agent_choice, command)
    study_identity = _study_identity(cfg, settings)
    study_hash = identity_hash(study_identity)
    target = _write_target(settings, study_identity["env"]) if settings.write else None
    records = _load_trials(settings.out, study_identity, study_hash)
    distributions = {p.name: p.distribution for p in settings.space.values() if not p.fixed}
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        study = optuna.create_study(direction=settings.direction, sampler=_sampler(settings, 0))
        trials: list[dict[str, Any]] = []
        done = sum(1 for n in range(settings.budget) if records.get(n, {}).get("state") in ("complete", "failed"))
        bar = tqdm(total=settings.budget, initial=done, desc=f"tune {settings.agent_choice} {settings.env_name}",
                   unit="trial", disable=not settings.progress)
        try:
            for number in range(settings.budget):
                record = records.get(number)
                if record is not None and record.get("state") in ("complete", "failed"):
                    _replay(study, record, distributions)
                    trials.append(record)
                    continue
                study.sampler = _sampler(settings, number)
                if record is not None and isinstance(record.get("params"), dict):
                    study.enqueue_trial(dict(record["params"]))  # an interrupted trial: the same values again
                elif settings.sampler == "grid":
                    study.enqueue_trial(_grid_point(settings, number))
                trial = study.ask(fixed_distributions=dict(distributions))
                params = dict(trial.params)
                try:
                    record = _run_trial(cfg, settings, number, params, study_identity, study_hash)
                except _ObjectiveMissingError:
                    raise
                except Exception as error:
                    if not any(t["state"] == "complete" for t in trials):
                        raise  # no trial has worked yet: a setting error, not these values' failure
                    log.warning("trial %d (%s) failed: %s", number, params, error)
                    record = {"schema": _SCHEMA, "version": _VERSION, "number": number, "state": "failed",
                              "params": params, "fixed": {p.name: p.spec for p in settings.space.values() if p.fixed},
                              "error": f"{type(error).__name__}: {error}", "study_hash": study_hash,
                              "study": study_identity}
                    write_json_atomic(_trial_path(settings.out, number), record)
                    study.tell(trial, state=optuna.trial.TrialState.FAIL)
                else:
                    study.tell(trial, record["value"])
                trials.append(record)
                best = _best(trials, settings.direction)
                bar.set_postfix({settings.objective: f"{best['value']:.4g}"} if best else {})
                bar.update(1)
                log.info("trial %d: %s -> %s", number, params, record.get("value"))
                write_json_atomic(settings.out / TUNED_FILE,
                                  _summary(settings, study_identity, study_hash, trials, best, target))
        finally:
            bar.close()
    best = _best(trials, settings.direction)
    summary = _summary(settings, study_identity, study_hash, trials, best, target)
    if best is None:
        raise TuneError(f"no trial of {settings.out} completed (every one failed: see {settings.out / 'trials'})")
    if target is not None:
        summary["written"] = _write(settings, summary, best, target)
    write_json_atomic(settings.out / TUNED_FILE, summary)
    _report(settings, summary)
    return summary


def _write(settings: _Settings, summary: Mapping[str, Any], best: Mapping[str, Any], target: Path) -> dict[str, Any]:
    # the best values into the task module's generated block, with the budget; warns on unequal budgets
    given = dict(best.get("planner_config") or {})
    key = tuned_keys(AGENTS[settings.planner].config_class, given)[0]
    budget = summary["budget"]
    metadata = {"trials": budget["trials"], "seeds": budget["seeds"], "episode_steps": budget["episode_steps"],
                "objective": settings.objective, "direction": settings.direction, "best": _round(best["value"]),
                "space": summary["space"], "sampler": f"{settings.sampler} (seed {settings.sampler_seed})",
                "env": summary["env_id"], "command": settings.command,
                "soppi_gym": summary["code"]["soppi_gym"], "git": summary["code"].get("git")}
    _, tuning = read_block(target.read_text(encoding="utf-8"), target)
    same = ("trials", "seeds", "episode_steps", "objective")
    unequal = sorted(k for k, v in tuning.items() if k != key and any(v.get(f) != metadata[f] for f in same))
    if unequal:
        log.warning("%s: %s were tuned on another budget (trials, seeds, episode steps or objective) than %s; "
                    "a comparison of them is not on an equal budget", target, unequal, key)
    write_block(target, key, summary["values"], metadata)
    return {"path": str(target), "key": key, "unequal_budgets": unequal}


def _report(settings: _Settings, summary: Mapping[str, Any]) -> None:
    best = summary["best"]
    budget = summary["budget"]
    lines = [
        f"best of {budget['finished_trials']} trials: {settings.objective} = {best['value']:.6g} "
        f"(trial {best['trial']})",
        f"budget: {summary['fairness']}",
        f"Hydra overrides: {summary['overrides']}",
        f"Python keywords: {summary['keywords']}",
        f"wrote {settings.out / TUNED_FILE}",
    ]
    if summary["written"]:
        lines.append(f"wrote {summary['written']['path']} (TUNED[{summary['written']['key']!r}])")
    print("\n".join(lines))


@hydra.main(version_base="1.3", config_path="hydra_configs", config_name="tune")
def _job(cfg: DictConfig) -> float:
    hydra_config = HydraConfig.get()
    overrides = list(hydra_config.overrides.task)
    command = "python -m soppi_gym.tune " + " ".join(shlex.quote(o) for o in overrides)
    agent_overrides = [o for o in overrides if o.startswith(("agent.", "+agent."))]
    if agent_overrides and cfg.get("write"):
        log.warning("tuning with %s: the written values were found under these settings (recorded with them)",
                    agent_overrides)
    summary = tune(cfg, agent_choice=hydra_config.runtime.choices.get("agent"), command=command.strip())
    return float(summary["best"]["value"])


def main() -> Any:
    """The entry point: Hydra's command line (``python -m soppi_gym.tune --help``); an unknown key, config-group
    choice (``env=`` also takes a registered Gymnasium id) or agent name exits with status 2 and one line naming
    the closest valid names."""
    try:
        check_command_line(sys.argv[1:], config_name="tune")
    except OverrideError as error:
        print(f"soppi-gym-tune: error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    return _job()


if __name__ == "__main__":
    main()
