"""Levels panel: the levels of a nested design (Alg. 4.2.1) or the Lyapunov
functions of a switched one (Thm 4.3.1), each with its verdict badge, and the
level active at the frame shown (the scene highlights it too).

The rows come from ``Compute``'s ``level_rows``; the active level per sample
from ``active_levels`` (``Trace.mode``, or the innermost level containing x).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import viser

from tsstudio.compute import level_rows
from tsstudio.panels.verdict import BADGE

if TYPE_CHECKING:
    from tsstudio.compute import LevelRow
    from tsstudio.panels.context import StudioContext

__all__ = [
    "SwitchingHandles",
    "active_text",
    "build",
    "checks_text",
    "describe_levels",
]

NO_LEVELS = "no levels yet: run the synthesis of a nested or switched preset"


@dataclass
class SwitchingHandles:
    """The Levels panel's widgets."""

    table: viser.GuiMarkdownHandle
    smoothing: viser.GuiNumberHandle
    active: viser.GuiMarkdownHandle
    checks: viser.GuiMarkdownHandle


def describe_levels(
    rows: Sequence[LevelRow], switched: Any | None = None, stale: bool = False
) -> str:
    """Markdown table of the levels (innermost first) with a badge each."""
    if not rows:
        return NO_LEVELS
    common = any(r.members for r in rows)
    lines = [
        "| level | α [1/s] | UoD | η | det Q | verdict |"
        + (" controllers |" if common else ""),
        "|---|---|---|---|---|---|" + ("---|" if common else ""),
    ]
    for r in rows:
        v = r.verdict
        word = "—" if v is None else f"{BADGE.get(v, '')} {v}"
        lines.append(
            f"| {r.name} | {r.alpha:g} | {r.design.uod_text().replace('|', '∣')} "
            f"| {r.eta:.4g} | {r.det_Q:.4g} | {word} |"
            + (f" {r.members} |" if common else "")
        )
    margins = tuple(getattr(switched, "nesting_margins", ()) or ())
    if margins:
        lines += [
            "",
            "nesting margins min eig(P_q/η_q − P_q+1/η_q+1): "
            + ", ".join(f"{m:.3g}" for m in margins),
        ]
    overall = getattr(switched, "verdict", None)
    if isinstance(overall, str):
        lines += ["", f"levels together: {BADGE.get(overall, '')} **{overall}**"]
    if stale:
        lines += ["", "(settings changed since: stale)"]
    return "\n".join(lines)


def active_text(rows: Sequence[LevelRow], active: int) -> str:
    """The readout of the active level (``active`` -1: the state is in none)."""
    if active < 0 or active >= len(rows):
        return "active level: **none** (outside every level)"
    return f"active level: **{rows[active].name}** (index {active})"


def build(gui: viser.GuiApi, ctx: StudioContext) -> SwitchingHandles:
    """The Levels panel (levels with badges, the active level)."""
    s = ctx.session
    rows = level_rows(s.switched)
    with gui.add_folder("Levels"):
        if hasattr(s.structured, "lyapunov"):  # experiment III
            gui.add_markdown(
                "Simulate runs the experiment's set-point schedule from rest "
                "(the start above is not used); the levels are its Lyapunov "
                "functions, each about the temporary set point."
            )
        table = gui.add_markdown(describe_levels(rows, s.switched, s.stale))
        smoothing = gui.add_number(
            "smoothing Δt [s]",
            initial_value=smoothing_default(s),
            min=0.0,
            max=2.0,
            step=0.01,
            hint="ramps (5.1)-(5.4) at a switch, bridged where needed "
            "(Thm 5.2.1); a bridged switch waits until the state lies in the set "
            "its bridge is proven on, so a level may be skipped; 0: hard switching",
        )
        active = gui.add_markdown(
            active_text(rows, -1) if rows else "active level: —"
        )
        checks = gui.add_markdown(checks_text(s.trace_checks, s.trace, s.trace_ramps))

    @smoothing.on_update
    def _(_: viser.GuiEvent) -> None:
        s.smoothing_dt = max(0.0, float(smoothing.value))

    return SwitchingHandles(table, smoothing, active, checks)


def smoothing_default(session: Any) -> float:
    """The smoothing delta_t shown: the session's, else the preset's run's
    (experiment III's scenario), else 0 (hard switching)."""
    if session.smoothing_dt is not None:
        return float(session.smoothing_dt)
    sc = session.switched_scenario()
    return float(getattr(sc, "smoothing", None) or 0.0)


def checks_text(
    checks: list[str] | None, trace: Any | None, ramps: Sequence[str] = ()
) -> str:
    """The switched run's own verdict: Thm 4.3.1 / (4.9) at every switch, and
    the smoothed switches left without a bridge (``ramps``: a plain ramp (5.4)
    without the guarantee of Thm 5.2.1, see ``compute.unbridged_switches``)."""
    if checks is None or trace is None:
        return "switches: no switched run yet"
    n = len(trace.switches)
    if not checks:
        text = (
            f"switches: ✔ all {n} hold the multiple-Lyapunov condition "
            "(Thm 4.3.1, (4.9)) and the DA membership"
        )
    else:
        shown = "\n".join(f"- {c}" for c in checks[:5])
        more = f"\n- … {len(checks) - 5} more" if len(checks) > 5 else ""
        text = (
            f"switches: ✘ **{len(checks)} violation(s)** of Thm 4.3.1:\n"
            f"{shown}{more}"
        )
    if ramps:
        text += (
            "\n\n⚠ **no bridge (Thm 5.2.1)** for the smoothed switch(es) "
            + "; ".join(ramps)
            + ": a plain ramp (5.4) is used there, without the bridge's guarantee "
            "(V' < 0 during the ramp is not proven)"
        )
    return text
