"""Limits panel: UoD per premise, u_max, u_dot_max and tau of every input, state
limits (Sec. 3.1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import viser

from tsstudio.errors import SpecError
from tsstudio.panels.units import display_unit, from_display, to_display

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext

__all__ = ["InputLimits", "LimitsHandles", "build", "input_labels", "reset"]

TAU_DEFAULT = 1000.0
"""Actuator inverse time constant shown where the project has none, 1/s."""


@dataclass
class InputLimits:
    """The limit fields of one input."""

    u_max: viser.GuiNumberHandle
    udot_max: viser.GuiNumberHandle
    tau: viser.GuiNumberHandle


@dataclass
class LimitsHandles:
    """The Limits panel's widgets (``inputs``: one set of fields per input, by
    name, in the model's order)."""

    uod: dict[str, viser.GuiNumberHandle]
    inputs: dict[str, InputLimits]
    x_max: dict[str, viser.GuiNumberHandle]
    apply: viser.GuiButtonHandle
    status: viser.GuiMarkdownHandle

    @property
    def u_max(self) -> viser.GuiNumberHandle:
        """u_max of the first input."""
        return next(iter(self.inputs.values())).u_max

    @property
    def udot_max(self) -> viser.GuiNumberHandle:
        """u_dot_max of the first input."""
        return next(iter(self.inputs.values())).udot_max

    @property
    def tau(self) -> viser.GuiNumberHandle:
        """tau of the first input."""
        return next(iter(self.inputs.values())).tau


def _units(ctx: StudioContext) -> dict[str, str]:
    i = ctx.session.plant_info()
    return dict(zip(i.state_names, i.state_units, strict=True))


def input_labels(name: str, unit: str, single: bool) -> tuple[str, str, str]:
    """Labels of an input's u_max, u_dot_max and tau fields.

    ``u`` in V gives "u_max [V]", "u_dot_max [V/s]", "tau [1/s]"; with several
    inputs tau carries the name too ("tau u2 [1/s]"). A unitless input shows "-".
    """
    u = unit or "-"
    rate = "1/s" if u == "-" else f"{u}/s"
    tau = "tau [1/s]" if single else f"tau {name} [1/s]"
    return f"{name}_max [{u}]", f"{name}_dot_max [{rate}]", tau


def _item(values: Any, k: int, default: float) -> float:
    return float(values[k]) if values is not None and k < len(values) else default


def build(gui: viser.GuiApi, ctx: StudioContext) -> LimitsHandles:
    """The Limits panel; Apply validates every field and changes all or nothing."""
    s = ctx.session
    units = _units(ctx)
    info = s.plant_info()
    names = info.input_names
    iunits = info.input_units or ("",) * len(names)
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
        inputs = {}
        for k, (name, iu) in enumerate(zip(names, iunits, strict=True)):
            l_max, l_dot, l_tau = input_labels(name, iu, len(names) == 1)
            inputs[name] = InputLimits(
                u_max=gui.add_number(
                    l_max,
                    initial_value=_item(s.spec.u_max, k, 0.0),
                    step=1e-3,
                    hint=f"amplitude limit of input {name}, > 0",
                ),
                udot_max=gui.add_number(
                    l_dot,
                    initial_value=_item(s.spec.udot_max, k, 0.0),
                    step=1e-3,
                    hint=f"rate limit of input {name} (3.9); 0 on every input: "
                    "no actuator model",
                ),
                tau=gui.add_number(
                    l_tau,
                    initial_value=_item(s.spec.tau, k, TAU_DEFAULT),
                    step=1e-3,
                    hint=f"actuator inverse time constant of input {name} (3.10)",
                ),
            )
        x_max = {}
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

    h = LimitsHandles(uod, inputs, x_max, apply, status)

    @apply.on_click
    def _(_: viser.GuiEvent) -> None:
        rates = [w.udot_max.value for w in inputs.values()]
        actuator = any(r != 0 for r in rates)
        fields: dict[str, Any] = {
            "uod": {z: from_display(w.value, units.get(z, "")) for z, w in uod.items()},
            "u_max": [w.u_max.value for w in inputs.values()],
            # a 0 beside a non-zero rate is sent as it is: the validation names it
            "udot_max": rates if actuator else None,
            "tau": [w.tau.value for w in inputs.values()] if actuator else None,
            "x_max": {
                k: from_display(w.value, units[k])
                for k, w in x_max.items()
                if w.value != 0
            },
        }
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
    for k, w in enumerate(h.inputs.values()):
        w.u_max.value = _item(s.spec.u_max, k, 0.0)
        w.udot_max.value = _item(s.spec.udot_max, k, 0.0)
        w.tau.value = _item(s.spec.tau, k, TAU_DEFAULT)
    for k, w in h.x_max.items():
        w.value = round(to_display(s.spec.x_max.get(k, 0.0), units[k]), 6)
