"""Units and names at the GUI edge: radians are shown in degrees, thesis symbols
in Greek (``phi_dot`` -> φ̇). The engine stays in SI units and plain names."""

from __future__ import annotations

import math

__all__ = ["display_name", "display_unit", "from_display", "to_display"]

_DEG = {"rad": "deg", "rad/s": "deg/s"}
_GREEK = {
    "alpha": "α",
    "beta": "β",
    "gamma": "γ",
    "delta": "δ",
    "theta": "θ",
    "phi": "φ",
    "psi": "ψ",
    "omega": "ω",
}
_DOT = "\u0307"  # combining dot above: x_dot -> ẋ


def display_unit(unit: str) -> str:
    """The unit a value is shown in ("rad" -> "deg")."""
    return _DEG.get(unit, unit)


def to_display(value: float, unit: str) -> float:
    """A value in SI ``unit`` as shown (radians to degrees)."""
    return math.degrees(value) if unit in _DEG else value


def from_display(value: float, unit: str) -> float:
    """A shown value back to SI ``unit`` (degrees to radians)."""
    return math.radians(value) if unit in _DEG else value


def display_name(name: str) -> str:
    """A state name as the thesis writes it: "phi" -> "φ", "x_dot" -> "ẋ"."""
    base, dot = (name[:-4], True) if name.endswith("_dot") else (name, False)
    base = _GREEK.get(base, base)
    return base + _DOT if dot else base
