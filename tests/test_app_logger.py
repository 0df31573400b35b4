"""The app's ``logger=`` (issue 18 §3): SB3's configure logger (stdout, CSV, TensorBoard) of each step's env cost,
ms per step and the planner's λ, ESS and SVGD move sizes, in ``<run folder>/logs``; not part of the run's
identity."""

from __future__ import annotations

import csv

import pytest
from hydra import compose, initialize_config_module

import soppi_gym  # noqa: F401
from soppi_gym.experiments.app import LOG_DIR, execute_run, logger_formats

TINY = ["agent.num_samples=8", "agent.horizon=4", "episode_steps=3", "progress=false"]


def _compose(overrides):
    with initialize_config_module(config_module="soppi_gym.hydra_configs", version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def _rows(folder):
    with open(folder / LOG_DIR / "progress.csv") as handle:
        return list(csv.DictReader(handle))


def test_the_app_logs_every_step_of_a_planner(tmp_path):
    outcome = execute_run(_compose(["agent=soppi", *TINY, "logger=[csv,tensorboard]"]), tmp_path / "run")
    rows = _rows(outcome.run_dir)
    assert len(rows) == 3 and [int(r["time/ms_per_step"] != "") for r in rows] == [1, 1, 1]
    costs = [float(r["env/cost"]) for r in rows]
    assert costs == pytest.approx(list(outcome.record["series"]["cost"]))
    for key in ("plan/ms", "plan/temperature", "plan/ess", "plan/driving_step", "plan/repulsive_step"):
        assert all(r[key] != "" for r in rows), key
    assert list((outcome.run_dir / LOG_DIR).glob("events.out.tfevents.*"))
    # the logger is no part of the identity: the same run without it is skipped
    again = execute_run(_compose(["agent=soppi", *TINY]), tmp_path / "run")
    assert again.skipped and again.run_dir == outcome.run_dir


def test_without_logger_nothing_is_written(tmp_path):
    outcome = execute_run(_compose(["agent=mppi", *TINY]), tmp_path / "run")
    assert not (outcome.run_dir / LOG_DIR).exists()


@pytest.mark.parametrize("value", ["tensorbord", "csv,wandb", [], 3])
def test_a_bad_logger_is_refused_by_name(value, tmp_path):
    with pytest.raises(ValueError, match="logger must be null or one or more of"):
        logger_formats(value)
    if isinstance(value, str):
        with pytest.raises(ValueError, match="logger must be"):
            execute_run(_compose(["agent=mppi", *TINY, f"logger={value!r}"]), tmp_path / "run")


def test_logger_formats():
    assert logger_formats(None) == [] and logger_formats(False) == []
    assert logger_formats("stdout") == ["stdout"]
    assert logger_formats("csv,tensorboard,csv") == ["csv", "tensorboard"]
    assert logger_formats(["json", "log"]) == ["json", "log"]
