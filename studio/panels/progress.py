"""A long job in the GUI: Run / Cancel buttons, a progress bar, its phase and result.

:class:`JobView` keeps the state of one kind of job (running, fraction, phase,
last result) for one client and draws it into the widgets of the panel that is
built at the moment (:class:`JobControls`): panels are rebuilt after project
changes while a job may run, and the new widgets show the same state. Results
and errors arrive on the job's worker thread; the view takes the GUI lock.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import viser

from tsstudio.errors import InfeasibleError, TSStudioError
from tsstudio.jobs import Busy, Cancelled, Job, Progress

__all__ = ["JobControls", "JobView", "add_job_controls"]

log = logging.getLogger(__name__)

DRAW_HZ = 10.0
"""Most redraws of a job's progress per second (each is a websocket message)."""

Submit = Callable[
    [Progress, Callable[[Any], None], Callable[[BaseException], None]], Job
]
"""``submit(on_progress, on_done, on_error) -> Job`` (a ``Compute.start_*`` call)."""


@dataclass
class JobControls:
    """The widgets of one job in a panel."""

    run: viser.GuiButtonHandle
    cancel: viser.GuiButtonHandle
    progress: viser.GuiProgressBarHandle
    phase: viser.GuiMarkdownHandle
    result: viser.GuiMarkdownHandle


def add_job_controls(
    gui: viser.GuiApi,
    run_label: str,
    cancel_label: str,
    result: str = "",
    color: str | None = None,
) -> JobControls:
    """Run and Cancel buttons, a hidden progress bar, phase and result texts."""
    run = gui.add_button(run_label, color=color)
    cancel = gui.add_button(cancel_label, disabled=True)
    progress = gui.add_progress_bar(0.0, visible=False)
    phase = gui.add_markdown("")
    res = gui.add_markdown(result)
    return JobControls(run, cancel, progress, phase, res)


class JobView:
    """The GUI state of one kind of job ("Synthesis", "Simulation", …).

    Parameters
    ----------
    title : str
        Capitalised job name for notifications ("Simulation cancelled").
    lock : threading.RLock
        The client's GUI lock.
    notify : callable
        ``notify(title, body, color)`` in the client's browser.
    """

    def __init__(
        self,
        title: str,
        lock: threading.RLock,
        notify: Callable[[str, str, str], None],
    ) -> None:
        self.title = title
        self.lock = lock
        self.notify = notify
        self.controls: JobControls | None = None
        self.job: Job | None = None
        self.running = False
        self.fraction = 0.0
        self.phase = ""
        self.result: str | None = None
        self._next = 0.0

    # -- drawing -------------------------------------------------------------
    def bind(self, controls: JobControls) -> None:
        """Draw the state into freshly built widgets (and keep them)."""
        with self.lock:
            self.controls = controls
            if self.result is not None:
                controls.result.content = self.result
            self._draw()

    def _draw(self) -> None:
        c = self.controls
        if c is None:
            return
        c.run.disabled = self.running
        c.cancel.disabled = not self.running
        c.progress.visible = self.running
        c.progress.value = float(min(100.0, max(0.0, 100.0 * self.fraction)))
        c.phase.content = self.phase

    def set_phase(self, text: str) -> None:
        """Show a phase or message line (e.g. a refused input)."""
        with self.lock:
            self.phase = text
            self._draw()

    def set_result(self, text: str) -> None:
        """Show a result text."""
        with self.lock:
            self.result = text
            if self.controls is not None:
                self.controls.result.content = text

    # -- running ---------------------------------------------------------------
    def run(
        self,
        submit: Submit,
        on_done: Callable[[Any], str],
    ) -> Job | None:
        """Start a job and show its progress, result or error.

        Parameters
        ----------
        submit : callable
            ``submit(on_progress, on_done, on_error) -> Job``; a SpecError it
            raises (bad input) propagates and nothing is shown as running.
        on_done : callable
            Gets the result (on the worker thread, GUI lock held) and returns
            the phase line to show ("done in 0.5 s").

        Returns
        -------
        Job or None
            None if another job was running (Busy, shown as a message).
        """
        with self.lock:
            previous = (self.running, self.fraction, self.phase)
            self.running, self.fraction, self.phase = True, 0.0, "starting…"
            self._draw()
        try:
            job = submit(self._progress, lambda r: self._done(r, on_done), self._error)
        except Busy as err:
            with self.lock:
                self.running, self.fraction, self.phase = False, 0.0, f"⚠ {err}"
                self._draw()
            self.notify("Busy", str(err), "yellow")
            return None
        except BaseException:
            with self.lock:
                self.running, self.fraction, self.phase = previous
                self._draw()
            raise
        self.job = job
        return job

    def cancel(self) -> None:
        """Ask the running job to stop."""
        with self.lock:
            job = self.job
            if job is None or not self.running:
                return
            job.cancel()
            self.phase = "cancelling…"
            self._draw()

    def _progress(self, phase: str, frac: float) -> None:
        text = f"{phase}… {100 * frac:.0f} %" if frac > 0 else f"{phase}…"
        now = time.monotonic()
        with self.lock:
            if not self.running or text == self.phase:
                return
            if text.split("…")[0] == self.phase.split("…")[0] and now < self._next:
                return  # same phase: at most DRAW_HZ redraws a second
            self._next = now + 1.0 / DRAW_HZ
            self.fraction = frac
            self.phase = text
            self._draw()

    def _done(self, result: Any, on_done: Callable[[Any], str]) -> None:
        with self.lock:
            self.running = False
            self.phase = "showing the result…"  # drawing a scene can take a second
            self._draw()
            try:
                text = on_done(result)
            except Exception as err:  # shown, never lost on the worker
                log.error("%s: showing the result failed", self.title, exc_info=err)
                text = f"⚠ internal error: {type(err).__name__}: {err}"
            self.phase = text
            self._draw()

    def _error(self, err: BaseException) -> None:
        with self.lock:
            self.running = False
            if isinstance(err, Cancelled):
                self.phase = "cancelled"
                note = (f"{self.title} cancelled", "nothing changed", "yellow")
            elif isinstance(err, InfeasibleError):
                self.phase = f"⚠ {err.label}: {err}"
                note = (err.label.capitalize(), str(err), "red")
            elif isinstance(err, TSStudioError):
                self.phase = f"⚠ {err}"
                note = (f"{self.title} failed", str(err), "red")
            else:
                log.error("%s failed", self.title, exc_info=err)
                self.phase = f"⚠ internal error: {type(err).__name__}: {err}"
                note = ("Internal error", f"{type(err).__name__}: {err}", "red")
            # the notification first: whoever sees the phase sees the note too
            self.notify(*note)
            self._draw()
