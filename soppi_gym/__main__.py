"""The experiments app: ``python -m soppi_gym agent=soppi env=cartpole_swingup seed=0`` (or ``soppi-gym``).

Sweeps: ``python -m soppi_gym -m agent=mppi,soppi 'seed=range(10)'`` (add ``hydra/launcher=joblib`` for
parallel processes); whole experiments: ``python -m soppi_gym +experiment=paper_cartpole``. Each run
writes ``result.json`` into its folder; ``python -m soppi_gym.report DIR`` tabulates them. A run whose
folder holds the record of the same run is skipped; one of other settings goes to ``<folder>_<n>``
(see :mod:`soppi_gym.experiments.identity`).

Planners and SB3 policies share a sweep through per-agent settings (``agents.<agent name>.<key>=value``):
``python -m soppi_gym -m agent=mppi,soppi,sb3 agents.sb3.path=<export folder> 'seed=range(2)'``; ``env=`` takes an
env config's name or a registered Gymnasium id (``env=Hopper-v5``). An unknown key, choice or agent name on the
command line (``agent.horizn=30``, ``agent=mpi``) exits with status 2 and one line naming the closest valid names
(:func:`soppi_gym.experiments.overrides.check_command_line`).
"""

from __future__ import annotations

import sys
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from soppi_gym.experiments.app import execute_run  # also registers the resolvers, env ids and the agents mapping
from soppi_gym.experiments.overrides import OverrideError, check_command_line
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
    when a job failed. An unknown key, config-group choice or agent name exits with status 2 and one line
    that names the closest valid names, before any job runs."""
    try:
        check_command_line(sys.argv[1:], config_name="config")
    except OverrideError as error:
        print(f"soppi-gym: error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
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
