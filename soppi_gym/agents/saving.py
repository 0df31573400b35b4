"""The file of a saved planning agent (:meth:`MPCAgent.save <soppi_gym.agents.base.MPCAgent.save>` and
:meth:`MPCAgent.load <soppi_gym.agents.base.MPCAgent.load>`): one ``.zip``, pickle-free.

- ``agent.json`` (plain JSON): the format and its version, the agent, planner and config classes, every field
  of the planner's config as resolved (the task's tuned values and the action bounds included; non-finite
  numbers as ``{"float": "inf"}``), the task's identity (the env id and its JSON-able constructor arguments, the
  observation and action spaces, the model's and cost's qualified names and whether the user gave them, the
  gradient model, the reference setting, ``nthread``) and, optionally, the description of the plan states.
- ``plan_states.pt`` (only with ``include_plan_states=True``): a ``torch.save`` of a flat dict of tensors (each
  plan's nominal, carried tensors and generator state), read with ``torch.load(weights_only=True)``.

Reading runs no code from the file: the JSON names classes only to be compared with the loading class, the
tensors go through ``weights_only`` unpickling (a pickle opcode payload is refused), the archive's declared
sizes are bounded before anything is unpacked, and every plan state is checked by
:func:`~soppi_gym.core.planner.check_plan_state` before the agent uses it. The file is written to a temporary
name in the same folder and renamed, so a crash never leaves half a file under the final name.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import numbers
import os
import zipfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import Tensor

from soppi_gym.agents.sb3_json import decode_space, encode_space
from soppi_gym.core import Planner, PlannerConfig, PlanState, check_plan_state
from soppi_gym.core.files import write_atomically
from soppi_gym.costs.callable import CallableCost

__all__ = [
    "AGENT_FORMAT",
    "DESCRIPTION_FILE",
    "FORMAT_VERSION",
    "PLAN_STATES_FILE",
    "SavedAgent",
    "SavedAgentError",
    "agent_path",
    "decode_config",
    "decode_plan_states",
    "decode_space_or_none",
    "describe_task",
    "encode_config",
    "encode_plan_states",
    "env_id",
    "identity_problems",
    "qualified_name",
    "read_agent_file",
    "write_agent_file",
]

AGENT_FORMAT = "soppi_gym.agent"
"""The ``format`` field of ``agent.json``."""

FORMAT_VERSION = 1
"""The ``format_version`` this code writes and the newest it reads."""

DESCRIPTION_FILE = "agent.json"
"""The archive entry describing the agent (plain JSON)."""

PLAN_STATES_FILE = "plan_states.pt"
"""The archive entry holding the plan states' tensors (``torch.load(weights_only=True)``)."""

_MAX_JSON_BYTES = 16 << 20
_MAX_EXPANSION = 4  # the archive is stored uncompressed: its entries cannot declare much more than its size
_NONE = type(None)
_TASK_FIELDS: dict[str, tuple[type, ...]] = {
    "env_id": (str, _NONE), "env_kwargs": (dict, _NONE), "observation_space": (dict, _NONE),
    "action_space": (dict, _NONE), "model": (dict,), "cost": (dict,), "gradient_model": (str, dict, _NONE),
    "gradient_weights": (str, _NONE), "resolved_gradient_model": (str, _NONE), "reference": (str, dict),
    "reference_weight": (int, float, _NONE), "nthread": (int, _NONE), "planner_kwargs": (dict,),
}
"""The fields of a saved task identity and their JSON types (checked on reading)."""
_IGNORED_ENV_KWARGS = frozenset({"render_mode", "num_envs", "vectorization_mode", "wrappers", "vector_kwargs",
                                 "env_spec_kwargs"})


class SavedAgentError(ValueError):
    """A saved agent file that is missing, damaged, of a newer format, of another planner, or that does not fit
    the env (or model, cost) it is loaded with. The message names the file and what is wrong."""


@dataclass(frozen=True)
class SavedAgent:
    """What :func:`read_agent_file` read: the file, its JSON description and its plan-state tensors (None when
    the agent was saved without plan states)."""

    path: Path
    description: dict[str, Any]
    tensors: dict[str, Tensor] | None


# -- names and identities ---------------------------------------------------------------------------------------
def qualified_name(obj: Any) -> str | None:
    """``module.QualifiedName`` of ``obj``'s class, or of ``obj`` itself for a function or class; for a cost made
    from functions (:class:`~soppi_gym.costs.callable.CallableCost`) the running (and terminal) function's. None
    for None."""
    if obj is None:
        return None
    if isinstance(obj, CallableCost):
        names = [qualified_name(obj.running_function)]
        if obj.terminal_function is not None:
            names.append(qualified_name(obj.terminal_function))
        return " + ".join(str(name) for name in names)
    target = obj if isinstance(obj, type) or (callable(obj) and hasattr(obj, "__qualname__")) else type(obj)
    module = getattr(target, "__module__", None)
    name = getattr(target, "__qualname__", type(target).__name__)
    return f"{module}.{name}" if module else name


def env_id(env: Any) -> str | None:
    """The registered id of ``env`` (``"InvertedPendulum-v5"``), of a vector env (``gym.make_vec`` sets its spec)
    or of its first sub-env; None for an env without a spec."""
    spec = _spec(env)
    return None if spec is None else str(spec.id)


def _spec(env: Any) -> Any:
    if env is None:
        return None
    spec = getattr(env, "spec", None) or getattr(getattr(env, "unwrapped", None), "spec", None)
    if spec is None and getattr(env, "envs", None):  # a DummyVecEnv or SyncVectorEnv built by hand
        first = env.envs[0]
        spec = getattr(first, "spec", None) or getattr(getattr(first, "unwrapped", None), "spec", None)
    return spec


def _plain(value: Any, depth: int = 0) -> Any:
    """A JSON form of an env constructor argument: numbers, strings, lists, dicts and plain dataclasses; other
    objects by their qualified name (``{"object": name}``)."""
    if depth > 8:
        return {"object": qualified_name(value)}
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        number = float(value)
        return number if math.isfinite(number) else {"float": repr(number)}
    if isinstance(value, (list, tuple)):
        return [_plain(v, depth + 1) for v in value]
    if isinstance(value, np.ndarray) and value.size <= 4096:
        return _plain(value.tolist(), depth + 1)
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        return {k: _plain(v, depth + 1) for k, v in sorted(value.items())}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {f.name: _plain(getattr(value, f.name), depth + 1) for f in dataclasses.fields(value)}
        return {"dataclass": qualified_name(value), "fields": fields}
    return {"object": qualified_name(value)}


def _env_kwargs(env: Any) -> dict[str, Any] | None:
    spec = _spec(env)
    kwargs = getattr(spec, "kwargs", None)
    if not isinstance(kwargs, dict):
        return None
    return {k: _plain(v) for k, v in sorted(kwargs.items()) if k not in _IGNORED_ENV_KWARGS}


def _space(space: Any) -> dict[str, Any] | None:
    if isinstance(space, spaces.Box):
        return encode_space(space, "observation_space")
    if isinstance(space, spaces.Discrete):
        return encode_space(space, "action_space")
    return None


def decode_space_or_none(data: Any, role: str, where: str) -> spaces.Space | None:
    """The space a saved identity describes (None where it saved none)."""
    if data is None:
        return None
    try:
        return decode_space(data, role, where)
    except ValueError as error:
        raise SavedAgentError(f"{where}: {error}") from error


def describe_task(
    env: Any,
    *,
    model: Any,
    cost: Any,
    model_given: bool,
    cost_given: bool,
    gradient_model: Any,
    gradient_weights: Any,
    resolved_gradient_model: Any,
    reference: Any,
    reference_weight: float | None,
    nthread: int | None,
    planner_kwargs: dict[str, Any],
    observation_space: Any,
    action_space: Any,
) -> dict[str, Any]:
    """The JSON identity of an agent's planning task: what a loaded agent's env, model and cost must match and
    how the agent was built (the arguments :meth:`MPCAgent.load` passes again)."""
    if gradient_model is None or isinstance(gradient_model, str):
        gradient = gradient_model
    else:
        gradient = {"object": qualified_name(gradient_model)}
    if reference is False or (isinstance(reference, str) and reference.lower() in ("none", "false")):
        ref: Any = "none"
    elif reference is None:
        ref = "task"
    elif isinstance(reference, (str, os.PathLike)):
        ref = {"path": os.fspath(reference)}
    else:
        ref = {"object": qualified_name(reference)}
    return {
        "env_id": env_id(env),
        "env_kwargs": _env_kwargs(env),
        "observation_space": _space(observation_space),
        "action_space": _space(action_space),
        "model": {"name": qualified_name(model), "nx": int(model.nx), "nu": int(model.nu), "given": bool(model_given)},
        "cost": {"name": qualified_name(cost), "given": bool(cost_given)},
        "gradient_model": gradient,
        "gradient_weights": None if gradient_weights is None else os.fspath(gradient_weights),
        "resolved_gradient_model": qualified_name(resolved_gradient_model),
        "reference": ref,
        "reference_weight": _plain(reference_weight),
        "nthread": _plain(nthread),
        "planner_kwargs": {k: qualified_name(v) for k, v in sorted((planner_kwargs or {}).items())},
    }


def identity_problems(saved: dict[str, Any], current: dict[str, Any]) -> tuple[list[str], list[str]]:
    """``(errors, warnings)``: how the identity of a loaded agent's task (``current``) differs from the saved one.

    Errors: another env id, observation or action space, or model state/action size; another model or cost class
    where both come from the env. Warnings: another qualified name of a model or cost the user gives (a renamed
    function still loads), other env constructor arguments, another resolved gradient model.
    """
    errors: list[str] = []
    warnings: list[str] = []
    if saved.get("env_id") is not None and current["env_id"] is not None and saved["env_id"] != current["env_id"]:
        errors.append(f"it was saved for the env {saved['env_id']!r}, the env given is {current['env_id']!r}")
    for role in ("observation_space", "action_space"):
        if saved.get(role) is not None and current[role] is not None and saved[role] != current[role]:
            errors.append(f"its {role} is {saved[role]}, the env's is {current[role]}")
    saved_model, model = saved.get("model") or {}, current["model"]
    for size in ("nx", "nu"):
        if saved_model.get(size) is not None and saved_model.get(size) != model[size]:
            errors.append(f"its model has {size}={saved_model.get(size)}, the model now has {size}={model[size]}")
    for part in ("model", "cost"):
        was, now = saved.get(part) or {}, current[part]
        if was.get("name") != now["name"]:
            message = f"its {part} was {was.get('name')!r}, the {part} now is {now['name']!r}"
            (warnings if was.get("given") or now["given"] else errors).append(message)
    if saved.get("env_kwargs") is not None and current["env_kwargs"] is not None:
        keys = sorted(set(saved["env_kwargs"]) | set(current["env_kwargs"]))
        differ = [k for k in keys if saved["env_kwargs"].get(k) != current["env_kwargs"].get(k)]
        if differ:
            pairs = ", ".join(f"{k}: saved {saved['env_kwargs'].get(k)!r}, now {current['env_kwargs'].get(k)!r}"
                              for k in differ)
            warnings.append(f"the env's constructor arguments differ ({pairs})")
    if saved.get("resolved_gradient_model") != current["resolved_gradient_model"]:
        warnings.append(f"its gradient model was {saved.get('resolved_gradient_model')!r}, now it is "
                        f"{current['resolved_gradient_model']!r}")
    return errors, warnings


# -- the config ---------------------------------------------------------------------------------------------------
def _encode_value(value: Any, where: str) -> Any:
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        number = float(value)
        return number if math.isfinite(number) else {"float": repr(number)}
    if isinstance(value, (tuple, list, np.ndarray)):
        return [_encode_value(v, where) for v in value]
    raise ValueError(f"{where} is a {type(value).__name__}, which a saved agent cannot hold (numbers, strings, "
                     "None and tuples of them)")


def _decode_value(value: Any, where: str) -> Any:
    if isinstance(value, list):
        return tuple(_decode_value(v, where) for v in value)
    if isinstance(value, dict):
        if set(value) == {"float"} and value["float"] in ("inf", "-inf", "nan"):
            return float(value["float"])
        raise SavedAgentError(f"{where} must be a number, string, null, list or {{'float': 'inf'}}, got {value!r}")
    return value


def encode_config(config: PlannerConfig) -> dict[str, Any]:
    """Every field of ``config`` as JSON (tuples as lists, non-finite numbers as ``{"float": "inf"}``)."""
    return {f.name: _encode_value(getattr(config, f.name), f"config.{f.name}") for f in dataclasses.fields(config)}


def decode_config(config_class: type[PlannerConfig], data: Any, where: str,
                  overrides: dict[str, Any] | None = None) -> PlannerConfig:
    """The ``config_class`` config of a saved ``config`` object (fields it lacks take their defaults), with
    ``overrides`` (e.g. ``device``) applied, checked by the config itself.

    Raises:
        SavedAgentError: naming ``where`` and the field, for a field the class does not have or a value it refuses.
    """
    if not isinstance(data, dict):
        raise SavedAgentError(f"{where}: config must be a JSON object, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(config_class)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise SavedAgentError(f"{where}: config has field(s) {unknown} that {config_class.__name__} does not have "
                              "(a file of another planner or a newer soppi_gym?)")
    values = {k: _decode_value(v, f"{where}: config.{k}") for k, v in data.items()}
    values.update(overrides or {})
    try:
        return config_class(**values)
    except (TypeError, ValueError) as error:
        raise SavedAgentError(f"{where}: its config is refused by {config_class.__name__}: {error}") from error


# -- plan states ----------------------------------------------------------------------------------------------------
def encode_plan_states(plan_states: list[PlanState]) -> tuple[list[dict[str, Any]], dict[str, Tensor]]:
    """The JSON entries and the tensors of ``plan_states``: per plan ``i`` the tensors ``"i/nominal"``,
    ``"i/generator"`` (its ``get_state()``) and ``"i/carry/<name>"``; the JSON holds ``step``, the planner's name,
    the carried names and the generator's device. The diagnostics of the last step (``last``) are not saved."""
    entries, tensors = [], {}
    for i, plan in enumerate(plan_states):
        tensors[f"{i}/nominal"] = plan.nominal.detach().cpu().clone()
        tensors[f"{i}/generator"] = plan.generator.get_state().clone()
        for name, tensor in plan.carry.items():
            tensors[f"{i}/carry/{name}"] = tensor.detach().cpu().clone()
        entries.append({"step": int(plan.step), "planner": plan.planner, "carry": sorted(plan.carry),
                        "generator_device": str(plan.generator.device)})
    return entries, tensors


def decode_plan_states(entries: Any, tensors: dict[str, Tensor] | None, planner: Planner,
                       where: str) -> list[PlanState]:
    """The plan states the saved ``entries`` and ``tensors`` describe, on ``planner``'s device, each checked by
    :func:`~soppi_gym.core.planner.check_plan_state` (its planner class, shapes, dtype, finite values).

    Raises:
        SavedAgentError: naming ``where`` and the plan state, for a missing tensor or a state that does not fit.
    """
    if not isinstance(entries, list):
        raise SavedAgentError(f"{where}: plan_states must be a list, got {type(entries).__name__}")
    if entries and tensors is None:
        raise SavedAgentError(f"{where}: it describes {len(entries)} plan state(s) but holds no {PLAN_STATES_FILE}")
    states = []
    for i, entry in enumerate(entries):
        label = f"{where}: plan state {i}"
        if not isinstance(entry, dict) or not isinstance(entry.get("carry"), list):
            raise SavedAgentError(f"{label} must be a JSON object with a carry list, got {entry!r}")

        def tensor(key: str, label: str = label) -> Tensor:
            if key not in tensors:
                raise SavedAgentError(f"{label}: {PLAN_STATES_FILE} has no tensor {key!r}")
            return tensors[key]

        state = tensor(f"{i}/generator")
        if state.dtype != torch.uint8 or state.dim() != 1:
            raise SavedAgentError(f"{label}: its generator state must be a 1-d uint8 tensor, got {state.dtype} "
                                  f"{tuple(state.shape)}")
        generator = torch.Generator(device=planner.device)
        try:
            generator.set_state(state)
        except (RuntimeError, TypeError, ValueError) as error:
            raise SavedAgentError(f"{label}: its generator (saved on {entry.get('generator_device')!r}) cannot "
                                  f"continue on {planner.device} ({error}); load with the device it was saved "
                                  "on, or save without plan states") from error
        carry = {str(name): tensor(f"{i}/carry/{name}").to(planner.device) for name in entry["carry"]}
        step = entry.get("step")
        planner_name = entry.get("planner")
        if planner_name is not None and not isinstance(planner_name, str):
            raise SavedAgentError(f"{label}: planner must be a string or null, got {planner_name!r}")
        plan = PlanState(tensor(f"{i}/nominal").to(planner.device), generator, step, None, carry, planner=planner_name)
        try:
            states.append(check_plan_state(plan, planner, f"plan state {i}"))
        except ValueError as error:
            raise SavedAgentError(f"{where}: {error}") from error
    return states


# -- the file ---------------------------------------------------------------------------------------------------
def agent_path(path: str | os.PathLike[str], *, reading: bool) -> Path:
    """The file of ``agent.save(path)`` / ``load(path)``, as Stable-Baselines3 names it: ``path`` with ``.zip``
    appended when it has no suffix (when reading: when ``path`` itself does not exist)."""
    path = Path(path)
    if reading:
        if not path.exists() and path.suffix != ".zip" and path.with_name(path.name + ".zip").exists():
            return path.with_name(path.name + ".zip")
        return path
    return path.with_suffix(".zip") if path.suffix == "" else path


def write_agent_file(path: str | os.PathLike[str], description: dict[str, Any],
                     tensors: dict[str, Tensor] | None) -> Path:
    """Write ``description`` (``agent.json``) and ``tensors`` (``plan_states.pt``, when not None) into the archive
    ``path`` atomically (a temporary file in the same folder, then a rename); returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    description = {**description, "soppi_gym_version": _package_version()}
    payload = (json.dumps(description, indent=1, allow_nan=False) + "\n").encode()
    buffer = io.BytesIO()
    if tensors is not None:
        torch.save(tensors, buffer)

    def write(handle: Any) -> None:
        with zipfile.ZipFile(handle, "w", compression=zipfile.ZIP_STORED) as archive:
            archive.writestr(DESCRIPTION_FILE, payload)
            if tensors is not None:
                archive.writestr(PLAN_STATES_FILE, buffer.getvalue())

    return write_atomically(path, write, binary=True)


def _package_version() -> str | None:
    try:
        return metadata.version("soppi-gym")
    except metadata.PackageNotFoundError:  # (a source tree that is not installed)
        return None


def read_agent_file(path: str | os.PathLike[str]) -> SavedAgent:
    """The description and plan-state tensors of a saved agent; runs no code from the file.

    Raises:
        SavedAgentError: naming the file, when it is missing, not an archive ``agent.save`` wrote, damaged
            (corrupt archive, JSON or tensors, over-large entries), of another format or of a newer format version,
            or when its tensors hold anything but tensors (a pickle payload is refused by ``weights_only``).
    """
    path = agent_path(path, reading=True)
    what = f"saved agent {str(path)!r}"
    if not path.is_file():
        raise SavedAgentError(f"{what} does not exist" + (" (it is a folder)" if path.is_dir() else "")
                              + "; agent.save(path) writes a .zip")
    if not zipfile.is_zipfile(path):
        raise SavedAgentError(f"{what} is not a saved agent: not a zip archive written by agent.save (damaged, or "
                              "another kind of file)")
    size = path.stat().st_size
    try:
        with zipfile.ZipFile(path) as archive:
            infos = {info.filename: info for info in archive.infolist()}
            unpacked = sum(info.file_size for info in infos.values())
            if unpacked > _MAX_EXPANSION * size + (1 << 20):
                raise SavedAgentError(f"{what} unpacks to {unpacked} bytes from {size} on disk: refused (agent.save "
                                      "stores its entries uncompressed)")
            if DESCRIPTION_FILE not in infos:
                raise SavedAgentError(f"{what} has no {DESCRIPTION_FILE}: not a file agent.save wrote")
            if infos[DESCRIPTION_FILE].file_size > _MAX_JSON_BYTES:
                raise SavedAgentError(f"{what}: its {DESCRIPTION_FILE} is over {_MAX_JSON_BYTES} bytes")
            raw = archive.read(DESCRIPTION_FILE)
            weights = archive.read(PLAN_STATES_FILE) if PLAN_STATES_FILE in infos else None
    except (OSError, zipfile.BadZipFile, zipfile.LargeZipFile, EOFError) as error:
        raise SavedAgentError(f"{what} is damaged: {error}") from error
    try:
        description = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as error:
        raise SavedAgentError(f"{what}: its {DESCRIPTION_FILE} is not valid JSON ({error})") from error
    _check_description(description, what)
    tensors = None if weights is None else _read_tensors(weights, what)
    return SavedAgent(path, description, tensors)


def _check_description(description: Any, what: str) -> None:
    if not isinstance(description, dict):
        raise SavedAgentError(f"{what}: its {DESCRIPTION_FILE} must be a JSON object, got {type(description).__name__}")
    if description.get("format") != AGENT_FORMAT:
        raise SavedAgentError(f"{what}: format must be {AGENT_FORMAT!r}, got {description.get('format')!r}")
    version = description.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise SavedAgentError(f"{what}: format_version must be a positive integer, got {version!r}")
    if version > FORMAT_VERSION:
        raise SavedAgentError(f"{what} has format version {version}, written by a newer soppi_gym "
                              f"({description.get('soppi_gym_version')!r}); this one reads up to version "
                              f"{FORMAT_VERSION}: upgrade soppi_gym to load it")
    for key in ("agent_class", "planner_class", "config_class"):
        if not isinstance(description.get(key), str):
            raise SavedAgentError(f"{what}: {key} must be a string, got {description.get(key)!r}")
    for key in ("config", "task"):
        if not isinstance(description.get(key), dict):
            raise SavedAgentError(f"{what}: {key} must be a JSON object, got {description.get(key)!r}")
    seed = description.get("random_seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
        raise SavedAgentError(f"{what}: random_seed must be an integer or null, got {seed!r}")
    if description.get("plan_states") is not None and not isinstance(description["plan_states"], list):
        raise SavedAgentError(f"{what}: plan_states must be a list or null, got {description['plan_states']!r}")
    task = description["task"]
    for key, kinds in _TASK_FIELDS.items():
        value = task.get(key)
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            names = " or ".join("null" if kind is type(None) else kind.__name__ for kind in kinds)
            raise SavedAgentError(f"{what}: task.{key} must be {names}, got {value!r}")
    if isinstance(task["reference"], str) and task["reference"] not in ("task", "none"):
        raise SavedAgentError(f"{what}: task.reference must be 'task', 'none', {{'path': ...}} or {{'object': ...}}, "
                              f"got {task['reference']!r}")
    if task.get("nthread") is not None and task["nthread"] < 1:
        raise SavedAgentError(f"{what}: task.nthread must be a positive integer or null, got {task['nthread']!r}")
    weight = task.get("reference_weight")
    if weight is not None and not (math.isfinite(weight) and weight >= 0):
        raise SavedAgentError(f"{what}: task.reference_weight must be a finite number >= 0 or null, got {weight!r}")
    for part in ("model", "cost"):
        if not isinstance(task[part].get("given"), bool):
            raise SavedAgentError(f"{what}: task.{part}.given must be true or false, got {task[part].get('given')!r}")


def _read_tensors(data: bytes, what: str) -> dict[str, Tensor]:
    try:
        tensors = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as error:  # weights_only refuses any pickle that would build other objects or call code
        raise SavedAgentError(f"{what}: its {PLAN_STATES_FILE} is damaged or holds more than tensors (read with "
                              f"torch.load(weights_only=True), which refuses code): {error}") from error
    if not isinstance(tensors, dict) or not all(isinstance(k, str) and isinstance(v, Tensor)
                                                for k, v in tensors.items()):
        raise SavedAgentError(f"{what}: its {PLAN_STATES_FILE} must hold a dict of named tensors")
    for key, tensor in tensors.items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise SavedAgentError(f"{what}: tensor {key!r} of its {PLAN_STATES_FILE} holds NaN or inf")
    return tensors
