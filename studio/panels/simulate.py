"""Simulate panel: initial state (inside / boundary / outside the DA, or typed),
run, then play / pause / scrub / speed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from tsstudio.errors import SpecError
from tsstudio.panels.units import from_display

if TYPE_CHECKING:
    from tsstudio.app import StudioUI

__all__ = ["STARTS", "SimulateHandles", "build"]

STARTS = {
    "inside the DA": "inside",
    "on the DA boundary": "boundary",
    "outside the DA": "outside",
    "typed": "typed",
}


@dataclass
class SimulateHandles:
    start: viser.GuiDropdownHandle
    typed: viser.GuiTextHandle
    t_end: viser.GuiNumberHandle
    run: viser.GuiButtonHandle
    play: viser.GuiButtonHandle
    time: viser.GuiSliderHandle
    speed: viser.GuiDropdownHandle
    clock: viser.GuiMarkdownHandle


def build(gui: viser.GuiApi, ui: StudioUI) -> SimulateHandles:
    s = ui.session
    with gui.add_folder("Simulate"):
        start = gui.add_dropdown(
            "Start", options=tuple(STARTS), initial_value="on the DA boundary"
        )
        typed = gui.add_text(
            "x0 (display units)",
            initial_value="",
            hint="comma-separated, one value per state; angles in deg",
        )
        t_end = gui.add_number(
            "t_end [s]", initial_value=5.0, min=0.1, max=120.0, step=0.1
        )
        run = gui.add_button("Simulate")
        play = gui.add_button("Play / Pause", disabled=True)
        time = gui.add_slider(
            "t [s]", min=0.0, max=5.0, step=1 / 30, initial_value=0.0, disabled=True
        )
        speed = gui.add_dropdown(
            "Speed", options=("0.25x", "0.5x", "1x", "2x"), initial_value="1x"
        )
        clock = gui.add_markdown("frame 0, t = 0.000 s")

    h = SimulateHandles(start, typed, t_end, run, play, time, speed, clock)

    @run.on_click
    def _(_: viser.GuiEvent) -> None:
        kind = STARTS[start.value]
        try:
            vals = None
            if kind == "typed":
                units = s.plant_info().state_units
                try:
                    raw = [float(t) for t in typed.value.split(",") if t.strip()]
                except ValueError:
                    raise SpecError(
                        f"simulate.x0 = {typed.value!r}: numbers separated by commas"
                    ) from None
                vals = [from_display(v, u) for v, u in zip(raw, units, strict=False)]
                if len(raw) != len(units):
                    vals = raw  # let the session report the count
            x0 = s.initial_state(kind, vals)
            trace = s.simulate(x0, float(t_end.value))
        except SpecError as err:
            ui.notify("Cannot simulate", str(err), "red")
            return
        ui.show_trace(trace)

    @play.on_click
    def _(_: viser.GuiEvent) -> None:
        ui.player.toggle()

    @time.on_update
    def _(_: viser.GuiEvent) -> None:
        if not ui.player.playing:
            ui.player.seek(time.value)

    @speed.on_update
    def _(_: viser.GuiEvent) -> None:
        ui.player.speed = float(speed.value.rstrip("x"))

    return h
