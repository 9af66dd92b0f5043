"""Car-distance panels (Sec. 7.3): the scene's description, and its run.

The ACC scenes have no LMI design: the hybrid automaton of Fig. 7.12(b)
(acc/automaton) and its switched-RFS form (acc/rfs, rule base in the Rules
panel) run from a start distance and speed (``Compute.start_acc``), then play
in the car scene with the distance and the mode as a label. The flows, rates
and the rule base are reconstructions (docs/decisions.md §10), said so here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from tsstudio.errors import SpecError
from tsstudio.panels.playback import add_player_controls
from tsstudio.panels.progress import JobControls, add_job_controls

if TYPE_CHECKING:
    from tsstudio.compute import AccRun
    from tsstudio.panels.context import StudioContext

__all__ = ["AccHandles", "SPEEDS", "build", "describe", "result_text"]

KMH = 1.0 / 3.6
SPEEDS = ("1x", "10x", "40x", "100x")
"""Playback speeds (a run lasts minutes)."""
TITLES = {
    "automaton": "Car distance: hybrid automaton (Sec. 7.3, Fig. 7.12(b))",
    "rfs": "Car distance: switched RFS (Sec. 7.3, Thm 5.3.1, Table 7.2)",
}


@dataclass
class AccHandles:
    """The ACC Run panel's widgets (``time``, ``play``, ``clock`` as the
    Simulate panel's: the player drives them)."""

    distance: viser.GuiNumberHandle
    speed0: viser.GuiNumberHandle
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


def describe(kind: str) -> str:
    """Markdown of the ACC scene: what runs, its numbers and what is rebuilt."""
    from tsstudio.plants.acc import MODE_TEXT, AccParams, automaton

    p = AccParams()
    ha = automaton(p)
    lines = [
        f"**{TITLES[kind]}**",
        "",
        "⚠ a reconstruction: the mode flows and rates are authored (the thesis "
        "gives them only in Fig. 7.12(b)), the rule base of Table 7.2 is rebuilt "
        "(docs/decisions.md §10).",
        "",
        "States: x [m] (distance to the leading car), v_r [m/s] (own speed); "
        "input v_r' [m/s^2].",
        "",
        "| parameter | value |",
        "|---|---|",
    ]
    for f in dataclasses.fields(p):
        lines.append(f"| {f.name} | {getattr(p, f.name):g} |")
    lines += ["", "| mode | meaning | flow | invariant |", "|---|---|---|---|"]
    for m in ha.modes:
        lines.append(
            f"| {m.name} | {MODE_TEXT.get(m.name, '')} | "
            f"{m.flow_text} | {m.invariant_text} |"
        )
    lines += ["", "| switch | guard |", "|---|---|"]
    lines += [f"| {e.source} → {e.target} | {e.text} |" for e in ha.edges]
    return "\n".join(lines)


def result_text(run: AccRun) -> str:
    """Markdown of a finished run's comfort and region figures."""
    st = run.stats
    inside = "✔ inside" if st.inside else "✘ leaves"
    return "\n".join(
        [
            f"{run.trace.t[-1]:g} s, {len(run.trace.switches)} mode switches",
            "",
            f"max |v_r'| = **{st.max_acc:.3g} m/s²**, largest jump "
            f"{st.max_jump:.3g} m/s², rms {st.rms_acc:.3g} m/s²",
            "",
            f"x in [{st.x_range[0]:.0f}, {st.x_range[1]:.0f}] m, v_r in "
            f"[{st.v_range[0]:.2f}, {st.v_range[1]:.2f}] m/s: {inside} the "
            "automaton's ε-region",
        ]
    )


def build(gui: viser.GuiApi, ctx: StudioContext) -> AccHandles:
    """The ACC Run panel: start, run as a job, play / scrub / speed."""
    kind = ctx.session.acc or "automaton"
    (x0, v0), t0 = ctx.session.acc_start()
    with gui.add_folder("Car distance run"):
        distance = gui.add_number(
            "x0 distance [m]", initial_value=x0, min=0.0, step=1.0
        )
        speed0 = gui.add_number(
            "v_r0 [km/h]", initial_value=v0 / KMH, min=0.0, max=70.0, step=1.0
        )
        t_end = gui.add_number(
            "run t_end [s]", initial_value=t0, min=1.0, max=3600.0, step=10.0
        )
        job = add_job_controls(
            gui,
            "Run automaton" if kind == "automaton" else "Run RFS-switched loop",
            "Cancel run",
        )
        pc = add_player_controls(gui, ctx, 1200.0, 0.1, SPEEDS, "40x")
        play, time, speed, clock = pc.play, pc.time, pc.speed, pc.clock
    h = AccHandles(
        distance,
        speed0,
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
    ctx.player.speed = float(speed.value.rstrip("x"))

    def on_done(run: AccRun) -> str:
        if ctx.session.trace is not run.trace:
            return "discarded: the scene changed meanwhile"
        ctx.show_trace(run.trace)
        view.set_result(result_text(run))
        return "done"

    @job.run.on_click
    def _(_: viser.GuiEvent) -> None:
        try:
            x0 = (float(distance.value), float(speed0.value) * KMH)
            t = float(t_end.value)
            view.run(
                lambda p, done, err: ctx.compute.start_acc(
                    x0, t, on_progress=p, on_done=done, on_error=err
                ),
                on_done,
            )
        except SpecError as err:
            view.set_phase(f"⚠ {err}")
            ctx.notify("Cannot run", str(err), "red")

    @job.cancel.on_click
    def _(_: viser.GuiEvent) -> None:
        view.cancel()

    return h
