"""The pickle-free export's description of a policy as plain JSON (``policy.json``): its observation and
action spaces and its constructor arguments, encoded by :func:`~soppi_gym.agents.sb3_files.export_safe` and
decoded, field by field against allow-lists and size bounds, by
:func:`~soppi_gym.agents.sb3_files.load_safe_policy` (so a crafted file can neither name other classes nor
declare a network much larger than its weights)."""

from __future__ import annotations

import itertools
import json
import math
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.dqn.policies import DQNPolicy
from stable_baselines3.sac.policies import SACPolicy
from stable_baselines3.td3.policies import TD3Policy
from torch import nn

__all__ = [
    "ACTIVATIONS",
    "POLICY_CLASSES",
    "decode_policy_kwargs",
    "decode_space",
    "encode_policy_kwargs",
    "encode_space",
    "parameter_lower_bound",
]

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
_FLOAT_DTYPES = ("float16", "float32", "float64")
_BOX_DTYPES = (*_FLOAT_DTYPES, "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32")


def _encode_numbers(values: np.ndarray) -> list[Any]:
    """A float array as nested lists, infinities as the strings "inf" / "-inf" (strict JSON has none)."""
    return [_encode_numbers(v) for v in values] if values.ndim else (
        float(values) if math.isfinite(float(values)) else ("inf" if values > 0 else "-inf"))


def encode_space(space: Any, role: str) -> dict[str, Any]:
    """A Box (or, as ``role="action_space"``, a Discrete) space as plain JSON."""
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


def decode_space(data: Any, role: str, where: str) -> spaces.Space:
    """The space :func:`encode_space` wrote, checked field by field (``where`` names the file in errors)."""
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


def decode_policy_kwargs(class_name: str, data: Any, where: str) -> dict[str, Any]:
    """The constructor arguments of ``class_name`` from JSON, each checked against its allowed kind."""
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


def parameter_lower_bound(class_name: str, kwargs: dict[str, Any], observation_space: spaces.Box,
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


def encode_policy_kwargs(class_name: str, parameters: dict[str, Any], policy: Any) -> dict[str, Any]:
    """The policy's constructor arguments an export may set (``parameters``: its
    ``_get_constructor_parameters()``), as plain JSON; the activation by its name in :data:`ACTIVATIONS`."""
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
    return kwargs
