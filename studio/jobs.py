"""Long work off the GUI thread: progress, cancel, result or error.

Architecture.md §6: the GUI never freezes; Cancel stops the job.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Cancelled", "Job", "JobRunner"]

log = logging.getLogger(__name__)


class Cancelled(Exception):
    """Raised inside a job when its Cancel was pressed."""


@dataclass
class Job:
    """A running job: ``cancel()`` asks it to stop at its next progress report."""

    name: str
    cancel_event: threading.Event = field(default_factory=threading.Event)
    future: Future | None = None
    phase: str = "queued"
    fraction: float = 0.0

    def cancel(self) -> None:
        self.cancel_event.set()

    @property
    def cancelled(self) -> bool:
        return self.cancel_event.is_set()

    @property
    def done(self) -> bool:
        return self.future is not None and self.future.done()


Progress = Callable[[str, float], None]


class JobRunner:
    """One worker thread per session; jobs run one at a time, in order."""

    def __init__(self) -> None:
        self._pool = ThreadPoolExecutor(
            max_workers=1, thread_name_prefix="tsstudio-job"
        )
        self._lock = threading.Lock()
        self.current: Job | None = None

    def submit(
        self,
        name: str,
        fn: Callable[[Progress], Any],
        on_progress: Progress | None = None,
        on_done: Callable[[Any], None] | None = None,
        on_error: Callable[[BaseException], None] | None = None,
    ) -> Job:
        """Run ``fn(progress)``; ``progress`` raises Cancelled once cancelled."""
        job = Job(name)

        def progress(phase: str, frac: float) -> None:
            if job.cancelled:
                raise Cancelled(name)
            job.phase, job.fraction = phase, frac
            if on_progress is not None:
                on_progress(phase, frac)

        def run() -> Any:
            try:
                result = fn(progress)
            except BaseException as err:  # delivered to the GUI, never lost
                if on_error is not None:
                    on_error(err)
                else:
                    log.exception("job %s failed", name)
                return None
            if on_done is not None:
                on_done(result)
            return result

        with self._lock:
            self.current = job
            job.future = self._pool.submit(run)
        return job

    def busy(self) -> bool:
        job = self.current
        return job is not None and not job.done

    def cancel(self) -> None:
        job = self.current
        if job is not None:
            job.cancel()

    def shutdown(self) -> None:
        self.cancel()
        self._pool.shutdown(wait=False, cancel_futures=True)
