"""The Trajectory panel (Ch. 8, Sec. 12.1-12.3): waypoints, constraints,
Generate / Optimise / Replan, the summary, the player and the plots.

A trajectory preset (``ballbot/waypoints``, ``pendulum/trajectory``,
``vtol/evasive-trajectory``, each a ``TrajectoryScene``) is planned by
``tsstudio.tracking.plan``: Generate runs ``plan`` (Algorithm 8.2.1, BISECT
for the single pieces), Optimise ``plan(optimise=True)`` (the Ballbot: the
optimiser of waypoint velocities and piece times within (12.13)), Replan
``replan`` from the player's current time through the waypoints not yet
passed (the table's, if edited). The waypoints are edited in the table (choose
one, edit x, y, Apply) or by clicking the plane in the 3D view (append, or move
the chosen one). Every edit is checked by planning it: a SpecError of the
engine (it names the field: ``waypoints[i][j]``, ``constraints['beta']``, ...)
is shown verbatim and changes nothing (the table, the plan and the scene stay).
The constraints (tilt, input limit, rho where the kind has them) are read at
Generate / Optimise; the VTOL's (12.17)/(12.18) are fixed by the engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import viser

from tsstudio.errors import SpecError
from tsstudio.jobs import Busy
from tsstudio.panels.playback import add_player_controls, slider_end
from tsstudio.panels.plots import COLORS, HEIGHT, TABS, PlotsPanel
from tsstudio.scene.trajectory import (
    TrajectoryView,
    camera_view,
    input_series,
    limit_line,
    path_series,
    peak_table,
    plane_points,
    remaining_waypoints,
    use_series,
    waypoint_rows,
)
from tsstudio.tracking.waypoints import TABLE_12_1

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext

__all__ = [
    "CONSTRAINTS",
    "NEW",
    "NO_SWITCHING",
    "OPTIMISE_BUDGET",
    "PLOT_HINT",
    "TrajectoryHandles",
    "apply_constraints",
    "build",
    "build_view",
    "describe",
    "floor_clicked",
    "generate",
    "limit_text",
    "move_waypoint",
    "optimise",
    "replan",
    "reset_limits",
    "show_frame",
    "show_point",
    "summary_text",
    "sync_scene",
    "waypoint_table",
]

NEW = "new (append)"
"""The waypoint choice under which Apply or a click appends."""
SPEEDS = ("0.5x", "1x", "2x", "4x", "8x")
PLOT_HINT = "no trajectory yet: Run ▸ Generate"
NO_SWITCHING = (
    "a planned trajectory has no switching: it is a reference x_T, u_T "
    "(Ch. 8) with no controller; see Response and Rate, c(t)"
)
"""The hint of a plot tab the plan has nothing for (the Switching tab)."""
OPTIMISE_BUDGET = 5.0
"""The optimiser's wall-time budget [s] (``tracking.plan.plan``'s ``budget``)."""
CONSTRAINTS: dict[str, tuple[tuple[str, str, str, float, float, bool], ...]] = {
    "ballbot-waypoints": (
        ("tilt_limit_deg", "|α_T|, |β_T| max [deg]", "tilt", 0.0, 90.0, False),
        ("u_limit", "|u_k,T| max [V]", "u_limit", 0.0, 12.0, True),
    ),
    "pendulum-trajectory": (
        ("tilt_limit_deg", "|φ_T| max [deg]", "tilt", 0.0, 90.0, False),
        ("u_limit", "u_max [V]", "u_limit", 0.0, 45.0, True),
        ("rho", "ρ (share of u_max) (2.51)", "rho", 0.0, 1.0, False),
    ),
    "vtol-evasive": (),
}
"""Per kind the editable constraints: (scene field, label, name in messages,
lower bound (excluded), upper bound, upper included). The engine checks what
these ranges do not (rho < 1, unreachable limits). The pendulum's u_max is
Table C.1's range (0, 45] V."""
FORMATS = {("pendulum-trajectory", "tilt_limit_deg"): ".2f"}
"""How a constraint field shows its value (default ".10g")."""


def limit_text(kind: str, key: str, value: float) -> str:
    """The text of constraint field ``key`` showing ``value`` (``FORMATS``)."""
    return format(float(value), FORMATS.get((kind, key), ".10g"))


@dataclass
class TrajectoryHandles:
    """The Trajectory panel's widgets (``time``, ``play``, ``clock`` as the
    Simulate panel's: the player drives them) and what it shows."""

    table: viser.GuiMarkdownHandle
    select: viser.GuiDropdownHandle
    x: viser.GuiTextHandle
    y: viser.GuiTextHandle | None
    apply: viser.GuiButtonHandle
    delete: viser.GuiButtonHandle
    limits: dict[str, viser.GuiTextHandle]
    generate: viser.GuiButtonHandle
    optimise: viser.GuiButtonHandle | None
    replan: viser.GuiButtonHandle | None
    status: viser.GuiMarkdownHandle
    summary: viser.GuiMarkdownHandle
    play: viser.GuiButtonHandle
    time: viser.GuiSliderHandle
    speed: viser.GuiDropdownHandle
    clock: viser.GuiMarkdownHandle
    readout: viser.GuiMarkdownHandle
    shown: dict[str, Any] = field(default_factory=dict)
    """"stale": the table or constraints changed since the plan shown."""


# -- texts ---------------------------------------------------------------------------
def describe(scene: Any) -> str:
    """Markdown of the trajectory scene for the Model tab."""
    what = {
        "ballbot-waypoints": "the Ballbot's flat subsystems (12.7)-(12.9), "
        "Algorithm 8.2.1 through the waypoints (12.11) under (12.12)",
        "pendulum-trajectory": "the linearised pendulum (12.1) through its flat "
        "output y_f = x - 0.25667 φ (12.2), rest-to-rest pieces timed by BISECT (8.8)",
        "vtol-evasive": "the VTOL (12.14) through its flat output (12.15), one "
        "rest-to-rest degree-11 piece under (12.17)/(12.18)",
    }.get(scene.kind, scene.kind)
    return "\n".join(
        [
            f"**Waypoint trajectory (Ch. 8): {what}**",
            "",
            "Nothing to design: Run ▸ Trajectory plans it (Generate), optimises "
            "it (the Ballbot), replans it from the player's time; click the "
            "plane in the 3D view to place a waypoint.",
            *([""] + [f"*{scene.title}*"] if scene.title else []),
            *(["", scene.note] if scene.note else []),
        ]
    )


def _dims(scene: Any) -> int:
    return 1 if scene.kind == "pendulum-trajectory" else 2


def waypoint_table(waypoints: Any, plan: Any = None, stale: bool = False) -> str:
    """Markdown table of the waypoints [m] (with the plan's velocities [m/s] at
    them and each piece's end time when the plan went through these waypoints)."""
    data = waypoint_rows(waypoints, None if stale else plan)
    d = len(data[0][0]) if data else 1
    same = bool(data) and data[0][1] is not None
    cols = ["x [m]", "y [m]"][:d]
    head = "| # | " + " | ".join(cols) + " |"
    if same:
        head += " v [m/s] | reached [s] |"
    rows = [head, "|---|" + "---|" * (len(cols) + (2 if same else 0))]
    for k, (w, v, t) in enumerate(data):
        line = f"| {k + 1} | " + " | ".join(f"{c:.4g}" for c in w) + " |"
        if v is not None and t is not None:
            line += " " + ", ".join(f"{c:.3g}" for c in v) + f" | {t:.3f} |"
        rows.append(line)
    return "\n".join(rows)


def summary_text(
    plan: Any, stale: bool = False, budget: float = OPTIMISE_BUDGET
) -> str:
    """Markdown of a plan: the method, the total time, the pieces, the peak use
    of every limit (with the limit), the compute time and the notes; an
    optimised plan beside the thesis's pattern search (Table 12.1) and, when
    the optimiser's ``budget`` [s] stopped it, saying so."""
    lines = []
    if stale:
        lines += ["⚠ *the waypoints or constraints changed: Generate to plan them*", ""]
    replanned = (
        f", replanned at t = {plan.replanned_at:.3f} s"
        if plan.replanned_at is not None
        else ""
    )
    lines += [
        f"**total time {plan.total_time:.4f} s** · {len(plan.piece_ends)} piece"
        f"{'s' if len(plan.piece_ends) != 1 else ''} · {plan.method}{replanned}",
        "",
        "piece ends [s]: " + ", ".join(f"{t:.3f}" for t in plan.piece_ends),
        "",
        "| constraint | peak use | limit (SI: rad, V, N/kg, …) |",
        "|---|---|---|",
    ]
    for name, r, limit in peak_table(plan):
        ls = "—" if limit is None else f"{limit:.4g}"
        mark = " ✘" if r > 1.0 + 1e-6 else ""
        lines.append(f"| {name} | {100 * r:.2f} %{mark} | {ls} |")
    lines += ["", f"compute time {1000 * plan.compute_time:.1f} ms"]
    if plan.method.startswith("optimiser"):
        ps, alg = TABLE_12_1["pattern_search"], TABLE_12_1["algorithm_821"]
        lines += [
            "",
            f"thesis (Table 12.1): pattern search {ps['transition_time']:.2f} s "
            f"in {ps['computation_time']:.2f} s; Algorithm 8.2.1 "
            f"{alg['transition_time']:.2f} s in {alg['computation_time']:.2f} s "
            "(Intel Core i5-3230M, MATLAB)",
        ]
        if plan.method.endswith("budget)"):
            lines += [
                "",
                f"stopped at the {budget:g} s budget: the result is the best "
                "found so far",
            ]
    lines += [f"- {n}" for n in plan.notes] if plan.notes else []
    return "\n".join(lines)


# -- the engine calls (plan, refusals) -------------------------------------------------
def _plan(scene: Any, waypoints: Any = None, optimise: bool = False) -> Any:
    from tsstudio.tracking.plan import plan

    if optimise:
        return plan(scene, waypoints, optimise=True, budget=OPTIMISE_BUDGET)
    return plan(scene, waypoints)


def _refuse(
    ctx: StudioContext, h: TrajectoryHandles, title: str, err: Exception
) -> None:
    """Show a refusal verbatim (status and a red notification); nothing changes."""
    text = str(err)
    h.status.content = f"⚠ {title}: {text} — nothing changed"
    ctx.notify(title, f"{text}; nothing changed", "red")


def _scene_waypoints(scene: Any) -> list[tuple[float, ...]]:
    return [tuple(float(v) for v in w) for w in scene.waypoints]


def _commit(
    ctx: StudioContext, h: TrajectoryHandles, scene: Any, plan: Any | None, note: str
) -> None:
    """Store the checked scene (and a plan to show: None keeps the one shown,
    marked stale), then redraw the table, the summary, the scene and the plots."""
    s = ctx.session
    with s.lock:
        s.trajectory = scene
        if plan is not None:
            s.trajectory_plan = plan
    h.shown["stale"] = plan is None and s.trajectory_plan is not None
    with ctx.gui_lock:
        refresh(ctx, h)
        if plan is not None:
            _show_plan(ctx, h, plan)
        h.status.content = note  # last: the table, summary and scene are shown
    s.changed()


def refresh(ctx: StudioContext, h: TrajectoryHandles, select: str = "") -> None:
    """Redraw the waypoint table, the choice, the markers and the summary."""
    s = ctx.session
    scene, plan = s.trajectory, s.trajectory_plan
    stale = bool(h.shown.get("stale"))
    h.table.content = waypoint_table(scene.waypoints, plan, stale)
    opts = (NEW, *(str(k + 1) for k in range(len(scene.waypoints))))
    keep = select or h.select.value
    h.select.options = opts
    h.select.value = keep if keep in opts else NEW
    if plan is not None:
        h.summary.content = summary_text(plan, stale)
    view = getattr(ctx, "trajectory_view", None)
    if view is not None:
        sel = -1 if h.select.value == NEW else int(h.select.value) - 1
        view.set_waypoints(plane_points(scene.waypoints), sel)


def move_waypoint(
    ctx: StudioContext, h: TrajectoryHandles, index: int, point: tuple[float, ...]
) -> bool:
    """Replace waypoint ``index`` by ``point`` (or append it, index = count),
    checked by planning the new waypoints; False (and a message) if refused."""
    s = ctx.session
    scene = s.trajectory
    W = _scene_waypoints(scene)
    point = tuple(float(v) for v in point)[: _dims(scene)]
    if index >= len(W):
        W.append(point)
    else:
        W[index] = point
    return _check_waypoints(ctx, h, W, f"waypoint {index + 1} at {_pt(point)}")


def _pt(p: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in p) + ") m"


def _check_waypoints(
    ctx: StudioContext, h: TrajectoryHandles, W: list[tuple[float, ...]], what: str
) -> bool:
    scene = ctx.session.trajectory
    new = replace(scene, waypoints=tuple(W))
    try:
        _plan(new)  # the engine checks them (its messages name the field)
    except SpecError as err:
        _refuse(ctx, h, "Waypoints refused", err)
        return False
    _commit(ctx, h, new, None, f"{what}: Generate to plan the new waypoints")
    return True


def delete_waypoint(ctx: StudioContext, h: TrajectoryHandles, index: int) -> bool:
    """Remove waypoint ``index`` (checked as an edit)."""
    W = _scene_waypoints(ctx.session.trajectory)
    if not 0 <= index < len(W):
        h.status.content = f"⚠ waypoint {index + 1}: there are {len(W)}"
        return False
    del W[index]
    return _check_waypoints(ctx, h, W, f"waypoint {index + 1} deleted")


def reset_limits(ctx: StudioContext, h: TrajectoryHandles) -> None:
    """Return every constraint field to the session scene's (last valid) value."""
    scene = ctx.session.trajectory
    for key, *_ in CONSTRAINTS.get(scene.kind, ()):
        h.limits[key].value = limit_text(scene.kind, key, getattr(scene, key))


def apply_constraints(ctx: StudioContext, h: TrajectoryHandles) -> Any | None:
    """The scene with the constraint fields' values, or None (and a message
    naming the field: "must be a number" or its range) if one is not a number
    in its range; the fields then return to the last valid values. A field
    still showing the scene's value (rounded, ``FORMATS``) keeps it exactly."""
    scene = ctx.session.trajectory
    changes: dict[str, float] = {}
    for key, label, name, lo, hi, closed in CONSTRAINTS.get(scene.kind, ()):
        text = str(h.limits[key].value).strip()
        last = float(getattr(scene, key))
        if text == limit_text(scene.kind, key, last):
            changes[key] = last
            continue
        try:
            v = float(text)
        except ValueError:
            why = f"must be a number in ({lo:g}, {hi:g}{']' if closed else ')'}"
        else:
            inside = math.isfinite(v) and v > lo and (v <= hi if closed else v < hi)
            why = (
                "" if inside else f"must be in ({lo:g}, {hi:g}{']' if closed else ')'}"
            )
        if why:
            back = limit_text(scene.kind, key, last)
            err = SpecError(
                f"constraints['{name}'] = {text!r} ({label}): {why}; the field is "
                f"back at {back}"
            )
            reset_limits(ctx, h)
            _refuse(ctx, h, "Constraint refused", err)
            return None
        changes[key] = v
    return replace(scene, **changes)


def generate(ctx: StudioContext, h: TrajectoryHandles) -> bool:
    """Generate: plan the table's waypoints under the constraints' fields."""
    scene = apply_constraints(ctx, h)
    if scene is None:
        return False
    try:
        plan = _plan(scene)
    except SpecError as err:
        reset_limits(ctx, h)
        _refuse(ctx, h, "Trajectory refused", err)
        return False
    _commit(ctx, h, scene, plan, f"planned: {plan.method}")
    reset_limits(ctx, h)  # the values planned, as the fields show them
    return True


def optimise(ctx: StudioContext, h: TrajectoryHandles) -> None:
    """Optimise (the Ballbot): ``plan(optimise=True)`` as a job; its result is
    shown when it arrives (a refusal as Generate's)."""
    base = ctx.session.trajectory  # what the table showed when Optimise was pressed
    scene = apply_constraints(ctx, h)
    if scene is None:
        return
    h.status.content = "optimising the waypoint velocities and piece times ..."

    def work(progress: Any) -> Any:
        progress("optimising", 0.1)
        return _plan(scene, optimise=True)

    def enable() -> None:
        if h.optimise is not None and ctx.session.trajectory is not None:
            h.optimise.disabled = False

    def done(plan: Any) -> None:
        if ctx.session.trajectory is None or ctx.session.trajectory.kind != scene.kind:
            return  # the preset changed meanwhile
        enable()
        if ctx.session.trajectory is not base:
            # a waypoint or constraint applied meanwhile: it stays, the result goes
            h.status.content = (
                "optimiser result dropped: the waypoints or constraints changed "
                "while it ran; Optimise again to optimise these"
            )
            return
        _commit(ctx, h, scene, plan, f"optimised: {plan.method}")
        reset_limits(ctx, h)

    def failed(err: BaseException) -> None:
        enable()
        if isinstance(err, SpecError):
            reset_limits(ctx, h)
            _refuse(ctx, h, "Optimisation refused", err)
        else:
            h.status.content = f"⚠ optimisation stopped: {type(err).__name__}: {err}"

    try:
        ctx.compute.jobs.submit(
            "trajectory optimiser", work, on_done=done, on_error=failed, exclusive=True
        )
    except Busy as err:
        _refuse(ctx, h, "Cannot optimise", err)
        return
    if h.optimise is not None:
        h.optimise.disabled = True  # one optimisation at a time


def replan(ctx: StudioContext, h: TrajectoryHandles, t: float | None = None) -> bool:
    """Replan from time ``t`` (default: the player's) of the plan shown through
    the waypoints not yet passed (the table's, if they were edited)."""
    from tsstudio.tracking.plan import replan as replan_plan

    s = ctx.session
    prev = s.trajectory_plan
    if prev is None:
        _refuse(
            ctx, h, "Cannot replan", SpecError("replan: Generate a trajectory first")
        )
        return False
    t = float(ctx.player.t if t is None else t)
    remaining = remaining_waypoints(s.trajectory.waypoints, prev, t)
    try:
        plan = replan_plan(s.trajectory, prev, t, remaining)
    except SpecError as err:
        _refuse(ctx, h, "Replan refused", err)
        return False
    scene = replace(
        s.trajectory,
        waypoints=tuple(tuple(float(v) for v in w) for w in plan.waypoints),
    )
    _commit(ctx, h, scene, plan, f"replanned from t = {t:.3f} s: {plan.method}")
    return True


def floor_clicked(ctx: StudioContext, x: float, y: float) -> None:
    """A click on the plane at (x, y) [m]: append a waypoint, or move the chosen
    one (a click is no finer than 1 mm; the pendulum takes x)."""
    h = getattr(ctx, "sim", None)
    if not isinstance(h, TrajectoryHandles) or ctx.session.trajectory is None:
        return
    n = len(ctx.session.trajectory.waypoints)
    index = n if h.select.value == NEW else int(h.select.value) - 1
    point = (round(float(x), 3), round(float(y), 3))
    if move_waypoint(ctx, h, index, point):
        with ctx.gui_lock:
            refresh(ctx, h, NEW if index >= n else str(index + 1))
            show_point(h, point)  # the fields show the point placed


def show_point(h: TrajectoryHandles, point: Any) -> None:
    """Show ``point`` [m] in the x (, y) fields; None empties them."""
    h.x.value = "" if point is None else f"{float(point[0]):.10g}"
    if h.y is not None:
        h.y.value = "" if point is None else f"{float(point[1]):.10g}"


# -- scene, player, plots ------------------------------------------------------------
def sync_scene(ctx: Any) -> None:
    """Create, replace or remove the client's ``trajectory_view`` for the
    session's trajectory scene (call after each build)."""
    s = ctx.session
    view = getattr(ctx, "trajectory_view", None)
    kind = None if s.trajectory is None else s.trajectory.kind
    if view is not None and view.kind != kind:
        view.remove()
        view = None
    if kind is not None and view is None:
        view = TrajectoryView(
            ctx.client.scene,
            kind,
            plane_points(s.trajectory.waypoints),
            lambda x, y: floor_clicked(ctx, x, y),
        )
    ctx.trajectory_view = view
    h = getattr(ctx, "sim", None)
    if isinstance(h, TrajectoryHandles):
        refresh(ctx, h)
        if s.trajectory_plan is not None:
            _show_plan(ctx, h, s.trajectory_plan, play=False)
    if view is not None and ctx.client.camera is not None:
        camera(ctx)


def camera(ctx: Any) -> None:
    """Look at the trajectory's plane (the waypoints and the path)."""
    s = ctx.session
    plan = s.trajectory_plan
    W = plane_points(s.trajectory.waypoints, None if plan is None else plan.path)
    pos, look = camera_view(s.trajectory.kind, W)
    cam = ctx.client.camera
    cam.position = pos
    cam.look_at = look


def _show_plan(ctx: Any, h: TrajectoryHandles, plan: Any, play: bool = True) -> None:
    view = getattr(ctx, "trajectory_view", None)
    if view is not None:
        view.fit(plane_points(ctx.session.trajectory.waypoints, plan.path))
        view.load(plan)
    show_plots(ctx.client.gui, ctx.plot_panel, plan)
    h.time.max = slider_end(plan.t[-1])
    h.time.disabled = False
    h.play.disabled = False
    ctx.player.load(SimpleNamespace(t=plan.t))
    ctx.player.playing = play


def show_frame(ctx: Any, k: int) -> None:
    """Frame ``k`` of the plan played: the plant, the reference, the read-out."""
    h = getattr(ctx, "sim", None)
    plan = ctx.session.trajectory_plan
    if not isinstance(h, TrajectoryHandles) or plan is None:
        return
    k = int(min(max(k, 0), plan.t.size - 1))
    view = getattr(ctx, "trajectory_view", None)
    if view is not None:
        view.show(k)
    u = ", ".join(
        f"{n} = {v:+.3g}" for n, v in zip(plan.input_names, plan.u[:, k], strict=True)
    )
    p = plan.path[k]
    h.readout.content = f"reference at ({p[0]:.3f}, {p[1]:.3f}) m · {u}"
    h.clock.content = f"frame {k}, t = {plan.t[k]:.3f} s"
    if ctx.player.playing:
        h.time.value = float(plan.t[k])


def show_plots(gui: viser.GuiApi, p: PlotsPanel, plan: Any) -> None:
    """Replace the plots by the plan's: every input against its ±limit
    ("input"), the rates against their ±rate limit where the kind has one
    ("rate"), the use |.| / limit of every constraint with its peak ("level"),
    the path's coordinates ("states")."""
    p.clear()
    t = plan.t
    dashed = {"dash": [4, 4], "width": 1.0}
    series = input_series(plan)
    inputs: list[Any] = []
    ser: list[dict[str, Any]] = []
    rates: list[Any] = []
    rser: list[dict[str, Any]] = []
    for i, name in enumerate(plan.input_names):
        col = COLORS[i % len(COLORS)]
        if f"input:{name}" in series:
            u, hi, lo = series[f"input:{name}"]
            inputs += [u, hi, lo]
            ser += [
                {"label": name, "stroke": col, "width": 1.5},
                {"label": f"+{name} max", "stroke": col, **dashed},
                {"label": f"-{name} max", "stroke": col, **dashed},
            ]
        if f"rate:{name}" in series:
            r, hi, lo = series[f"rate:{name}"]
            rates += [r, hi, lo]
            rser += [
                {"label": f"{name}_dot", "stroke": col, "width": 1.5},
                {"label": f"+{name}_dot max", "stroke": col, **dashed},
                {"label": f"-{name}_dot max", "stroke": col, **dashed},
            ]
        else:
            rates.append(plan.u_dot[i])
            rser.append({"label": f"{name}_dot (no limit)", "stroke": col, "width": 1})
    use = use_series(plan)
    path = path_series(plan.kind, plan)
    peaks = {n: r for n, r, _ in peak_table(plan)}
    plots: dict[str, tuple[str, tuple[Any, ...], tuple[dict[str, Any], ...]]] = {
        "states": (
            "reference position [m]",
            tuple(y for _, y in path),
            tuple(
                {"label": lab, "stroke": COLORS[j], "width": 1.5}
                for j, (lab, _) in enumerate(path)
            ),
        ),
        "input": ("inputs and their limits", tuple(inputs), tuple(ser)),
        "rate": (
            "input rates"
            + (" and their limits" if plan.rate_limits else " (no limits)"),
            tuple(rates),
            tuple(rser),
        ),
        "level": (
            "use |.| / limit of each constraint (peak in the label)",
            (*use.values(), limit_line(plan)),
            (
                *(
                    {
                        "label": f"{n} (peak {100 * peaks.get(n, float('nan')):.1f} %)",
                        "stroke": COLORS[j % len(COLORS)],
                        "width": 1.5,
                    }
                    for j, n in enumerate(use)
                ),
                {"label": "limit", "stroke": "#d62728", "dash": [4, 4], "width": 1.0},
            ),
        ),
    }
    for (_, _, keys), hint in zip(TABS, p.hints, strict=True):
        hint.visible = not any(k in plots for k in keys)
        if hint.visible:
            hint.content = NO_SWITCHING
    for key, (title, ys, sr) in plots.items():
        with p.tabs[key]:
            p.plots[key] = gui.add_uplot(
                (t, *ys),
                ({"label": "t [s]"}, *sr),
                title=title,
                scales={"x": {"time": False}},
                height=HEIGHT,
                padding=(12, 24, 0, 0),
            )


# -- the panel -----------------------------------------------------------------------
def build(gui: viser.GuiApi, ctx: StudioContext) -> TrajectoryHandles:
    """The Run tab of a trajectory scene: waypoints, constraints, Generate /
    Optimise / Replan, the summary, the player and the read-out."""
    s = ctx.session
    scene = s.trajectory
    d = _dims(scene)
    with gui.add_folder("Waypoints"):
        table = gui.add_markdown(waypoint_table(scene.waypoints))
        select = gui.add_dropdown(
            "Waypoint",
            options=(NEW, *(str(k + 1) for k in range(len(scene.waypoints)))),
            initial_value=NEW,
        )
        # text fields: a number field does not send an empty or unparsable entry
        x = gui.add_text("x [m]", initial_value="0")
        y = gui.add_text("y [m]", initial_value="0") if d == 2 else None
        with gui.add_folder(None):
            apply = gui.add_button("Apply waypoint")
            delete = gui.add_button("Delete waypoint")
    limits: dict[str, viser.GuiTextHandle] = {}
    with gui.add_folder("Constraints"):
        for key, label, _, _, _, _ in CONSTRAINTS.get(scene.kind, ()):
            limits[key] = gui.add_text(
                label, initial_value=limit_text(scene.kind, key, getattr(scene, key))
            )
        if scene.kind == "vtol-evasive":
            gui.add_markdown(
                "|v1,T|, |v2,T| and their rates (12.17)/(12.18), fixed by the "
                "engine (``tracking.vtol.VtolLimits``): see the summary."
            )
    with gui.add_folder("Trajectory"):
        generate_b = gui.add_button("Generate")
        optimise_b = (
            gui.add_button("Optimise") if scene.kind == "ballbot-waypoints" else None
        )
        replan_b = (
            gui.add_button("Replan from current time")
            if scene.kind != "vtol-evasive"
            else None
        )
        status = gui.add_markdown("not planned yet: Generate")
        summary = gui.add_markdown("")
        pc = add_player_controls(gui, ctx, 60.0, 0.01, SPEEDS, "2x")
        readout = gui.add_markdown("reference: — (Generate first)")
    h = TrajectoryHandles(
        table, select, x, y, apply, delete, limits, generate_b, optimise_b,
        replan_b, status, summary, pc.play, pc.time, pc.speed, pc.clock, readout,
    )  # fmt: skip
    ctx.player.speed = float(pc.speed.value.rstrip("x"))

    @select.on_update
    def _(_: viser.GuiEvent) -> None:
        W = s.trajectory.waypoints
        if select.value != NEW and W:
            show_point(h, W[min(int(select.value) - 1, len(W) - 1)])
        elif select.value == NEW:
            show_point(h, None)  # a new point: type it or click the plane
        with ctx.gui_lock:
            view = getattr(ctx, "trajectory_view", None)
            if view is not None:
                sel = -1 if select.value == NEW else int(select.value) - 1
                view.set_waypoints(plane_points(s.trajectory.waypoints), sel)

    @apply.on_click
    def _(_: viser.GuiEvent) -> None:
        n = len(s.trajectory.waypoints)
        index = n if select.value == NEW else int(select.value) - 1
        vals = []
        for name, w in (("x", x), ("y", y)):
            if w is None:
                continue
            text = str(w.value).strip()
            try:
                vals.append(float(text))  # "nan" passes: the engine names it
            except ValueError:
                err = SpecError(f"waypoints[{index}] {name} = {text!r}: not a number")
                _refuse(ctx, h, "Waypoints refused", err)
                return
        if move_waypoint(ctx, h, index, tuple(vals)):
            with ctx.gui_lock:
                refresh(ctx, h, str(index + 1))

    @delete.on_click
    def _(_: viser.GuiEvent) -> None:
        if select.value == NEW:
            ctx.notify("Nothing deleted", "choose a waypoint first", "yellow")
            return
        if delete_waypoint(ctx, h, int(select.value) - 1):
            with ctx.gui_lock:
                refresh(ctx, h, NEW)

    generate_b.on_click(lambda _: generate(ctx, h))
    if optimise_b is not None:
        optimise_b.on_click(lambda _: optimise(ctx, h))
    if replan_b is not None:
        replan_b.on_click(lambda _: replan(ctx, h))
    return h


def build_view(gui: viser.GuiApi, ctx: StudioContext) -> None:
    """The View tab of a trajectory scene: the legend and the camera."""
    gui.add_markdown(
        "The trajectory's plane: waypoints 1..w+1 (orange; the chosen one red), "
        "the planned path (blue), the velocity at each waypoint (green arrows, "
        "to scale, the longest 12 % of the path's extent), the moving reference "
        "(purple) and the plant following it. The VTOL flies in the vertical "
        "x-z plane (its y is up), 10 m per unit, the aircraft drawn enlarged."
    )
    cams = gui.add_button_group("Camera", options=("Trajectory", "DA"))
    cams.on_click(
        lambda _: camera(ctx) if cams.value == "Trajectory" else ctx.camera("DA")
    )
