"""View panel: the three coordinates of the DA view, layers and camera presets."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from tsstudio.scene.da import view_axes

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext

__all__ = ["ViewHandles", "build"]


@dataclass
class ViewHandles:
    """The View panel's widgets."""

    axes: tuple[viser.GuiDropdownHandle, ...]
    layers: dict[str, viser.GuiCheckboxHandle]
    cameras: viser.GuiButtonGroupHandle


def build(gui: viser.GuiApi, ctx: StudioContext) -> ViewHandles:
    """The View panel; its choices are kept with the project's GUI layout."""
    names = ctx.session.plant_info().state_names
    opt = ctx.da.options
    saved = ctx.session.layout
    if (
        saved.get("axes")
        and all(a in names for a in saved["axes"])
        and len(set(saved["axes"])) == min(3, len(names))
    ):
        opt.axes = tuple(names.index(a) for a in saved["axes"])  # type: ignore[assignment]
    for key, on in (saved.get("layers") or {}).items():
        if hasattr(opt, key):
            setattr(opt, key, bool(on))
    with gui.add_folder("View"):
        axes = tuple(
            gui.add_dropdown(
                f"{label} axis",
                options=names,
                initial_value=names[view_axes(opt.axes, len(names))[k]],
            )
            for k, label in enumerate(("X", "Y", "Z")[: len(names)])
        )
        layers = {
            key: gui.add_checkbox(label, initial_value=getattr(opt, key))
            for key, label in (
                ("projection", "projection (shadow)"),
                ("section", "section (slice)"),
                ("uod", "UoD box"),
                ("slabs", "saturation slabs"),
                ("paths", "Monte-Carlo paths"),
            )
        }
        cameras = gui.add_button_group("Camera", options=("DA", "Plant", "Both"))

    def changed(_: viser.GuiEvent) -> None:
        picked = tuple(names.index(a.value) for a in axes)
        if len(set(picked)) < len(axes):
            ctx.notify("Axes", f"pick {len(axes)} different coordinates", "yellow")
            return
        opt.axes = picked  # type: ignore[assignment]
        for key, box in layers.items():
            setattr(opt, key, box.value)
        ctx.session.layout = {
            "axes": [names[i] for i in picked],
            "layers": {k: b.value for k, b in layers.items()},
        }
        ctx.session.changed()
        ctx.refresh_scene()

    for w in (*axes, *layers.values()):
        w.on_update(changed)

    @cameras.on_click
    def _(_: viser.GuiEvent) -> None:
        ctx.camera(cameras.value)

    return ViewHandles(axes, layers, cameras)
