"""Alg. 6.4.1: implicit recurrent fuzzy interpolation of x_t* (Sec. 6.4.3)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from tsstudio.arrays import Array
from tsstudio.setpoint.governor import SegmentGovernor

__all__ = ["FuzzyGovernor"]


@dataclass
class FuzzyGovernor(SegmentGovernor):
    """GINA by Alg. 6.4.1: a candidate c(k) moved by the rule base of Table 6.1.

    No root solving: the candidate follows (6.16), its step Delta(k) is the
    output of Table 6.1 on the ratios (6.18), aiming at (6.17). Rule base with
    the parameters (7.5) (reconstruction: product inference,
    Delta = 0.5 (mu_S - mu_L)(mu_R - mu_F), docs/decisions.md §7.2).

    Parameters
    ----------
    s_cores : (float, float)
        [s1, s2] of the "small"/"large" trapezoids on nu_t, (7.5).
    delta_out : (float, float)
        The singletons [reduce, enlarge], (7.5).
    iota : float
        Step factor after a rejected candidate, iota < 1, iota ~ 1 (7.5).
    probe : float
        delta << 1 of the neighbours x_t*^-(k), x_t*^+(k) in (6.18).
    rising_width : float
        The "rising"/"falling" memberships on nu_t^+- rise within +-this around 1
        (the thesis gives no cores).

    The other parameters as :class:`SegmentGovernor`.
    """

    strategy: ClassVar[str] = "fuzzy"

    s_cores: tuple[float, float] = (0.8, 1.2)
    delta_out: tuple[float, float] = (-0.5, 0.5)
    iota: float = 0.99
    probe: float = 1e-3
    rising_width: float = 0.05
    _shrink: float = field(init=False, default=1.0)
    _cand: float = field(init=False, default=0.0)

    def _restart(self) -> None:
        """Alg. 6.4.1, lines 4-5 and 20-21: candidate c(k) := c, full step."""
        self._cand = 0.0
        self._shrink = 1.0

    def _nu(self, x: Array, c: float) -> float:
        """nu_t of (6.18) for the candidate at c (its level within (3.5a))."""
        x_t, u_t = self.point(c)
        lvl = self.level(u_t, x_t)
        return self.V(x, x_t) / lvl if lvl > 0 else np.inf

    def _advance(self, x: Array) -> None:
        """Alg. 6.4.1, lines 7-16: iterate the candidate c(k) by (6.16) and Table 6.1.

        Reconstruction (the thesis leaves the scale open): the rule base's
        singleton output (reduce, enlarge) is scaled by a step h that the
        factor iota shrinks after every rejected candidate ("to reduce the
        iteration step", Sec. 6.4.3) and 1/iota regrows after an acceptance.
        The nu^+- memberships rise within +-``rising_width`` around 1.
        """
        s1, s2 = self.s_cores
        lo, hi = self.delta_out
        w = self.rising_width
        for _ in range(self.iterations):
            ck = self._cand
            nu = self._nu(x, ck)
            nu_p = self._nu(x, min(ck + self.probe, 1.0))
            nu_m = self._nu(x, max(ck - self.probe, 0.0))
            ratio = nu_p / nu_m if nu_m > 0 else (np.inf if nu_p > 0 else 1.0)
            mu_s = float(np.clip((s2 - nu) / (s2 - s1), 0.0, 1.0))
            mu_r = float(np.clip((ratio - (1 - w)) / (2 * w), 0.0, 1.0))
            mu_l, mu_f = 1.0 - mu_s, 1.0 - mu_r
            # Table 6.1: [S,R] enlarge, [L,R] reduce, [S,F] reduce, [L,F] enlarge
            out = (
                mu_s * mu_r * hi
                + mu_l * mu_r * lo
                + mu_s * mu_f * lo
                + mu_l * mu_f * hi
            )
            cand = float(np.clip(ck + self._shrink * out, 0.0, 1.0))
            x_c, u_c = self.point(cand)
            if self.V(x, x_c) <= self.level(u_c, x_c):
                if cand > self.c:  # valid and closer to x_d*: activate (line 13)
                    self.c = cand
                self._shrink = min(1.0, self._shrink / self.iota)
            else:
                self._shrink *= self.iota
            self._cand = max(cand, self.c)
