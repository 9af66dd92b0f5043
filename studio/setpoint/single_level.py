"""Thm 6.4.2 and Cor. 6.4.2: one input decides for every c (Sec. 6.4.2)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from tsstudio.arrays import Array
from tsstudio.setpoint.governor import binding_input
from tsstudio.setpoint.optimal import OptimalGovernor

__all__ = ["SingleLevelGovernor"]


@dataclass
class SingleLevelGovernor(OptimalGovernor):
    """Alg. 6.3.1 with one binding input: Thm 6.4.2 and Cor. 6.4.2.

    On a segment (6.14) with one end at the origin (u* = 0 there) the smallest
    level (6.9) belongs to one fixed input for every c (A.11)-(A.15):

    * Thm 6.4.2 (x_r* = 0 valid, x_d* != 0): i* = argmax_i |u_d,i| / u_max,i;
    * Cor. 6.4.2 (x_d* = 0, u_d* = 0): the roles swapped (6.15), the segment
      from a stabilisable reference x_r* (6.13) to the origin, and
      i* = argmax_i |u_r,i| / u_max,i.

    When x_d* != 0 and x_r* = 0 is not valid (x outside the DA of the origin),
    Cor. 6.4.2 is used "until Theorem 6.4.2 is applicable again" (Sec. 6.4.2):
    the governor steers towards the origin from x_r* (6.13), and once x lies
    in X_0(P, eta_0) it takes x_r* = 0 and Thm 6.4.2 to x_d*. With u* = 0 at
    every equilibrium the level is eta0 (Cor. 6.4.1) and no input binds; the
    reference is then (6.13) directly. The state limits (3.5a) enter every
    level as in :class:`SegmentGovernor`. Parameters as :class:`SegmentGovernor`.
    """

    strategy: ClassVar[str] = "single-level"

    via_origin: bool = field(init=False, default=False)
    """The goal is the origin (Cor. 6.4.2 on the way to x_d* != 0)."""

    def _origin_valid(self, x: Array) -> bool:
        """x_r* = 0 is a valid reference: x in X_0(P, eta_0), (6.4)."""
        zero_x, zero_u = np.zeros_like(self.x_d), np.zeros_like(self.u_d)
        return self.valid(x, zero_x, zero_u)

    def _reference_point(self, x: Array) -> str:
        """x_r* = 0 (Thm 6.4.2) when valid, else (6.13) and Cor. 6.4.2."""
        self.via_origin = False
        if self.u_max is None:  # Cor. 6.4.1: constant level, no input binds
            return super()._reference_point(x)
        if np.allclose(self.x_d, 0.0):  # Cor. 6.4.2 proper: x_d* = 0
            super()._reference_point(x)
            return "x_d* = 0: reference by (6.13), roles swapped (Cor. 6.4.2)"
        if self._origin_valid(x):  # Thm 6.4.2
            self.x_r = np.zeros_like(x)
            self.u_r = np.zeros_like(self.u_d)
            self.x_g, self.u_g = self.x_d, self.u_d
            return ""
        super()._reference_point(x)
        self.x_g, self.u_g = np.zeros_like(self.x_d), np.zeros_like(self.u_d)
        self.via_origin = True
        return (
            "x_r* = 0 not valid (Thm 6.4.2): towards the origin by (6.13) and "
            "Cor. 6.4.2 first"
        )

    def _stage(self, x: Array) -> str:
        """Cor. 6.4.2 -> Thm 6.4.2 once x lies in the DA of the origin."""
        if self.via_origin and self._origin_valid(x):
            self.via_origin = False
            self.x_r = np.zeros_like(self.x_d)
            self.u_r = np.zeros_like(self.u_d)
            self.x_g, self.u_g = self.x_d, self.u_d
            self.c = 0.0
            self._restart()
            return "x_r* = 0 valid: Thm 6.4.2 from the origin"
        return ""

    def _inputs(self) -> tuple[Array | None, Array, Array]:
        """The binding input alone when one end of the segment is the origin
        (Thm 6.4.2: u_r* = 0; Cor. 6.4.2: u_g* = 0), else every input."""
        u_max, u_r, du = super()._inputs()
        if u_max is None:
            return u_max, u_r, du
        if np.allclose(u_r, 0.0):
            i = binding_input(self.u_g, u_max)  # Thm 6.4.2, (A.11)-(A.15)
        elif np.allclose(self.u_g, 0.0):
            i = binding_input(u_r, u_max)  # Cor. 6.4.2, (6.15)
        else:
            return u_max, u_r, du
        return u_max[i : i + 1], u_r[i : i + 1], du[i : i + 1]
