"""The experiments app: ``python -m soppi_gym agent=soppi env=cartpole_swingup seed=0`` (or ``soppi-gym``).

Sweeps: ``python -m soppi_gym -m agent=mppi,soppi 'seed=range(10)'`` (add ``hydra/launcher=joblib`` for
parallel processes); whole experiments: ``python -m soppi_gym +experiment=paper_cartpole``. Each run
writes ``result.json`` into its folder; ``python -m soppi_gym.report DIR`` tabulates them.
"""

from __future__ import annotations

from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig


@hydra.main(version_base="1.3", config_path="hydra_configs", config_name="config")
def main(cfg: DictConfig) -> Any:
    """Run one experiment (Hydra calls this once per job of a sweep)."""
    from soppi_gym.experiments.app import run_experiment

    record = run_experiment(cfg, HydraConfig.get().runtime.output_dir)
    return objective_value(record, cfg.get("objective"))


def objective_value(record: dict[str, Any], objective: str | None) -> Any:
    """What a job returns to Hydra's sweeper: the metrics, or with ``objective`` set (for the Optuna
    sweeper) that metric as a float; a settling time that never settled counts as the episode's length."""
    if not objective:
        return record["metrics"]
    if objective not in record["metrics"]:
        raise ValueError(f"objective must be one of {sorted(record['metrics'])}, got {objective!r}")
    value = record["metrics"][objective]
    if value is None:
        return float(len(record["series"]["t"]) * record["dt"])
    return float(value)


if __name__ == "__main__":
    main()
