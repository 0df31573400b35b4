"""A Hydra callback that reports a sweep's progress: one line per finished job (ran, skipped or failed, and
the sweep's counts so far) and a summary at the end that lists the failed jobs. Enabled in the app's config
(``hydra.callbacks.progress``).

It works with any launcher, also those that run jobs in other processes (joblib, submitit): each job appends
one JSON line to ``<sweep dir>/.sweep_jobs.jsonl`` (an append of one short line is atomic), and counts are
read back from that file, so every process sees the whole sweep. Hydra stops calling callbacks when a job
failed (its sweeper re-raises the job's error after the batch), so the app's entry point calls
:func:`finish_sweep` on its way out; the summary is printed once either way.
"""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path
from typing import Any

from hydra.core.utils import JobStatus
from hydra.experimental.callback import Callback
from hydra.types import RunMode

__all__ = ["JOBS_FILE", "SweepProgress", "finish_sweep", "note_job_outcome", "sweep_counts"]

log = logging.getLogger("soppi_gym.sweep")

JOBS_FILE = ".sweep_jobs.jsonl"
"""One line per finished job of the current sweep, in the sweep folder (started afresh by each sweep)."""

_outcome: dict[str, str | None] = {"last": None}  # "ran" or "skipped", noted by the job in this process
_active: list[SweepProgress] = []  # the sweep of this process (the launcher's), for finish_sweep


def note_job_outcome(outcome: str) -> None:
    """Called by the app's job: ``"ran"`` or ``"skipped"`` (read by the callback when the job ends)."""
    if outcome not in ("ran", "skipped"):
        raise ValueError(f"outcome must be 'ran' or 'skipped', got {outcome!r}")
    _outcome["last"] = outcome


def _append(path: Path, entry: dict[str, Any]) -> None:
    line = (json.dumps(entry) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line)
    finally:
        os.close(fd)


def _entries(path: Path) -> list[dict[str, Any]]:
    try:
        lines = path.read_text().splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        try:
            out.append(json.loads(line))
        except ValueError:
            continue  # a line being written
    return out


def sweep_counts(sweep_dir: str | Path) -> dict[str, Any]:
    """``{"ran", "skipped", "failed", "failures": [(overrides, error), ...]}`` of the sweep in ``sweep_dir``."""
    entries = _entries(Path(sweep_dir) / JOBS_FILE)
    counts: dict[str, Any] = {"ran": 0, "skipped": 0, "failed": 0, "failures": []}
    for entry in entries:
        status = entry.get("status")
        if status in ("ran", "skipped", "failed"):
            counts[status] += 1
        if status == "failed":
            counts["failures"].append((entry.get("overrides", ""), entry.get("error", "")))
    return counts


class SweepProgress(Callback):
    """Counts a sweep's jobs as they end, across processes (see the module docstring)."""

    def __init__(self) -> None:
        self.started = time.time()
        self.sweep_dir: Path | None = None
        self.summarized = False

    def on_multirun_start(self, config: Any, **kwargs: Any) -> None:
        """Start the sweep's job file afresh and remember the sweep for the summary."""
        self.started = time.time()
        self.sweep_dir = Path(str(config.hydra.sweep.dir))
        self.sweep_dir.mkdir(parents=True, exist_ok=True)
        (self.sweep_dir / JOBS_FILE).write_text("")
        self.summarized = False
        _active[:] = [self]
        log.info("sweep into %s", self.sweep_dir)

    def on_job_end(self, config: Any, job_return: Any, **kwargs: Any) -> None:
        """Append this job's outcome and print the sweep's counts so far."""
        sweep_dir = Path(str(config.hydra.sweep.dir))
        overrides = " ".join(config.hydra.overrides.task)
        if getattr(job_return, "status", None) == JobStatus.FAILED:
            error = getattr(job_return, "_return_value", None)
            entry = {"status": "failed", "overrides": overrides, "error": f"{type(error).__name__}: {error}"}
        else:
            entry = {"status": _outcome["last"] or "ran", "overrides": overrides}
        _outcome["last"] = None
        if config.hydra.mode != RunMode.MULTIRUN:  # a single run
            return
        sweep_dir.mkdir(parents=True, exist_ok=True)
        _append(sweep_dir / JOBS_FILE, entry)
        counts = sweep_counts(sweep_dir)
        done = counts["ran"] + counts["skipped"] + counts["failed"]
        log.info("[%d jobs: %d ran, %d skipped, %d failed, %.0f s] %s%s", done, counts["ran"], counts["skipped"],
                 counts["failed"], time.time() - self.started, overrides,
                 f" FAILED ({entry['error']})" if entry["status"] == "failed" else "")

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        """Print the summary (and the failures)."""
        self.summarize()

    def summarize(self) -> None:
        """The sweep's summary line and one line per failed job; printed once."""
        if self.summarized or self.sweep_dir is None:
            return
        self.summarized = True
        counts = sweep_counts(self.sweep_dir)
        total = counts["ran"] + counts["skipped"] + counts["failed"]
        level = logging.ERROR if counts["failed"] else logging.INFO
        log.log(level, "sweep finished: %d jobs, %d ran, %d skipped, %d failed, in %.0f s (%s)", total, counts["ran"],
                counts["skipped"], counts["failed"], time.time() - self.started, self.sweep_dir)
        for overrides, error in counts["failures"]:
            log.error("failed: %s: %s", overrides, error)


def finish_sweep() -> None:
    """Print the summary of this process's sweep if Hydra did not (a failed job ends a sweep early)."""
    for progress in _active:
        progress.summarize()
    _active.clear()
