"""Limits panel: UoD per premise, u_max, u_dot_max and tau, state limits (Sec. 3.1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from tsstudio.errors import SpecError
from tsstudio.panels.units import display_unit, from_display, to_display

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext

__all__ = ["LimitsHandles", "build"]


@dataclass
class LimitsHandles:
    """The Limits panel's widgets."""

    uod: dict[str, viser.GuiNumberHandle]
    u_max: viser.GuiNumberHandle
    udot_max: viser.GuiNumberHandle
    tau: viser.GuiNumberHandle
    x_max: dict[str, viser.GuiNumberHandle]
    apply: viser.GuiButtonHandle
    status: viser.GuiMarkdownHandle


def _units(ctx: StudioContext) -> dict[str, str]:
    i = ctx.session.plant_info()
    return dict(zip(i.state_names, i.state_units, strict=True))


def build(gui: viser.GuiApi, ctx: StudioContext) -> LimitsHandles:
    """The Limits panel; Apply validates every field and changes all or nothing."""
    s = ctx.session
    units = _units(ctx)
    iu = s.plant_info().input_units[0] if s.plant_info().input_units else ""
    with gui.add_folder("Limits"):
        uod = {}
        for z, b in s.spec.uod.items():
            u = units.get(z, "")
            hi = b if not isinstance(b, tuple) else b[1]
            uod[z] = gui.add_number(
                f"UoD |{z}| [{display_unit(u)}]",
                initial_value=round(to_display(hi, u), 6),
                step=1e-3,
                hint="symmetric UoD bound of the premise (2.9)",
            )
        u_max = gui.add_number(
            f"u_max [{iu}]",
            initial_value=float(s.spec.u_max[0]),
            step=1e-3,
            hint="input amplitude limit, > 0",
        )
        ud = s.spec.udot_max
        udot_max = gui.add_number(
            f"u_dot_max [{iu}/s]",
            initial_value=float(ud[0]) if ud is not None else 0.0,
            step=1e-3,
            hint="rate limit (3.9); 0: no actuator model",
        )
        tau = gui.add_number(
            "tau [1/s]",
            initial_value=float(s.spec.tau[0] if s.spec.tau is not None else 1000.0),
            step=1e-3,
            hint="actuator inverse time constant (3.10)",
        )
        x_max = {}
        info = s.plant_info()
        for name in info.state_names:
            if name in info.input_names:
                continue  # the actuator state of the augmented model
            u = units[name]
            v = s.spec.x_max.get(name, 0.0)
            x_max[name] = gui.add_number(
                f"|{name}| max [{display_unit(u)}]",
                initial_value=round(to_display(v, u), 6),
                step=1e-3,
                hint="physical state limit; 0: none",
            )
        apply = gui.add_button("Apply limits")
        status = gui.add_markdown("")

    h = LimitsHandles(uod, u_max, udot_max, tau, x_max, apply, status)

    @apply.on_click
    def _(_: viser.GuiEvent) -> None:
        fields = {
            "uod": {z: from_display(w.value, units.get(z, "")) for z, w in uod.items()},
            "u_max": [u_max.value],
            "udot_max": [udot_max.value] if udot_max.value != 0 else None,
            "x_max": {
                k: from_display(w.value, units[k])
                for k, w in x_max.items()
                if w.value != 0
            },
        }
        if udot_max.value != 0:
            fields["tau"] = [tau.value]
        try:
            s.update(**fields)
        except SpecError as err:
            status.content = f"⚠ {err}"
            ctx.notify("Invalid limits", str(err), "red")
            reset(ctx, h)  # nothing changes
            return
        status.content = "limits applied"
        ctx.settings_changed()

    return h


def reset(ctx: StudioContext, h: LimitsHandles) -> None:
    """Put the session's values back into the widgets."""
    s = ctx.session
    units = _units(ctx)
    for z, w in h.uod.items():
        b = s.spec.uod[z]
        w.value = round(
            to_display(b if not isinstance(b, tuple) else b[1], units.get(z, "")), 6
        )
    h.u_max.value = float(s.spec.u_max[0])
    h.udot_max.value = float(s.spec.udot_max[0]) if s.spec.udot_max is not None else 0.0
    for k, w in h.x_max.items():
        w.value = round(to_display(s.spec.x_max.get(k, 0.0), units[k]), 6)
