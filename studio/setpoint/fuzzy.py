"""Alg. 6.4.1: implicit recurrent fuzzy interpolation of x_t* (Sec. 6.4.3).

Real time (issue 10: <= 20 us per governor step): every inner iteration of
Alg. 6.4.1 evaluates nu_t (6.18) at four candidates c; on the segment (6.14)
V_{x_t*(c)}(x) is one quadratic in c (App. A.2, (A.9)) and every level row
(6.9), (3.5a) is w (b - |a + c g|)_+^2 (A.10), so a sample costs one small
matrix-vector product and the iterations run on plain floats. The numbers are
those of the direct evaluation point(c) -> V, level up to rounding:
tests/studio/test_fuzzy_fast.py keeps a transcription of the algorithm and
compares the governed set points sample by sample on the exp-1 trace, to
1e-12 against the transcription with V in 80-digit decimals and to 1e-11
against the old float code (the recurrence amplifies rounding, so two
float evaluations of Alg. 6.4.1 drift apart over a run; see there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.setpoint.governor import SegmentGovernor

__all__ = ["FuzzyGovernor"]

_INF = math.inf


def _nan_min(values: list[float]) -> float:
    """min of the values that propagates NaN, as ``np.min`` does."""
    m = values[0]
    for v in values[1:]:
        if v < m or v != v:
            m = v
            if v != v:
                break
    return m


@dataclass(frozen=True, slots=True)
class _Level:
    """eta(c) = :meth:`SegmentGovernor.level` at (x_t*(c), u_t*(c)) on floats.

    (6.9): eta0 min_i ((u_max,i - |u_r,i + c du_i|)_+ / u_max,i)^2, then the
    min with (3.5a): min_i (x_max,i - |x_r,i + c dx_i|)_+^2 / (P^-1)_ii, the
    same operations as :func:`input_level` and :func:`state_level` (NaN
    propagated as there). A class, not a closure, so a governor pickles.
    """

    eta0: float
    u_rows: tuple[tuple[float, float, float], ...]
    """(u_max,i, u_r,i, du_i) per input; empty when u* = 0 (Lemma 6.3.2)."""
    x_rows: tuple[tuple[float, float, float, float], ...]
    """(x_max,i, x_r,i, dx_i, (P^-1)_ii) per limited state (3.5a)."""

    def __call__(self, c: float) -> float:
        if self.u_rows:
            vals = []
            for m, a, g in self.u_rows:
                room = m - abs(a + c * g)
                if room < 0.0:
                    room = 0.0
                q = room / m
                vals.append(q * q)
            lvl = self.eta0 * _nan_min(vals)
        else:
            lvl = self.eta0
        if self.x_rows:
            vals = []
            for m, a, g, p in self.x_rows:
                room = m - abs(a + c * g)
                if room < 0.0:
                    room = 0.0
                vals.append(room * room / p)
            lvl = min(lvl, _nan_min(vals))
        return lvl


@dataclass(frozen=True, slots=True)
class _Segment:
    """Per-reference constants of the segment (6.14) from x_r* to the goal x_g*.

    With the Cholesky factor P = L L^T, g = L^T d (d = x_g* - x_r*) and the
    projector Q = I - g g^T / (g^T g), the rows K = [g^T L^T; Q L^T] give for
    z = K (x - x_r*): b = d^T P e = z_0 and the residual r = z_1: of L^T e off
    g, so V(c) = a2 (c - b / a2)^2 + r^T r with a2 = g^T g = d^T P d ((A.9),
    without the cancellation of e^T P e - 2 c b + c^2 a2).
    """

    x_r: Array
    """x_r* the constants belong to (compared by identity)."""
    x_g: Array
    """x_g* the constants belong to (identity)."""
    u_r: Array
    """u_r* (identity)."""
    u_g: Array
    """u_g* (identity)."""
    dx: Array
    """(n,) float: x_g* - x_r*."""
    du: Array
    """(m,) float: u_g* - u_r*."""
    K: Array
    """(n + 1, n) float: [g^T L^T; Q L^T]."""
    a2: float
    """g^T g = d^T P d."""
    level: _Level | None
    """eta(c) of the levels (6.9) and (3.5a) at x_t*(c), or None when it is
    the constant eta0 > 0."""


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
        [s1, s2] of the "small"/"large" trapezoids on nu_t, (7.5); s1 < s2.
    delta_out : (float, float)
        The singletons [reduce, enlarge], (7.5).
    iota : float
        Step factor after a rejected candidate, 0 < iota <= 1, iota ~ 1 (7.5).
    probe : float
        delta << 1 of the neighbours x_t*^-(k), x_t*^+(k) in (6.18), > 0.
    rising_width : float
        The "rising"/"falling" memberships on nu_t^+- rise within +-this around 1
        (the thesis gives no cores), > 0.

    The other parameters as :class:`SegmentGovernor`. All are read at
    construction (the rule constants and the Cholesky factor of P are
    computed once there).
    """

    strategy: ClassVar[str] = "fuzzy"

    s_cores: tuple[float, float] = (0.8, 1.2)
    delta_out: tuple[float, float] = (-0.5, 0.5)
    iota: float = 0.99
    probe: float = 1e-3
    rising_width: float = 0.05
    _shrink: float = field(init=False, default=1.0)
    _cand: float = field(init=False, default=0.0)
    _chol_t: Array = field(init=False, repr=False)
    _seg: _Segment | None = field(init=False, default=None, repr=False)
    _rules: tuple[float, ...] = field(init=False, repr=False)
    """(eta0, s2, s2 - s1, reduce, enlarge, 1 - w, 2 w, probe, iota): the
    constants of Table 6.1 and (7.5), fixed at construction."""

    def __post_init__(self) -> None:
        super().__post_init__()
        s1, s2 = (float(s) for s in self.s_cores)
        if not s1 < s2:
            raise SpecError(
                f"governor 'fuzzy': s_cores = {self.s_cores}: need s1 < s2 (7.5)"
            )
        if not 0.0 < self.iota <= 1.0:
            raise SpecError(
                f"governor 'fuzzy': iota = {self.iota:g}: must be in (0, 1]"
            )
        if not self.probe > 0.0:
            raise SpecError(f"governor 'fuzzy': probe = {self.probe:g}: must be > 0")
        if not self.rising_width > 0.0:
            raise SpecError(
                f"governor 'fuzzy': rising_width = {self.rising_width:g}: must be > 0"
            )
        w = self.rising_width
        lo, hi = self.delta_out
        self._rules = (
            float(self.eta0),
            s2,
            s2 - s1,
            lo,
            hi,
            1 - w,
            2 * w,
            self.probe,
            self.iota,
        )
        try:
            self._chol_t = np.linalg.cholesky(np.asarray(self.P, dtype=float)).T
        except np.linalg.LinAlgError:
            raise SpecError(
                "governor 'fuzzy': P is not positive definite (V of (6.4) needs P > 0)"
            ) from None

    def _restart(self) -> None:
        """Alg. 6.4.1, lines 4-5 and 20-21: candidate c(k) := c, full step."""
        self._cand = 0.0
        self._shrink = 1.0

    # -- the segment in closed form ------------------------------------------------
    def _segment(self) -> _Segment:
        """The constants of the current segment (6.14), rebuilt when x_r* or the
        goal changed (a new reference, Alg. 6.4.1 line 20, or Cor. 6.4.2)."""
        seg = self._seg
        if (
            seg is not None
            and seg.x_r is self.x_r
            and seg.x_g is self.x_g
            and seg.u_r is self.u_r
            and seg.u_g is self.u_g
        ):
            return seg
        Lt = self._chol_t
        dx = self.x_g - self.x_r
        g = Lt @ dx
        a2 = float(g @ g)
        Q = np.eye(len(g)) - (np.outer(g, g) / a2 if a2 > 0 else 0.0)
        seg = _Segment(
            x_r=self.x_r,
            x_g=self.x_g,
            u_r=self.u_r,
            u_g=self.u_g,
            dx=dx,
            du=self.u_g - self.u_r,
            K=np.vstack([g @ Lt, Q @ Lt]),
            a2=a2,
            level=self._level_function(dx),
        )
        self._seg = seg
        return seg

    def point(self, c: float) -> tuple[Array, Array]:
        """(6.14): x_t = x_r + c (x_g - x_r), u_t = u_r + c (u_g - u_r), with the
        differences kept per segment (the same numbers as
        :meth:`SegmentGovernor.point`)."""
        seg = self._segment()
        return self.x_r + c * seg.dx, self.u_r + c * seg.du

    def V(self, x: Array, x_t: Array) -> float:
        """V_{x_t*}(x) = (x - x_t*)^T P (x - x_t*), (6.4), as
        :meth:`SegmentGovernor.V` (the same BLAS products, a lighter call)."""
        e = x - x_t
        return float(e.dot(self.P).dot(e))

    def _level_function(self, dx: Array) -> _Level | None:
        """eta(c) = :meth:`level` at (x_t*(c), u_t*(c)) on the segment with
        x_g* - x_r* = dx (:class:`_Level`), or None when it is the constant
        eta0 > 0 (Lemma 6.3.2, no state limit)."""
        eta0 = float(self.eta0)
        u_rows: list[tuple[float, float, float]] = []
        x_rows: list[tuple[float, float, float, float]] = []
        if self.u_max is not None:
            du = self.u_g - self.u_r
            u_rows = [
                (float(m), float(a), float(g))
                for m, a, g in zip(self.u_max, self.u_r, du, strict=True)
            ]
        if self.x_max is not None:
            lim = np.flatnonzero(np.isfinite(self.x_max))
            x_rows = [
                (
                    float(self.x_max[i]),
                    float(self.x_r[i]),
                    float(dx[i]),
                    float(self._p_inv_diag[i]),
                )
                for i in lim
            ]
        if not u_rows and not x_rows and eta0 > 0:
            return None
        return _Level(eta0, tuple(u_rows), tuple(x_rows))

    # -- Alg. 6.4.1 ----------------------------------------------------------------
    def _advance(self, x: Array) -> None:
        """Alg. 6.4.1, lines 7-16: iterate the candidate c(k) by (6.16) and Table 6.1.

        Reconstruction (the thesis leaves the scale open): the rule base's
        singleton output (reduce, enlarge) is scaled by a step h that the
        factor iota shrinks after every rejected candidate ("to reduce the
        iteration step", Sec. 6.4.3) and 1/iota regrows after an acceptance.
        The nu^+- memberships rise within +-``rising_width`` around 1.

        nu_t(c) = V(c) / eta(c) (6.18), inf where eta(c) <= 0; V(c) in the
        closed form of :class:`_Segment`, so each iteration is float math.
        """
        seg = self._segment()
        z = (seg.K @ (x - self.x_r)).tolist()
        vmin = 0.0
        for r in z[1:]:
            vmin += r * r
        a2 = seg.a2
        c0 = z[0] / a2 if a2 > 0.0 else 0.0
        level = seg.level
        eta, s2, den_s, lo, hi, r_lo, den_r, probe, iota = self._rules
        c_act, ck, shrink = self.c, self._cand, self._shrink
        # nu_t at ck (6.18); afterwards carried from the acceptance test
        t = ck - c0
        if level is None:
            nu = (a2 * t * t + vmin) / eta
        else:
            lv = level(ck)
            nu = (a2 * t * t + vmin) / lv if lv > 0 else _INF
        for _ in range(self.iterations):
            cp = ck + probe
            if cp > 1.0:
                cp = 1.0
            cm = ck - probe
            if cm < 0.0:
                cm = 0.0
            tp = cp - c0
            tm = cm - c0
            if level is None:
                nu_p = (a2 * tp * tp + vmin) / eta
                nu_m = (a2 * tm * tm + vmin) / eta
            else:
                lv = level(cp)
                nu_p = (a2 * tp * tp + vmin) / lv if lv > 0 else _INF
                lv = level(cm)
                nu_m = (a2 * tm * tm + vmin) / lv if lv > 0 else _INF
            ratio = nu_p / nu_m if nu_m > 0 else (_INF if nu_p > 0 else 1.0)
            mu_s = (s2 - nu) / den_s
            if mu_s < 0.0:
                mu_s = 0.0
            elif mu_s > 1.0:
                mu_s = 1.0
            mu_r = (ratio - r_lo) / den_r
            if mu_r < 0.0:
                mu_r = 0.0
            elif mu_r > 1.0:
                mu_r = 1.0
            mu_l = 1.0 - mu_s
            mu_f = 1.0 - mu_r
            # Table 6.1: [S,R] enlarge, [L,R] reduce, [S,F] reduce, [L,F] enlarge
            out = (
                mu_s * mu_r * hi
                + mu_l * mu_r * lo
                + mu_s * mu_f * lo
                + mu_l * mu_f * hi
            )
            cand = ck + shrink * out
            if cand < 0.0:
                cand = 0.0
            elif cand > 1.0:
                cand = 1.0
            t = cand - c0
            v = a2 * t * t + vmin
            lv = eta if level is None else level(cand)
            if v <= lv:
                if cand > c_act:  # valid and closer to x_d*: activate (line 13)
                    c_act = cand
                shrink /= iota
                if shrink > 1.0:
                    shrink = 1.0
            else:
                shrink *= iota
            if c_act > cand:
                ck = c_act
                t = ck - c0
                if level is None:
                    nu = (a2 * t * t + vmin) / eta
                else:
                    lv = level(ck)
                    nu = (a2 * t * t + vmin) / lv if lv > 0 else _INF
            else:  # ck = cand: nu_t from the test above
                ck = cand
                nu = v / lv if lv > 0 else _INF
        self.c, self._cand, self._shrink = c_act, ck, shrink
