"""The experiments app: ``python -m soppi_gym agent=soppi env=cartpole_swingup seed=0`` (or ``soppi-gym``).

Sweeps: ``python -m soppi_gym -m agent=mppi,soppi 'seed=range(10)'`` (add ``hydra/launcher=joblib`` for
parallel processes); whole experiments: ``python -m soppi_gym +experiment=paper_cartpole``. Each run
writes ``result.json`` into its folder; ``python -m soppi_gym.report DIR`` tabulates them. A run whose
folder holds the record of the same run is skipped; one of other settings goes to ``<folder>_<n>``
(see :mod:`soppi_gym.experiments.identity`).
"""

from __future__ import annotations

from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from soppi_gym.experiments.app import execute_run  # also registers the config's resolvers
from soppi_gym.experiments.sweep_progress import finish_sweep, note_job_outcome

__all__ = ["main", "objective_value"]


@hydra.main(version_base="1.3", config_path="hydra_configs", config_name="config")
def _job(cfg: DictConfig) -> Any:
    # one experiment (Hydra calls this once per job of a sweep)
    outcome = execute_run(cfg, HydraConfig.get().runtime.output_dir)
    note_job_outcome("skipped" if outcome.skipped else "ran")
    return objective_value(outcome.record, cfg.get("objective"))


def main() -> Any:
    """The app's entry point: Hydra's command line; a sweep prints its summary (and its failed jobs) even
    when a job failed."""
    try:
        return _job()
    finally:
        finish_sweep()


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
