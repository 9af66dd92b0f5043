"""Alg. 6.3.1 (Sec. 6.3): c := the largest valid c in closed form."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from tsstudio.arrays import Array
from tsstudio.setpoint.governor import GovernorStep, SegmentGovernor, largest_feasible_c

__all__ = ["OptimalGovernor"]


@dataclass
class OptimalGovernor(SegmentGovernor):
    """GINA by Alg. 6.3.1: c := the largest c with V_{x_t*(c)}(x) <= eta_{u_t*(c)}.

    Alg. 6.3.1, lines 7-8, in the closed form of App. A.2 (V(c) and each eta_i(c)
    are quadratics in c, (A.9)-(A.10)); when u* = 0 at every equilibrium the
    level is eta0 (Lemma 6.3.2) and one quadratic decides (Cor. 6.4.1).
    Parameters as :class:`SegmentGovernor`.
    """

    strategy: ClassVar[str] = "optimal"

    def _shortcut(self, x: Array, event: str) -> GovernorStep | None:
        """The constant-level fast path when eta = eta0 everywhere (Cor. 6.4.1)."""
        if self.u_max is None:
            return self._optimal_constant_level(x, event)
        return None

    def _optimal_constant_level(self, x: Array, event: str) -> GovernorStep | None:
        """Alg. 6.3.1 when eta = eta0 everywhere (Cor. 6.4.1, Lemma 6.3.2).

        V(c) = eta0 is one quadratic, c+ = (b + sqrt(b^2 - a (e'Pe - eta0))) / a
        with e = x - x_r*, d = x_d* - x_r*, a = d'Pd, b = d'Pe (A.9). Returns
        None when x has left the DA of x_t*: the general path then recomputes
        the reference (Alg. 6.3.1, line 10).
        """
        if self.c >= 1.0:
            return GovernorStep(self.x_d, self.u_d, 1.0, event)
        d = self.x_d - self.x_r
        e = x - self.x_r
        Pe = self.P @ e
        ePe = float(e @ Pe)
        b = float(d @ Pe)
        a = float(d @ self.P @ d)
        eta = self.eta0
        if ePe - 2 * b + a <= eta:  # V_{x_d*}(x) <= eta: GINA inactive (line 4)
            self.c = 1.0
            return GovernorStep(self.x_d, self.u_d, 1.0, "desired set point active")
        c = self.c
        if ePe - 2 * c * b + c * c * a > eta * (1 + 1e-9):
            return None  # lost: the general path recomputes the reference
        disc = b * b - a * (ePe - eta)
        if a > 0 and disc >= 0:
            self.c = max(c, min(1.0, (b + np.sqrt(disc)) / a))
        x_t = self.x_r + self.c * d
        return GovernorStep(
            x_t, self.u_r + self.c * (self.u_d - self.u_r), self.c, event
        )

    def _inputs(self) -> tuple[Array | None, Array, Array]:
        """(u_max, u_r*, u_d* - u_r*) of the levels (6.9) to compare: every input.

        Alg. 6.3.1, line 7: (6.7) = eta_i for every i, the min restored by
        taking the smallest level at each candidate c.
        """
        return self.u_max, self.u_r, self.u_d - self.u_r

    def _advance(self, x: Array) -> None:
        """Alg. 6.3.1, line 8: c := max feasible c >= current c (App. A.2)."""
        u_max, u_r, du = self._inputs()
        c = largest_feasible_c(
            x - self.x_r,
            self.x_d - self.x_r,
            self.P,
            u_r,
            du,
            u_max,
            self.eta0,
            c_min=self.c,
        )
        if c is not None:
            self.c = max(self.c, c)
