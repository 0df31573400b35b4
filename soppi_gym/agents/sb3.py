"""A saved Stable-Baselines3 policy as an agent with the same ``predict`` as the planners, including its
``VecNormalize`` observation statistics, so SB3 policies and planners run through one runner.

:meth:`SB3Agent.load` reads the pickle-free export (a folder with ``policy.json``; see
:mod:`soppi_gym.agents.sb3_files`), and SB3's own pickled ``model.zip`` / ``*_vecnormalize.pkl`` only with
``trust_pickle=True``, since a crafted pickle runs code. :func:`convert_sb3_model`
(``python -m soppi_gym.convert_sb3 model.zip OUT``) turns a trusted SB3 file into the export once.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm

from soppi_gym.agents.sb3_files import (
    POLICY_FILE,
    STATISTICS_FILE,
    algorithm_class,
    algorithm_from_zip,
    export_safe,
    is_safe_export,
    load_pickled_statistics,
    load_safe_policy,
    load_statistics,
    raw_angle_dims,
    untrusted_file_error,
    vecnormalize_path,
)
from soppi_gym.envs.observation_features import angle_features

__all__ = ["TRAIN_RESULT_FILE", "SB3Agent", "convert_sb3_model", "read_training"]

TRAIN_RESULT_FILE = "train_result.json"
"""The training summary ``train_sb3`` and ``train_reference`` write next to the policy they export."""

_MAX_TRAIN_RESULT = 16 << 20  # bytes: a summary larger than this is not read


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not JSON (a non-finite number)")


def _malformed(path: Path, problem: str) -> None:
    warnings.warn(f"{path}: {problem}; the policy's training cost is unknown (ignoring the file)", stacklevel=3)


def read_training(folder: str | Path) -> dict[str, Any] | None:
    """The training cost in a policy's ``train_result.json`` (in ``folder``): ``{"train_env_steps": int | None,
    "train_seconds": float | None}``, or None when there is no such file.

    ``train_env_steps`` is the file's ``train_env_steps``, else its ``config.total_timesteps``; ``train_seconds``
    its ``train_seconds``; a value the file does not hold is None. The file is untrusted JSON: one that cannot be
    read, is not a JSON object, or holds a value of the wrong type (steps: an integer >= 0; seconds: a finite
    number >= 0) is ignored with a warning (None)."""
    path = Path(folder) / TRAIN_RESULT_FILE
    if not path.is_file():
        return None
    try:
        if path.stat().st_size > _MAX_TRAIN_RESULT:
            _malformed(path, f"larger than {_MAX_TRAIN_RESULT} bytes")
            return None
        data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_reject_constant)
    except (OSError, UnicodeDecodeError, ValueError) as error:
        _malformed(path, f"unreadable ({error})")
        return None
    if not isinstance(data, dict):
        _malformed(path, f"expected a JSON object, got {type(data).__name__}")
        return None
    steps, source = data.get("train_env_steps"), "train_env_steps"
    if steps is None:
        config = data.get("config")
        if config is not None and not isinstance(config, dict):
            _malformed(path, f"config: expected an object, got {type(config).__name__}")
            return None
        steps, source = (config or {}).get("total_timesteps"), "config.total_timesteps"
    if steps is not None and (not isinstance(steps, int) or isinstance(steps, bool) or steps < 0):
        _malformed(path, f"{source}: expected an integer >= 0, got {steps!r}")
        return None
    seconds = data.get("train_seconds")
    if seconds is not None and (not isinstance(seconds, (int, float)) or isinstance(seconds, bool)
                                or not math.isfinite(seconds) or seconds < 0):
        _malformed(path, f"train_seconds: expected a finite number >= 0, got {seconds!r}")
        return None
    return {"train_env_steps": steps, "train_seconds": None if seconds is None else float(seconds)}


def convert_sb3_model(path: str | Path, out: str | Path, vecnormalize: str | Path | None = None,
                      algo: str | None = None) -> Path:
    """Load a *trusted* SB3 ``model.zip`` (and its ``*_vecnormalize.pkl``: ``vecnormalize``, or the one next to
    it) — which unpickles them and so runs any code they hold — and write the pickle-free export into ``out``.
    Call this only on files you made or trust; it is the one-time step after which no pickle is needed."""
    agent = SB3Agent.load(path, algo=algo, vecnormalize=vecnormalize, trust_pickle=True)
    statistics = None
    if agent.obs_rms is not None:
        statistics = SimpleNamespace(obs_rms=agent.obs_rms, clip_obs=agent.clip_obs, epsilon=agent.epsilon,
                                        norm_obs=True)
    return export_safe(agent.model, out, statistics, algo=algo)


# -- the agent ------------------------------------------------------------------------------------------------
class SB3Agent:
    """An SB3 model (and optional observation normalisation) behind SB3's ``predict`` signature.

    Args:
        model: a loaded SB3 algorithm (``PPO.load(...)``) or policy, anything with ``predict``.
        obs_rms: the ``VecNormalize`` observation statistics (``obs_rms``) and its ``clip_obs`` and
            ``epsilon``, or None for raw observations.
        deterministic: the default of ``predict``'s ``deterministic`` (True: the policy's mean action).
        algorithm: the algorithm's display name (``"PPO"``; None: ``model``'s class name when it is an SB3
            algorithm, else None).
        angle_dims: the raw observation's entries the policy sees as ``(cos, sin)`` (the export's
            ``observation_features``; :func:`~soppi_gym.envs.observation_features.angle_features`), applied
            before the normalisation; None: the observation as it is.
        seed: seeds the sampling of stochastic actions (``deterministic=False``) from a generator of the
            agent's own, so a seeded evaluation repeats and different seeds differ (None: torch's global one).
        training: what training the policy cost, as :func:`read_training` reads it (None: unknown).
    """

    training: dict[str, Any] | None
    """The policy's training cost, ``{"train_env_steps": int | None, "train_seconds": float | None}`` from the
    ``train_result.json`` beside it (:func:`read_training`; :meth:`load` reads it), or None when there is none
    (or it was malformed). Run records report it as their ``compute``."""

    def __init__(self, model: Any, obs_rms: Any = None, clip_obs: float = 10.0, epsilon: float = 1e-8,
                 deterministic: bool = True, algorithm: str | None = None, *,
                 angle_dims: Sequence[int] | None = None, seed: int | None = None,
                 training: dict[str, Any] | None = None) -> None:
        self.model = model
        self.obs_rms = obs_rms
        self.clip_obs = clip_obs
        self.epsilon = epsilon
        self.deterministic = deterministic
        if algorithm is None and isinstance(model, BaseAlgorithm):
            algorithm = type(model).__name__
        self.algorithm = None if algorithm is None else str(algorithm).upper()
        self.training = training
        self.observation_space = getattr(model, "observation_space", None)
        self.action_space = getattr(model, "action_space", None)
        self.angle_dims = None
        if angle_dims is not None:
            self.angle_dims = raw_angle_dims(list(angle_dims), self.observation_space, "angle_dims")
            size = self.observation_space.shape[0] - len(self.angle_dims)
            self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
        self._rng_state = None if seed is None else torch.Generator().manual_seed(seed).get_state()

    @classmethod
    def load(cls, path: str | Path, algo: str | None = None, vecnormalize: str | Path | None = None,
             device: str = "cpu", deterministic: bool = True, *, trust_pickle: bool = False,
             seed: int | None = None) -> SB3Agent:
        """Load a policy and, if given or found next to it, its VecNormalize statistics and its training cost
        (:attr:`training`, from the ``train_result.json`` in its folder).

        Args:
            path: a pickle-free export (a folder with ``policy.json``, or that file), or — only with
                ``trust_pickle=True`` — an SB3 model ``.zip``.
            algo: the algorithm name of an SB3 zip (None: read from the zip's JSON, never its pickles); an
                export names its own.
            vecnormalize: the statistics: a ``vecnormalize.npz``, or (with ``trust_pickle=True``) SB3's ``.pkl``
                (None: ``vecnormalize.npz`` in the export's folder, or :func:`vecnormalize_path` of the zip,
                if it exists).
            device: torch device of the policy.
            deterministic: the default of ``predict``'s ``deterministic``.
            trust_pickle: allow SB3's pickled files (they run code when crafted): only for files you trust.
            seed: seeds stochastic actions (see the class).

        Raises:
            UntrustedFileError: (a ``ValueError``) for a pickled file without ``trust_pickle=True``, saying why
                and how to convert it.
            ValueError: for a missing or malformed file (``WeightsError`` for bad weights).
        """
        path = Path(path)
        stats_path = Path(vecnormalize) if vecnormalize is not None else None
        if stats_path is not None and not stats_path.is_file():
            raise ValueError(f"vecnormalize {str(stats_path)!r} does not exist")
        if stats_path is not None and stats_path.suffix != ".npz" and not trust_pickle:
            raise untrusted_file_error("vecnormalize", stats_path)
        angle_dims = None
        if is_safe_export(path):
            policy, data = load_safe_policy(path, device)
            angle_dims = (data.get("observation_features") or {}).get("angle_dims")
            folder = path if path.is_dir() else path.parent
            model, algorithm = policy, data.get("algorithm")
            if algo is not None and algorithm is not None and algo.lower() != algorithm:
                raise ValueError(f"algo={algo!r} does not match the export {str(path)!r}, which holds a {algorithm} "
                                 "policy (leave algo null for an export)")
            if stats_path is None and (folder / STATISTICS_FILE).is_file():
                stats_path = folder / STATISTICS_FILE
        elif not path.exists():
            raise ValueError(f"path {str(path)!r} does not exist (agent.path must name a pickle-free export folder "
                             f"holding {POLICY_FILE}, or a trusted SB3 model .zip)")
        elif path.is_dir():
            raise ValueError(f"path {str(path)!r} is a folder without {POLICY_FILE} (not a pickle-free export; "
                             "train_sb3 and train_reference write one into their run folder)")
        elif not trust_pickle:
            raise untrusted_file_error("path", path)
        else:
            model = algorithm_class(algo or algorithm_from_zip(path)).load(path, device=device)
            algorithm = None
            if vecnormalize is None and vecnormalize_path(path).is_file():
                stats_path = vecnormalize_path(path)
        obs_rms, clip_obs, epsilon = None, 10.0, 1e-8
        if stats_path is not None and stats_path.suffix == ".npz":
            obs_rms, clip_obs, epsilon = load_statistics(stats_path, model.observation_space.shape)
        elif stats_path is not None:
            obs_rms, clip_obs, epsilon = load_pickled_statistics(stats_path)
        folder = path if path.is_dir() else path.parent
        return cls(model, obs_rms, clip_obs, epsilon, deterministic, algorithm=algorithm, angle_dims=angle_dims,
                   seed=seed, training=read_training(folder))

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        """The observation as the policy saw it in training: its angle features, if any, then VecNormalize's
        transform."""
        if self.angle_dims is not None:
            observation = angle_features(observation, self.angle_dims)
        if self.obs_rms is None:
            return observation
        scaled = (observation - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon)
        return np.clip(scaled, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool | None = None,
    ) -> tuple[np.ndarray, Any]:
        """SB3's ``predict`` on the normalised observation (single or batched, as SB3 accepts)."""
        deterministic = self.deterministic if deterministic is None else deterministic
        observation = self.normalize(np.asarray(observation))
        if deterministic or self._rng_state is None:
            return self.model.predict(observation, state=state, episode_start=episode_start,
                                      deterministic=deterministic)
        with torch.random.fork_rng(devices=[]):  # the agent's own generator: torch's global one is left alone
            torch.set_rng_state(self._rng_state)
            result = self.model.predict(observation, state=state, episode_start=episode_start, deterministic=False)
            self._rng_state = torch.get_rng_state()
        return result
