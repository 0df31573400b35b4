"""``python -m soppi_gym.train_reference env=walker2d``: train the PPO reference gait a task tracks; with
``install=true``, install it in the package.

It is :func:`soppi_gym.train_sb3.train` (SB3 PPO at its defaults with ``VecNormalize``, 1M steps), which
writes the pickle-free export (``policy.json``, ``policy.pt``, ``vecnormalize.npz``), SB3's own files and
``train_result.json`` into the run folder (``logs/train_reference/<env>_<seed>/``). By default nothing else is
written: use the run folder as ``reference=<run folder>``. Only ``install=true`` copies the export and
``train_result.json`` into ``soppi_gym/assets/reference/<env.name>/`` — over the shipped reference, which
:func:`soppi_gym.agents.reference.default_reference_path` loads for every walker agent — and says so. The
shipped files were made by this command; see the README section "Walker2d task".
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from soppi_gym.agents.reference import REFERENCE_DIR
from soppi_gym.agents.sb3_files import POLICY_FILE, STATISTICS_FILE, WEIGHTS_FILE, is_safe_export, load_safe_policy
from soppi_gym.train_sb3 import train

__all__ = ["INSTALLED_FILES", "install_reference", "main"]

log = logging.getLogger(__name__)

INSTALLED_FILES = (POLICY_FILE, WEIGHTS_FILE, STATISTICS_FILE, "train_result.json")
"""What :func:`install_reference` copies (the pickle-free export and the training summary; never a pickle).
``vecnormalize.npz`` only when the run has one (``normalize=true``); a stale one in the target is removed."""


def install_reference(run_dir: str | Path, env_name: str, target_root: str | Path = REFERENCE_DIR) -> Path:
    """Copy a training run's pickle-free export and summary into ``target_root/env_name`` (default: the
    package's ``assets/reference/``, replacing a shipped reference there); returns the folder.

    Raises:
        FileNotFoundError: when the run folder lacks the export or ``train_result.json``.
        ValueError: when the run folder's export does not load (checked before anything is replaced).
    """
    run_dir = Path(run_dir)
    for name in INSTALLED_FILES:
        if name != STATISTICS_FILE and not (run_dir / name).is_file():
            raise FileNotFoundError(f"{run_dir / name} is missing: the training run did not finish")
    if not is_safe_export(run_dir):
        raise ValueError(f"{run_dir} is not a pickle-free export")
    load_safe_policy(run_dir)  # refuse to install an export that does not load
    target = Path(target_root) / env_name
    target.mkdir(parents=True, exist_ok=True)
    for name in INSTALLED_FILES:
        if not (run_dir / name).is_file():  # no statistics (normalize=false)
            (target / name).unlink(missing_ok=True)
            continue
        staging = target / f".{name}.tmp"
        shutil.copyfile(run_dir / name, staging)
        staging.replace(target / name)  # atomic per file
    return target


@hydra.main(version_base="1.3", config_path="hydra_configs", config_name="train_reference")
def main(cfg: DictConfig) -> Any:
    """Hydra entry point: train, evaluate, and install only with ``install=true``."""
    install = cfg.get("install", False)
    if not isinstance(install, bool):
        raise ValueError(f"install must be true or false, got {install!r}")
    run_dir = HydraConfig.get().runtime.output_dir
    summary = train(cfg, run_dir)
    print(f"trained {cfg.algo} on {cfg.env.id} in {summary['train_seconds']:.0f} s: eval mean return "
          f"{summary['eval_mean_return']:.1f}, mean length {summary['eval_mean_length']:.0f}")
    if install:
        target = install_reference(run_dir, cfg.env.name)
        message = (f"install=true: installed the reference into the package at {target}, replacing the one "
                   f"shipped there (every {cfg.env.name} agent now loads it by default)")
    else:
        message = (f"saved the reference in the run folder {run_dir} (use it with reference={run_dir}); the "
                   f"package's shipped reference is unchanged (install=true replaces it)")
    log.info(message)
    print(message)
    return summary


if __name__ == "__main__":
    main()
