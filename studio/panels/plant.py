"""Plant panel: pick a plant or preset; states, inputs, parameters, T-S structure."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from tsstudio.errors import SpecError
from tsstudio.panels.units import display_unit

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext

__all__ = ["PlantHandles", "build", "describe"]


@dataclass
class PlantHandles:
    """The Plant panel's widgets."""

    preset: viser.GuiDropdownHandle
    info: viser.GuiMarkdownHandle


def describe(ctx: StudioContext) -> str:
    """Markdown of the plant and its T-S structure (or of an ACC scene)."""
    if ctx.session.acc is not None:
        from tsstudio.panels.acc import describe as acc_describe

        return acc_describe(ctx.session.acc)
    i = ctx.session.plant_info()
    states = ", ".join(
        f"{n} [{display_unit(u)}]"
        for n, u in zip(i.state_names, i.state_units, strict=True)
    )
    inputs = ", ".join(
        f"{n} [{u}]" for n, u in zip(i.input_names, i.input_units, strict=True)
    )
    lines = [
        f"**{i.title}**",
        "",
        i.note,
        "",
        f"Source: {i.source}",
        "",
        f"States: {states}",
        "",
        f"Inputs: {inputs}",
        "",
    ]
    if i.params:
        lines += ["| parameter | value | source |", "|---|---|---|"]
        lines += [f"| {k} | {v:g} {u} | {s} |" for k, v, u, s in i.params]
        lines.append("")
    lines.append(
        f"T-S structure: premises {', '.join(i.premises) or 'none'}, "
        f"{len(i.bounds)} nonlinearities, **{i.vertices} vertices**"
    )
    if i.bounds:
        lines += [
            "",
            "| θ | expression | min | max | sampled min | sampled max | bounds |",
            "|---|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {n} | {e} | {lo:.10g} | {hi:.10g} | {s_lo:.10g} | {s_hi:.10g} | "
            + ("proven" if proven else "sampled only")
            + " |"
            for n, e, lo, hi, s_lo, s_hi, proven in i.bounds
        ]
    return "\n".join(lines)


def build(gui: viser.GuiApi, ctx: StudioContext) -> PlantHandles:
    """The Plant panel: the preset and the plant's description."""
    with gui.add_folder("Plant"):
        preset = gui.add_dropdown(
            "Preset",
            options=tuple(ctx.session.presets()),
            initial_value=ctx.session.preset,
        )
        info = gui.add_markdown(describe(ctx))

    @preset.on_update
    def _(_: viser.GuiEvent) -> None:
        try:
            ctx.choose(preset.value)
        except SpecError as err:
            ctx.notify("Invalid preset", str(err), "red")

    return PlantHandles(preset, info)
