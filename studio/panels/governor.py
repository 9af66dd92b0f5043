"""Governor panel: GINA strategy and the desired set point on the equilibria (Ch. 6).

The set-point run is a job (``Compute.start_set_point``) with a progress bar and
Cancel; its summary and trace arrive when it is done.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from tsstudio.errors import SpecError
from tsstudio.panels.progress import JobControls, add_job_controls
from tsstudio.panels.units import display_unit, from_display, to_display

if TYPE_CHECKING:
    from tsstudio.compute import SetPointRun
    from tsstudio.panels.context import StudioContext

__all__ = ["GOVERNORS", "GovernorHandles", "build", "describe"]

GOVERNORS = {
    "optimal (Alg. 6.3.1)": "optimal",
    "single level (Thm 6.4.2)": "single-level",
    "fuzzy interpolation (Alg. 6.4.1)": "fuzzy",
    "equilibrium curve (Alg. 6.5.1)": "curve",
    "none (set point at once)": "none",
}


@dataclass
class GovernorHandles:
    """The Governor panel's widgets."""

    strategy: viser.GuiDropdownHandle
    targets: tuple[viser.GuiSliderHandle, ...]
    t_end: viser.GuiNumberHandle
    run: viser.GuiButtonHandle
    cancel: viser.GuiButtonHandle
    progress: viser.GuiProgressBarHandle
    phase: viser.GuiMarkdownHandle
    result: viser.GuiMarkdownHandle

    @property
    def job(self) -> JobControls:
        """The job widgets (for the job view)."""
        return JobControls(
            self.run, self.cancel, self.progress, self.phase, self.result
        )


def describe(summary: dict) -> str:
    """Markdown of a set-point run."""

    def f(v: object) -> str:
        return "—" if v is None else (f"{v:.3g}" if isinstance(v, float) else str(v))

    ok = summary["converged"] and not summary["violations"]
    lines = [
        f"**{'reached x_d*' if ok else 'FAILED'}** ({summary['governor']})",
        "",
        f"x_t* = x_d* at t = {f(summary['t_reach'])} s; "
        f"settling {f(summary['settling_time'])} s",
        "",
        "max |u| = "
        + ", ".join(f"{v:.3g}" for v in summary["max_abs_u"])
        + "; max |u_dot| = "
        + ", ".join(f"{v:.4g}" for v in summary["max_abs_udot"]),
    ]
    for k, v in summary["max_abs_premise"].items():
        lines += ["", f"max |{k}| = {v:.3g}"]
    lines += ["", "violations: " + ("; ".join(summary["violations"]) or "none")]
    return "\n".join(lines)


def build(gui: viser.GuiApi, ctx: StudioContext) -> GovernorHandles:
    """The Governor panel; Run starts the set-point run as a job."""
    sc = ctx.session.scenario()
    axes = ctx.compute.set_point_axes()
    with gui.add_folder("Governor (GINA)"):
        default = next(
            (k for k, v in GOVERNORS.items() if sc is not None and v == sc.governor),
            next(iter(GOVERNORS)),
        )
        strategy = gui.add_dropdown(
            "Strategy", options=tuple(GOVERNORS), initial_value=default
        )
        targets = []
        for a in axes:
            val = to_display(a.value, a.unit)
            span = max(1.0, 2 * abs(val))
            targets.append(
                gui.add_slider(
                    f"x_d: {a.name} [{display_unit(a.unit)}]",
                    min=-span,
                    max=span,
                    step=0.01,
                    initial_value=round(val, 2),
                )
            )
        t_end = gui.add_number(
            "t_end [s] ", initial_value=6.0, min=0.5, max=120.0, step=0.5
        )
        job = add_job_controls(gui, "Run set-point change", "Cancel set-point run")

    h = GovernorHandles(
        strategy,
        tuple(targets),
        t_end,
        job.run,
        job.cancel,
        job.progress,
        job.phase,
        job.result,
    )
    view = ctx.job_view("set-point run")
    view.bind(job)

    def on_done(run: SetPointRun) -> str:
        if ctx.session.trace is not run.trace:  # another design or project came
            return "discarded: the design changed meanwhile"
        tr = run.trace
        if len(tr.t) > 0:
            ctx.show_trace(tr)
        if tr.failure:  # the integration stopped early: the run is shorter
            ctx.notify("Set-point run stopped early", tr.failure, "red")
            view.set_result(  # last: a watcher reads the result as the end
                f"⚠ **stopped early**: {tr.failure}\n\n" + describe(run.summary)
            )
        else:
            view.set_result(describe(run.summary))
        return "⚠ the integration stopped before t_end" if tr.failure else "done"

    @job.run.on_click
    def _(_: viser.GuiEvent) -> None:
        values = [
            from_display(w.value, a.unit) for w, a in zip(targets, axes, strict=True)
        ]
        try:
            view.run(
                lambda p, done, err: ctx.compute.start_set_point(
                    values,
                    GOVERNORS[strategy.value],
                    float(t_end.value),
                    on_progress=p,
                    on_done=done,
                    on_error=err,
                ),
                on_done,
            )
        except SpecError as err:
            view.set_result(f"⚠ {err}")
            ctx.notify("Cannot run the set-point change", str(err), "red")

    @job.cancel.on_click
    def _(_: viser.GuiEvent) -> None:
        view.cancel()

    return h
