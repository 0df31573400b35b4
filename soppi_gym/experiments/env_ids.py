"""Gymnasium ids as choices of the app's ``env`` group: ``env=soppi_gym/CartPoleSwingUp-v0``, ``env=Hopper-v5``.

:func:`register_env_ids` stores one Hydra config per registered Gymnasium id in Hydra's ``ConfigStore`` (the
entry points' import of :mod:`soppi_gym.experiments.app` calls it), so ``env=<id>`` works wherever ``env=<name>``
does:

- an id that a shipped env config names (``env/<name>.yaml``'s ``id``) gets that config itself:
  ``env=soppi_gym/CartPoleSwingUp-v0`` *is* ``env=cartpole_swingup`` (the same ``env`` node, so the same run
  identity, run folder and record), and the SB3 row's policy of that env (``hyperparams/<agent>/<name>.yaml``)
  is stored under the id too;
- any other id gets a generic config (:func:`generic_env_config`): its name derived from the id
  (:func:`env_config_name`), the id, ``kwargs: null``, ``metrics: return`` and ``cost: null``, so a planner
  plans it through the registered MuJoCo task provider (with its shipped cost, or the ``env.cost`` you give).

A slash in an id is a subgroup, as Hydra reads ``env=a/b``: ``soppi_gym/CartPoleSwingUp-v0`` is the config
``CartPoleSwingUp-v0`` of the group ``env/soppi_gym``. Ids registered after the import (by your own code) are
picked up by calling :func:`register_env_ids` again.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

import soppi_gym

__all__ = ["CONFIGS", "env_config_name", "generic_env_config", "is_env_id", "register_env_ids", "shipped_env_ids"]

CONFIGS = Path(soppi_gym.__file__).resolve().parent / "hydra_configs"
"""The app's config folder (``soppi_gym/hydra_configs``)."""


def env_config_name(env_id: str) -> str:
    """The generic config's ``name`` of a Gymnasium id: the id in snake case, its namespace, name and version
    joined by ``_`` (``Reacher-v5`` -> ``reacher_v5``, ``InvertedDoublePendulum-v5`` ->
    ``inverted_double_pendulum_v5``, ``phys2d/CartPole-v1`` -> ``phys2d_cart_pole_v1``): one name per id, never
    the name of a shipped config (those carry no version)."""
    if not isinstance(env_id, str) or not env_id.strip():
        raise ValueError(f"env_id must be a non-empty Gymnasium id such as 'Reacher-v5', got {env_id!r}")
    text = re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", env_id.strip())
    text = re.sub(r"(?<=[A-Z])(?=[A-Z][a-z])", "_", text)
    return re.sub(r"_+", "_", re.sub(r"[^a-z0-9]+", "_", text.lower())).strip("_")


def generic_env_config(env_id: str) -> dict[str, Any]:
    """The env config of an id no shipped config names: ``{name, id, kwargs: None, metrics: "return",
    cost: None}`` (the task's own cost: the MuJoCo task provider's shipped one, where there is one)."""
    return {"name": env_config_name(env_id), "id": env_id, "kwargs": None, "metrics": "return", "cost": None}


def _load(path: Path) -> dict[str, Any]:
    # a config file's content, interpolations left as written (${soppi_asset:...} resolves when the run reads it)
    content = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    if not isinstance(content, dict):
        raise ValueError(f"{path} must hold a mapping")
    return content


def shipped_env_ids(configs: Path = CONFIGS) -> dict[str, str]:
    """``{Gymnasium id: env config name}`` of the shipped env configs (``env/<name>.yaml`` and its ``id``)."""
    out = {}
    for path in sorted((configs / "env").glob("*.yaml")):
        env_id = _load(path).get("id")
        if isinstance(env_id, str) and env_id not in out:
            out[env_id] = path.stem
    return out


def is_env_id(choice: Any) -> bool:
    """Whether an ``env=`` choice is a registered Gymnasium id (rather than an env config's name)."""
    return isinstance(choice, str) and choice in gym.registry


def _split(env_id: str) -> tuple[str, str]:
    # "soppi_gym/CartPoleSwingUp-v0" -> ("env/soppi_gym", "CartPoleSwingUp-v0")
    namespace, _, name = env_id.rpartition("/")
    return ("env/" + namespace if namespace else "env"), name


def _storable(env_id: str) -> bool:
    # Hydra reads a choice as a config path: no empty parts, no characters its override grammar splits on
    return bool(re.fullmatch(r"[A-Za-z0-9_.\-]+(/[A-Za-z0-9_.\-]+)*", env_id))


def register_env_ids(ids: Iterable[str] | None = None, configs: Path = CONFIGS) -> dict[str, str]:
    """Store a Hydra config for every Gymnasium id (default: every id registered now) as an ``env`` choice,
    and the per-agent files of a shipped env (``hyperparams/<agent>/<name>.yaml``) under the ids that name it.

    Returns ``{id: the config's name}`` (the shipped config's name, or :func:`env_config_name` for a generic
    one). Calling it again stores the same configs again (and any ids registered since)."""
    store = ConfigStore.instance()
    shipped = shipped_env_ids(configs)
    files = {path.stem: _load(path) for path in (configs / "env").glob("*.yaml")}
    per_agent: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    for path in sorted((configs / "hyperparams").glob("*/*.yaml")):
        per_agent.setdefault(path.stem, []).append((path.parent.name, _load(path)))
    out: dict[str, str] = {}
    for env_id in sorted(gym.registry if ids is None else ids):
        if not _storable(env_id):
            continue
        group, name = _split(env_id)
        config_name = shipped.get(env_id)
        node: Mapping[str, Any] = files[config_name] if config_name else generic_env_config(env_id)
        store.store(group=group, name=name, node=dict(node), provider="soppi_gym")
        for agent, content in per_agent.get(config_name or "", []):
            namespace = group.removeprefix("env")
            store.store(group=f"hyperparams/{agent}{namespace}", name=name, node=dict(content), provider="soppi_gym")
        out[env_id] = str(node["name"])
    return out
