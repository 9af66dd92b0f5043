"""Governor panel: GINA strategy and the desired set point on the equilibria (Ch. 6)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from tsstudio.errors import SpecError

if TYPE_CHECKING:
    from tsstudio.app import StudioUI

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
    strategy: viser.GuiDropdownHandle
    targets: tuple[viser.GuiSliderHandle, ...]
    t_end: viser.GuiNumberHandle
    run: viser.GuiButtonHandle
    result: viser.GuiMarkdownHandle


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


def build(gui: viser.GuiApi, ui: StudioUI) -> GovernorHandles:
    s = ui.session
    sc = s.scenario()
    with gui.add_folder("Governor (GINA)", expand_by_default=False):
        default = next(
            (k for k, v in GOVERNORS.items() if sc is not None and v == sc.governor),
            next(iter(GOVERNORS)),
        )
        strategy = gui.add_dropdown(
            "Strategy", options=tuple(GOVERNORS), initial_value=default
        )
        basis = ui.equilibrium_labels()
        targets = tuple(
            gui.add_slider(
                f"x_d: {label}", min=lo, max=hi, step=0.01, initial_value=init
            )
            for label, lo, hi, init in basis
        )
        t_end = gui.add_number(
            "t_end [s] ", initial_value=6.0, min=0.5, max=120.0, step=0.5
        )
        run = gui.add_button("Run set-point change")
        result = gui.add_markdown("")

    h = GovernorHandles(strategy, targets, t_end, run, result)

    @run.on_click
    def _(_: viser.GuiEvent) -> None:
        try:
            trace, summary = s.run_set_point(
                [t.value for t in targets],
                GOVERNORS[strategy.value],
                float(t_end.value),
            )
        except SpecError as err:
            result.content = f"⚠ {err}"
            ui.notify("Cannot run the set-point change", str(err), "red")
            return
        result.content = describe(summary)
        ui.show_trace(trace)

    return h
