"""Play / Pause, a time slider, a speed choice and a clock: the player's widgets.

One builder for every panel that animates a trace (a simulation, an ACC run):
the widgets are created in the current folder and wired to the client's
player (``ctx.player``): Play toggles, moving the slider while paused seeks,
the speed choice sets the playback rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext

__all__ = ["PlayerControls", "add_player_controls", "slider_end"]


def slider_end(t_end: float) -> float:
    """The time slider's end for a trace ending at ``t_end`` s: rounded up to
    10 ms, so the slider reads "36.72", not "36.710992" (the player clips a
    seek to the trace)."""
    return math.ceil(float(t_end) * 100.0 - 1e-9) / 100.0


@dataclass
class PlayerControls:
    """The widgets of the player in a panel."""

    play: viser.GuiButtonHandle
    time: viser.GuiSliderHandle
    speed: viser.GuiDropdownHandle
    clock: viser.GuiMarkdownHandle


def add_player_controls(
    gui: viser.GuiApi,
    ctx: StudioContext,
    t_end: float,
    step: float,
    speeds: tuple[str, ...],
    speed: str,
) -> PlayerControls:
    """The player's widgets, wired to ``ctx.player``.

    ``t_end`` is the slider's range while no trace is shown; ``speeds`` are
    labels such as ``"2x"``, ``speed`` the initial one.
    """
    shown = ctx.player.trace
    play = gui.add_button("Play / Pause", disabled=shown is None)
    time = gui.add_slider(
        "t [s]",
        min=0.0,
        max=float(shown.t[-1]) if shown is not None else t_end,
        step=step,
        initial_value=0.0,
        disabled=shown is None,
    )
    rate = gui.add_dropdown("Speed", options=speeds, initial_value=speed)
    clock = gui.add_markdown("frame 0, t = 0.000 s")

    @play.on_click
    def _(_: viser.GuiEvent) -> None:
        ctx.player.toggle()

    @time.on_update
    def _(_: viser.GuiEvent) -> None:
        if not ctx.player.playing:
            ctx.player.seek(time.value)

    @rate.on_update
    def _(_: viser.GuiEvent) -> None:
        ctx.player.speed = float(rate.value.rstrip("x"))

    return PlayerControls(play, time, rate, clock)
