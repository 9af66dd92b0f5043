"""Alg. 6.5.1: unified iteration along a sampled equilibrium curve (Sec. 6.5)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from tsstudio.arrays import Array
from tsstudio.setpoint.governor import SegmentGovernor

__all__ = ["CurveGovernor"]


@dataclass
class CurveGovernor(SegmentGovernor):
    """GINA by Alg. 6.5.1 on a sampled equilibrium curve (6.3).

    The curve holds the equilibria x_l* from x_r* to x_d* with their levels,
    refined until Assumption 6.5.1 holds (each DA contains its neighbours,
    App. B.1 tabulation); in real time x_t* steps to the next point while that
    point is valid.

    Parameters
    ----------
    curve_step : float
        Initial spacing of the curve in c, before the refinement.

    The other parameters as :class:`SegmentGovernor`.
    """

    strategy: ClassVar[str] = "curve"

    curve_step: float = 0.02
    _curve: Array | None = field(init=False, default=None)

    def _restart(self) -> None:
        """Alg. 6.5.1, line 2 for the new reference: the curve from x_r* to x_d*."""
        self._build_curve()

    def _build_curve(self) -> None:
        """Sampled equilibria from x_r* to x_d* (6.3), refined until each DA
        contains its neighbours (Assumption 6.5.1, (6.19) with Q fixed); each
        DA's level keeps the state limits (3.5a)."""
        cs = np.linspace(0.0, 1.0, max(2, int(np.ceil(1.0 / self.curve_step)) + 1))
        while True:
            pts = [self.point(c) for c in cs]
            lv = [self.level(u, x) for x, u in pts]
            bad = [
                k
                for k in range(len(cs) - 1)
                if min(lv[k], lv[k + 1]) > 0  # a point without a DA is never valid
                and (
                    self.V(pts[k + 1][0], pts[k][0]) > lv[k]
                    or self.V(pts[k][0], pts[k + 1][0]) > lv[k + 1]
                )
            ]
            if not bad or len(cs) > 100_000:
                break
            mids = [(cs[k] + cs[k + 1]) / 2 for k in bad]
            cs = np.sort(np.concatenate([cs, mids]))
        self._curve = cs

    def _advance(self, x: Array) -> None:
        """Alg. 6.5.1, lines 11-19: advance along the stored curve while the
        next point is valid (x_t^+(k)), stop at the first that is not."""
        cs = self._curve
        assert cs is not None  # built with every reference (_restart)
        k = int(np.searchsorted(cs, self.c - 1e-12))
        for _ in range(self.iterations * 100):
            if k + 1 >= len(cs):
                break
            x_c, u_c = self.point(float(cs[k + 1]))
            if self.V(x, x_c) <= self.level(u_c, x_c):
                k += 1
                self.c = float(cs[k])
            else:
                break
