"""Long work off the GUI thread: progress, cancel, result or error.

Architecture.md §6: the GUI never freezes; Cancel stops the job. A job is a
callable ``fn(progress)``; the engine calls ``progress(phase, fraction)`` at its
checkpoints, and that call raises :class:`Cancelled` once Cancel was pressed, so
the job unwinds at its next checkpoint and nothing it computed is kept.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from tsstudio.errors import TSStudioError

__all__ = [
    "Busy",
    "Cancelled",
    "FairGate",
    "Job",
    "JobRunner",
    "Progress",
    "Shared",
    "Tell",
]

log = logging.getLogger(__name__)


class Cancelled(Exception):
    """Raised inside a job when its Cancel was pressed."""


class Busy(TSStudioError):
    """Another job of the same session is still running."""


Progress = Callable[[str, float], None]
"""``progress(phase, fraction)``: fraction in [0, 1]; raises Cancelled if cancelled."""


@dataclass
class Job:
    """A submitted job: ``cancel()`` asks it to stop at its next progress report."""

    name: str
    cancel_event: threading.Event = field(default_factory=threading.Event)
    future: Future | None = None
    phase: str = "queued"
    fraction: float = 0.0
    delivering: bool = False
    """The work is over and its result or error is being delivered."""

    def cancel(self) -> None:
        """Ask the job to stop (it raises Cancelled at its next checkpoint)."""
        self.cancel_event.set()

    @property
    def cancelled(self) -> bool:
        """Whether Cancel was pressed."""
        return self.cancel_event.is_set()

    @property
    def done(self) -> bool:
        """Whether the job has finished (result, error or cancelled)."""
        return self.future is not None and self.future.done()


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
        exclusive: bool = False,
    ) -> Job:
        """Run ``fn(progress)`` on the worker; ``progress`` raises Cancelled once
        cancelled.

        Parameters
        ----------
        name : str
            What the job does, for messages ("simulation").
        fn : callable
            The work; gets the job's ``progress(phase, fraction)``.
        on_progress, on_done, on_error : callable, optional
            Called on the worker thread with each report, the result, or the
            exception (Cancelled when cancelled).
        exclusive : bool
            Refuse (raise Busy) while another job runs instead of queueing.

        Returns
        -------
        Job
        """
        job = Job(name)

        def progress(phase: str, frac: float) -> None:
            if job.cancelled:
                raise Cancelled(name)
            job.phase, job.fraction = phase, frac
            if on_progress is not None:
                on_progress(phase, frac)

        def run() -> Any:
            try:
                if job.cancelled:  # cancelled while queued
                    raise Cancelled(name)
                result = fn(progress)
            except BaseException as err:  # delivered to the GUI, never lost
                job.delivering = True
                if on_error is not None:
                    on_error(err)
                else:
                    log.exception("job %s failed", name)
                return None
            job.delivering = True
            if on_done is not None:
                on_done(result)
            return result

        with self._lock:
            cur = self.current
            if exclusive and cur is not None and not (cur.done or cur.delivering):
                raise Busy(f"busy: the {cur.name} is still running; cancel it first")
            self.current = job
            job.future = self._pool.submit(run)
        return job

    def busy(self) -> bool:
        """Whether the last submitted job is still queued or running."""
        job = self.current
        return job is not None and not job.done

    def cancel(self) -> None:
        """Cancel the last submitted job."""
        job = self.current
        if job is not None:
            job.cancel()

    def shutdown(self) -> None:
        """Cancel the running job and stop the worker (without waiting)."""
        self.cancel()
        self._pool.shutdown(wait=False, cancel_futures=True)


class FairGate:
    """At most ``slots`` jobs at once over all sessions, admitted first come,
    first served (the studio's share of the cluster: one job per worker process).

    Parameters
    ----------
    slots : int
        Jobs that may hold a slot at the same time (>= 1).
    """

    def __init__(self, slots: int) -> None:
        if int(slots) < 1:
            raise ValueError(f"slots = {slots}: must be >= 1")
        self.slots = int(slots)
        self._cond = threading.Condition()
        self._queue: deque[object] = deque()
        self._running = 0

    @property
    def running(self) -> int:
        """Jobs holding a slot now."""
        return self._running

    @property
    def waiting(self) -> int:
        """Jobs queued for a slot now."""
        return len(self._queue)

    @contextlib.contextmanager
    def slot(
        self, waiting: Callable[[int], None] | None = None, poll_s: float = 0.1
    ) -> Iterator[None]:
        """Hold a slot for the block, after every job that asked before.

        ``waiting(ahead)`` is called about every ``poll_s`` while queued, with the
        number of jobs queued ahead; an exception it raises (Cancelled) leaves
        the queue and propagates.
        """
        ticket = object()
        with self._cond:
            self._queue.append(ticket)
        try:
            while True:
                with self._cond:
                    ahead = self._queue.index(ticket)
                    if ahead == 0 and self._running < self.slots:
                        self._queue.popleft()
                        self._running += 1
                        break
                    self._cond.wait(poll_s)
                if waiting is not None:
                    waiting(ahead)
        except BaseException:
            with self._cond:
                if ticket in self._queue:
                    self._queue.remove(ticket)
                self._cond.notify_all()
            raise
        try:
            yield
        finally:
            with self._cond:
                self._running -= 1
                self._cond.notify_all()


Tell = Callable[[str, tuple], None]
"""``tell(kind, args)``: a job's message before its result (a stage's arguments)."""


class _Flight:
    """One shared job: what it told, its latest progress, its end."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.told: list[tuple[str, tuple]] = []
        self.phase, self.fraction = "waiting for a worker", 0.0
        self.done = False
        self.result: Any = None
        self.error: BaseException | None = None
        self.followers = 0
        self.stop = threading.Event()


class Shared:
    """Identical jobs in flight, computed once (a class on one studio: every
    client presses Run on the same preset).

    ``run(key, work, progress, tell)`` joins the job of ``key`` that is running
    or starts it: ``work(progress, tell)`` runs once, in a thread of its own;
    each caller gets every ``tell`` message (those told before it joined
    first), the job's progress while it waits, and the job's result or error.
    A caller that is cancelled (its ``progress`` raises Cancelled) leaves; the
    job stops at its next checkpoint once every caller has left, and a new
    call of the same key then starts a new job. Finished results are not kept:
    a later call computes afresh.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._flights: dict[object, _Flight] = {}

    @property
    def running(self) -> int:
        """Jobs in flight now."""
        with self._lock:
            return len(self._flights)

    def followers(self, key: object) -> int:
        """Callers waiting on ``key``'s job now (0: none in flight)."""
        with self._lock:
            fl = self._flights.get(key)
            return 0 if fl is None else fl.followers

    def run(
        self,
        key: object,
        work: Callable[[Progress, Tell], Any],
        progress: Progress | None = None,
        tell: Tell | None = None,
        poll_s: float = 0.1,
    ) -> Any:
        with self._lock:
            fl = self._flights.get(key)
            start = fl is None
            if fl is None:
                fl = self._flights[key] = _Flight()
            fl.followers += 1
        if start:
            threading.Thread(
                target=self._fly,
                args=(key, fl, work),
                daemon=True,
                name="tsstudio-shared",
            ).start()
        seen = 0
        try:
            while True:
                with fl.cond:
                    fl.cond.wait_for(
                        lambda n=seen: fl.done or len(fl.told) > n, poll_s
                    )
                    news, seen = fl.told[seen:], len(fl.told)
                    phase, frac, done = fl.phase, fl.fraction, fl.done
                for kind, args in news:
                    if tell is not None:
                        tell(kind, args)
                if done:
                    break
                if progress is not None:
                    progress(phase, frac)  # raises Cancelled once this caller is
        except BaseException:
            self._leave(key, fl)
            raise
        with self._lock:
            fl.followers -= 1
        if fl.error is not None:
            raise fl.error
        return fl.result

    def _leave(self, key: object, fl: _Flight) -> None:
        """A caller gives up: the last one stops the job (a new call starts anew)."""
        with self._lock:
            fl.followers -= 1
            if fl.followers == 0 and not fl.done:
                fl.stop.set()
                if self._flights.get(key) is fl:
                    del self._flights[key]

    def _fly(
        self, key: object, fl: _Flight, work: Callable[[Progress, Tell], Any]
    ) -> None:
        def progress(phase: str, frac: float) -> None:
            if fl.stop.is_set():
                raise Cancelled("shared job")
            with fl.cond:
                fl.phase, fl.fraction = phase, frac

        def tell(kind: str, args: tuple) -> None:
            with fl.cond:
                fl.told.append((kind, args))
                fl.cond.notify_all()

        try:
            result, error = work(progress, tell), None
        except BaseException as e:  # noqa: BLE001 - handed to every caller
            result, error = None, e
        with self._lock:
            if self._flights.get(key) is fl:
                del self._flights[key]
        with fl.cond:
            fl.result, fl.error, fl.done = result, error, True
            fl.cond.notify_all()
