"""Sweep panel: one design per value of a parameter, det Q against the value.

``alpha=0.5:4:8`` (``tsstudio.synthesis.sweep.parse_param``'s syntax) runs a
design with its verification per value as a job (``Compute.start_sweep``, on
the studio's cluster); the result is a plot of det Q against the swept value,
each point coloured by its verdict as the verdict badge is (green certified,
yellow sample-backed, red refuted), and one Load button per point, labelled
with its value and verdict: viser's plots (uPlot, Plotly) send no click
events, so the buttons stand in for a click on a point. Loading makes that
design the session's, with its settings.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import viser

from tsstudio.errors import SpecError
from tsstudio.panels.progress import add_job_controls
from tsstudio.panels.synthesis import COLOR, describe

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext

__all__ = ["DEFAULT", "VERDICT_COLORS", "SweepHandles", "build", "load_point"]

DEFAULT = "alpha=0.5:4:5"
"""The sweep offered at first: 5 decay rates from 0.5 to 4 1/s."""
VERDICT_COLORS = {
    "certified": "#2f9e44",
    "sample-backed": "#f2b705",
    "refuted": "#e03131",
}
"""Point colours of each verdict (those of the verdict badge 🟢 🟡 🔴)."""
HEIGHT = 200
"""Height of the sweep plot, px."""


@dataclass
class SweepHandles:
    """The Sweep panel's widgets (the plot and buttons exist after a sweep)."""

    param: viser.GuiTextHandle
    run: viser.GuiButtonHandle
    cancel: viser.GuiButtonHandle
    result: viser.GuiMarkdownHandle
    holder: viser.GuiFolderHandle
    plot: viser.GuiUplotHandle | None = None
    loads: tuple[viser.GuiButtonHandle, ...] = ()


def build(gui: viser.GuiApi, ctx: StudioContext) -> SweepHandles:
    """The Sweep panel; a finished sweep of this session is drawn at once."""
    with gui.add_folder("Sweep", expand_by_default=True):
        param = gui.add_text(
            "sweep",
            initial_value=ctx.compute.sweep_param or DEFAULT,
            hint="name=start:stop:count, e.g. alpha=0.5:4:8",
        )
        job = add_job_controls(
            gui, "Run sweep", "Cancel sweep", "no sweep yet: press Run sweep"
        )
        holder = gui.add_folder(None)
    h = SweepHandles(param, job.run, job.cancel, job.result, holder)
    view = ctx.job_view("sweep")
    view.bind(job)
    if ctx.compute.last_sweep is not None:
        _draw(gui, ctx, h, ctx.compute.last_sweep)

    @job.run.on_click
    def _(_: viser.GuiEvent) -> None:
        if ctx.compute.jobs.busy():
            ctx.notify("Busy", "a job is running; cancel it first", "yellow")
            return

        def on_done(sw: Any) -> str:
            with ctx.gui_lock:
                _draw(gui, ctx, h, sw)
            ok = sum(p.design is not None for p in sw.points)
            return f"{ok} of {len(sw.points)} designs"

        try:
            view.run(
                lambda p, done, err: ctx.compute.start_sweep(
                    param.value, on_progress=p, on_done=done, on_error=err
                ),
                on_done,
            )
        except SpecError as err:
            view.set_phase(f"⚠ {err}")
            ctx.notify("Invalid sweep", str(err), "red")

    @job.cancel.on_click
    def _(_: viser.GuiEvent) -> None:
        view.cancel()

    return h


def _draw(gui: viser.GuiApi, ctx: StudioContext, h: SweepHandles, sw: Any) -> None:
    """The plot of det Q against the swept value and the Load buttons."""
    from tsstudio.compute import VERDICTS, sweep_plot

    if h.plot is not None:
        h.plot.remove()
    for b in h.loads:
        b.remove()
    data = sweep_plot(sw)
    lines = [f"sweep of {sw.param}: {len(data.points)} points"]
    for p in data.points:
        if p.design is None:
            lines.append(f"- {sw.param} = {p.value:g}: no design ({p.error})")
    h.result.content = "\n".join(lines)
    series = tuple(
        {
            "label": verdict,
            "stroke": "rgba(0,0,0,0)",  # points only
            "width": 1,
            "points": {
                "show": True,
                "size": 10,
                "fill": VERDICT_COLORS[verdict],
                "stroke": VERDICT_COLORS[verdict],
            },
        }
        for verdict in VERDICTS
    )
    with h.holder:
        h.plot = gui.add_uplot(
            (data.x, *data.det_q),
            ({"label": sw.param}, *series),
            title=f"det Q against {sw.param}",
            scales={
                "x": {"time": False, "range": data.x_range},
                "y": {"range": data.y_range},
            },
            height=HEIGHT,
            padding=(12, 24, 0, 0),
        )
        loads = []
        for p in data.points:
            if p.design is None:
                continue
            b = gui.add_button(
                f"Load {sw.param} = {p.value:g} ({p.verdict})",
                color=COLOR.get(p.verdict),
                hint=f"det Q = {p.det_Q:.6g}, eta = {p.eta:.4g}",
            )
            b.on_click(lambda _e, p=p: load_point(ctx, sw.param, p))
            loads.append(b)
    h.loads = tuple(loads)


def load_point(ctx: StudioContext, param: str, point: Any) -> None:
    """Make a sweep point's design the session's (its settings too) and show it
    (a short job: the point's loop is rebuilt, see ``Compute.start_load``)."""
    if ctx.compute.jobs.busy():
        ctx.notify("Busy", "a job is running; cancel it first", "yellow")
        return
    view = ctx.job_view("synthesis")

    def on_done(design: Any) -> str:
        ctx.build()
        ctx.notify(
            f"Loaded {param} = {point.value:g}",
            f"{point.verdict}, det Q = {point.det_Q:.4g}",
            COLOR.get(point.verdict, "blue"),
        )
        view.set_result(describe(design))  # last: a watcher reads it as the end
        return f"loaded the sweep's design at {param} = {point.value:g}"

    try:
        view.run(
            lambda p, done, err: ctx.compute.start_load(
                point.design, on_progress=p, on_done=done, on_error=err
            ),
            on_done,
        )
    except SpecError as err:
        ctx.notify("Cannot load the design", str(err), "red")
