"""Thm 6.4.2: a single level value, one input decides for every c (Sec. 6.4.2)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from tsstudio.arrays import Array
from tsstudio.setpoint.governor import binding_input
from tsstudio.setpoint.optimal import OptimalGovernor

__all__ = ["SingleLevelGovernor"]


@dataclass
class SingleLevelGovernor(OptimalGovernor):
    """Alg. 6.3.1 with the reference x_r* = 0 and one binding input.

    Thm 6.4.2 (with Cor. 6.4.1 when u* = 0 everywhere): if x_r* = 0 is a valid
    reference, the smallest level (6.9) belongs to the fixed input
    i* = argmax_i |u_d,i| / u_max,i for every c in [0, 1] (A.11)-(A.15), so one
    quadratic per sign branch decides instead of one per input. When x_r* = 0
    is not valid the reference falls back to (6.13) (Thm 6.4.1), and the single
    input is used only while u_r* = 0. Parameters as :class:`SegmentGovernor`.
    """

    strategy: ClassVar[str] = "single-level"

    def _reference_point(self, x: Array) -> str:
        """x_r* = 0 if x lies in its DA (Thm 6.4.2), else (6.13) with a note."""
        origin_ok = self.V(x, np.zeros_like(x)) <= self.level(np.zeros_like(self.u_d))
        if origin_ok:
            self.x_r = np.zeros_like(x)
            self.u_r = np.zeros_like(self.u_d)
            return ""
        super()._reference_point(x)
        return "x_r* = 0 not valid (Thm 6.4.2): reference by (6.13)"

    def _inputs(self) -> tuple[Array | None, Array, Array]:
        """The binding input i* alone while u_r* = 0 (Thm 6.4.2), else every input."""
        u_max, u_r, du = super()._inputs()
        if u_max is not None and np.allclose(u_r, 0.0):
            i = binding_input(self.u_d, u_max)  # one input decides for all c
            return u_max[i : i + 1], u_r[i : i + 1], du[i : i + 1]
        return u_max, u_r, du
