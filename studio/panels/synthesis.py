"""Synthesis panel: decay rate, gains, relaxation, samples; Run / Cancel; results.

The run is a job (``Compute.start_synthesis``): a progress bar with the solver's
phase, Cancel, the DA in the scene as soon as the LMIs are solved, the proof's
verdict as soon as the proof is checked (the sampled checks still running), then
the verification's final verdict, then the scene's Monte-Carlo paths.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from tsstudio.errors import SpecError
from tsstudio.panels.progress import JobControls, add_job_controls
from tsstudio.panels.verdict import BADGE, COLOR

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext
    from tsstudio.synthesis.design import Design, Proof

__all__ = [
    "GAINS",
    "PAIRS",
    "SATURATIONS",
    "SynthesisHandles",
    "build",
    "describe",
    "describe_proof",
    "result_text",
    "start",
]

GAINS = {
    "LQR per vertex (7.4)": "lqr",
    "co-design (Rmk 3.2.2)": "co-design",
    "co-design one linear F (Sec. 12.3)": "linear",
    "fixed (preset)": "fixed",
}
SATURATIONS = {
    "over-saturation (Thm 3.2.2 / 3.2.3)": "over",
    "avoid saturation (Prop. 3.2.1)": "avoid",
}
"""The treatment of saturation (``design.saturation``)."""
PAIRS = {
    "auto (i = j where B is common)": "auto",
    "i = j (Thm 3.2.3)": "diagonal",
    "every pair (Thm 3.2.2)": "all",
}
"""The Lyapunov pairs (i, j) (``design.pairs``): "diagonal" needs a common input
matrix (the engine refuses it otherwise, by name); "auto" takes i = j there and
every pair elsewhere."""


@dataclass
class SynthesisHandles:
    """The Synthesis panel's widgets."""

    alpha: viser.GuiNumberHandle
    gains: viser.GuiDropdownHandle
    lqr_q: viser.GuiTextHandle
    lqr_r: viser.GuiTextHandle
    saturation: viser.GuiDropdownHandle
    pairs: viser.GuiDropdownHandle
    samples: viser.GuiNumberHandle
    mc_runs: viser.GuiNumberHandle
    run: viser.GuiButtonHandle
    cancel: viser.GuiButtonHandle
    progress: viser.GuiProgressBarHandle
    phase: viser.GuiMarkdownHandle
    results: viser.GuiMarkdownHandle

    @property
    def job(self) -> JobControls:
        """The job widgets (for the job view)."""
        return JobControls(
            self.run, self.cancel, self.progress, self.phase, self.results
        )


def _numbers(text: str, field: str) -> list[float]:
    try:
        vals = [float(t) for t in text.replace(";", ",").split(",") if t.strip()]
    except ValueError:
        raise SpecError(
            f"{field} = {text!r}: must be numbers separated by commas"
        ) from None
    return vals




def describe(design: Design, stale: bool = False) -> str:
    """Markdown of a design's results."""
    v = design.verification
    s = design.solver
    verdict = "" if v is None else f"{BADGE[v.verdict]} **{v.verdict}**"
    head = verdict + (" (settings changed since: stale)" if stale else "")
    lines = [
        *([head, ""] if head else []),
        f"det Q = **{design.det_Q:.6g}**, η = {design.eta:.4g}, "
        f"α = {design.alpha:g} 1/s",
        "",
        f"solver {s.name}: {s.status}, build {s.build_s:.3f} s, "
        f"solve {s.solve_s:.3f} s, {s.lmi_count} LMIs",
    ]
    if v is not None:
        lines += ["", "because:"] + [f"- {r}" for r in v.reasons]
        if v.counterexample is not None:
            x = ", ".join(f"{c:.4g}" for c in v.counterexample)
            lines.append(f"- counterexample x = [{x}]")
    F = design.gains
    lines += ["", "gains F_j (u = F x), first vertices:"]
    lines += [
        f"- F{j + 1} = [{', '.join(f'{g:.4g}' for g in F[j, 0])}]"
        for j in range(min(4, F.shape[0]))
    ]
    if F.shape[0] > 4:
        lines.append(f"- … {F.shape[0] - 4} more")
    lines += ["", *[f"note: {n}" for n in design.notes]]
    return "\n".join(lines)


SAMPLED_RUNNING = "the sampled checks are running"
"""Said while V' samples and Monte-Carlo runs follow a proof's verdict."""


def describe_proof(design: Design, proof: Proof) -> str:
    """Markdown of the proof half of a verification, the sampled checks running.

    A proof's verdict is final unless the sampled checks contradict it (then
    the verdict becomes "refuted" with the counterexample, a fault to report);
    without a proof the verdict waits for them.
    """
    spec = design.spec
    checks = f"V' on the DA's shells, {spec.mc_runs} Monte-Carlo runs"
    v = proof.verdict
    if v is None:
        head = (
            f"⏳ **no proof** up to the design's η: the verdict (sample-backed or "
            f"refuted) waits for them; {SAMPLED_RUNNING} ({checks})"
        )
    elif v == "certified":
        head = (
            f"{BADGE[v]} **{v}** (proof checked); {SAMPLED_RUNNING} ({checks}) "
            "and can only contradict it"
        )
    else:
        head = f"{BADGE[v]} **{v}** (the nesting fails); {SAMPLED_RUNNING}"
    lines = [head, ""]
    stop = design.level.stop
    if "lowered to" in stop:  # the repair loop (§5.3): a new proof of the lower η
        lines += [
            f"η = {design.eta:.4g}: the sampled checks found a counterexample "
            "above it, so this lower level is proven and checked again "
            f"({stop.split('; ', 1)[-1]})",
            "",
        ]
    lines += ["because:", *[f"- {r}" for r in proof.reasons]]
    return "\n".join(lines) + "\n\n" + describe(design)


def result_text(ctx: StudioContext, design: Design, stale: bool = False) -> str:
    """``describe`` of the design, after the levels table of a nested or
    switched design (a verdict badge per level; ``design`` is its outermost)."""
    from tsstudio.compute import level_rows
    from tsstudio.panels.switching import describe_levels

    sw = ctx.session.switched
    text = describe(design, stale=stale)
    if sw is None or design is not ctx.session.design:
        return text
    return describe_levels(level_rows(sw), sw) + "\n\n**outermost level**\n\n" + text


def _controllers_fixed(session: object) -> bool:
    """A switched design (Table 7.1): its controllers and decay rates come with
    it, only the verification effort is edited here."""
    return hasattr(getattr(session, "structured", None), "lyapunov")


def _diag(values: list[float]) -> list[list[float]]:
    """The diagonal matrix of ``values`` (a JSON list of rows)."""
    return [
        [v if i == j else 0.0 for j in range(len(values))] for i, v in enumerate(values)
    ]


def build(gui: viser.GuiApi, ctx: StudioContext) -> SynthesisHandles:
    """The Synthesis panel; Run validates the settings and starts the job."""
    s = ctx.session
    spec = s.spec
    mode = spec.gains if isinstance(spec.gains, str) else "fixed"
    gain_label = next(k for k, v in GAINS.items() if v == mode)
    sat_label = next(
        (k for k, v in SATURATIONS.items() if v == spec.saturation),
        next(iter(SATURATIONS)),
    )
    pairs_label = next(
        (k for k, v in PAIRS.items() if v == spec.pairs), next(iter(PAIRS))
    )
    q = spec.lqr_Q.diagonal().tolist() if spec.lqr_Q is not None else []
    r = spec.lqr_R.diagonal().tolist() if spec.lqr_R is not None else []
    with gui.add_folder("Synthesis"):
        alpha = gui.add_number(
            "alpha [1/s]",
            initial_value=float(spec.alpha),
            step=1e-3,
            hint="decay rate: V' <= -alpha V (2.37)",
        )
        gains = gui.add_dropdown(
            "Gains", options=tuple(GAINS), initial_value=gain_label
        )
        lqr_q = gui.add_text(
            "LQR Q (diagonal)", initial_value=", ".join(f"{v:g}" for v in q)
        )
        lqr_r = gui.add_text(
            "LQR R (diagonal)", initial_value=", ".join(f"{v:g}" for v in r)
        )
        saturation = gui.add_dropdown(
            "LMIs", options=tuple(SATURATIONS), initial_value=sat_label
        )
        pairs = gui.add_dropdown(
            "Pairs (i, j)",
            options=tuple(PAIRS),
            initial_value=pairs_label,
            hint="Lyapunov pairs: i = j needs a common input matrix B",
        )
        samples = gui.add_number(
            "boundary samples", initial_value=int(spec.samples), step=1, min=100
        )
        mc_runs = gui.add_number(
            "Monte-Carlo runs", initial_value=int(spec.mc_runs), step=1, min=0
        )
        d = s.design
        job = add_job_controls(
            gui,
            "Run synthesis",
            "Cancel synthesis",
            result_text(ctx, d, stale=s.stale)
            if d is not None
            else "no design yet: press Run",
            color="blue",
        )

    h = SynthesisHandles(
        alpha,
        gains,
        lqr_q,
        lqr_r,
        saturation,
        pairs,
        samples,
        mc_runs,
        job.run,
        job.cancel,
        job.progress,
        job.phase,
        job.result,
    )
    view = ctx.job_view("synthesis")
    view.bind(job)
    if _controllers_fixed(s):  # the controllers and alphas come with the design
        for w in (alpha, gains, lqr_q, lqr_r, saturation, pairs):
            w.disabled = True

    @job.run.on_click
    def _(_: viser.GuiEvent) -> None:
        if ctx.compute.jobs.busy():
            ctx.notify("Busy", "a job is running; cancel it first", "yellow")
            return
        fields: dict = {
            "alpha": alpha.value,
            "samples": int(samples.value),
            "mc_runs": int(mc_runs.value),
        }
        if _controllers_fixed(s):  # a switched design: its controllers are its own
            try:
                s.update(samples=fields["samples"], mc_runs=fields["mc_runs"])
            except SpecError as err:
                view.set_phase(f"⚠ {err}")
                ctx.notify("Invalid synthesis settings", str(err), "red")
                return
            start(ctx)
            return
        g = GAINS[gains.value]
        if g != "fixed":
            fields["gains"] = g
        elif isinstance(s.spec.gains, str):
            ctx.notify(
                "Invalid gains",
                "this preset has no fixed gains; choose LQR or co-design",
                "red",
            )
            return
        fields["saturation"] = SATURATIONS[saturation.value]
        fields["pairs"] = PAIRS[pairs.value]
        try:
            if g == "lqr":
                qd = _numbers(lqr_q.value, "LQR Q")
                rd = _numbers(lqr_r.value, "LQR R")
                fields["lqr"] = {"Q": _diag(qd), "R": _diag(rd)}
            s.update(**fields)
        except SpecError as err:
            view.set_phase(f"⚠ {err}")
            ctx.notify("Invalid synthesis settings", str(err), "red")
            return
        start(ctx)

    @job.cancel.on_click
    def _(_: viser.GuiEvent) -> None:
        view.cancel()

    return h


def start(ctx: StudioContext) -> None:
    """Run the synthesis of the session's spec as a job, shown in the panel."""
    view = ctx.job_view("synthesis")
    started = time.perf_counter()

    def on_solved(design: Design) -> None:
        with ctx.gui_lock:
            ctx.solved_after = time.perf_counter() - started
            ctx.da.draw(design, None, stale=False)
            view.set_result("verifying…\n\n" + describe(design))

    def on_proof(design: Design, proof: Proof) -> None:
        with ctx.gui_lock:
            view.set_result(describe_proof(design, proof))

    def on_verified(design: Design) -> None:
        with ctx.gui_lock:
            view.set_result(
                describe(design) + "\n\n(the scene's Monte-Carlo paths: running)"
            )

    def on_done(design: Design) -> str:
        # the notification once the run is the session's (a cancel during the
        # scene's paths discards it)
        ctx.refresh_scene()
        ver = design.verification
        word = "not verified" if ver is None else ver.verdict
        ctx.notify(
            f"Synthesis: {word}",
            f"det Q = {design.det_Q:.4g}",
            COLOR.get(word, "red"),
        )
        view.set_result(result_text(ctx, design))  # last: read as the end
        return f"done in {time.perf_counter() - started:.2f} s"

    def failed(err: Callable[[BaseException], None]) -> Callable[[BaseException], None]:
        def on_error(e: BaseException) -> None:
            # the solved design and its proof were shown but are not the
            # session's (cancelled or failed): back to the session's design
            with ctx.gui_lock:
                d = ctx.session.design
                stale = ctx.session.stale
                view.set_result("" if d is None else result_text(ctx, d, stale=stale))
                ctx.refresh_scene()
            err(e)

        return on_error

    view.run(
        lambda p, done, err: ctx.compute.start_synthesis(
            on_progress=p,
            on_solved=on_solved,
            on_done=done,
            on_error=failed(err),
            on_proof=on_proof,
            on_verified=on_verified,
        ),
        on_done,
    )
