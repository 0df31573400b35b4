"""A Hydra callback that reports a sweep's progress: one line per finished job (done, skipped or
failed, and how many so far) and a summary at the end. Enabled in the app's config
(``hydra.callbacks.progress``)."""

from __future__ import annotations

import logging
import time
from typing import Any

from hydra.experimental.callback import Callback

__all__ = ["SweepProgress"]

log = logging.getLogger("soppi_gym.sweep")


class SweepProgress(Callback):
    """Counts jobs as they end; works with any launcher whose jobs report back to this process."""

    def __init__(self) -> None:
        self.started = time.time()
        self.finished = 0
        self.failed = 0

    def on_multirun_start(self, config: Any, **kwargs: Any) -> None:
        self.started = time.time()
        log.info("sweep into %s", config.hydra.sweep.dir)

    def on_job_end(self, config: Any, job_return: Any, **kwargs: Any) -> None:
        from hydra.core.utils import JobStatus

        if getattr(job_return, "status", None) == JobStatus.FAILED:
            self.failed += 1
        else:
            self.finished += 1
        log.info("[%d done, %d failed, %.0f s] %s", self.finished, self.failed, time.time() - self.started,
                 " ".join(config.hydra.overrides.task))

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        if self.finished or self.failed:
            log.info("sweep finished: %d jobs done, %d failed, in %.0f s", self.finished, self.failed,
                     time.time() - self.started)
