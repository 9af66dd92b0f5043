"""Simulate panel: initial state (inside / boundary / outside the DA, or typed),
run as a job (progress, Cancel), then play / pause / scrub / speed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from tsstudio.errors import SpecError
from tsstudio.panels.playback import add_player_controls
from tsstudio.panels.progress import JobControls, add_job_controls
from tsstudio.panels.units import from_display

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext
    from tsstudio.sim.trace import Trace

__all__ = ["STARTS", "SimulateHandles", "build", "parse_state"]

STARTS = {
    "inside the DA": "inside",
    "on the DA boundary": "boundary",
    "outside the DA": "outside",
    "typed": "typed",
}


@dataclass
class SimulateHandles:
    """The Simulate panel's widgets."""

    start: viser.GuiDropdownHandle
    typed: viser.GuiTextHandle
    t_end: viser.GuiNumberHandle
    run: viser.GuiButtonHandle
    cancel: viser.GuiButtonHandle
    progress: viser.GuiProgressBarHandle
    phase: viser.GuiMarkdownHandle
    result: viser.GuiMarkdownHandle
    play: viser.GuiButtonHandle
    time: viser.GuiSliderHandle
    speed: viser.GuiDropdownHandle
    clock: viser.GuiMarkdownHandle

    @property
    def job(self) -> JobControls:
        """The job widgets (for the job view)."""
        return JobControls(
            self.run, self.cancel, self.progress, self.phase, self.result
        )


def parse_state(text: str, units: tuple[str, ...]) -> list[float]:
    """Comma-separated values in display units (deg) to SI (rad).

    A wrong count is passed on unconverted (the compute side names the count).
    """
    try:
        raw = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise SpecError(
            f"simulate.x0 = {text!r}: numbers separated by commas"
        ) from None
    if len(raw) != len(units):
        return raw
    return [from_display(v, u) for v, u in zip(raw, units, strict=True)]


def build(gui: viser.GuiApi, ctx: StudioContext) -> SimulateHandles:
    """The Simulate panel; Simulate starts a job, the player shows its trace."""
    s = ctx.session
    with gui.add_folder("Simulate"):
        start = gui.add_dropdown(
            "Start", options=tuple(STARTS), initial_value="on the DA boundary"
        )
        typed = gui.add_text(
            "x0 (display units)",
            initial_value="",
            hint="comma-separated, one value per state; angles in deg",
        )
        t_end = gui.add_number(
            "t_end [s]", initial_value=5.0, min=0.1, max=120.0, step=0.1
        )
        job = add_job_controls(gui, "Simulate", "Cancel simulation")
        pc = add_player_controls(
            gui, ctx, 5.0, 1 / 30, ("0.25x", "0.5x", "1x", "2x"), "1x"
        )
        play, time, speed, clock = pc.play, pc.time, pc.speed, pc.clock

    h = SimulateHandles(
        start,
        typed,
        t_end,
        job.run,
        job.cancel,
        job.progress,
        job.phase,
        job.result,
        play,
        time,
        speed,
        clock,
    )
    view = ctx.job_view("simulation")
    view.bind(job)

    def on_done(trace: Trace) -> str:
        if ctx.session.trace is not trace:  # another design or project came
            return "discarded: the design changed meanwhile"
        if len(trace.t) > 0:
            ctx.show_trace(trace)
        if trace.failure:  # the integrator stopped early: the run is shorter
            view.set_result(
                f"⚠ **stopped early**: {trace.failure} ({len(trace.t)} frames)"
            )
            ctx.notify("Simulation stopped early", trace.failure, "red")
            return "⚠ the integration stopped before t_end"
        view.set_result(f"{trace.t[-1]:g} s simulated ({len(trace.t)} frames)")
        return "done"

    @job.run.on_click
    def _(_: viser.GuiEvent) -> None:
        kind = STARTS[start.value]
        try:
            vals = None
            if kind == "typed":
                vals = parse_state(typed.value, s.plant_info().state_units)
            x0 = ctx.compute.initial_state(kind, vals)
            t = float(t_end.value)
            view.run(
                lambda p, done, err: ctx.compute.start_simulation(
                    x0, t, on_progress=p, on_done=done, on_error=err
                ),
                on_done,
            )
        except SpecError as err:
            view.set_phase(f"⚠ {err}")
            ctx.notify("Cannot simulate", str(err), "red")

    @job.cancel.on_click
    def _(_: viser.GuiEvent) -> None:
        view.cancel()

    return h
