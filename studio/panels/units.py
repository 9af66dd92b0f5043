"""Unit conversion at the panel edge: radians are shown in degrees."""

from __future__ import annotations

import math

__all__ = ["display_unit", "from_display", "to_display"]

_DEG = {"rad": "deg", "rad/s": "deg/s"}


def display_unit(unit: str) -> str:
    return _DEG.get(unit, unit)


def to_display(value: float, unit: str) -> float:
    return math.degrees(value) if unit in _DEG else value


def from_display(value: float, unit: str) -> float:
    return math.radians(value) if unit in _DEG else value
