"""The files of a saved Stable-Baselines3 policy: the pickle-free export and the guarded reading of SB3's own.

- **The pickle-free export** (what this package ships and what ``train_sb3`` / ``train_reference`` write into
  their run folder): a folder holding ``policy.json`` (algorithm, SB3 policy class, observation and action
  spaces, the policy's constructor arguments as plain JSON), ``policy.pt`` (the policy's ``state_dict``, read
  with ``torch.load(weights_only=True)``) and optionally ``vecnormalize.npz`` (the observation statistics,
  read with ``np.load(allow_pickle=False)``). Loading it runs no code from the files: the policy class and
  activation come from allow-lists (:data:`POLICY_CLASSES`, :data:`ACTIVATIONS`), the declared layer sizes
  are checked against the tensors before the policy is built, and non-finite weights are refused (the JSON
  codec of ``policy.json`` is :mod:`soppi_gym.agents.sb3_json`).
- **SB3's own files** (``model.zip`` from ``model.save``, ``*_vecnormalize.pkl`` from ``VecNormalize.save``).
  SB3 unpickles parts of both while loading, so a crafted file runs code: :class:`~soppi_gym.agents.sb3.SB3Agent`
  loads them only with ``trust_pickle=True`` (:func:`untrusted_file_error` says why and how).
"""

from __future__ import annotations

import json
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
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.torch_layers import FlattenExtractor

from soppi_gym.agents.sb3_json import (
    ACTIVATIONS,
    POLICY_CLASSES,
    decode_policy_kwargs,
    decode_space,
    encode_policy_kwargs,
    encode_space,
    parameter_lower_bound,
)
from soppi_gym.envs.observation_features import check_angle_dims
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
    "raw_angle_dims",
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

_ALGORITHM_CLASSES: dict[str, type[BaseAlgorithm]] = {
    "a2c": stable_baselines3.A2C, "ddpg": stable_baselines3.DDPG, "dqn": stable_baselines3.DQN,
    "ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC, "td3": stable_baselines3.TD3,
}
_ALGORITHM_POLICY = {"a2c": "ActorCriticPolicy", "ppo": "ActorCriticPolicy", "sac": "SACPolicy",
                     "td3": "TD3Policy", "ddpg": "TD3Policy", "dqn": "DQNPolicy"}
_MAX_JSON_BYTES, _MAX_STATISTICS_BYTES = 64 << 20, 64 << 20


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
    observation_space = decode_space(data.get("observation_space"), "observation_space", str(description))
    action_space = decode_space(data.get("action_space"), "action_space", str(description))
    if class_name in ("SACPolicy", "TD3Policy") and not isinstance(action_space, spaces.Box):
        raise ValueError(f"{description}: {class_name} needs a Box action_space, got {action_space!r}")
    if class_name == "DQNPolicy" and not isinstance(action_space, spaces.Discrete):
        raise ValueError(f"{description}: DQNPolicy needs a Discrete action_space, got {action_space!r}")
    kwargs = decode_policy_kwargs(class_name, data.get("policy_kwargs", {}), str(description))
    weights_path = folder / WEIGHTS_FILE
    state_dict = check_state_dict(weights_path, read_weights_file(weights_path))
    held = sum(t.numel() for t in state_dict.values())
    needed = parameter_lower_bound(class_name, kwargs, observation_space, action_space)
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
    features = data.get("observation_features")
    if features is not None:
        if not isinstance(features, dict) or set(features) != {"angle_dims"}:
            raise ValueError(f"{description}: observation_features must be {{'angle_dims': [...]}}, got {features!r}")
        raw_angle_dims(features["angle_dims"], observation_space, f"{description}: observation_features.angle_dims")
    return policy, data


def raw_angle_dims(angle_dims: Any, feature_space: spaces.Space, name: str) -> tuple[int, ...]:
    """The angle indices of the raw observation whose ``(cos, sin)`` features make up ``feature_space`` (a
    one-dimensional Box of ``n + len(angle_dims)`` entries), checked (:func:`check_angle_dims`).

    Raises:
        ValueError: naming ``name`` when they are not distinct indices of the raw observation.
    """
    if not isinstance(feature_space, spaces.Box) or len(feature_space.shape) != 1:
        raise ValueError(f"{name}: angle features need a one-dimensional Box observation space, got {feature_space!r}")
    count = len(angle_dims) if isinstance(angle_dims, (list, tuple)) else 0
    return check_angle_dims(angle_dims, feature_space.shape[0] - count, name)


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


def export_safe(model: Any, out: str | Path, vecnormalize: Any = None, algo: str | None = None,
                angle_dims: Sequence[int] | None = None) -> Path:
    """Write ``model``'s policy (and ``vecnormalize``'s observation statistics) into the folder ``out`` in the
    pickle-free format :meth:`SB3Agent.load` reads without trust; returns ``out``.

    Args:
        model: an SB3 algorithm (``PPO``, ``SAC``, …, with an ``MlpPolicy``) or its policy.
        out: the folder (created; ``policy.json``, ``policy.pt`` and ``vecnormalize.npz`` in it are replaced,
            and a stale ``vecnormalize.npz`` is removed when ``vecnormalize`` is None).
        vecnormalize: a ``VecNormalize`` (its ``obs_rms``, ``clip_obs``, ``epsilon``, ``norm_obs``) or None.
        algo: the algorithm's name (None: from ``model``'s class; null in the file for a bare policy).
        angle_dims: the indices of the env's raw observation that the policy saw as ``(cos, sin)``
            (:class:`~soppi_gym.envs.observation_features.AngleFeatures` in training), recorded as
            ``observation_features`` so the loaded agent applies the same map; None: the raw observation.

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
    kwargs = encode_policy_kwargs(class_name, parameters, policy)
    data = {"format": SAFE_FORMAT, "algorithm": algo, "policy_class": class_name,
            "observation_space": encode_space(policy.observation_space, "observation_space"),
            "action_space": encode_space(policy.action_space, "action_space"),
            "policy_kwargs": kwargs, "stable_baselines3_version": stable_baselines3.__version__}
    if angle_dims is not None:
        data["observation_features"] = {"angle_dims": list(raw_angle_dims(angle_dims, policy.observation_space,
                                                                           "angle_dims"))}
    decode_policy_kwargs(class_name, kwargs, "the exported policy")  # what load will accept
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
