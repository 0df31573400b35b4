"""The files of a saved Stable-Baselines3 policy: the pickle-free export and the guarded reading of SB3's own.

- **The pickle-free export** (what this package ships and what ``train_sb3`` / ``train_reference`` write into
  their run folder): a folder holding ``policy.json`` (algorithm, SB3 policy class, observation and action
  spaces, the policy's constructor arguments as plain JSON), ``policy.pt`` (the policy's ``state_dict``, read
  with ``torch.load(weights_only=True)``) and optionally ``vecnormalize.npz`` (the observation statistics,
  read with ``np.load(allow_pickle=False)``). Loading it runs no code from the files: the policy class and
  activation come from allow-lists (:data:`POLICY_CLASSES`, :data:`ACTIVATIONS`), the declared layer sizes
  are checked against the tensors before the policy is built, and non-finite weights are refused.
- **SB3's own files** (``model.zip`` from ``model.save``, ``*_vecnormalize.pkl`` from ``VecNormalize.save``).
  SB3 unpickles parts of both while loading, so a crafted file runs code: :class:`~soppi_gym.agents.sb3.SB3Agent`
  loads them only with ``trust_pickle=True`` (:func:`untrusted_file_error` says why and how).
"""

from __future__ import annotations

import itertools
import json
import math
import pickle
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3
import torch
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.dqn.policies import DQNPolicy
from stable_baselines3.sac.policies import SACPolicy
from stable_baselines3.td3.policies import TD3Policy
from torch import nn

from soppi_gym.models.learned import WeightsError, check_declared_shapes, check_state_dict, read_weights_file

__all__ = [
    "ACTIVATIONS",
    "POLICY_CLASSES",
    "POLICY_FILE",
    "SAFE_FORMAT",
    "SB3_ALGORITHMS",
    "STATISTICS_FILE",
    "WEIGHTS_FILE",
    "UntrustedFileError",
    "algorithm_class",
    "algorithm_from_zip",
    "export_safe",
    "is_safe_export",
    "load_pickled_statistics",
    "load_safe_policy",
    "load_statistics",
    "untrusted_file_error",
    "vecnormalize_path",
]

SB3_ALGORITHMS = ("a2c", "ddpg", "dqn", "ppo", "sac", "td3")
"""The SB3 algorithms :meth:`SB3Agent.load` knows by name."""

SAFE_FORMAT = "soppi_gym.sb3_policy/1"
"""The ``format`` field of ``policy.json``."""

POLICY_FILE = "policy.json"
"""The export's description of the policy (plain JSON)."""

WEIGHTS_FILE = "policy.pt"
"""The export's policy ``state_dict`` (``torch.load(weights_only=True)``)."""

STATISTICS_FILE = "vecnormalize.npz"
"""The export's ``VecNormalize`` observation statistics (``np.load(allow_pickle=False)``)."""

ACTIVATIONS: dict[str, type[nn.Module]] = {
    cls.__name__: cls
    for cls in (nn.Tanh, nn.ReLU, nn.ELU, nn.LeakyReLU, nn.GELU, nn.SiLU, nn.Sigmoid, nn.Softplus, nn.Mish, nn.SELU,
                nn.Identity)
}
"""The activation functions an export may name (``policy_kwargs.activation_fn``)."""

POLICY_CLASSES: dict[str, type[BasePolicy]] = {
    "ActorCriticPolicy": ActorCriticPolicy, "SACPolicy": SACPolicy, "TD3Policy": TD3Policy, "DQNPolicy": DQNPolicy,
}
"""The SB3 policy classes (each algorithm's ``MlpPolicy``) an export may name."""

_ALGORITHM_CLASSES: dict[str, type[BaseAlgorithm]] = {
    "a2c": stable_baselines3.A2C, "ddpg": stable_baselines3.DDPG, "dqn": stable_baselines3.DQN,
    "ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC, "td3": stable_baselines3.TD3,
}
_ALGORITHM_POLICY = {"a2c": "ActorCriticPolicy", "ppo": "ActorCriticPolicy", "sac": "SACPolicy",
                     "td3": "TD3Policy", "ddpg": "TD3Policy", "dqn": "DQNPolicy"}
_BOOL, _OPTIONAL_BOOL, _FLOAT, _INT, _NET_ARCH, _ACTIVATION = "bool", "bool or null", "number", "int", "net_arch", "act"
_POLICY_KWARGS = {  # each class's constructor arguments an export may set, and their kinds
    "ActorCriticPolicy": {"net_arch": _NET_ARCH, "activation_fn": _ACTIVATION, "ortho_init": _BOOL, "use_sde": _BOOL,
                          "log_std_init": _FLOAT, "full_std": _OPTIONAL_BOOL, "use_expln": _OPTIONAL_BOOL,
                          "squash_output": _OPTIONAL_BOOL, "share_features_extractor": _BOOL,
                          "normalize_images": _BOOL},
    "SACPolicy": {"net_arch": _NET_ARCH, "activation_fn": _ACTIVATION, "use_sde": _BOOL, "log_std_init": _FLOAT,
                  "use_expln": _BOOL, "clip_mean": _FLOAT, "n_critics": _INT, "share_features_extractor": _BOOL,
                  "normalize_images": _BOOL},
    "TD3Policy": {"net_arch": _NET_ARCH, "activation_fn": _ACTIVATION, "n_critics": _INT,
                  "share_features_extractor": _BOOL, "normalize_images": _BOOL},
    "DQNPolicy": {"net_arch": _NET_ARCH, "activation_fn": _ACTIVATION, "normalize_images": _BOOL},
}
_NET_ARCH_KEYS = {"ActorCriticPolicy": ("pi", "vf"), "SACPolicy": ("pi", "qf"), "TD3Policy": ("pi", "qf"),
                  "DQNPolicy": ()}
_DEFAULT_NET_ARCH = {"ActorCriticPolicy": [64, 64], "SACPolicy": [256, 256], "TD3Policy": [400, 300],
                     "DQNPolicy": [64, 64]}
_MAX_WIDTH, _MAX_LAYERS, _MAX_CRITICS, _MAX_SPACE_SIZE = 1 << 16, 64, 16, 1 << 20
_MAX_JSON_BYTES, _MAX_STATISTICS_BYTES = 64 << 20, 64 << 20
_FLOAT_DTYPES = ("float16", "float32", "float64")
_BOX_DTYPES = (*_FLOAT_DTYPES, "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32")


class UntrustedFileError(ValueError):
    """A pickled file (an SB3 ``.zip`` or ``.pkl``) was given without ``trust_pickle=True``."""


def vecnormalize_path(model_path: str | Path) -> Path:
    """Where :mod:`soppi_gym.train_sb3` saves SB3's statistics of ``model.zip``: ``model_vecnormalize.pkl``."""
    model_path = Path(model_path)
    stem = model_path.name[:-4] if model_path.name.endswith(".zip") else model_path.name
    return model_path.with_name(f"{stem}_vecnormalize.pkl")


def is_safe_export(path: str | Path) -> bool:
    """Whether ``path`` is a pickle-free export: a folder with ``policy.json``, or that ``policy.json`` itself."""
    path = Path(path)
    return (path.is_dir() and (path / POLICY_FILE).is_file()) or (path.name == POLICY_FILE and path.is_file())


def untrusted_file_error(what: str, path: Path) -> UntrustedFileError:
    """The error for a pickled file given without ``trust_pickle=True``: why it is refused, and how to go on."""
    return UntrustedFileError(
        f"{what} {str(path)!r} is a pickled Stable-Baselines3 file: loading it unpickles Python objects, and a "
        "crafted file runs code on this machine. If you made it yourself or trust where it came from, pass "
        "trust_pickle=True (on the command line: agent.trust_pickle=true, or trust_pickle=true for "
        "train_dynamics); or convert it once into the pickle-free format and load that folder instead: "
        f"python -m soppi_gym.convert_sb3 {path} OUT_DIR"
    )


def algorithm_class(name: str) -> type[BaseAlgorithm]:
    """The SB3 algorithm class of a name in :data:`SB3_ALGORITHMS` (``"ppo"`` -> ``PPO``)."""
    key = name.lower() if isinstance(name, str) else name
    if key not in SB3_ALGORITHMS:
        raise ValueError(f"algo must be one of {list(SB3_ALGORITHMS)}, got {name!r}")
    return _ALGORITHM_CLASSES[key]


def algorithm_from_zip(path: Path) -> str:
    """The algorithm of an SB3 zip from the keys of its ``data`` JSON. Only the JSON is parsed: its
    ``":serialized:"`` values (base64 cloudpickle) are never decoded."""
    try:
        with zipfile.ZipFile(path) as archive:
            if archive.getinfo("data").file_size > _MAX_JSON_BYTES:
                raise ValueError(f"its data entry is over {_MAX_JSON_BYTES} bytes")
            data = json.loads(archive.read("data").decode())
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as error:
        raise ValueError(f"path {str(path)!r} is not a Stable-Baselines3 model zip ({error})") from error
    if not isinstance(data, dict):
        raise ValueError(f"path {str(path)!r} is not a Stable-Baselines3 model zip (its data is not a JSON object)")
    markers = (("clip_range", "ppo"), ("exploration_rate", "dqn"), ("target_entropy", "sac"),
               ("policy_delay", "td3"), ("gae_lambda", "a2c"))
    for key, name in markers:
        if key in data:
            return name
    raise ValueError(f"cannot tell the algorithm of {str(path)!r}; pass algo= (one of {list(SB3_ALGORITHMS)})")


# -- JSON encoding of spaces and policy arguments -------------------------------------------------------------
def _encode_numbers(values: np.ndarray) -> list[Any]:
    """A float array as nested lists, infinities as the strings "inf" / "-inf" (strict JSON has none)."""
    return [_encode_numbers(v) for v in values] if values.ndim else (
        float(values) if math.isfinite(float(values)) else ("inf" if values > 0 else "-inf"))


def _encode_space(space: Any, role: str) -> dict[str, Any]:
    if isinstance(space, spaces.Box):
        return {"type": "Box", "shape": list(space.shape), "dtype": str(space.dtype),
                "low": _encode_numbers(space.low.astype(np.float64)),
                "high": _encode_numbers(space.high.astype(np.float64))}
    if isinstance(space, spaces.Discrete) and role == "action_space":
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    raise ValueError(f"the pickle-free export supports a Box observation space and a Box or Discrete action space; "
                     f"the policy's {role} is {space!r}")


def _decode_bound(values: Any, shape: tuple[int, ...], where: str) -> np.ndarray:
    flat: list[float] = []

    def walk(item: Any) -> None:
        if isinstance(item, list):
            for element in item:
                walk(element)
        elif item in ("inf", "-inf"):
            flat.append(math.inf if item == "inf" else -math.inf)
        elif isinstance(item, (int, float)) and not isinstance(item, bool) and math.isfinite(item):
            flat.append(float(item))
        else:
            raise ValueError(f"{where} must hold finite numbers or 'inf' / '-inf', got {item!r}")
        if len(flat) > _MAX_SPACE_SIZE:
            raise ValueError(f"{where} holds more than {_MAX_SPACE_SIZE} numbers")

    walk(values)
    if len(flat) != math.prod(shape):
        raise ValueError(f"{where} holds {len(flat)} numbers, its shape {list(shape)} needs {math.prod(shape)}")
    return np.asarray(flat, dtype=np.float64).reshape(shape)


def _decode_space(data: Any, role: str, where: str) -> spaces.Space:
    kind = data.get("type") if isinstance(data, dict) else None
    if kind == "Box":
        shape = data.get("shape")
        if not (isinstance(shape, list) and 1 <= len(shape) <= 8
                and all(isinstance(s, int) and not isinstance(s, bool) and s >= 1 for s in shape)
                and math.prod(shape) <= _MAX_SPACE_SIZE):
            raise ValueError(f"{where}: {role}.shape must be a list of 1 to 8 positive integers with at most "
                             f"{_MAX_SPACE_SIZE} elements, got {shape!r}")
        if data.get("dtype") not in _BOX_DTYPES:
            raise ValueError(f"{where}: {role}.dtype must be one of {list(_BOX_DTYPES)}, got {data.get('dtype')!r}")
        low = _decode_bound(data.get("low"), tuple(shape), f"{where}: {role}.low")
        high = _decode_bound(data.get("high"), tuple(shape), f"{where}: {role}.high")
        if np.any(low > high):
            raise ValueError(f"{where}: {role}.low must be <= {role}.high")
        dtype = np.dtype(data["dtype"])
        if dtype.kind != "f" and not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise ValueError(f"{where}: {role}.low and high must be finite for dtype {dtype}")
        return spaces.Box(low.astype(dtype), high.astype(dtype), tuple(shape), dtype=dtype)
    if kind == "Discrete" and role == "action_space":
        n, start = data.get("n"), data.get("start", 0)
        if not (isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= _MAX_SPACE_SIZE
                and isinstance(start, int)):
            raise ValueError(f"{where}: {role}.n must be an integer in [1, {_MAX_SPACE_SIZE}], got {n!r}")
        return spaces.Discrete(n, start=start)
    expected = "'Box' or 'Discrete'" if role == "action_space" else "'Box'"
    raise ValueError(f"{where}: {role}.type must be {expected}, got {kind!r}")


def _check_widths(value: Any, where: str) -> list[int]:
    if not (isinstance(value, list) and len(value) <= _MAX_LAYERS
            and all(isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= _MAX_WIDTH for w in value)):
        raise ValueError(f"{where} must be a list of at most {_MAX_LAYERS} integers in [1, {_MAX_WIDTH}], "
                         f"got {value!r}")
    return value


def _decode_policy_kwargs(class_name: str, data: Any, where: str) -> dict[str, Any]:
    allowed = _POLICY_KWARGS[class_name]
    if not isinstance(data, dict):
        raise ValueError(f"{where}: policy_kwargs must be a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: policy_kwargs {unknown} are not accepted for {class_name}; "
                         f"valid: {sorted(allowed)}")
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        kind, name = allowed[key], f"{where}: policy_kwargs.{key}"
        if kind == _ACTIVATION:
            if value not in ACTIVATIONS:
                raise ValueError(f"{name} must be one of {sorted(ACTIVATIONS)}, got {value!r}")
            value = ACTIVATIONS[value]
        elif kind == _NET_ARCH:
            keys = _NET_ARCH_KEYS[class_name]
            if isinstance(value, dict) and keys:
                if not set(value) <= set(keys):
                    raise ValueError(f"{name} may only have the keys {list(keys)}, got {sorted(value)}")
                value = {k: _check_widths(v, f"{name}.{k}") for k, v in value.items()}
            elif value is not None:
                value = _check_widths(value, name)
        elif kind in (_BOOL, _OPTIONAL_BOOL):
            if not (isinstance(value, bool) or (kind == _OPTIONAL_BOOL and value is None)):
                raise ValueError(f"{name} must be {kind}, got {value!r}")
        elif kind == _INT:
            if not (isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= _MAX_CRITICS):
                raise ValueError(f"{name} must be an integer in [1, {_MAX_CRITICS}], got {value!r}")
        elif not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
        kwargs[key] = value
    return kwargs


def _parameter_lower_bound(class_name: str, kwargs: dict[str, Any], observation_space: spaces.Box,
                           action_space: spaces.Space) -> int:
    """A lower bound on the weights the declared policy has: the products of consecutive layer widths of its
    actor and critic networks (so a small file cannot declare a large network)."""
    arch = kwargs.get("net_arch")
    arch = _DEFAULT_NET_ARCH[class_name] if arch is None else arch
    actor_key, critic_key = (_NET_ARCH_KEYS[class_name] or ("pi", "qf"))
    actor = arch.get(actor_key, []) if isinstance(arch, dict) else arch
    critic = arch.get(critic_key, []) if isinstance(arch, dict) else arch
    obs = math.prod(observation_space.shape)
    out = int(action_space.n) if isinstance(action_space, spaces.Discrete) else math.prod(action_space.shape)

    def weights(widths: list[int]) -> int:
        return sum(a * b for a, b in itertools.pairwise(widths))

    if class_name == "DQNPolicy":
        return weights([obs, *actor, out])
    if class_name == "ActorCriticPolicy":
        return weights([obs, *actor, out]) + weights([obs, *critic, 1])
    return weights([obs, *actor, out]) + int(kwargs.get("n_critics", 2)) * weights([obs + out, *critic, 1])


def _no_learning(_progress: float) -> float:
    """The learning-rate schedule of a loaded policy (it is used for inference only)."""
    return 0.0


def _read_policy_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise ValueError(f"{path} does not exist (a pickle-free export is a folder holding {POLICY_FILE}, "
                         f"{WEIGHTS_FILE} and optionally {STATISTICS_FILE})")
    if path.stat().st_size > _MAX_JSON_BYTES:
        raise ValueError(f"{path} is over {_MAX_JSON_BYTES} bytes; a policy description is a few KB")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as error:
        raise ValueError(f"{path} is not valid JSON: {error}") from error
    if not isinstance(data, dict) or data.get("format") != SAFE_FORMAT:
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise ValueError(f"{path}: format must be {SAFE_FORMAT!r}, got {found!r}")
    return data


def load_safe_policy(path: str | Path, device: str | torch.device = "cpu") -> tuple[BasePolicy, dict[str, Any]]:
    """The SB3 policy of a pickle-free export (a folder, or its ``policy.json``), in eval mode, and its JSON
    description. Runs no code from the files.

    Raises:
        ValueError: naming the file and field when ``policy.json`` is malformed or names a class, activation
            or size outside the allow-lists.
        WeightsError: naming ``policy.pt`` when it is corrupt, holds non-finite values, or does not fit the
            declared policy (checked against a lower bound of the declared sizes before the policy is built).
    """
    path = Path(path)
    folder = path.parent if path.name == POLICY_FILE and not path.is_dir() else path
    description = folder / POLICY_FILE
    data = _read_policy_json(description)
    algorithm, class_name = data.get("algorithm"), data.get("policy_class")
    if algorithm is not None and algorithm not in SB3_ALGORITHMS:
        raise ValueError(f"{description}: algorithm must be one of {list(SB3_ALGORITHMS)} or null, got {algorithm!r}")
    if class_name not in POLICY_CLASSES:
        raise ValueError(f"{description}: policy_class must be one of {sorted(POLICY_CLASSES)}, got {class_name!r}")
    if algorithm is not None and _ALGORITHM_POLICY[algorithm] != class_name:
        raise ValueError(f"{description}: policy_class of {algorithm} must be {_ALGORITHM_POLICY[algorithm]!r}, "
                         f"got {class_name!r}")
    observation_space = _decode_space(data.get("observation_space"), "observation_space", str(description))
    action_space = _decode_space(data.get("action_space"), "action_space", str(description))
    if class_name in ("SACPolicy", "TD3Policy") and not isinstance(action_space, spaces.Box):
        raise ValueError(f"{description}: {class_name} needs a Box action_space, got {action_space!r}")
    if class_name == "DQNPolicy" and not isinstance(action_space, spaces.Discrete):
        raise ValueError(f"{description}: DQNPolicy needs a Discrete action_space, got {action_space!r}")
    kwargs = _decode_policy_kwargs(class_name, data.get("policy_kwargs", {}), str(description))
    weights_path = folder / WEIGHTS_FILE
    state_dict = check_state_dict(weights_path, read_weights_file(weights_path))
    held = sum(t.numel() for t in state_dict.values())
    needed = _parameter_lower_bound(class_name, kwargs, observation_space, action_space)
    if needed > held:
        raise WeightsError(f"weights file {weights_path} does not fit {description}: its net_arch "
                           f"{kwargs.get('net_arch')!r} needs at least {needed} weights, the file holds {held}")
    policy = POLICY_CLASSES[class_name](observation_space, action_space, _no_learning, **kwargs)
    declared = {k: tuple(v.shape) for k, v in policy.state_dict().items()}
    check_declared_shapes(weights_path, declared, state_dict, f"{description} ({class_name}, "
                          f"net_arch={kwargs.get('net_arch')!r})")
    policy.load_state_dict(state_dict)
    policy.to(device)
    policy.set_training_mode(False)
    return policy, data


# -- VecNormalize statistics ----------------------------------------------------------------------------------
def load_statistics(path: str | Path, observation_shape: Sequence[int]) -> tuple[RunningMeanStd | None, float, float]:
    """``(obs_rms, clip_obs, epsilon)`` from an export's ``vecnormalize.npz`` (``np.load(allow_pickle=False)``);
    ``obs_rms`` is None when the statistics were saved with ``norm_obs=False``.

    Raises:
        ValueError: naming the file and the entry that is missing, of the wrong shape (``observation_shape``)
            or not finite.
    """
    path = Path(path)
    shape = tuple(int(s) for s in observation_shape)
    try:
        with zipfile.ZipFile(path) as archive:
            unpacked = sum(info.file_size for info in archive.infolist())
        if unpacked > _MAX_STATISTICS_BYTES:
            raise ValueError(f"it unpacks to {unpacked} bytes (at most {_MAX_STATISTICS_BYTES})")
        with np.load(path, allow_pickle=False) as archive:
            arrays = {key: archive[key] for key in archive.files}
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        raise ValueError(f"statistics file {path} is not a {STATISTICS_FILE} written by export_safe: "
                         f"{error}") from error
    for key, expected in (("mean", shape), ("var", shape), ("count", ()), ("clip_obs", ()), ("epsilon", ()),
                          ("norm_obs", ())):
        if key not in arrays:
            raise ValueError(f"statistics file {path} has no {key!r} entry")
        if arrays[key].shape != expected:
            raise ValueError(f"statistics file {path}: {key!r} must have shape {expected}, got {arrays[key].shape}")
        if key != "norm_obs" and (arrays[key].dtype.kind != "f" or not np.all(np.isfinite(arrays[key]))):
            raise ValueError(f"statistics file {path}: {key!r} must hold finite floats, got {arrays[key]!r}")
    if np.any(arrays["var"] < 0) or float(arrays["clip_obs"]) <= 0 or float(arrays["epsilon"]) <= 0:
        raise ValueError(f"statistics file {path}: var must be >= 0 and clip_obs, epsilon > 0")
    if arrays["norm_obs"].dtype != np.bool_:
        raise ValueError(f"statistics file {path}: 'norm_obs' must be a bool, got {arrays['norm_obs']!r}")
    clip_obs, epsilon = float(arrays["clip_obs"]), float(arrays["epsilon"])
    if not bool(arrays["norm_obs"]):
        return None, clip_obs, epsilon
    obs_rms = RunningMeanStd(shape=shape)
    obs_rms.mean, obs_rms.var, obs_rms.count = arrays["mean"], arrays["var"], float(arrays["count"])
    return obs_rms, clip_obs, epsilon


def load_pickled_statistics(path: Path) -> tuple[Any, float, float]:
    """SB3's own ``VecNormalize.save`` file: a pickle (the caller has checked the user trusts it)."""
    with open(path, "rb") as handle:
        stats = pickle.load(handle)  # only with trust_pickle=True
    if not getattr(stats, "norm_obs", True):
        return None, stats.clip_obs, stats.epsilon
    return stats.obs_rms, stats.clip_obs, stats.epsilon


# -- export ---------------------------------------------------------------------------------------------------
def _write_atomic(path: Path, write: Any) -> None:
    temporary = path.with_name(f".{path.name}.tmp")
    write(temporary)
    temporary.replace(path)


def export_safe(model: Any, out: str | Path, vecnormalize: Any = None, algo: str | None = None) -> Path:
    """Write ``model``'s policy (and ``vecnormalize``'s observation statistics) into the folder ``out`` in the
    pickle-free format :meth:`SB3Agent.load` reads without trust; returns ``out``.

    Args:
        model: an SB3 algorithm (``PPO``, ``SAC``, …, with an ``MlpPolicy``) or its policy.
        out: the folder (created; ``policy.json``, ``policy.pt`` and ``vecnormalize.npz`` in it are replaced,
            and a stale ``vecnormalize.npz`` is removed when ``vecnormalize`` is None).
        vecnormalize: a ``VecNormalize`` (its ``obs_rms``, ``clip_obs``, ``epsilon``, ``norm_obs``) or None.
        algo: the algorithm's name (None: from ``model``'s class; null in the file for a bare policy).

    Raises:
        ValueError: when the policy is not one of :data:`POLICY_CLASSES` with a flatten features extractor, or
            uses an activation outside :data:`ACTIVATIONS`, or the statistics are not a Box's.
    """
    policy = getattr(model, "policy", model)
    if algo is None and isinstance(model, BaseAlgorithm):
        algo = type(model).__name__.lower()
    if algo is not None and algo not in SB3_ALGORITHMS:
        raise ValueError(f"algo must be one of {list(SB3_ALGORITHMS)} or None, got {algo!r}")
    class_name = type(policy).__name__
    if POLICY_CLASSES.get(class_name) is not type(policy):
        raise ValueError(f"model's policy must be one of {sorted(POLICY_CLASSES)} (an MlpPolicy), got "
                         f"{type(policy).__module__}.{class_name}")
    parameters = policy._get_constructor_parameters()
    extractor = parameters.get("features_extractor_class")
    extractor_kwargs = parameters.get("features_extractor_kwargs")
    if extractor is not FlattenExtractor or extractor_kwargs:
        raise ValueError(f"model's policy must use FlattenExtractor without kwargs, got {extractor} {extractor_kwargs}")
    kwargs: dict[str, Any] = {}
    for key, kind in _POLICY_KWARGS[class_name].items():
        value = parameters[key] if key in parameters else getattr(policy, key, None)
        if value is None and kind != _OPTIONAL_BOOL:
            continue
        if kind == _ACTIVATION:
            names = [name for name, cls in ACTIVATIONS.items() if cls is value]
            if not names:
                raise ValueError(f"model's activation_fn must be one of {sorted(ACTIVATIONS)}, got {value!r}")
            value = names[0]
        kwargs[key] = json.loads(json.dumps(value))
    data = {"format": SAFE_FORMAT, "algorithm": algo, "policy_class": class_name,
            "observation_space": _encode_space(policy.observation_space, "observation_space"),
            "action_space": _encode_space(policy.action_space, "action_space"),
            "policy_kwargs": kwargs, "stable_baselines3_version": stable_baselines3.__version__}
    _decode_policy_kwargs(class_name, kwargs, "the exported policy")  # what load will accept
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    statistics = out / STATISTICS_FILE
    if vecnormalize is not None:
        obs_rms = vecnormalize.obs_rms
        if not isinstance(obs_rms, RunningMeanStd) or obs_rms.mean.shape != policy.observation_space.shape:
            raise ValueError(f"vecnormalize.obs_rms must be one RunningMeanStd of the observation shape "
                             f"{policy.observation_space.shape}, got {obs_rms!r}")
        arrays = {"mean": np.asarray(obs_rms.mean, np.float64), "var": np.asarray(obs_rms.var, np.float64),
                  "count": np.float64(obs_rms.count), "clip_obs": np.float64(vecnormalize.clip_obs),
                  "epsilon": np.float64(vecnormalize.epsilon), "norm_obs": np.bool_(vecnormalize.norm_obs)}

        def write_statistics(target: Path) -> None:
            with open(target, "wb") as handle:
                np.savez(handle, **arrays)

        _write_atomic(statistics, write_statistics)
    elif statistics.exists():
        statistics.unlink()
    state_dict = {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()}
    _write_atomic(out / WEIGHTS_FILE, lambda target: torch.save(state_dict, target))
    _write_atomic(out / POLICY_FILE, lambda target: target.write_text(json.dumps(data, indent=1) + "\n"))
    return out
