"""Time plots in a panel of their own (viser's movable panels, docked right):
the states, the input with its limits, its rate, V/η and GINA's c(t) (uPlot),
and for a switched run the switching timeline (active controller / level over
time, Thm 4.2.1 / 4.3.1) with the weights applied (smoothing (5.1)-(5.4), RFS
(5.5)-(5.10)).

The series come from ``Compute.plot_data`` in SI units; this module converts
them to display units (degrees) and draws them, nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import viser

from tsstudio.panels.units import display_unit, to_display

if TYPE_CHECKING:
    from tsstudio.compute import TracePlots

__all__ = ["COLORS", "PlotsPanel", "build"]

COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")
WIDTH = 400
"""Width of the docked plot panel, px (room for the 3D view at 1280 px)."""


TABS = (
    ("Response", viser.Icon.CHART_LINE, ("states", "input", "level")),
    ("Rate, c(t)", viser.Icon.CHART_DOTS, ("rate", "c")),
    ("Switching", viser.Icon.SWITCH_HORIZONTAL, ("mode", "blend")),
)
"""Tabs of the plot panel and the plots in each (three fit 800 px in height)."""
HEIGHT = 170
"""Height of one plot, px."""
HINT = "no run yet: Run ▸ Simulate or Run set-point change"
SWITCH_HINT = "no switched run yet: a nested or switched preset, then Simulate"


@dataclass
class PlotsPanel:
    """The plot panel and the plots shown in it (keyed "states", "input", …)."""

    panel: viser.PanelHandle
    tabs: dict[str, viser.GuiTabHandle]
    """Tab of each plot key."""
    hints: tuple[viser.GuiMarkdownHandle, ...]
    plots: dict[str, viser.GuiUplotHandle] = field(default_factory=dict)

    def clear(self) -> None:
        """Remove the plots (a new plant or project)."""
        for h in self.plots.values():
            h.remove()
        self.plots.clear()
        for hint in self.hints:
            hint.visible = True


def build(gui: viser.GuiApi) -> PlotsPanel:
    """The plot panel, docked on the right edge of the client's window."""
    panel = gui.add_panel()
    tabs: dict[str, viser.GuiTabHandle] = {}
    hints = []
    for label, icon, keys in TABS:
        tab = panel.add_tab(label, icon)
        with tab:
            hints.append(
                gui.add_markdown(SWITCH_HINT if label == "Switching" else HINT)
            )
        tabs.update(dict.fromkeys(keys, tab))
    panel.dock_right()
    panel.set_width(WIDTH)
    return PlotsPanel(panel, tabs, tuple(hints))


def show(gui: viser.GuiApi, p: PlotsPanel, data: TracePlots) -> None:
    """Replace the plots by those of one trace."""
    p.clear()
    t = data.t
    states = tuple(
        to_display(1.0, u) * data.states[:, i] for i, u in enumerate(data.units)
    )
    iu = data.input_unit
    dashed = {"stroke": "#d62728", "dash": [4, 4]}
    plots = {
        "states": (
            "states",
            states,
            tuple(
                {
                    "label": f"{n} [{display_unit(u)}]",
                    "stroke": COLORS[i % len(COLORS)],
                    "width": 1.5,
                }
                for i, (n, u) in enumerate(zip(data.names, data.units, strict=True))
            ),
        ),
        "input": (
            f"input u [{iu}] and its limits",
            (data.u, data.v, data.u_upper, data.u_lower),
            (
                {"label": "u", "stroke": "#1f77b4", "width": 2},
                {"label": "v (command)", "stroke": "#aaaaaa", "width": 1},
                {"label": "+u_max", **dashed},
                {"label": "-u_max", **dashed},
            ),
        ),
        "rate": (
            f"input rate [{iu}/s]",
            (data.udot,),
            ({"label": "u_dot", "stroke": "#9467bd", "width": 1.5},),
        ),
        "level": (
            "V(x(t) - x_t*) / eta",
            (data.level,),
            ({"label": "V/eta", "stroke": "#2ca02c", "width": 2},),
        ),
    }
    if data.mode is not None:
        ys: tuple = (data.mode,)
        ser: tuple = ({"label": "active", "stroke": "#d62728", "width": 2},)
        if data.active_level is not None:  # controllers sharing Lyapunov functions
            ys += (data.active_level,)
            ser = (
                {"label": "controller", "stroke": "#d62728", "width": 2},
                {"label": "Lyapunov fn", "stroke": "#1f77b4", "width": 1.5},
            )
        plots["mode"] = ("active controller / level (index, 0 = innermost)", ys, ser)
    if data.blend is not None:
        names = data.mode_names
        plots["blend"] = (
            "weights applied (smoothing / RFS)",
            tuple(data.blend[:, q] for q in range(data.blend.shape[1])),
            tuple(
                {
                    "label": f"w {names[q] if q < len(names) else q}",
                    "stroke": COLORS[q % len(COLORS)],
                    "width": 1.5,
                }
                for q in range(data.blend.shape[1])
            ),
        )
    if data.c is not None:
        plots["c"] = (
            "GINA c(t)",
            (data.c,),
            ({"label": "c", "stroke": "#ff7f0e", "width": 2},),
        )
    for (_, _, keys), hint in zip(TABS, p.hints, strict=True):
        hint.visible = not any(k in plots for k in keys)
    for key, (title, ys, ser) in plots.items():
        with p.tabs[key]:
            p.plots[key] = gui.add_uplot(
                (t, *ys),
                ({"label": "t [s]"}, *ser),
                title=title,
                scales={"x": {"time": False}},
                height=HEIGHT,
                padding=(12, 24, 0, 0),  # room for the top tick label
            )
