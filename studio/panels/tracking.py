"""The Tracking panel (Ch. 10-12, Framework 11.2.1): a LISA-GINA run of a
tracking preset, its summary, the player and the plots.

A tracking preset (``pendulum/tracking``, ``ballbot/tracking``,
``vtol/evasive``, ``vtol/evasive-small``, each a ``TrackingScene``) is
prepared by ``scene.scenario()`` (``tsstudio.tracking.lisa_gina``: the
trajectory, the error gain, its DA with the verdict of the error-domain
design, eta0(t), alpha_L; 1-5 s) as a job when the preset opens; Run runs
``scenario.run(allocation, governor, e0)`` as a job (2-3 s). The summary shows
alpha_L computed beside the thesis-reported value, the DA's decay alpha and
whether the LISA condition alpha > alpha_L holds, the verdict and what it
covers, the notes; the result the c = 1 time (beside the thesis-reported one
for the VTOL's large error), the settling time of the position error, the peak
demands (beside Table 12.3 for the VTOL's large error) and the failure if any.
Table 12.3 and the thesis-reported c = 1 time appear only for the thesis's
configuration (vtol/evasive, the printed gain, LISA, GINA on, e0 of Sec. 12.3);
✘ lines say when c never reaches 1, when the position error is not removed by
the end and when the design is refuted on the plant; a "previous run" line keeps
the last run's key numbers for a comparison (LISA vs static). Before a run the
scene shows the reference's path and the plant at x_T(0). The initial error e0
is edited in text fields named by the error states; a value that is not a
finite number, or beyond |e0_i| <= 1e4 (SI units), is refused with a message
naming the field, and nothing changes. No numpy here: the arrays are read by
``tsstudio.scene.tracking``'s small functions.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import viser

from tsstudio.errors import SpecError
from tsstudio.jobs import Busy, Cancelled
from tsstudio.panels.playback import add_player_controls, slider_end
from tsstudio.panels.plots import COLORS, HEIGHT, TABS, PlotsPanel
from tsstudio.scene.tracking import (
    E0_MAX,
    TrackingView,
    alpha_series,
    initial_error,
    input_series,
    is_thesis_run,
    is_thesis_start,
    limits,
    peak_rows,
    plane_positions,
    position_axes,
    run_key,
    tracking_camera,
    trajectory_of,
)

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext

__all__ = [
    "ALLOCATIONS",
    "PLOT_HINT",
    "THESIS_VTOL_E0",
    "E0_HINT",
    "TrackingHandles",
    "band_name",
    "build",
    "build_view",
    "describe",
    "error_labels",
    "key_line",
    "prepare",
    "read_e0",
    "result_text",
    "run",
    "scenario_text",
    "show_frame",
    "show_plots",
    "sync_scene",
]

ALLOCATIONS = {"LISA (10.4)": "lisa", "static (2.50)": "static"}
"""The allocation choice: its label -> ``scenario.run(allocation=...)``."""
SPEEDS = ("0.5x", "1x", "2x", "4x", "8x")
PLOT_HINT = "no tracking run yet: Run ▸ Run tracking"
_BUILDING = threading.Lock()
"""Held while a scenario is built (one at a time)."""
E0_HINT = (
    f"the initial error x_T − x in SI units (m, m/s, rad, rad/s, N); "
    f"|e0_i| ≤ {E0_MAX:g}"
)
THESIS_VTOL_E0 = (-50.0, 0.0, -20.0, 0.0, 0.0, 0.0, 0.0, 0.0)
"""The initial error of Sec. 12.3 for which the thesis reports c = 1 at 9.6 s
(``THESIS_C_ONE_TIME``) and Table 12.3."""

PEAK_LEGEND = {
    "u_e_demand": "u_e_demand the error controller's demand F (e − e_t*), unsaturated",
    "u_e": "u_e the share applied (within its band)",
    "u_e_clip": "u_e_clip what the band cut off, ∣demand − share∣",
    "rate_demand": "rate_demand the actuator rate's error share asked for",
    "rate": "rate that share applied",
    "u": "u the command applied, u_T + share",
    "udot": "udot the actuator's rate",
    "u_state": "u_state the actuator's state",
}
"""What each row of a run's peak table measures (``TrackingTrace.peaks``)."""


@dataclass
class TrackingHandles:
    """The Tracking panel's widgets (``time``, ``play``, ``clock`` as the
    Simulate panel's: the player drives them)."""

    summary: viser.GuiMarkdownHandle
    allocation: viser.GuiDropdownHandle
    gina: viser.GuiCheckboxHandle
    e0_folder: viser.GuiFolderHandle
    e0: dict[str, viser.GuiTextHandle]
    run: viser.GuiButtonHandle
    status: viser.GuiMarkdownHandle
    result: viser.GuiMarkdownHandle
    play: viser.GuiButtonHandle
    time: viser.GuiSliderHandle
    speed: viser.GuiDropdownHandle
    clock: viser.GuiMarkdownHandle
    readout: viser.GuiMarkdownHandle
    cancel: viser.GuiButtonHandle
    shown: dict[str, Any] = field(default_factory=dict)
    e0_wait: viser.GuiMarkdownHandle | None = None
    """The e0 folder's placeholder until the fields come. viser's folder opens
    with a height transition when its first child arrives; in a tab not shown
    that transition never ends and the folder stays 4 px tall, its fields under
    the Run button (a browser walk after a preset change). A folder that is
    never empty has no such transition."""


# -- texts ---------------------------------------------------------------------------
def describe(scene: Any) -> str:
    """Markdown of the tracking scene for the Model tab."""
    return "\n".join(
        [
            "**Trajectory tracking (Ch. 10-12): LISA-GINA, Framework 11.2.1**",
            "",
            "The plant follows a planned trajectory (x_T, u_T) under "
            "u = u_T + σ_t(u_e), u_e = F (e − e_t*), e = x_T − x: LISA splits "
            "each limit between the feedforward and the error share (10.4), "
            "the error DA E(P, η0(t)) breathes with it, GINA shifts the error's "
            "temporary set point e_t* until c = 1. Nothing to design here: "
            "Run ▸ Tracking prepares and runs it.",
            *([""] + [f"*{scene.title}*"] if scene.title else []),
            *(["", scene.note] if scene.note else []),
        ]
    )


def error_labels(scenario: Any) -> tuple[str, ...]:
    """The e0 fields' names: the error states e = x_T - x in the scenario's
    order (the VTOL's actuator errors last)."""
    return tuple(scenario.error_names)


def scenario_text(scenario: Any) -> str:
    """Markdown of a prepared scenario: alpha_L (computed, thesis-reported),
    the DA's decay alpha and level, the LISA condition, the error-domain
    design's verdict with what it covers, the notes."""
    sc, da = scenario, scenario.da
    thesis = (
        f" · thesis-reported {sc.alpha_L_thesis:g}"
        if math.isfinite(sc.alpha_L_thesis)
        else " · no thesis value"
    )
    held = sc.lisa_condition
    sat = (
        "over-saturating (3.24)"
        if da.saturation == "over"
        else "avoiding saturation (2.41)"
    )
    cond = (
        f"✔ LISA condition holds: α = {da.alpha:.4g} > α_L = {sc.alpha_L:.4g} "
        "(Thm 11.2.1)"
        if held
        else f"✘ LISA condition NOT met: α = {da.alpha:.4g} ≤ α_L = "
        f"{sc.alpha_L:.4g}; E(P, η0(t)) is not proven (Thm 10.4.1): GINA uses the "
        "largest level V̇ ≤ −αV keeps invariant"
    )
    between = (
        []
        if da.between_margin is None
        else [
            "",
            f"between the LO samples the decay claim "
            f"{'holds' if da.between_margin >= 0 else '**fails**'} on the true "
            f"linearisation (spare decay {da.between_margin:.3g} 1/s, sampled)",
        ]
    )
    lines = [
        f"**α_L = {sc.alpha_L:.4g}** computed{thesis}",
        "",
        f"error DA: decay α = {da.alpha:.4g}, η0 = {da.eta0:.4g}, "
        f"{sat}, ρ = {sc.rho:.4g}",
        "",
        cond,
        "",
        f"tracking design on the plant: **{sc.verdict}** · on the error model: "
        f"{da.verdict or 'no verdict'}",
        *[f"- {r}" for r in da.reasons],
        *between,
    ]
    if sc.notes:
        lines += ["", "notes:", *[f"- {n}" for n in sc.notes]]
    return "\n".join(lines)


def _is_thesis_vtol(scenario: Any, trace: Any) -> bool:
    """The thesis's configuration of Table 12.3 (``is_thesis_run``)."""
    return is_thesis_run(scenario, trace, THESIS_VTOL_E0)


def key_line(key: dict[str, Any]) -> str:
    """One line of a run's key numbers (``scene.tracking.run_key``)."""
    gina = "on" if key["governor"] else "off"
    c1 = (
        "GINA off"
        if not key["governor"]
        else f"c = 1 at {key['c_one']:.3f} s"
        if math.isfinite(key["c_one"])
        else "c never 1"
    )
    settle = (
        f"settled at {key['settling']:.3f} s"
        if math.isfinite(key["settling"])
        else f"not settled ({key['final_error']:.3g} m left)"
    )
    return f"allocation {key['allocation']}, GINA {gina}, {c1}, {settle}"


def result_text(
    scenario: Any, trace: Any, previous: dict[str, Any] | None = None
) -> str:
    """Markdown of a run: what ran, the c = 1 time, the settling time of the
    position error, ✘ lines (c never 1, error not removed by the end, the
    design refuted on the plant, a failure), the peaks of the demands (and
    Table 12.3 for the thesis's configuration only), and the ``previous`` run's
    key numbers (``run_key``) when given."""
    from tsstudio.tracking.lisa_gina import TABLE_12_3, THESIS_C_ONE_TIME

    sc, tr = scenario, trace
    thesis = _is_thesis_vtol(sc, tr)
    axes = position_axes(sc.N)
    names = [error_labels(sc)[i] for i in axes]
    e0 = ", ".join(f"{v:.4g}" for v in initial_error(tr))
    key = run_key(sc, tr)
    lines = [
        f"allocation **{tr.allocation}**, GINA **{'on' if tr.governor else 'off'}**, "
        f"e0 = [{e0}]",
        "",
    ]
    if tr.failure:
        lines += [f"✘ **failure**: {tr.failure}", ""]
    c1 = tr.c_one_time()
    if not tr.governor:
        lines.append("GINA off: no c(t)")
        if is_thesis_start(sc, tr, THESIS_VTOL_E0) and not tr.failure:
            lines += [
                "",
                "thesis-reported: unstable without GINA (Sec. 12.3); this run does "
                "not diverge on the reconstructed model (docs/decisions.md §11.g "
                "item 7): the governor's role shows as the guarantee it restores "
                "(see the DA check below), not as a fall here",
            ]
    elif math.isfinite(c1):
        ref = f" (thesis-reported {THESIS_C_ONE_TIME['vtol']:g} s)" if thesis else ""
        lines.append(f"**c = 1 at {c1:.3f} s**{ref}")
    else:
        lines.append(
            f"✘ **c never reached 1 in {key['t_end']:.3g} s**: GINA too slow for "
            "this DA (the shifted set point e_t* never reached zero)"
        )
    settle, tol = key["settling"], key["tolerance"]
    after = f"**{settle:.3f} s**" if math.isfinite(settle) else "**never**"
    lines += [
        "",
        f"position error |{', '.join(names)}| within {tol:.3g} m (1 % of its "
        f"start) for good after {after}",
    ]
    if not math.isfinite(settle):
        lines += [
            "",
            f"✘ **the position error is not removed by the end** "
            f"(t = {key['t_end']:.3g} s): |{', '.join(names)}| = "
            f"{key['final_error']:.3g} m left",
        ]
    outside, worst = tr.outside_da()
    if math.isfinite(outside):
        lines += [
            "",
            f"✘ **outside the DA until t = {outside:.3f} s** (max V/η = "
            f"{worst:.3g}): the error lay outside E(P, η(t)) around e_t* (0 "
            "without GINA), so no guarantee covers this run",
        ]
    else:
        lines += [
            "",
            f"DA check: the error stays in E(P, η(t)) around e_t* at every "
            f"recorded step (max V/η = {worst:.3g})",
        ]
    if sc.verdict == "refuted":
        lines += [
            "",
            "✘ **the tracking design is refuted on the plant** (see the summary): "
            "this run shows what happens, it proves nothing",
        ]
    lines.append("")
    m = len(tr.input_names)
    head = "| peak of ∣·∣ | " + " | ".join(tr.input_names) + " |"
    if thesis:
        head += " Table 12.3 |"
    lines += [head, "|---|" + "---|" * (m + (1 if thesis else 0))]
    for name, v in peak_rows(tr):
        row = f"| {name} | " + " | ".join(f"{x:.4g}" for x in v) + " |"
        if thesis:
            ref = TABLE_12_3.get(name)
            row += (
                " " + ", ".join(f"{x:g}" for x in ref[1]) + f" ({ref[0]}) |"
                if ref
                else " — |"
            )
        lines.append(row)
    lines.append(
        "| limit u_max | "
        + " | ".join(f"{x:.4g}" for x in limits(sc))
        + (" |  |" if thesis else " |")
    )
    legend = [PEAK_LEGEND[n] for n, _ in peak_rows(tr) if n in PEAK_LEGEND]
    if legend:
        lines += ["", "peaks over every integration step: " + "; ".join(legend)]
    if previous is not None:
        lines += ["", f"previous run: {key_line(previous)}"]
    return "\n".join(lines)


# -- the engine calls ----------------------------------------------------------------
def _ensure_scenario(ctx: StudioContext, scene: Any) -> Any:
    """The session's prepared scenario of ``scene`` (built here, once)."""
    s = ctx.session
    with _BUILDING:
        sc = s.tracking_scenario
        if sc is None or s.tracking is not scene:
            sc = scene.scenario()
            with s.lock:
                if s.tracking is scene:
                    s.tracking_scenario = sc
        return sc


def _handles(ctx: Any) -> TrackingHandles | None:
    h = getattr(ctx, "sim", None)
    return h if isinstance(h, TrackingHandles) else None


def _refuse(ctx: Any, h: TrackingHandles, title: str, err: Exception) -> None:
    """Show a refusal verbatim (status and a red notification); nothing changes."""
    text = str(err)
    h.status.content = f"⚠ {title}: {text} — nothing changed"
    ctx.notify(title, f"{text}; nothing changed", "red")


def prepare(ctx: StudioContext) -> None:
    """Prepare the session's scenario as a job (the summary and the e0 fields
    appear when it is ready); nothing if it is ready."""
    s = ctx.session
    scene = s.tracking
    if scene is None:
        return
    if s.tracking_scenario is not None:
        _ready(ctx, s.tracking_scenario)
        return

    token = s.choices

    def work(progress: Any) -> Any:
        progress("preparing the scenario", 0.1)
        return _ensure_scenario(ctx, scene)

    def done(sc: Any) -> None:
        if ctx.session.tracking is scene and ctx.session.choices == token:
            _ready(ctx, sc)

    def failed(err: BaseException) -> None:
        if isinstance(err, Cancelled) or ctx.session.choices != token:
            return  # the preset was left meanwhile: nothing failed here
        h = _handles(ctx)
        if h is not None:
            h.status.content = f"⚠ the scenario failed: {type(err).__name__}: {err}"

    ctx.compute.jobs.submit("tracking scenario", work, on_done=done, on_error=failed)


def _ready(ctx: Any, sc: Any) -> None:
    """Show a prepared scenario: the summary, the e0 fields, Run enabled."""
    with ctx.gui_lock:
        h = _handles(ctx)
        if h is None:
            return
        h.summary.content = scenario_text(sc)
        if not h.e0:
            tr = ctx.session.tracking_trace
            e0 = tuple(float(v) for v in sc.e0) if tr is None else initial_error(tr)
            gui = ctx.client.gui
            with h.e0_folder:
                for name, v in zip(error_labels(sc), e0, strict=True):
                    h.e0[name] = gui.add_text(
                        name, initial_value=f"{v:.10g}", hint=E0_HINT
                    )
            if h.e0_wait is not None:  # after the fields: never an empty folder
                h.e0_wait.remove()
                h.e0_wait = None
        if ctx.session.tracking_trace is None:
            view = getattr(ctx, "tracking_view", None)
            if view is not None and view.run is None:
                view.preview(sc)  # drawn before Run is enabled: no race with it
            h.status.content = "ready: Run tracking"
        h.run.disabled = False


def read_e0(h: TrackingHandles) -> tuple[float, ...]:
    """The e0 fields' values.

    Raises
    ------
    SpecError
        Naming the field if a value is not a finite number or |value| > E0_MAX.
    """
    out = []
    for name, w in h.e0.items():
        text = str(w.value).strip()
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not math.isfinite(v):
            raise SpecError(
                f"e0['{name}'] = {text!r}: must be a finite number (the initial "
                "error x_T - x in SI units)"
            )
        if abs(v) > E0_MAX:
            raise SpecError(
                f"e0['{name}'] = {text}: must lie in [-{E0_MAX:g}, {E0_MAX:g}] "
                "(SI units: m, m/s, rad, rad/s, N); a larger error is a different "
                "trajectory, not a tracking error"
            )
        out.append(v)
    return tuple(out)


def run(ctx: StudioContext, h: TrackingHandles) -> bool:
    """Run: ``scenario.run`` with the panel's allocation, GINA and e0 as a job;
    False (and a message, nothing changed) if e0 is refused or a job runs."""
    s = ctx.session
    scene, sc = s.tracking, s.tracking_scenario
    if scene is None or sc is None:
        _refuse(ctx, h, "Cannot run", SpecError("the scenario is still being prepared"))
        return False
    try:
        e0 = read_e0(h)
        sc.check_e0(e0)  # a start beyond the plant's failure bound
    except SpecError as err:
        _refuse(ctx, h, "Initial error refused", err)
        return False
    allocation = ALLOCATIONS[h.allocation.value]
    gina = bool(h.gina.value)
    token = s.choices

    def work(progress: Any) -> Any:
        progress("tracking run", 0.1)
        end = float(sc.t_end)

        def check(t: float, e: Any) -> str:
            progress("tracking run", 0.1 + 0.9 * min(1.0, t / end))  # Cancel
            return ""

        return sc.simulate(sc.controller(allocation), gina, e0, stop_when=check)

    def idle(hh: TrackingHandles | None) -> None:
        """Run enabled and Cancel disabled again (this choice's panel only)."""
        if hh is not None and ctx.session.choices == token:
            hh.run.disabled = False
            hh.cancel.disabled = True

    def done(trace: Any) -> None:
        if ctx.session.tracking is not scene or ctx.session.choices != token:
            return  # the preset changed meanwhile
        idle(_handles(ctx))
        old = ctx.session.tracking_trace
        prev = None if old is None else run_key(sc, old)
        with ctx.session.lock:
            ctx.session.tracking_trace = trace
        with ctx.gui_lock:
            hh = _handles(ctx)
            if hh is not None:
                if prev is not None:
                    hh.shown["previous"] = prev
                _show_run(ctx, hh, sc, trace)
                hh.status.content = (
                    f"ran: {trace.allocation}, GINA {'on' if trace.governor else 'off'}"
                    + (f" — failed: {trace.failure}" if trace.failure else "")
                )

    def failed(err: BaseException) -> None:
        if ctx.session.choices != token:
            return  # the preset was left meanwhile
        hh = _handles(ctx)
        if hh is None:
            return
        idle(hh)
        if isinstance(err, Cancelled):
            hh.status.content = "run cancelled — nothing changed"
        elif isinstance(err, SpecError):
            _refuse(ctx, hh, "Run refused", err)
        else:
            hh.status.content = f"⚠ the run stopped: {type(err).__name__}: {err}"

    try:
        ctx.compute.jobs.submit(
            "tracking run", work, on_done=done, on_error=failed, exclusive=True
        )
    except Busy as err:
        _refuse(ctx, h, "Cannot run", err)
        return False
    h.status.content = f"running ({allocation}, GINA {'on' if gina else 'off'}) ..."
    h.run.disabled = True  # one run at a time; Cancel stops it within a step
    h.cancel.disabled = False
    return True


# -- scene, player, plots ------------------------------------------------------------
def sync_scene(ctx: Any) -> None:
    """Create, replace or remove the client's ``tracking_view`` for the
    session's tracking scene (call after each build, after the trajectory
    scene's own ``sync_scene``)."""
    s = ctx.session
    view = getattr(ctx, "tracking_view", None)
    kind = None if s.tracking is None else s.tracking.kind
    if view is not None and (view.kind != kind or s.tracking_trace is None):
        view.remove()
        view = None
    if kind is not None and view is None:
        from tsstudio.tracking.plan import plan

        view = TrackingView(ctx.client.scene, kind, plan(trajectory_of(kind)))
    ctx.tracking_view = view
    h = _handles(ctx)
    if h is not None:
        sc, tr = s.tracking_scenario, s.tracking_trace
        if sc is not None and tr is not None:
            _show_run(ctx, h, sc, tr, play=False)
    if view is not None and ctx.client.camera is not None:
        camera(ctx)


def camera(ctx: Any) -> None:
    """Look at the trajectory's plane (the waypoints and the path)."""
    view = ctx.tracking_view
    pos, look = tracking_camera(view.kind, view.points)
    cam = ctx.client.camera
    cam.position = pos
    cam.look_at = look


def _show_run(
    ctx: Any, h: TrackingHandles, sc: Any, trace: Any, play: bool = True
) -> None:
    view = getattr(ctx, "tracking_view", None)
    if view is not None:
        view.load(trace, sc.da.P, position_axes(sc.N))
    prev = h.shown.get("previous")
    h.result.content = result_text(sc, trace, prev)
    show_plots(ctx.client.gui, ctx.plot_panel, sc, trace)
    h.time.max = slider_end(trace.t[-1])
    h.time.disabled = False
    h.play.disabled = False
    ctx.player.load(SimpleNamespace(t=trace.t))
    ctx.player.playing = play


def show_frame(ctx: Any, k: int) -> None:
    """Frame ``k`` of the run played: the plant, the markers, the DA, the read-out."""
    h = _handles(ctx)
    tr = ctx.session.tracking_trace
    if h is None or tr is None:
        return
    k = int(min(max(k, 0), tr.t.size - 1))
    view = getattr(ctx, "tracking_view", None)
    if view is not None:
        view.show(k)
    names = tuple(tr.state_names)
    p, r = (
        plane_positions(tr.x[k : k + 1], names)[0],
        plane_positions(tr.x_T[k : k + 1], names)[0],
    )
    h.readout.content = (
        f"plant at ({p[0]:.3f}, {p[1]:.3f}) m · reference ({r[0]:.3f}, {r[1]:.3f}) m"
        + (f" · c = {tr.c[k]:.3f}" if tr.governor else " · GINA off")
        + f" · η0 = {tr.eta[k]:.4g}"
    )
    h.clock.content = f"frame {k}, t = {tr.t[k]:.3f} s"
    if ctx.player.playing:
        h.time.value = float(tr.t[k])


def band_name(allocation: str) -> str:
    """The error share's band by the allocation that set it: "LISA (10.4)",
    "LISA asymmetric (10.1)" or "static (2.50)"."""
    return {
        "lisa": "LISA (10.4)",
        "lisa-asymmetric": "LISA asymmetric (10.1)",
        "static": "static (2.50)",
    }.get(str(allocation), str(allocation))


def show_plots(gui: viser.GuiApi, p: PlotsPanel, sc: Any, tr: Any) -> None:
    """Replace the plots by the run's: every input against its time-varying
    limit (u, u_T, the allocation's band u_T + lo .. u_T + hi, named by the
    allocation, ±u_max, the unsaturated demand u_T + u_e_demand), the position
    errors, c(t), alpha(t) with alpha_L and the DA's alpha, eta0(t) with V."""
    p.clear()
    t = tr.t
    dashed = {"dash": [4, 4], "width": 1.0}
    band = band_name(tr.allocation)
    plots: dict[str, tuple[str, str, Any, tuple[Any, ...], tuple[dict, ...]]] = {}
    for i, name in enumerate(tr.input_names):
        _, *ys = input_series(sc, tr, i)
        plots[f"input:{name}"] = (
            "input",
            f"{name}: applied, feedforward, {band} band, ±limit, demand",
            t,
            tuple(ys),
            (
                {"label": name, "stroke": COLORS[0], "width": 2},
                {"label": f"{name}_T", "stroke": "#555555", "width": 1},
                {"label": f"{name}_T + lo", "stroke": COLORS[2], **dashed},
                {"label": f"{name}_T + hi", "stroke": COLORS[2], **dashed},
                {"label": f"+{name} max", "stroke": "#d62728", **dashed},
                {"label": f"-{name} max", "stroke": "#d62728", **dashed},
                {"label": "unsaturated demand", "stroke": COLORS[1], "width": 1},
            ),
        )
    axes = position_axes(sc.N)
    labels = [
        n if n.startswith("e_") else f"e_{n}" for n in (tr.state_names[i] for i in axes)
    ]
    plots["states"] = (
        "states",
        "position error e = x_T − x [m]",
        t,
        tuple(tr.e[:, i] for i in axes),
        tuple(
            {"label": n, "stroke": COLORS[j % len(COLORS)], "width": 1.5}
            for j, n in enumerate(labels)
        ),
    )
    c1 = tr.c_one_time()
    plots["c"] = (
        "c",
        "c(t): GINA off (the desired error 0 at once)"
        if not tr.governor
        else "GINA c(t)" + (f" (c = 1 at {c1:.3f} s)" if math.isfinite(c1) else ""),
        t,
        (tr.c,),
        ({"label": "c", "stroke": "#ff7f0e", "width": 2},),
    )
    ta, *alphas = alpha_series(sc)
    plots["alpha"] = (
        "c",
        "α(t) of the level law, α_L and the DA's α",
        ta,
        tuple(alphas),
        (
            {"label": "α(t)", "stroke": COLORS[4], "width": 1.5},
            {"label": f"α_L = {sc.alpha_L:.4g}", "stroke": "#d62728", **dashed},
            {"label": f"α = {sc.da.alpha:.4g}", "stroke": COLORS[2], **dashed},
        ),
    )
    plots["eta"] = (
        "c",
        "η0(t) and V = (e − e_t*)ᵀ P (e − e_t*)",
        t,
        (tr.eta, tr.V),
        (
            {"label": "η0(t)", "stroke": COLORS[4], "width": 2},
            {"label": "V", "stroke": COLORS[0], "width": 1.5},
        ),
    )
    used = {tab for tab, *_ in plots.values()}
    for (_, _, keys), hint in zip(TABS, p.hints, strict=True):
        hint.visible = not any(k in used for k in keys)
    for key, (tab, title, x, ys, sr) in plots.items():
        with p.tabs[tab]:
            p.plots[key] = gui.add_uplot(
                (x, *ys),
                ({"label": "t [s]"}, *sr),
                title=title,
                scales={"x": {"time": False}},
                height=HEIGHT,
                padding=(12, 24, 0, 0),
            )


# -- the panel -----------------------------------------------------------------------
def build(gui: viser.GuiApi, ctx: StudioContext) -> TrackingHandles:
    """The Run tab of a tracking scene: the summary, allocation, GINA, e0, Run,
    the result, the player and the read-out."""
    with gui.add_folder("Scenario"):
        summary = gui.add_markdown(
            "preparing the scenario (its error DA: seconds) ..."
        )
    with gui.add_folder("Run"):
        allocation = gui.add_dropdown(
            "Allocation", options=tuple(ALLOCATIONS), initial_value="LISA (10.4)"
        )
        gina = gui.add_checkbox(
            "GINA", initial_value=True, hint="the governor (Alg. 6.3.1 on the error)"
        )
        e0_folder = gui.add_folder("Initial error e0 = x_T − x (SI)")
        with e0_folder:
            e0_wait = gui.add_markdown("(the fields come with the scenario)")
        run_b = gui.add_button("Run tracking", disabled=True)
        cancel_b = gui.add_button("Cancel run", disabled=True)
        status = gui.add_markdown("preparing the scenario ...")
    with gui.add_folder("Result"):
        result = gui.add_markdown("no run yet")
        pc = add_player_controls(gui, ctx, 60.0, 0.01, SPEEDS, "2x")
        readout = gui.add_markdown("plant: — (Run first)")
    h = TrackingHandles(
        summary, allocation, gina, e0_folder, {}, run_b, status, result,
        pc.play, pc.time, pc.speed, pc.clock, readout, cancel_b, e0_wait=e0_wait,
    )  # fmt: skip
    ctx.player.speed = float(pc.speed.value.rstrip("x"))
    run_b.on_click(lambda _: run(ctx, h))
    cancel_b.on_click(lambda _: ctx.compute.jobs.cancel())
    return h


def build_view(gui: viser.GuiApi, ctx: StudioContext) -> None:
    """The View tab of a tracking scene: the legend and the camera."""
    gui.add_markdown(
        "The trajectory's plane: its path (blue) and waypoints (orange), the "
        "reference x_T(t) (purple), the plant at its actual state x(t), GINA's "
        "displayed set point x_T − e_t* (teal) and the shadow of the error DA "
        "E(P, η0(t)) on the position plane around it (magenta), scaled with "
        "√η0(t). The VTOL flies in the vertical x-z plane, 10 m per unit."
    )
    cams = gui.add_button_group("Camera", options=("Tracking", "DA"))
    cams.on_click(
        lambda _: camera(ctx) if cams.value == "Tracking" else ctx.camera("DA")
    )
