"""``python -m soppi_gym.train_reference env=walker2d``: train the PPO reference gait a task tracks and
install it in the package.

It is :func:`soppi_gym.train_sb3.train` (SB3 PPO at its defaults with ``VecNormalize``, 1M steps) followed
by an install step that copies ``model.zip``, ``model_vecnormalize.pkl`` and ``train_result.json`` (the
config, training time and deterministic evaluation) into ``soppi_gym/assets/reference/<env.name>/``, which
:func:`soppi_gym.agents.reference.default_reference_path` finds. The shipped files were made by exactly this
command; see the README section "Walker2d task".
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

__all__ = ["install_reference", "main"]


def install_reference(run_dir: str | Path, env_name: str) -> Path:
    """Copy a training run's model, statistics and summary into the package; returns the folder."""
    from soppi_gym.agents.reference import REFERENCE_DIR

    run_dir = Path(run_dir)
    target = REFERENCE_DIR / env_name
    target.mkdir(parents=True, exist_ok=True)
    for name in ("model.zip", "model_vecnormalize.pkl", "train_result.json"):
        source = run_dir / name
        if not source.is_file():
            raise FileNotFoundError(f"{source} is missing: the training run did not finish")
        staging = target / f".{name}.tmp"
        shutil.copyfile(source, staging)
        staging.replace(target / name)  # atomic per file
    return target


@hydra.main(version_base="1.3", config_path="hydra_configs", config_name="train_reference")
def main(cfg: DictConfig) -> Any:
    """Hydra entry point: train, evaluate, install."""
    from soppi_gym.train_sb3 import train

    run_dir = HydraConfig.get().runtime.output_dir
    summary = train(cfg, run_dir)
    print(f"trained {cfg.algo} on {cfg.env.id} in {summary['train_seconds']:.0f} s: eval mean return "
          f"{summary['eval_mean_return']:.1f}, mean length {summary['eval_mean_length']:.0f}")
    if cfg.install:
        print(f"installed in {install_reference(run_dir, cfg.env.name)}")
    return summary


if __name__ == "__main__":
    main()
