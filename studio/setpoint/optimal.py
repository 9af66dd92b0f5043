"""Alg. 6.3.1 (Sec. 6.3): c := the largest valid c in closed form."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from tsstudio.arrays import Array
from tsstudio.setpoint.governor import SegmentGovernor, largest_feasible_c

__all__ = ["OptimalGovernor"]


@dataclass
class OptimalGovernor(SegmentGovernor):
    """GINA by Alg. 6.3.1: c := the largest c with V_{x_t*(c)}(x) <= eta_{u_t*(c)}.

    Alg. 6.3.1, lines 7-8, in the closed form of App. A.2 (V(c) and each eta_i(c)
    are quadratics in c, (A.9)-(A.10)); when u* = 0 at every equilibrium and no
    state limit (3.5a) binds along the equilibria the level is eta0
    (Lemma 6.3.2) and one quadratic decides (Cor. 6.4.1). Parameters as
    :class:`SegmentGovernor`.
    """

    strategy: ClassVar[str] = "optimal"

    def _optimal_constant_level(self, x: Array) -> float | None:
        """Alg. 6.3.1, line 8, when eta = eta0 everywhere (Cor. 6.4.1, Lemma 6.3.2).

        V(c) = eta0 is one quadratic, c+ = (b + sqrt(b^2 - a (e'Pe - eta0))) / a
        with e = x - x_r*, d = x_g* - x_r*, a = d'Pd, b = d'Pe (A.9). Returns
        the new c, or None when the constant level does not apply (input
        levels (6.9) or state limits (3.5a)): the general closed form decides.
        """
        if self.u_max is not None or self.x_max is not None:
            return None
        d = self.x_g - self.x_r
        e = x - self.x_r
        Pe = self.P @ e
        ePe = float(e @ Pe)
        b = float(d @ Pe)
        a = float(d @ self.P @ d)
        disc = b * b - a * (ePe - self.eta0)
        if a > 0 and disc >= 0:
            return max(self.c, min(1.0, (b + np.sqrt(disc)) / a))
        return self.c

    def _inputs(self) -> tuple[Array | None, Array, Array]:
        """(u_max, u_r*, u_g* - u_r*) of the levels (6.9) to compare: every input.

        Alg. 6.3.1, line 7: (6.7) = eta_i for every i, the min restored by
        taking the smallest level at each candidate c.
        """
        return self.u_max, self.u_r, self.u_g - self.u_r

    def _advance(self, x: Array) -> None:
        """Alg. 6.3.1, line 8: c := max feasible c >= current c (App. A.2),
        the state limits (3.5a) among the levels."""
        fast = self._optimal_constant_level(x)
        if fast is not None:
            self.c = fast
            return
        u_max, u_r, du = self._inputs()
        c = largest_feasible_c(
            x - self.x_r,
            self.x_g - self.x_r,
            self.P,
            u_r,
            du,
            u_max,
            self.eta0,
            c_min=self.c,
            limits=self._limit_rows(),
        )
        if c is not None:
            self.c = max(self.c, c)
