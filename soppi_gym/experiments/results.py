"""Run records (``result.json``): one schema for the writer and every reader, written atomically.

A record is a JSON object checked by :class:`RunRecord`: ``"status": "complete"``, the agent's ``label``, the
``seed``, the resolved ``config`` (its ``agent`` and ``env``), the task's ``metrics`` and, when present, the
per-step ``series``, ``dt``, ``initial_state``, ``first_actions``, ``planner_config``, ``code`` (provenance) and
``compute`` (what the agent cost: :data:`COMPUTE_FIELDS`; records of older runs have none).
The app validates a record before it writes it (:func:`write_result`); the report and the sweep's skip
decision validate it when they read it (:func:`load_result`). A file that fails is not a finished run: the
sweep redoes it and the report skips it, naming the file and the field (:class:`RecordError`).

Metric values are finite numbers (never booleans); a metric in :data:`NEVER_METRICS` may be ``null``,
meaning "it never happened" (a settling time of a run that never settled); a metric in
:data:`NONNEGATIVE_METRICS` (errors, times, counts) must be >= 0.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from soppi_gym.core.files import write_atomically

__all__ = [
    "COMPUTE_FIELDS",
    "NEVER_METRICS",
    "NONNEGATIVE_METRICS",
    "RESULT_FILE",
    "SCHEMA_VERSION",
    "SIGNED_METRICS",
    "RecordError",
    "RunRecord",
    "find_results",
    "load_record",
    "load_result",
    "to_jsonable",
    "write_json_atomic",
    "write_result",
]

RESULT_FILE = "result.json"
"""The name of a run's record in its output folder."""

SCHEMA_VERSION = 1
"""The version of :class:`RunRecord` the app writes (a record without ``schema_version`` is version 1)."""

NEVER_METRICS = frozenset({"ts_x_0.25", "ts_x_0.5", "ts_theta_2", "ts_theta_5", "ts_theta_10", "pushes_to_tolerance",
                           "time_to_goal"})
"""Metrics that may be ``null``: the event never happened in the episode (never settled, never reached the
tolerance). Any other metric that is null or non-finite makes the record incomplete."""

SIGNED_METRICS = frozenset({"return", "distance", "mean_speed", "min_clearance"})
"""Metrics that may be negative (a return, a walker that went backwards)."""

NONNEGATIVE_METRICS = frozenset({
    "mse_x", "mse_theta", *NEVER_METRICS, "ms_per_step", "length", "rms_angle", "max_angle", "rms_slider",
    "walking_time", "fell", "stairs_climbed", "distance_error_mm", "along_error_mm", "lateral_error_mm",
    "angle_error_deg", "overshoot_mm", "min_distance_error_mm", "success", "collided", "path_length",
})
"""Metrics that are errors, times or counts: a negative value is a damaged record. Metrics named in neither
set must still be finite numbers."""

COMPUTE_FIELDS = ("train_env_steps", "train_seconds", "model_steps_per_control_step")
"""The keys of a record's ``compute``: the env steps and seconds of the agent's training (planners: 0 and 0.0; an SB3
policy: from its ``train_result.json``, null when unknown) and the model steps of one control step (planners:
K·H; SB3: 0), each a number >= 0 or null (the steps integers)."""

_SERIES_PER_STEP = ("t", "action", "cost", "planner_ms")  # one entry per env step, like "state"


class RecordError(ValueError):
    """A run record that does not follow the schema: names the file, the field and what was expected."""

    def __init__(self, path: str | Path | None, field: str, problem: str) -> None:
        self.path = None if path is None else str(path)
        self.field = field
        self.problem = problem
        where = f"{self.path}: " if self.path else ""
        super().__init__(f"{where}field {field!r}: {problem}")


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_finite_number(value: Any) -> bool:
    return _is_number(value) and math.isfinite(value)


def _numeric_array(value: Any, path: Any, field: str, ndim: int | None = None) -> tuple[int, ...]:
    """Check ``value`` is a rectangular nested list of finite numbers (or nulls, read as NaN); its shape."""
    if _is_number(value) or value is None:
        if ndim not in (None, 0):
            raise RecordError(path, field, f"expected a {ndim}-d list of numbers, got {type(value).__name__}")
        return ()
    if not isinstance(value, list):
        raise RecordError(path, field, f"expected a list of numbers, got {type(value).__name__}")
    shapes = {_numeric_array(item, path, field, None if ndim is None else ndim - 1) for item in value}
    if len(shapes) > 1:
        raise RecordError(path, field, "ragged: its rows have different lengths")
    shape = (len(value), *(shapes.pop() if shapes else ()))
    if ndim is not None and len(shape) != ndim and value:
        raise RecordError(path, field, f"expected a {ndim}-d list of numbers, got {len(shape)}-d")
    return shape


def _check_metrics(metrics: Any, path: Any) -> dict[str, float | None]:
    if not isinstance(metrics, dict):
        raise RecordError(path, "metrics", f"expected an object of metric values, got {type(metrics).__name__}")
    out: dict[str, float | None] = {}
    for name, value in metrics.items():
        field = f"metrics.{name}"
        if value is None:
            if name not in NEVER_METRICS:
                raise RecordError(path, field, "null (a NaN or missing value); only settling-type metrics "
                                  f"({sorted(NEVER_METRICS)}) may be null")
            out[name] = None
            continue
        if not _is_finite_number(value):
            raise RecordError(path, field, f"expected a finite number, got {value!r}")
        if name in NONNEGATIVE_METRICS and value < 0:
            raise RecordError(path, field, f"expected a number >= 0 (an error, time or count), got {value!r}")
        out[name] = float(value)
    return out


def _check_first_actions(value: Any, path: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise RecordError(path, "first_actions", f"expected an object step -> {{actions, weights}}, got "
                          f"{type(value).__name__}")
    for step, entry in value.items():
        field = f"first_actions.{step}"
        if not str(step).isdigit():
            raise RecordError(path, field, "expected an env step index as the key")
        if not isinstance(entry, dict) or set(entry) != {"actions", "weights"}:
            raise RecordError(path, field, "expected an object with exactly 'actions' and 'weights'")
        actions = _numeric_array(entry["actions"], path, f"{field}.actions")
        weights = _numeric_array(entry["weights"], path, f"{field}.weights", ndim=1)
        if not actions or actions[0] != (weights[0] if weights else 0):
            raise RecordError(path, field, f"actions ({actions}) and weights ({weights}) differ in length")
        if any(w is None or not math.isfinite(w) or w < 0 for w in entry["weights"]):
            raise RecordError(path, f"{field}.weights", "expected finite weights >= 0")
    return value


def _check_compute(value: Any, path: Any) -> dict[str, Any] | None:
    if value is None:
        return None
    if not isinstance(value, dict) or set(value) != set(COMPUTE_FIELDS):
        raise RecordError(path, "compute", f"expected an object with exactly {list(COMPUTE_FIELDS)}, got {value!r}")
    for name, entry in value.items():
        if entry is None:
            continue
        integer = name != "train_seconds"
        if (not _is_finite_number(entry) or entry < 0
                or (integer and not isinstance(entry, int))):
            kind = "an integer" if integer else "a finite number"
            raise RecordError(path, f"compute.{name}", f"expected {kind} >= 0 or null, got {entry!r}")
    return value


def _check_series(series: Any, path: Any) -> dict[str, Any]:
    if not isinstance(series, dict):
        raise RecordError(path, "series", f"expected an object of per-step lists, got {type(series).__name__}")
    lengths = {}
    for name, values in series.items():
        shape = _numeric_array(values, path, f"series.{name}")
        if not shape:
            raise RecordError(path, f"series.{name}", "expected a list (one entry per env step)")
        lengths[name] = shape[0]
    if "state" in series and series["state"] and len(_numeric_array(series["state"], path, "series.state")) != 2:
        raise RecordError(path, "series.state", "expected one state vector per env step (a 2-d list)")
    per_step = {n: lengths[n] for n in ("state", *_SERIES_PER_STEP) if n in lengths}
    if len(set(per_step.values())) > 1:
        raise RecordError(path, "series", f"the per-step series differ in length: {per_step}")
    return series


@dataclasses.dataclass(frozen=True)
class RunRecord:
    """One run's record as the app writes it and every reader checks it (see the module docstring)."""

    label: str
    """The row name in reports (``agent.label``, or e.g. ``"MPPI H=80, K=500, update=noise"``)."""
    agent: str
    """The agent's registry name (``mppi``, ``soppi``, ``stein_mpc``, ``svg_mppi``, ``sb3``)."""
    seed: int
    """The seed of the env reset and the agent's generator."""
    config: dict[str, Any]
    """The resolved app config (its ``agent`` and ``env`` objects are required)."""
    metrics: dict[str, float | None]
    """The task's metrics and ``ms_per_step``."""
    env: str | None = None
    """The env config's name (``cartpole_swingup``, ...)."""
    dt: float | None = None
    """Seconds per env step."""
    series: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Per-step lists: ``t``, ``state`` (one vector per step), ``action``, ``cost``, ``planner_ms``, ..."""
    initial_state: list[Any] | None = None
    """The state before the first step."""
    first_actions: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Step -> the candidate first actions and their weights (heaviest first)."""
    planner_config: dict[str, Any] | None = None
    """Every hyperparameter as the planner used it (the config's nulls resolved); None for SB3 policies."""
    code: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Provenance: the installed distribution's version and, in a git checkout of this project, the commit."""
    identity: dict[str, Any] | None = None
    """What decides the result (see :func:`soppi_gym.experiments.app.run_identity`); None in older records."""
    identity_hash: str | None = None
    """A short hash of ``identity``."""
    wall_seconds: float | None = None
    """Wall-clock seconds of the episode."""
    compute: dict[str, Any] | None = None
    """What the agent cost (:data:`COMPUTE_FIELDS`); None in records of older runs."""
    status: str = "complete"
    """Always ``"complete"``: a run writes its record only when it finished."""
    schema_version: int = SCHEMA_VERSION
    """The schema's version."""

    @classmethod
    def from_dict(cls, data: Any, path: str | Path | None = None) -> RunRecord:
        """Check ``data`` against the schema; raises :class:`RecordError` naming ``path`` and the field."""
        if not isinstance(data, dict):
            raise RecordError(path, "(record)", f"expected a JSON object, got {type(data).__name__}")
        if data.get("status") != "complete":
            raise RecordError(path, "status", f"expected 'complete', got {data.get('status')!r} (not a finished run)")
        if data.get("schema_version", 1) != SCHEMA_VERSION:
            raise RecordError(path, "schema_version", f"expected {SCHEMA_VERSION}, got {data.get('schema_version')!r}")
        known = {f.name for f in dataclasses.fields(cls)}
        for name in ("label", "seed", "config", "metrics"):
            if name not in data:
                raise RecordError(path, name, "missing")
        label = data["label"]
        if not isinstance(label, str) or not label.strip():
            raise RecordError(path, "label", f"expected a non-empty string, got {label!r}")
        seed = data["seed"]
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise RecordError(path, "seed", f"expected an integer, got {seed!r}")
        config = data["config"]
        if not isinstance(config, dict):
            raise RecordError(path, "config", f"expected an object, got {type(config).__name__}")
        agent_config = config.get("agent")
        if not isinstance(agent_config, dict) or not isinstance(agent_config.get("name"), str):
            raise RecordError(path, "config.agent", "expected an object with the agent's 'name'")
        if not isinstance(config.get("env"), dict):
            raise RecordError(path, "config.env", "expected an object (the env config)")
        steps = config.get("episode_steps")
        if steps is not None and (not isinstance(steps, int) or isinstance(steps, bool) or steps <= 0):
            raise RecordError(path, "config.episode_steps", f"expected a positive integer or null, got {steps!r}")
        agent = data.get("agent", agent_config["name"])
        if agent != agent_config["name"]:
            raise RecordError(path, "agent", f"{agent!r} differs from config.agent.name {agent_config['name']!r}")
        metrics = _check_metrics(data["metrics"], path)
        dt = data.get("dt")
        if dt is not None and (not _is_finite_number(dt) or dt <= 0):
            raise RecordError(path, "dt", f"expected a finite number > 0, got {dt!r}")
        series = _check_series(data.get("series", {}), path)
        initial_state = data.get("initial_state")
        if initial_state is not None:
            _numeric_array(initial_state, path, "initial_state", ndim=1)
            state = series.get("state")
            if state and len(initial_state) != len(state[0]):
                raise RecordError(path, "initial_state", "its length differs from the states' in series.state")
        first_actions = _check_first_actions(data.get("first_actions", {}), path)
        for name in ("planner_config", "identity"):
            if data.get(name) is not None and not isinstance(data[name], dict):
                raise RecordError(path, name, f"expected an object or null, got {type(data[name]).__name__}")
        code = data.get("code", {})
        if not isinstance(code, dict):
            raise RecordError(path, "code", f"expected an object, got {type(code).__name__}")
        for name in ("env", "identity_hash"):
            if data.get(name) is not None and not isinstance(data[name], str):
                raise RecordError(path, name, f"expected a string or null, got {data[name]!r}")
        wall = data.get("wall_seconds")
        if wall is not None and (not _is_finite_number(wall) or wall < 0):
            raise RecordError(path, "wall_seconds", f"expected a finite number >= 0, got {wall!r}")
        compute = _check_compute(data.get("compute"), path)
        unknown = sorted(set(data) - known)
        if unknown:
            raise RecordError(path, unknown[0], f"not a field of the run record (fields: {sorted(known)})")
        return cls(label=label, agent=agent, seed=seed, config=config, metrics=metrics, env=data.get("env"),
                   dt=None if dt is None else float(dt), series=series, initial_state=initial_state,
                   first_actions=first_actions, planner_config=data.get("planner_config"), code=code,
                   identity=data.get("identity"), identity_hash=data.get("identity_hash"),
                   wall_seconds=None if wall is None else float(wall), compute=compute)

    def as_dict(self) -> dict[str, Any]:
        """The record as a plain dict (what ``result.json`` holds)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def to_jsonable(value: Any) -> Any:
    """Numpy arrays and scalars, tuples and non-finite floats turned into plain JSON values
    (NaN and ±inf become None)."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars, 0-d tensors
        return to_jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json_atomic(path: str | Path, record: Any) -> Path:
    """Write ``record`` as JSON to ``path`` through a temporary file in the same folder and a rename
    (:func:`~soppi_gym.core.files.write_atomically`), so a reader (or a killed sweep) never sees a half-written
    file; readable as the umask allows."""
    return write_atomically(path, lambda handle: json.dump(to_jsonable(record), handle, allow_nan=False))


def write_result(path: str | Path, record: Mapping[str, Any]) -> Path:
    """Check ``record`` against :class:`RunRecord` (as JSON will store it) and write it atomically; raises
    :class:`RecordError` (and writes nothing) when it would not read back as a complete record."""
    plain = to_jsonable(dict(record))
    RunRecord.from_dict(plain, path)
    return write_json_atomic(path, plain)


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not JSON (a non-finite number)")


def load_record(path: str | Path) -> RunRecord:
    """The checked record in ``path``; raises :class:`RecordError` (a ``ValueError``) naming the file and the
    field when it is unreadable, not complete or does not follow the schema."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(), parse_constant=_reject_constant)
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise RecordError(path, "(file)", f"unreadable ({error})") from error
    return RunRecord.from_dict(data, path)


def load_result(path: str | Path) -> dict[str, Any]:
    """:func:`load_record` as a plain dict (what the report and the figures read)."""
    return load_record(path).as_dict()


def find_results(root: str | Path) -> Iterator[Path]:
    """Every ``result.json`` under ``root``, in sorted order."""
    yield from sorted(Path(root).rglob(RESULT_FILE))
