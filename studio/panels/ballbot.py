"""Ballbot panels (Sec. 7.2): the set points, the run and its player, the units'
read-outs, their DAs and verdicts, and the time plots.

The Ballbot scenes (``ballbot/exp-linear``, ``ballbot/exp-ts``) run the switched
architecture of Sec. 7.2 (``tsstudio.setpoint.ballbot``): the velocity unit
(VCU) drives towards the active set point and brakes (Cor. 6.4.2), the position
unit (PCU) takes over near it, GINA in each. The set points (7.33) are edited
here or placed by clicking the floor (a click appends one with the previous
yaw, or replaces the selected one); angles are shown in degrees, the engine
gets radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import viser

from tsstudio.errors import SpecError
from tsstudio.panels.playback import add_player_controls
from tsstudio.panels.plots import COLORS, HEIGHT, TABS, PlotsPanel
from tsstudio.panels.progress import JobControls, add_job_controls
from tsstudio.panels.units import from_display, to_display
from tsstudio.panels.verdict import BADGE
from tsstudio.scene.ballbot import (
    UNIT_NAMES,
    plot_series,
    run_summary,
    unit_columns,
)

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext

__all__ = [
    "ACTIVE",
    "DA_AXES",
    "NEW",
    "PLOT_HINT",
    "BallbotHandles",
    "BallbotRun",
    "UnitsHandles",
    "build",
    "build_view",
    "clear_results",
    "describe",
    "floor_clicked",
    "points_table",
    "readout_text",
    "result_text",
    "show_plots",
    "units_text",
]

DA_AXES = {
    "PCU": ("x", "y", "alpha"),
    "VCU": ("x_dot", "y_dot", "beta"),
}
"""The three coordinates each unit's DA is shown on."""
NEW = "new (append)"
"""The set-point choice under which a floor click appends."""
SPEEDS = ("0.5x", "1x", "2x", "4x")
ACTIVE = "active unit"
"""The DA choice that follows the played sample's unit."""
PLOT_HINT = "no run yet: Run ▸ Run Ballbot"
"""The plot panel's hint in a Ballbot scene."""
VARIANTS = {
    "linear": "linear PCU / VCU with the transformation unit (7.22)-(7.26)",
    "ts": "local T-S over the yaw angle, triangular memberships (7.27)-(7.30)",
}


@dataclass(frozen=True, slots=True)
class BallbotRun:
    """A finished Ballbot run: the units' design and the trace."""

    design: Any
    """``tsstudio.setpoint.ballbot.BallbotDesign``."""
    trace: Any
    """``tsstudio.setpoint.ballbot.BallbotTrace``."""


@dataclass
class BallbotHandles:
    """The Ballbot Run panel's widgets (``time``, ``play``, ``clock`` as the
    Simulate panel's: the player drives them), and what it shows."""

    variant: viser.GuiMarkdownHandle
    table: viser.GuiMarkdownHandle
    select: viser.GuiDropdownHandle
    x: viser.GuiTextHandle
    y: viser.GuiTextHandle
    gamma: viser.GuiTextHandle
    after: viser.GuiTextHandle
    apply: viser.GuiButtonHandle
    delete: viser.GuiButtonHandle
    clear: viser.GuiButtonHandle
    gina: viser.GuiCheckboxHandle
    run: viser.GuiButtonHandle
    cancel: viser.GuiButtonHandle
    progress: viser.GuiProgressBarHandle
    phase: viser.GuiMarkdownHandle
    result: viser.GuiMarkdownHandle
    play: viser.GuiButtonHandle
    time: viser.GuiSliderHandle
    speed: viser.GuiDropdownHandle
    clock: viser.GuiMarkdownHandle
    readout: viser.GuiMarkdownHandle
    units: viser.GuiMarkdownHandle
    da: viser.GuiDropdownHandle | None = None
    """The View tab's choice of the DA shown ("PCU", "VCU", "off")."""
    shown: dict[str, Any] = field(default_factory=dict)
    """The run shown ("run": a BallbotRun) and the DA drawn ("da")."""

    @property
    def job(self) -> JobControls:
        """The job widgets (for the job view)."""
        return JobControls(
            self.run, self.cancel, self.progress, self.phase, self.result
        )


# -- texts ---------------------------------------------------------------------------
def describe(variant: str, title: str = "", note: str = "") -> str:
    """Markdown of the Ballbot scene: the architecture, the variant, the states
    (and the preset's ``title`` and ``note``)."""
    from tsstudio.plants.ballbot import STATE_NAMES, STATE_UNITS, BallbotParams

    p = BallbotParams()
    states = ", ".join(
        f"{n} [{u}]" for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True)
    )
    return "\n".join(
        [
            f"**Ballbot experiment (7.33): {VARIANTS.get(variant, variant)}**",
            "",
            "A robot balancing on a ball, three omniwheels at 120 deg (Sec. 7.2, "
            "App. C.2). The velocity unit (VCU) drives towards the active set point "
            "and brakes at 0.3 m (Cor. 6.4.2); the position unit (PCU) takes over "
            "when (7.19) holds; a yaw unit turns it; GINA in the PCU and the VCU.",
            "",
            f"States (7.11): {states}. Inputs: motor voltages u1..u3 [V], "
            f"|u_i| <= {p.u_max:g} V.",
            "",
            f"r_B = {p.r_B:g} m, l = {p.l:g} m; click the floor (Run tab, 3D view) "
            "to place a set point.",
            *([""] + [f"*{title}*"] if title else []),
            *(["", note] if note else []),
        ]
    )


def variant_text(ctx: StudioContext) -> str:
    """The variant in words, with the T-S variant's number of yaw models."""
    v = ctx.session.ballbot or "ts"
    text = VARIANTS.get(v, v)
    if v == "ts":
        r = ctx.session.ballbot_models or 360
        text += f", {r} models at {360 / r:g} deg" + (
            " (the thesis's)" if r == 360 else " (the thesis: 360)"
        )
    return text


def _deg(rad: float) -> float:
    return to_display(float(rad), "rad")


def points_table(points: list[Any], active: int = -1, trace: Any = None) -> str:
    """Markdown table of the set points (x, y [m], γ [deg], after [s]); with
    the ``trace`` of a run of these set points also its leg [s] (reached -
    activated; "superseded" or "—" where none)."""
    if not points:
        return "no set points: the first is the start, click the floor to add"
    legs = None
    if trace is not None and tuple(trace.set_points) == tuple(points):
        legs = _legs(trace)
    head = "| # | x [m] | y [m] | γ [deg] | after |" + (" leg [s] |" if legs else "")
    rows = [head, "|---|---|---|---|---|" + ("---|" if legs else "")]
    for k, sp in enumerate(points):
        after = "reached" if sp.after is None else f"{sp.after:g} s"
        after = "start" if k == 0 else after
        mark = " ▶" if k == active else ""
        rows.append(
            f"| {k + 1}{mark} | {sp.x:.3g} | {sp.y:.3g} | {_deg(sp.gamma):.4g} "
            f"| {after} |" + (f" {legs[k]} |" if legs else "")
        )
    return "\n".join(rows)


def _legs(trace: Any) -> list[str]:
    """Per set point: its leg [s] (reached - activated), "superseded", "—"."""
    reached = [float(r) for r in trace.reached]
    act = [float(a) for a in trace.activated]
    sup = [bool(v) for v in getattr(trace, "superseded", [False] * len(reached))]
    out = []
    for j, r in enumerate(reached):
        if sup[j] and not math.isfinite(r):
            out.append("superseded")
        elif j == 0 or not math.isfinite(r - act[j]):
            out.append("—")
        else:
            out.append(f"{r - act[j]:.2f}")
    return out


def units_text(design: Any) -> str:
    """The units' verdicts and levels (after the design): per unit its wall
    time, the LMI path (the yaw-symmetry reduction, the numpy re-check), the
    number of yaw models, the verdict with its reasons, and eta0's meaning."""
    if design is None:
        return "units: designed on the first run (or Design ▸ Design units)"
    lines = ["| unit | verdict | η0 | states |", "|---|---|---|---|"]
    for key in ("pcu", "vcu"):
        d = getattr(design, key)
        word = d.verification.verdict
        lines.append(
            f"| {key.upper()} | {BADGE.get(word, '')} {word} | "
            f"{d.level.eta0:.3g} | {', '.join(d.state_names)} |"
        )
    seconds = getattr(design, "seconds", {}) or {}
    for key in ("pcu", "vcu"):
        d = getattr(design, key)
        lines += ["", f"**{key.upper()}**: " + unit_line(d, seconds.get(key))]
        v = d.verification
        reasons = tuple(getattr(v, "reasons", ()))
        if reasons:
            lines += ["", "because:"] + [f"- {r}" for r in reasons]
    lines += [
        "",
        "η0 = 1: the unit's DA is {e : eᵀ P e <= η0} around its (temporary) set "
        "point, the level of Algorithm 3.2.1 on which the LMIs and the input "
        "boxes are certified (P carries the scale); V/η <= 1 in the Run tab "
        "means inside it.",
    ]
    return "\n".join(lines)


def unit_line(d: Any, seconds: float | None) -> str:
    """One unit's wall time, yaw models and LMI path in words."""
    info = getattr(d, "solver", None)
    v = d.verification
    parts = []
    if seconds is not None:
        parts.append(f"designed in {float(seconds):.2f} s")
    A = getattr(getattr(d, "model", None), "A", None)
    r = 0 if A is None else len(A)
    if r:
        parts.append("one linear model" if r == 1 else f"{r} yaw models")
    if info is not None:
        checked = getattr(v, "lmi_checked", 0)
        solve = float(getattr(info, "solve_s", 0.0))
        if getattr(info, "reduced_from", 0):
            parts.append(
                f"symmetry reduction: {info.lmi_count} of {info.reduced_from} LMIs "
                f"solved in {solve:.2f} s ({info.name}, {info.status}), all "
                f"{checked} re-checked with numpy"
            )
        else:
            parts.append(
                f"{info.lmi_count} LMIs solved in {solve:.2f} s ({info.name}, "
                f"{info.status}), {checked} re-checked with numpy"
            )
    summary = getattr(v, "summary", None)
    if callable(summary):
        parts.append(summary())
    return "; ".join(parts)


def readout_text(trace: Any, k: int) -> str:
    """The read-outs at sample ``k``: active unit, set point, V/η, voltages."""
    unit = int(trace.unit[k])
    name = UNIT_NAMES[unit] if 0 <= unit < len(UNIT_NAMES) else str(unit)
    tgt = int(trace.target[k])
    pts = trace.set_points
    sp = pts[tgt] if 0 <= tgt < len(pts) else None
    where = (
        f"set point {tgt + 1} of {len(pts)} (x = {sp.x:.3g} m, y = {sp.y:.3g} m, "
        f"γ = {_deg(sp.gamma):.4g}°)"
        if sp is not None
        else "no set point"
    )
    eta = float(trace.eta[k])
    ratio = float(trace.V[k]) / eta if eta > 0 else float("nan")
    u = ", ".join(f"{v:+.2f}" for v in trace.u[k])
    return (
        f"active unit: **{name}** · {where}\n\n"
        f"V/η = {ratio:.3f} ({'inside' if ratio <= 1 + 1e-9 else 'outside'} its DA)"
        f" · u = [{u}] V"
    )


def _fmt(v: float) -> str:
    return f"{v:.2f}" if math.isfinite(v) else "—"


def result_text(run: BallbotRun) -> str:
    """Markdown of a finished run: a FAILED / OK line (the active unit's DA left,
    the motors over-saturated), the set points reached (superseded ones named),
    the demanded and applied voltages, and a table of the legs (to the
    "reached" rule and to the position's 2 % settling)."""
    tr = run.trace
    st = run_summary(tr)
    k = len(st.reached)
    sup = [bool(v) for v in getattr(tr, "superseded", [False] * k)]
    act = [float(a) for a in getattr(tr, "activated", [math.nan] * k)]
    u_max = float(getattr(tr, "u_max", 12.0) or 12.0)
    d_peak = st.u_demand_peak
    clipped = d_peak > 12.0 + 1e-9
    left = not st.in_da
    if left or clipped or tr.fell:
        why = []
        if left:
            why.append(
                f"the DA of the active unit was left (max V/η {st.worst_ratio:.3g})"
            )
        if clipped:
            why.append("the motors over-saturated")
        if tr.fell:
            why.append("the robot fell")
        head = "**✘ FAILED**: " + " and ".join(why)
    else:
        head = (
            f"**✔ OK**: inside the active unit's DA throughout (max V/η "
            f"{st.worst_ratio:.3g}), voltages within 12 V"
        )
    if not tr.gina:
        head += " · GINA off: the set points applied directly"
    n_sup = sum(sup)
    notes = [
        f"set point {j + 1} superseded at {act[j + 1]:.2f} s by {j + 2}"
        for j in range(k)
        if sup[j] and j + 1 < k
    ]
    if k:  # the start counts as reached at t = 0: say so
        notes.insert(0, "set point 1 is the start")
    count = f"{st.n_reached} of {k - n_sup} set points reached" + (
        f" ({'; '.join(notes)})" if notes else ""
    )
    lines = [
        head,
        "",
        f"{st.t_end:g} s simulated, {count}"
        + (" · ✘ the robot fell" if tr.fell else ""),
        "",
        f"max |u_i| = **{st.u_peak:.3g} V** applied"
        + (
            f" (demanded {d_peak:.3g} V, clipped at 12 V)"
            if clipped
            else f" (demanded {d_peak:.3g} V)"
        )
        + f", the planar units' s_u_max {u_max:.3g} V; max V/η of the active unit = "
        f"**{st.worst_ratio:.3g}**; units used: {', '.join(st.units)}",
    ]
    if k:
        lines += [
            "",
            "| # | activated [s] | reached [s] | leg [s] | within 2 % [s] |",
            "|---|---|---|---|---|",
        ]
        legs = _legs(tr)
        settle = getattr(tr, "settling_time", None)
        for j, r in enumerate(st.reached):
            a = act[j] if j < len(act) else math.nan
            reached = "superseded" if legs[j] == "superseded" else _fmt(r)
            s2 = _fmt(settle(j)) if settle is not None and j > 0 else "—"
            lines.append(f"| {j + 1} | {_fmt(a)} | {reached} | {legs[j]} | {s2} |")
        lines += [
            "",
            "leg: until the set point counts as reached (position, yaw and speed "
            "within their tolerances, the PCU's c = 1), which activates the next; "
            "within 2 %: from then on the position stays within 2 % of "
            "the leg's length (Sec. 7.2.4's δt: 16.2 s T-S, 21.1 s linear, read off "
            "its figures)",
        ]
    return "\n".join(lines)


def clear_results(ctx: StudioContext) -> None:
    """Forget the Design and Run result texts (a preset or yaw-model change):
    the job views' result and phase, and the widgets that show them."""
    for name in ("synthesis", "simulation"):
        view = ctx.job_view(name)
        with view.lock:
            if view.running:
                continue
            view.result = None
            view.phase = ""
            c = view.controls
            if c is not None:
                c.result.content = ""
                c.phase.content = ""
    h = getattr(ctx, "sim", None)
    if isinstance(h, BallbotHandles):
        h.units.content = units_text(None)
        h.readout.content = "active unit: — (run first)"
        h.shown.pop("run", None)
        h.shown.pop("da", None)


def _number(text: Any) -> float | None:
    """A field's text as a finite number (None: empty, not a number, nan, inf)."""
    try:
        v = float(str(text).strip())
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _refused(err: SpecError) -> str:
    """A refusal with the set point numbered as the table shows it (1-based)."""
    import re

    def one(m: re.Match[str]) -> str:
        return f"set point #{int(m.group(1)) + 1} {m.group(2)}"

    text = re.sub(r"ballbot\.set_points\[(\d+)\]\.(\w+)", one, str(err))
    if re.search(r"set point #\d+ after = ", text):
        text += " (in this field: 0 = when reached)"
    return text


# -- the panel -----------------------------------------------------------------------
def _options(n: int) -> tuple[str, ...]:
    return (NEW, *(str(k + 1) for k in range(n)))


def refresh_points(ctx: StudioContext, h: BallbotHandles, select: str = "") -> None:
    """Redraw the set-point table, the choice and the scene's markers."""
    pts = list(ctx.session.ballbot_points)
    run = h.shown.get("run")
    h.table.content = points_table(pts, trace=None if run is None else run.trace)
    opts = _options(len(pts))
    keep = select or h.select.value
    h.select.options = opts
    h.select.value = keep if keep in opts else NEW
    view = getattr(ctx, "ballbot", None)
    if view is not None:
        view.set_points([(sp.x, sp.y) for sp in pts])


def _selected(ctx: StudioContext, h: BallbotHandles) -> int:
    """The index a click or Apply changes (the list's length: append)."""
    n = len(ctx.session.ballbot_points)
    return n if h.select.value == NEW else int(h.select.value) - 1


def floor_clicked(ctx: StudioContext, h: BallbotHandles, x: float, y: float) -> None:
    """A click on the floor at (x, y) [m]: append a set point with the previous
    yaw, or move the selected one (its yaw and timing kept); a refused value is
    a red notification naming the field, and nothing changes."""
    index = _selected(ctx, h)
    pts = ctx.session.ballbot_points
    old = pts[index] if index < len(pts) else None
    x, y = round(float(x), 3), round(float(y), 3)  # a click is no finer than 1 mm
    try:
        ctx.session.set_ballbot_point(
            index,
            x,
            y,
            None if old is None else old.gamma,
            None if old is None else old.after,
        )
    except SpecError as err:
        ctx.notify("Set point refused", _refused(err), "red")
        return
    with ctx.gui_lock:
        refresh_points(ctx, h, NEW if old is None else str(index + 1))
    ctx.notify("Set point placed", f"{index + 1}: x = {x:.2f} m, y = {y:.2f} m")


def build(gui: viser.GuiApi, ctx: StudioContext) -> BallbotHandles:
    """The Ballbot Run panel: set points, GINA, Run as a job, player, read-outs."""
    s = ctx.session
    variant = s.ballbot or "ts"
    with gui.add_folder("Ballbot set points (7.33)"):
        line = gui.add_markdown(f"Variant: **{variant_text(ctx)}**")
        table = gui.add_markdown(points_table(list(s.ballbot_points)))
        select = gui.add_dropdown(
            "Set point", options=_options(len(s.ballbot_points)), initial_value=NEW
        )
        # text fields: a number field of the browser does not send an empty or
        # unparsable entry, so Apply would reuse a value the user no longer sees
        x = gui.add_text("x [m]", initial_value="0")
        y = gui.add_text("y [m]", initial_value="0")
        gamma = gui.add_text("γ [deg]", initial_value="0")
        after = gui.add_text("after [s] (0: when reached)", initial_value="0")
        with gui.add_folder(None):
            apply = gui.add_button("Apply set point")
            delete = gui.add_button("Delete set point")
            clear = gui.add_button("Clear targets (keep the start)")
    with gui.add_folder("Ballbot run"):
        gina = gui.add_checkbox("GINA", initial_value=True)
        job = add_job_controls(gui, "Run Ballbot", "Cancel run")
        pc = add_player_controls(gui, ctx, 60.0, 0.01, SPEEDS, "1x")
        readout = gui.add_markdown("active unit: — (run first)")
        units = gui.add_markdown(units_text(None))
    h = BallbotHandles(
        line, table, select, x, y, gamma, after, apply, delete, clear, gina,
        job.run, job.cancel, job.progress, job.phase, job.result,
        pc.play, pc.time, pc.speed, pc.clock, readout, units,
    )  # fmt: skip
    view = ctx.job_view("simulation")
    view.bind(job)
    ctx.player.speed = float(pc.speed.value.rstrip("x"))

    @select.on_update
    def _(_: viser.GuiEvent) -> None:
        pts = s.ballbot_points
        if select.value == NEW or not pts:
            return
        k = min(int(select.value) - 1, len(pts) - 1)
        sp = pts[k]
        x.value, y.value, gamma.value = (
            f"{sp.x:g}",
            f"{sp.y:g}",
            f"{_deg(sp.gamma):.10g}",
        )
        after.value = "0" if sp.after is None else f"{sp.after:g}"

    @apply.on_click
    def _(_: viser.GuiEvent) -> None:
        index = _selected(ctx, h)
        vals = {}
        for name, w in (("x", x), ("y", y), ("γ", gamma), ("after", after)):
            vals[name] = _number(w.value)
            if vals[name] is None:
                ctx.notify(
                    "Set point refused",
                    f"set point #{index + 1} {name} = {str(w.value).strip()!r}: "
                    "empty or not a number; nothing changed",
                    "red",
                )
                return
        a = vals["after"]
        try:
            s.set_ballbot_point(
                index,
                vals["x"],
                vals["y"],
                from_display(vals["γ"], "rad"),
                a if a else None,
            )
        except SpecError as err:
            ctx.notify("Set point refused", _refused(err), "red")
            return
        refresh_points(ctx, h, str(index + 1))

    @delete.on_click
    def _(_: viser.GuiEvent) -> None:
        if select.value == NEW:
            ctx.notify("Nothing deleted", "choose a set point first", "yellow")
            return
        if select.value == "1":
            ctx.notify(
                "Not deleted",
                "set point #1 is the start: it cannot be deleted (choose it, edit "
                "x, y, γ and Apply to move it)",
                "red",
            )
            return
        s.delete_ballbot_point(int(select.value) - 1)
        refresh_points(ctx, h, NEW)

    @clear.on_click
    def _(_: viser.GuiEvent) -> None:
        s.delete_ballbot_point(-1)
        refresh_points(ctx, h, NEW)

    def on_done(run: BallbotRun) -> str:
        if s.ballbot_trace is not run.trace:
            return "discarded: the scene changed meanwhile"
        show = getattr(ctx, "show_ballbot", None)
        if show is not None:
            show(run)
        h.units.content = units_text(run.design)
        with ctx.gui_lock:
            refresh_points(ctx, h)  # the legs of this run in the table
        view.set_result(result_text(run))  # last: a watcher reads it as the end
        return "done"

    @job.run.on_click
    def _(_: viser.GuiEvent) -> None:
        try:
            pts = tuple(s.ballbot_points)
            if len(pts) < 2:
                raise SpecError(
                    "ballbot.set_points: a start and at least one target; "
                    "click the floor to add one"
                )
            use_gina = bool(gina.value)
            view.run(
                lambda p, done, err: ctx.compute.jobs.submit(
                    "simulation",
                    lambda progress: _run(ctx, variant, pts, use_gina, progress),
                    on_progress=p,
                    on_done=done,
                    on_error=err,
                    exclusive=True,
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


def _design(ctx: StudioContext, variant: str) -> Any:
    """The units' design of ``variant`` (cached per process by the engine), with
    the session's number of yaw models for the T-S variant."""
    from tsstudio.setpoint.ballbot import design_units

    models = ctx.session.ballbot_models
    if variant == "ts" and models is not None:
        return design_units(variant, models=models)
    return design_units(variant)


def _run(
    ctx: StudioContext, variant: str, points: tuple, gina: bool, progress: Any
) -> BallbotRun:
    """The job: the units' design (cached per process), then the run."""
    from tsstudio.setpoint.ballbot import run_ballbot

    progress(f"designing the units ({variant})", 0.05)
    design = _design(ctx, variant)
    progress("running the set points", 0.5)
    trace = run_ballbot(design, list(points), gina=gina)
    progress("done", 1.0)
    s = ctx.session
    with s.lock:
        if s.ballbot == variant:
            s.ballbot_trace = trace
    return BallbotRun(design, trace)


def build_view(gui: viser.GuiApi, ctx: StudioContext) -> viser.GuiDropdownHandle:
    """The View tab of a Ballbot scene: the cameras and the DA shown."""
    gui.add_markdown(
        "The Ballbot on its floor (set points 1..k, the path, x_t* in purple); "
        "the DA of a unit at the world's origin, on PCU (x, y, α) or VCU "
        "(ẋ, ẏ, β), each axis scaled by the DA's half-extent.\n\n"
        "Legend of the DA view: light blue (translucent): the DA's shadow on the "
        "three axes (every state of the DA projected); dark blue: its section "
        "(the other states at their set point); yellow ball: the error "
        "x - x_t* of the run's state to GINA's temporary set point (inside the "
        "shadow when V <= η). *active unit* follows the unit of the played sample "
        "(PCU, or the VCU while driving and braking)."
    )
    cams = gui.add_button_group("Camera", options=("Ballbot", "Top", "DA"))
    cams.on_click(lambda _: ctx.camera(cams.value))
    return gui.add_dropdown("DA shown", options=("PCU", "VCU", ACTIVE, "off"))


def da_columns(design: Any, unit: str) -> tuple[Any, tuple[int, ...]]:
    """The unit design's state columns in the 11-state trace (7.11) and the
    indices of its DA axes (``DA_AXES``) among its states."""
    return unit_columns(design.state_names, DA_AXES[unit])


def show_plots(gui: viser.GuiApi, p: PlotsPanel, trace: Any) -> None:
    """Replace the plots by those of a Ballbot run: x / y [m], γ [deg] on its
    own plot (the Rate tab), the motor voltages with ±u_max and the demanded
    peak, V/η of the active unit, the active unit and set point, GINA's c."""
    p.clear()
    data = plot_series(trace)
    dashed = {"stroke": "#d62728", "dash": [4, 4]}

    def line(label: str, k: int, width: float = 1.5) -> dict[str, Any]:
        return {"label": label, "stroke": COLORS[k], "width": width}

    plots = {
        "states": ("position [m]", (line("x [m]", 0), line("y [m]", 1))),
        "rate": ("yaw γ [deg]", (line("γ [deg]", 2),)),
        "input": (
            "motor voltages [V], ±12 V, and the demand before the clip",
            (
                line("u1", 0),
                line("u2", 1),
                line("u3", 2),
                {"label": "+u_max", **dashed},
                {"label": "-u_max", **dashed},
                {
                    "label": "max |u| demanded",
                    "stroke": "#000000",
                    "dash": [2, 3],
                    "width": 1.5,
                },
            ),
        ),
        "level": (
            "V / η of the active unit",
            ({"label": "V/η", "stroke": "#2ca02c", "width": 2},),
        ),
        "mode": (
            "active unit (0 VCU, 1 braking, 2 PCU) and set point #",
            (
                {"label": "unit", "stroke": "#d62728", "width": 2},
                {"label": "set point #", "stroke": "#1f77b4", "width": 1.5},
            ),
        ),
        "c": ("GINA c(t)", ({"label": "c", "stroke": "#ff7f0e", "width": 2},)),
    }
    for (_, _, keys), hint in zip(TABS, p.hints, strict=True):
        hint.visible = not any(k in plots for k in keys)
    for key, (title, ser) in plots.items():
        with p.tabs[key]:
            p.plots[key] = gui.add_uplot(
                (*data["t"], *data[key]),
                ({"label": "t [s]"}, *ser),
                title=title,
                scales={"x": {"time": False}},
                height=HEIGHT,
                padding=(12, 24, 0, 0),
            )


@dataclass
class UnitsHandles:
    """The Ballbot Design tab's widgets."""

    models: viser.GuiNumberHandle | None
    """Yaw models of the T-S variant (None for the linear one)."""
    variant: viser.GuiMarkdownHandle
    job: JobControls


def build_design(gui: viser.GuiApi, ctx: StudioContext) -> UnitsHandles:
    """The Design tab of a Ballbot scene: design the PCU and VCU (a job) and
    show each unit's verdict badge (the Run button designs them too)."""
    variant = ctx.session.ballbot or "ts"
    with gui.add_folder("Ballbot units"):
        gui.add_markdown(
            "The PCU and the VCU (DA LMIs with GINA's level), designed once per "
            "studio process and number of yaw models."
        )
        models = None
        if variant == "ts":
            models = gui.add_number(
                "yaw models (T-S)",
                initial_value=ctx.session.ballbot_models or 360,
                min=6,
                max=360,
                step=1,
                hint="models over the yaw at 360/r deg (7.27); the thesis: 360",
            )
        line = gui.add_markdown(f"Variant: **{variant_text(ctx)}**")
        job = add_job_controls(gui, "Design units", "Cancel design")
    view = ctx.job_view("synthesis")
    view.bind(job)

    if models is not None:

        @models.on_update
        def _(_: viser.GuiEvent) -> None:
            try:
                v = int(models.value)
                ctx.session.set_ballbot_models(None if v == 360 else models.value)
            except (SpecError, ValueError) as err:
                ctx.notify("Invalid yaw models", str(err), "red")
                models.value = ctx.session.ballbot_models or 360
            clear_results(ctx)
            text = f"Variant: **{variant_text(ctx)}**"
            line.content = text
            run = getattr(ctx, "sim", None)
            if isinstance(run, BallbotHandles):
                run.variant.content = text

    def design(progress: Any) -> Any:
        progress(f"designing the units ({variant})", 0.05)
        return _design(ctx, variant)

    def on_done(d: Any) -> str:
        s = ctx.session
        models = getattr(getattr(d.pcu, "model", None), "A", None)
        wanted = s.ballbot_models or 360
        if s.ballbot != variant or (
            variant == "ts" and models is not None and len(models) != wanted
        ):
            return "discarded: the preset or the yaw models changed meanwhile"
        text = units_text(d)
        run = getattr(ctx, "sim", None)
        if isinstance(run, BallbotHandles):  # before the Design tab's text, which
            run.units.content = text  # tells a watcher that the job is done
        view.set_result(text)
        return "done"

    @job.run.on_click
    def _(_: viser.GuiEvent) -> None:
        view.run(
            lambda p, done, err: ctx.compute.jobs.submit(
                "synthesis",
                design,
                on_progress=p,
                on_done=done,
                on_error=err,
                exclusive=True,
            ),
            on_done,
        )

    @job.cancel.on_click
    def _(_: viser.GuiEvent) -> None:
        view.cancel()

    return UnitsHandles(models, line, job)
