"""A saved Stable-Baselines3 model as an agent with the same ``predict`` as the planners, including its
``VecNormalize`` observation statistics, so SB3 policies and planners run through one runner."""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SB3_ALGORITHMS", "SB3Agent", "vecnormalize_path"]

SB3_ALGORITHMS = ("a2c", "ddpg", "dqn", "ppo", "sac", "td3")
"""The SB3 algorithms :meth:`SB3Agent.load` knows by name."""


def vecnormalize_path(model_path: str | Path) -> Path:
    """Where :mod:`soppi_gym.train_sb3` saves the statistics of ``model.zip``: ``model_vecnormalize.pkl``."""
    model_path = Path(model_path)
    stem = model_path.name[:-4] if model_path.name.endswith(".zip") else model_path.name
    return model_path.with_name(f"{stem}_vecnormalize.pkl")


def _algorithm_class(name: str) -> Any:
    import stable_baselines3

    key = name.lower()
    if key not in SB3_ALGORITHMS:
        raise ValueError(f"algo must be one of {list(SB3_ALGORITHMS)}, got {name!r}")
    return getattr(stable_baselines3, key.upper())


def _algorithm_from_zip(path: Path) -> str:
    # the zip's "data" JSON holds the algorithm's attributes; a few are specific to one algorithm
    import json

    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data").decode())
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as error:
        raise ValueError(f"path {str(path)!r} is not a Stable-Baselines3 model zip ({error})") from error
    markers = (("clip_range", "ppo"), ("exploration_rate", "dqn"), ("target_entropy", "sac"),
               ("policy_delay", "td3"), ("gae_lambda", "a2c"))
    for key, name in markers:
        if key in data:
            return name
    raise ValueError(f"cannot tell the algorithm of {str(path)!r}; pass algo= (one of {list(SB3_ALGORITHMS)})")


class SB3Agent:
    """An SB3 model (and optional observation normalisation) behind SB3's ``predict`` signature.

    Args:
        model: a loaded SB3 algorithm (``PPO.load(...)``) or policy, anything with ``predict``.
        obs_rms: the ``VecNormalize`` observation statistics (``obs_rms``) and its ``clip_obs`` and
            ``epsilon``, or None for raw observations.
        deterministic: the default of ``predict``'s ``deterministic`` (True: the policy's mean action).
    """

    def __init__(self, model: Any, obs_rms: Any = None, clip_obs: float = 10.0, epsilon: float = 1e-8,
                 deterministic: bool = True) -> None:
        self.model = model
        self.obs_rms = obs_rms
        self.clip_obs = clip_obs
        self.epsilon = epsilon
        self.deterministic = deterministic
        self.observation_space = getattr(model, "observation_space", None)
        self.action_space = getattr(model, "action_space", None)

    @classmethod
    def load(cls, path: str | Path, algo: str | None = None, vecnormalize: str | Path | None = None,
             device: str = "cpu", deterministic: bool = True) -> SB3Agent:
        """Load ``path`` (a model ``.zip``) and, if given or found next to it, its VecNormalize statistics.

        Args:
            path: the model file.
            algo: the algorithm name (None: read from the zip).
            vecnormalize: the statistics ``.pkl`` (None: :func:`vecnormalize_path` of ``path`` if it exists).
            device: torch device of the policy.
            deterministic: the default of ``predict``'s ``deterministic``.
        """
        import pickle

        path = Path(path)
        if not path.is_file():
            raise ValueError(f"path {str(path)!r} does not exist (agent.path must name a saved SB3 model .zip)")
        model = _algorithm_class(algo or _algorithm_from_zip(path)).load(path, device=device)
        stats_path = Path(vecnormalize) if vecnormalize is not None else vecnormalize_path(path)
        if vecnormalize is not None and not stats_path.is_file():
            raise ValueError(f"vecnormalize {str(stats_path)!r} does not exist")
        obs_rms, clip_obs, epsilon = None, 10.0, 1e-8
        if stats_path.is_file():
            with open(stats_path, "rb") as handle:  # SB3's own format (VecNormalize.save pickles itself)
                stats = pickle.load(handle)
            if getattr(stats, "norm_obs", True):
                obs_rms, clip_obs, epsilon = stats.obs_rms, stats.clip_obs, stats.epsilon
        return cls(model, obs_rms, clip_obs, epsilon, deterministic)

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        """The observation as the policy saw it in training (VecNormalize's transform)."""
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
        return self.model.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)
