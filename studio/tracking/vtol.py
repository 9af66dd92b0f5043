"""VTOL evasive manoeuvre (Sec. 12.3): one rest-to-rest degree-11 piece, BISECT (8.8).

Waypoints Gamma0 = [100, 100] -> Gamma1 = [200, 100] (x, y; every other state 0).
Each flat output (12.15) gets a polynomial in normalised time s = t / t_e with
derivatives 1..5 zero at both ends (12 conditions, 12 coefficients, degree 11;
printed "q_k = 12", C12-3), so v = u + u'/tau (needs y_f^(5)) starts and ends at
hover. The feedforward limits (12.17) |v1,T| <= 15, |v2,T| <= 15 and rates
(12.18) |v1,T'| <= 30, |v2,T'| <= 30 are checked on a dense grid, and the piece
duration comes from ``bisect_time`` (8.8) started at t(1) = 20 s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.plants.vtol import STATE_NAMES, VtolParams, parametrise
from tsstudio.tracking.flatness import hermite_coefficients, poly_derivatives
from tsstudio.tracking.waypoints import bisect_time

__all__ = [
    "VtolLimits",
    "VtolTrajectory",
    "evaluate",
    "evasive_trajectory",
]

_PARAMS = VtolParams()

_R = 6
"""Boundary derivatives 0..5 per end: 12 coefficients (degree 11)."""


@dataclass(frozen=True, slots=True)
class VtolLimits:
    """Feedforward limits (12.17) and their rates (12.18)."""

    v1: float = 15.0
    """|v1,T| limit [N/kg]."""
    v2: float = 15.0
    """|v2,T| limit [1/s^2]."""
    v1_dot: float = 30.0
    """|v1,T'| limit [N/(kg s)]."""
    v2_dot: float = 30.0
    """|v2,T'| limit [1/s^3]."""

    def __post_init__(self) -> None:
        for name in ("v1", "v2", "v1_dot", "v2_dot"):
            val = getattr(self, name)
            if not np.isfinite(val) or val <= 0:
                raise SpecError(f"limits.{name}: got {val!r}, need a finite value > 0")

    def array(self) -> Array:
        return np.array([self.v1, self.v2, self.v1_dot, self.v2_dot])


LIMIT_NAMES: tuple[str, ...] = ("v1", "v2", "v1_dot", "v2_dot")


@dataclass(frozen=True)
class VtolTrajectory:
    """The timed piece and its samples.

    Attributes
    ----------
    t_e : duration [s] from BISECT (8.8).
    coefficients : (2, 12) of y_f1(s), y_f2(s) in normalised time s = t / t_e.
    t : (K,) time grid [s].
    x_T : (6, K) states in (12.20) order; u_T, v_T, v_T_dot : (2, K).
    peaks : name -> max |.| on the grid (v1, v2, v1_dot, v2_dot, theta, u1, u2, ...).
    ratios : (4,) peak use of the limits (12.17)/(12.18) at t_e.
    evaluations : number of constraint evaluations in the bisection.
    compute_time : wall time of the bisection [s].
    """

    t_e: float
    coefficients: Array
    t: Array
    x_T: Array
    u_T: Array
    v_T: Array
    v_T_dot: Array
    peaks: dict[str, float]
    ratios: Array
    evaluations: int
    compute_time: float
    state_names: tuple[str, ...] = STATE_NAMES

    def to_json(self) -> dict:
        """The trajectory JSON of ``tsstudio trajectory`` (same keys as the CLI's)."""
        s = self.t / self.t_e
        Y = poly_derivatives(self.coefficients, self.t_e, 6, s)
        names = [*LIMIT_NAMES]
        return {
            "preset": "vtol/evasive-trajectory",
            "method": "single rest-to-rest degree-11 piece, BISECT (8.8)",
            "t": self.t.tolist(),
            "state_names": list(self.state_names),
            "input_names": ["u1", "u2"],
            "x_T": self.x_T.T.tolist(),
            "u_T": self.u_T.T.tolist(),
            "v_T": self.v_T.T.tolist(),
            "flat_outputs": {
                "names": ["y_f1", "y_f2"],
                "derivatives": Y.tolist(),
            },
            "pieces": [
                {
                    "t0": 0.0,
                    "duration": self.t_e,
                    "v_start": [0.0, 0.0],
                    "v_end": [0.0, 0.0],
                    "coefficients": self.coefficients.tolist(),
                    "peak": self.ratios.tolist(),
                }
            ],
            "waypoints": [self.x_T[[0, 2], 0].tolist(), self.x_T[[0, 2], -1].tolist()],
            "constraint_names": names,
            "peak": self.ratios.tolist(),
            "peaks": dict(self.peaks),
            "total_time": self.t_e,
            "compute_time": self.compute_time,
        }


def _flat_ends(gamma: Array, eps: float) -> tuple[Array, Array]:
    """(2, 6) derivatives 0..5 of y_f at rest at gamma (theta = 0: y_f2 = y + eps)."""
    y = np.zeros((2, _R))
    y[0, 0] = gamma[0]
    y[1, 0] = gamma[1] + eps
    return y, y


def _coefficients(g0: Array, g1: Array, T: float, eps: float) -> Array:
    y0, _ = _flat_ends(g0, eps)
    ye, _ = _flat_ends(g1, eps)
    return hermite_coefficients(y0, ye, T)


def evaluate(
    coefficients: Array, t_e: float, t: Array | int, p: VtolParams = _PARAMS
) -> dict[str, Array]:
    """Sample the piece: ``parametrise`` at times t in [0, t_e] (or K grid points)."""
    s = (
        np.linspace(0.0, 1.0, t)
        if isinstance(t, int)
        else np.asarray(t, dtype=float) / t_e
    )
    Y = poly_derivatives(coefficients, t_e, 6, s)
    return parametrise(Y, p)


def _check_point(name: str, g: Array) -> Array:
    g = np.asarray(g, dtype=float)
    if g.shape != (2,) or not np.all(np.isfinite(g)):
        raise SpecError(
            f"{name}: got {g.tolist()!r}, need two finite numbers [x, y] in m"
        )
    return g


def evasive_trajectory(
    gamma0: Array = (100.0, 100.0),
    gamma1: Array = (200.0, 100.0),
    limits: VtolLimits | None = None,
    params: VtolParams = _PARAMS,
    T0: float = 20.0,
    chi: int = 30,
    grid: int = 2001,
) -> VtolTrajectory:
    """The single-piece rest-to-rest manoeuvre Gamma0 -> Gamma1 timed by BISECT (8.8).

    Parameters
    ----------
    gamma0, gamma1 : [x, y] start and end [m] (Sec. 12.3: [100, 100] -> [200, 100]).
    limits : (12.17)/(12.18); default VtolLimits().
    params : Table 12.2.
    T0 : t(1) of the bisection [s] (20 s).
    chi : iteration cap.
    grid : points of the constraint grid.

    Returns
    -------
    VtolTrajectory

    Raises
    ------
    SpecError
        On a non-finite waypoint, two equal waypoints, a bad T0/chi/grid, or an
        unreachable limit (from ``bisect_time``).
    """
    g0 = _check_point("gamma0", gamma0)
    g1 = _check_point("gamma1", gamma1)
    if np.allclose(g0, g1):
        raise SpecError(
            f"gamma1: equals gamma0 {g0.tolist()}; need two different waypoints"
        )
    if not np.isfinite(T0) or T0 <= 0:
        raise SpecError(f"T0: got {T0!r}, need a finite duration > 0 s")
    if int(chi) < 1:
        raise SpecError(f"chi: got {chi!r}, need an integer >= 1")
    if int(grid) < 11:
        raise SpecError(f"grid: got {grid!r}, need >= 11 points")
    limits = VtolLimits() if limits is None else limits
    lim = limits.array()

    def peaks_of(T: float) -> Array:
        out = evaluate(_coefficients(g0, g1, T, params.eps), T, int(grid), params)
        return np.r_[
            np.max(np.abs(out["v"]), axis=1), np.max(np.abs(out["v_dot"]), axis=1)
        ]

    start = time.perf_counter()
    t_e, ratios, evals = bisect_time(
        lambda T: peaks_of(T) / lim, LIMIT_NAMES, T0=T0, chi=int(chi), what="VTOL piece"
    )
    elapsed = time.perf_counter() - start
    coef = _coefficients(g0, g1, t_e, params.eps)
    t = np.linspace(0.0, t_e, int(grid))
    out = evaluate(coef, t_e, int(grid), params)
    x, u, v, vd = out["x"], out["u"], out["v"], out["v_dot"]
    peaks = {
        "v1": float(np.max(np.abs(v[0]))),
        "v2": float(np.max(np.abs(v[1]))),
        "v1_dot": float(np.max(np.abs(vd[0]))),
        "v2_dot": float(np.max(np.abs(vd[1]))),
        "u1": float(np.max(np.abs(u[0]))),
        "u2": float(np.max(np.abs(u[1]))),
        "u1_dot": float(np.max(np.abs(out["u_dot"][0]))),
        "u2_dot": float(np.max(np.abs(out["u_dot"][1]))),
        "theta": float(np.max(np.abs(x[4]))),
        "theta_dot": float(np.max(np.abs(x[5]))),
    }
    return VtolTrajectory(
        t_e=float(t_e),
        coefficients=coef,
        t=t,
        x_T=x,
        u_T=u,
        v_T=v,
        v_T_dot=vd,
        peaks=peaks,
        ratios=np.asarray(ratios),
        evaluations=int(evals),
        compute_time=elapsed,
    )
