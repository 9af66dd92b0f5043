"""LISA: Limits of Inputs and States are Allocated (thesis Ch. 10, App. A.4).

The error controller gets whatever the feedforward leaves unused at each
instant. Its estimated DA E_0(P, eta0(t)) = {e : e^T P e <= eta0(t)} (10.3)
breathes along the trajectory, and V0 must decay at least as fast as eta0(t)
shrinks: alpha(t) = -eta0'(t)/eta0(t) and alpha_L = max(alpha_u, alpha_udot,
alpha_x, beta) (Thm 10.4.1, (10.34)/(10.35)).

Convention (docs/decisions.md, methods-tracking G-1): e = x_T - x and
u = u_T + u_e. Only under this sign are the time-varying limits (10.1)
u_e in [-u_max - u_T, u_max - u_T] right; the thesis's (9.2) u_e = u_T - u
would flip the band.

Contents
--------
* ``static_allocation``: the 2-DOF split (2.50)/(2.51), error share (1 - rho) limit.
* ``error_limits``: the symmetric (10.4) or, only for an over-saturating DA and
  never for states, the exact asymmetric (10.1) limits (Thm 10.3.1).
* ``eta_closed_form``: the level laws (A.16)/(10.15)/(10.24), their derivatives
  (A.17)/(10.20)/(10.28), aggregation (A.18), alpha(t).
* ``alpha_lisa``: the LISA condition over amplitude, rate and state limits.
* ``eta_numerical``: Lemmas 10.2.2/10.2.4/10.2.6, a sampled level search,
  central differences (10.8)/(10.9) and the interpolation (10.10) with the
  erratum L-7 (mu = 1 at k Xi).
* ``linear_level``: the exact level of a linear design limited by tangency,
  eta(zeta) = min_i zeta_i^2 / (f_i^T P^-1 f_i) (2.41), a reference for the above.
* ``alpha_controller``: the alpha-controller (12.5)/(12.6) (Remark 11.2.1,
  erratum C12-1), V' = -alpha V exactly (up to eps).
* ``example_10_2_1``: the three ellipses of Ex. 10.2.1 (Fig. 10.2).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg

from tsstudio.arrays import Array
from tsstudio.errors import SpecError

__all__ = [
    "AlphaDecayError",
    "Example1021",
    "LisaResult",
    "NumericalLevel",
    "alpha_controller",
    "alpha_error_input",
    "alpha_lisa",
    "error_limits",
    "eta_closed_form",
    "eta_numerical",
    "example_10_2_1",
    "linear_level",
    "static_allocation",
]

_TIE = 1e-12
"""Relative tolerance under which two level values count as equal minimisers (A.18)."""


class AlphaDecayError(SpecError):
    """The alpha-controller (12.6) cannot give V' = -alpha V for this (A, b, alpha)."""


# -- validation -----------------------------------------------------------------
def _finite(name: str, a: object) -> Array:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SpecError(f"{name}: must be an array of numbers ({exc})") from None
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise SpecError(
            f"{name}: must be finite; entry {tuple(int(i) for i in bad)} is "
            f"{arr[tuple(bad)]}"
        )
    return arr


def _limit(name: str, a: object, m: int | None = None) -> Array:
    arr = np.atleast_1d(_finite(name, a))
    if arr.ndim != 1:
        raise SpecError(f"{name}: must be a vector (m,), got shape {arr.shape}")
    if m is not None and arr.size == 1 and m > 1:
        arr = np.full(m, float(arr[0]))
    if m is not None and arr.size != m:
        raise SpecError(
            f"{name}: must have {m} entries (one per signal), got {arr.size}"
        )
    if np.any(arr <= 0):
        i = int(np.argmax(arr <= 0))
        raise SpecError(f"{name}[{i}] = {arr[i]}: must be > 0")
    return arr


def _signal(name: str, s: object, m: int | None = None) -> Array:
    arr = _finite(name, s)
    if arr.ndim == 1:
        arr = arr[:, None] if m in (None, 1) else arr[None, :]
    if arr.ndim != 2:
        raise SpecError(f"{name}: must have shape (K, m) (K samples), got {arr.shape}")
    if m is not None and arr.shape[1] != m:
        raise SpecError(f"{name}: must have shape (K, {m}), got {arr.shape}")
    if arr.shape[0] < 1:
        raise SpecError(f"{name}: needs at least one sample")
    return arr


def _max_name(field: str) -> str:
    """The limit's name for a signal's: u_T -> u_max, u_dot_T -> u_dot_max."""
    return (field[:-2] if field.endswith("_T") else field) + "_max"


def _below_limit(name: str, s: Array, s_max: Array) -> None:
    """Assumption 2.4.1 / (2.51): |s| < s_max everywhere (rho < 1)."""
    ratio = np.abs(s) / s_max
    if np.any(ratio >= 1.0):
        k, i = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        raise SpecError(
            f"{name}[{k}, {i}] = {s[k, i]:.6g} reaches its limit {s_max[i]:.6g} "
            f"(rho = {ratio[k, i]:.4g}): the feedforward must keep rho < 1 "
            "everywhere ((2.51), Assumption 2.4.1)"
        )


# -- static allocation and limits ------------------------------------------------
def static_allocation(limit: float | Array, rho: float) -> float | Array:
    """Error share of a limit under the static 2-DOF split.

    (2.50)/(2.51): the feedforward may use rho * limit, the error controller
    gets u_e,max = limit - rho * limit = (1 - rho) * limit, 0 <= rho < 1.

    Parameters
    ----------
    limit : float or (m,) float
        The limit (> 0), e.g. u_max.
    rho : float
        The feedforward share, in [0, 1).

    Returns
    -------
    float or (m,) float
        (1 - rho) * limit.
    """
    r = float(_finite("rho", rho))
    if not 0.0 <= r < 1.0:
        raise SpecError(f"rho = {r}: must be in [0, 1) ((2.51))")
    lim = _limit("limit", limit)
    out = (1.0 - r) * lim
    return float(out[0]) if np.ndim(limit) == 0 else out


def error_limits(
    limit: float | Array,
    demand: Array,
    symmetric: bool = True,
    *,
    over_saturating: bool = False,
    kind: Literal["input", "rate", "state"] = "input",
) -> tuple[Array, Array]:
    """Time-varying limits of the error part, u = u_T + u_e (G-1).

    Symmetric, conservative (10.4): u_e,max(t) = u_max - |u_T(t)|,
    u_e,min = -u_e,max. Asymmetric, exact (10.1): u_e,max(t) = u_max - u_T(t),
    u_e,min(t) = -u_max - u_T(t); allowed only when the caller states that the
    DA is over-saturating (Thm 10.3.1, Sec. 3.2.2), and never for states (the
    theorem covers amplitude and rate only).

    Parameters
    ----------
    limit : float or (m,) float
        u_max, u_dot_max or x_max (> 0).
    demand : (K, m) or (K,) float
        The feedforward's use of it: u_T, u_dot_T or x_T; |demand| < limit.
    symmetric : bool
        True for (10.4), False for (10.1).
    over_saturating : bool
        The DA over-saturates (needed for ``symmetric=False``).
    kind : "input", "rate" or "state"
        Which limit; "state" refuses the asymmetric form.

    Returns
    -------
    lo, hi : (K, m) float
        The band of the error part at each sample.
    """
    if kind not in ("input", "rate", "state"):
        raise SpecError(f"kind = {kind!r}: must be 'input', 'rate' or 'state'")
    lim0 = _limit("limit", limit)
    s = _signal("demand", demand, lim0.size if lim0.size > 1 else None)
    lim = _limit("limit", lim0, s.shape[1])
    _below_limit("demand", s, lim)
    if symmetric:
        hi = lim - np.abs(s)
        return -hi, hi
    if kind == "state":
        raise SpecError(
            "symmetric = False: the asymmetric limits (10.1) of Thm 10.3.1 do not "
            "apply to state limits (kind = 'state'); use the symmetric (10.4)"
        )
    if not over_saturating:
        raise SpecError(
            "symmetric = False: the asymmetric limits (10.1) need an over-saturating "
            "DA (Thm 10.3.1, Sec. 3.2.2); pass over_saturating=True only for such "
            "a design"
        )
    return -lim - s, lim - s


# -- closed-form level laws ---------------------------------------------------------
def _levels(s: Array, s_dot: Array, s_max: Array, eta0: float) -> tuple[Array, Array]:
    """Per-signal eta_i and eta_i' ((A.16)/(A.17) and their rate/state twins)."""
    a = np.abs(s)
    # sgn guard: |s| has a kink at s = 0; there the forward derivative of |s|
    # is |s'|, i.e. sgn(s) -> sgn(s'), the side on which the DA shrinks.
    sg = np.where(s != 0.0, np.sign(s), np.sign(s_dot))
    eta = eta0 * ((s_max - a) / s_max) ** 2
    eta_dot = 2.0 * eta0 * s_dot * (a - s_max) * sg / s_max**2
    return eta, eta_dot


def _aggregate(eta_i: Array, eta_dot_i: Array) -> tuple[Array, Array, Array]:
    """eta0 = min_i eta_i, eta0' = min over the minimisers p (A.18), and the index."""
    eta = eta_i.min(axis=1)
    tied = eta_i <= eta[:, None] * (1.0 + _TIE) + 1e-300
    cand = np.where(tied, eta_dot_i, np.inf)
    index = np.argmin(cand, axis=1)
    eta_dot = np.take_along_axis(cand, index[:, None], axis=1)[:, 0]
    return eta, eta_dot, index


def eta_closed_form(
    s: Array,
    s_dot: Array,
    s_max: Array | float,
    eta0: float = 1.0,
    *,
    field: str = "s",
) -> tuple[Array, Array, Array, Array]:
    """The level law of linear error feedback along a feedforward, closed form.

    eta_i(t) = eta0 ((s_max,i - |s_i(t)|)/s_max,i)^2: amplitude (A.16) with
    s = u_T, rate (10.15)/(10.18) with s = u_dot_T (erratum L-3), state
    (10.24)/(10.26) with s = x_T (L-5). Derivatives (A.17)/(10.20)/(10.28):
    eta_i' = 2 eta0 s_i' (|s_i| - s_max,i) sgn(s_i) / s_max,i^2, with sgn(0)
    replaced by sgn(s_i') (the one-sided derivative on which the DA shrinks).
    Aggregation eta0(t) = min_i eta_i(t) and eta0'(t) = min over the minimisers
    (A.18); alpha(t) = -eta0'/eta0 = 2 s_p' sgn(s_p)/(s_max,p - |s_p|), which
    does not depend on eta0.

    Scope (one rule, also in ``alpha_lisa`` and ``tracking.lisa_gina``): exact
    for a linear error controller whose DA is limited by tangency to the
    saturation hyperplanes (App. A.4); valid (not exact) by homogeneity for any
    DA of a controller linear in e (one gain, or gains blended by premises that
    do not depend on e, e.g. time) certified by LMIs that scale with the limits
    ((2.41) or (3.24) without UoD boxes): limits scaled by s give the DA
    E(P, s^2 eta0). Otherwise (premises of e, UoD boxes) use ``eta_numerical``.

    Parameters
    ----------
    s, s_dot : (K, m) float
        The feedforward signal and its time derivative ((K,) for m = 1).
    s_max : (m,) float or float
        Its limit, > 0; |s| < s_max everywhere (2.51).
    eta0 : float
        The nominal level (thesis: 1).
    field : str
        The name used in error messages (e.g. "u_T").

    Returns
    -------
    eta, eta_dot, alpha_t : (K,) float
    index : (K,) int
        The signal that binds at each sample (the minimiser chosen by (A.18)).
    """
    e0 = float(_finite("eta0", eta0))
    if e0 <= 0:
        raise SpecError(f"eta0 = {e0}: must be > 0")
    S = _signal(field, s)
    Sd = _signal(f"{field}_dot", s_dot, S.shape[1])
    if Sd.shape[0] != S.shape[0]:
        raise SpecError(
            f"{field}_dot: must have the shape of {field} {S.shape}, got {Sd.shape}"
        )
    smax = _limit(_max_name(field), s_max, S.shape[1])
    _below_limit(field, S, smax)
    eta_i, eta_dot_i = _levels(S, Sd, smax, e0)
    eta, eta_dot, index = _aggregate(eta_i, eta_dot_i)
    return eta, eta_dot, -eta_dot / eta, index


# -- the LISA condition -------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class LisaResult:
    """The LISA condition (Thm 10.4.1) along a trajectory.

    ``eta_t`` is the level of E_0(P, eta_t) (10.3): eta0 times the smallest
    factor over every allocated limit; ``alpha_t`` the pointwise required
    decay max over the families; ``binding`` names the limit that sets
    ``alpha_t`` ("u_T[0]", "u_dot_T[1]", "x_T[2]"), ``eta_binding`` the one
    that sets ``eta_t``. A family that was not given has None for its maximum
    and its series. ``alpha_L = max(alpha_u, alpha_udot, alpha_x, beta)``
    (10.35) with (A.20)/(10.21b)/(10.29).
    """

    t: Array
    eta_t: Array
    alpha_t: Array
    binding: tuple[str, ...]
    eta_binding: tuple[str, ...]
    alpha_u: float | None
    alpha_udot: float | None
    alpha_x: float | None
    beta: float
    alpha_L: float
    t_alpha_max: float
    eta_min: float
    eta0: float
    allocation: str
    alpha_u_t: Array | None = None
    alpha_udot_t: Array | None = None
    alpha_x_t: Array | None = None
    eta_u_t: Array | None = None
    eta_udot_t: Array | None = None
    eta_x_t: Array | None = None
    u_e_lo: Array | None = None
    u_e_hi: Array | None = None
    udot_e_lo: Array | None = None
    udot_e_hi: Array | None = None
    x_e_lo: Array | None = None
    x_e_hi: Array | None = None
    derivatives: str = "given"

    @property
    def binding_family(self) -> str:
        """The family whose maximum is alpha_L ("u", "udot", "x" or "beta")."""
        vals = {"u": self.alpha_u, "udot": self.alpha_udot, "x": self.alpha_x}
        best = max(
            ((k, v) for k, v in vals.items() if v is not None),
            key=lambda kv: kv[1],
            default=("beta", self.beta),
        )
        return best[0] if best[1] >= self.beta else "beta"


def _derivative(
    name: str, given: Array | None, s: Array, t: Array, notes: list[str]
) -> Array:
    if given is not None:
        return _signal(name, given, s.shape[1])
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise SpecError(
            f"{name}: not given, and t is not strictly increasing (repeated "
            "times, e.g. piece ends); pass the derivative"
        )
    if t.size < 3:
        raise SpecError(
            f"{name}: not given, and t has fewer than 3 samples to differentiate"
        )
    notes.append(f"{name} by np.gradient (2nd order)")
    return np.gradient(s, t, axis=0, edge_order=2)


def alpha_lisa(
    t: Array,
    *,
    u_T: Array | None = None,
    u_dot_T: Array | None = None,
    u_ddot_T: Array | None = None,
    u_max: Array | float | None = None,
    udot_max: Array | float | None = None,
    x_T: Array | None = None,
    x_dot_T: Array | None = None,
    x_max: Array | None = None,
    beta: float = 1e-3,
    eta0: float = 1.0,
    over_saturating: bool = False,
    relax: bool = False,
) -> LisaResult:
    """Required decay rate alpha_L of the LISA condition (Thm 10.4.1).

    Amplitude (Lemma 10.2.1, (A.16)-(A.20)) when ``u_max`` is given, rate
    (Lemma 10.2.3, (10.15)-(10.21)) when ``udot_max`` is given, state
    (Lemma 10.2.5, (10.24)-(10.29)) when ``x_max`` is given; alpha_L =
    max(alpha_u, alpha_udot, alpha_x, beta) (10.35). Closed form: see the scope
    rule of ``eta_closed_form`` (exact at tangency, valid by homogeneity for
    controllers linear in e; ``eta_numerical`` otherwise).

    ``relax=True`` (Thm 10.3.1) returns the asymmetric limits (10.1) for
    amplitude and rate; it requires ``over_saturating=True`` (the caller's
    statement that the DA over-saturates, Sec. 3.2.2). The state limits stay
    symmetric (10.4). The relaxation changes the limits, not alpha.

    Parameters
    ----------
    t : (K,) float
        Non-decreasing sample times (a repeated time, e.g. a piece end, is
        fine when every derivative is given).
    u_T, u_dot_T, u_ddot_T : (K, m) float, optional
        Feedforward input and its derivatives; a missing derivative is taken
        by ``np.gradient`` (said in ``derivatives``).
    u_max, udot_max : (m,) float or float, optional
        Amplitude and rate limits (> 0).
    x_T, x_dot_T : (K, n) float, optional
        Reference state and its derivative.
    x_max : (n,) float, optional
        State limits; ``inf`` marks an unconstrained state.
    beta : float
        The small positive floor beta of (A.20).
    eta0 : float
        Nominal level of the error DA (thesis: 1).
    over_saturating, relax : bool
        See above.

    Returns
    -------
    LisaResult
    """
    tt = _finite("t", t)
    if tt.ndim != 1 or tt.size < 1:
        raise SpecError(f"t: must be a non-empty vector (K,), got shape {tt.shape}")
    if tt.size > 1 and np.any(np.diff(tt) < 0):
        raise SpecError("t: must be non-decreasing (sample times)")
    b = float(_finite("beta", beta))
    if b <= 0:
        raise SpecError(f"beta = {b}: must be > 0 (A.20)")
    e0 = float(_finite("eta0", eta0))
    if e0 <= 0:
        raise SpecError(f"eta0 = {e0}: must be > 0")
    if relax and not over_saturating:
        raise SpecError(
            "relax = True: the asymmetric limits (10.1) of Thm 10.3.1 need an "
            "over-saturating DA; pass over_saturating=True only for such a design"
        )
    K = tt.size
    notes: list[str] = []
    fams: dict[str, tuple[Array, Array, list[str]]] = {}
    out: dict[str, object] = {}

    def family(key: str, field: str, s: Array, sd: Array, smax: Array) -> None:
        eta_i, eta_dot_i = _levels(s, sd, smax, e0)
        eta, eta_dot, idx = _aggregate(eta_i, eta_dot_i)
        names = [f"{field}[{i}]" for i in range(s.shape[1])]
        fams[key] = (eta, -eta_dot / eta, [names[i] for i in idx])

    def check_len(name: str, s: Array) -> None:
        if s.shape[0] != K:
            raise SpecError(f"{name}: must have {K} samples (len(t)), got {s.shape[0]}")

    if u_max is not None:
        if u_T is None:
            raise SpecError("u_T: needed with u_max (amplitude allocation, (A.16))")
        U = _signal("u_T", u_T)
        check_len("u_T", U)
        um = _limit("u_max", u_max, U.shape[1])
        _below_limit("u_T", U, um)
        Ud = _derivative("u_dot_T", u_dot_T, U, tt, notes)
        check_len("u_dot_T", Ud)
        family("u", "u_T", U, Ud, um)
        lo, hi = error_limits(um, U, not relax, over_saturating=over_saturating)
        out.update(u_e_lo=lo, u_e_hi=hi)
    if udot_max is not None:
        if u_dot_T is None and u_T is None:
            raise SpecError("u_dot_T: needed with udot_max (rate allocation, (10.15))")
        Ud = (
            _signal("u_dot_T", u_dot_T)
            if u_dot_T is not None
            else _derivative("u_dot_T", None, _signal("u_T", u_T), tt, notes)
        )
        check_len("u_dot_T", Ud)
        udm = _limit("udot_max", udot_max, Ud.shape[1])
        _below_limit("u_dot_T", Ud, udm)
        Udd = _derivative("u_ddot_T", u_ddot_T, Ud, tt, notes)
        check_len("u_ddot_T", Udd)
        family("udot", "u_dot_T", Ud, Udd, udm)
        lo, hi = error_limits(
            udm, Ud, not relax, over_saturating=over_saturating, kind="rate"
        )
        out.update(udot_e_lo=lo, udot_e_hi=hi)
    if x_max is not None:
        if x_T is None:
            raise SpecError("x_T: needed with x_max (state allocation, (10.24))")
        X = _signal("x_T", x_T)
        check_len("x_T", X)
        xm = np.atleast_1d(np.asarray(x_max, dtype=float))
        if xm.shape != (X.shape[1],) or np.any(np.isnan(xm)):
            raise SpecError(
                f"x_max: must be ({X.shape[1]},) numbers (inf = unconstrained), "
                f"got {xm}"
            )
        cols = np.flatnonzero(np.isfinite(xm))
        if cols.size == 0:
            raise SpecError("x_max: every entry is inf; give at least one state limit")
        xmc = _limit("x_max (finite entries)", xm[cols])
        Xd = _derivative("x_dot_T", x_dot_T, X, tt, notes)
        check_len("x_dot_T", Xd)
        Xc = X[:, cols]
        _below_limit("x_T", Xc, xmc)
        eta_i, eta_dot_i = _levels(Xc, Xd[:, cols], xmc, e0)
        eta, eta_dot, idx = _aggregate(eta_i, eta_dot_i)
        fams["x"] = (eta, -eta_dot / eta, [f"x_T[{int(cols[i])}]" for i in idx])
        lo = np.full(X.shape, -np.inf)
        hi = np.full(X.shape, np.inf)
        hi[:, cols] = xmc - np.abs(Xc)
        lo[:, cols] = -hi[:, cols]
        out.update(x_e_lo=lo, x_e_hi=hi)
    if not fams:
        raise SpecError("alpha_lisa: give at least one of u_max, udot_max, x_max")

    keys = list(fams)
    etas = np.stack([fams[k][0] for k in keys])
    alphas = np.stack([fams[k][1] for k in keys])
    ia = np.argmax(alphas, axis=0)
    ie = np.argmin(etas, axis=0)
    alpha_t = alphas[ia, np.arange(K)]
    eta_t = etas[ie, np.arange(K)]
    binding = tuple(fams[keys[ia[k]]][2][k] for k in range(K))
    eta_binding = tuple(fams[keys[ie[k]]][2][k] for k in range(K))
    fam_max = {k: float(np.max(fams[k][1])) for k in keys}
    alpha_L = max(b, *fam_max.values())
    kmax = int(np.argmax(alpha_t))
    return LisaResult(
        t=tt,
        eta_t=eta_t,
        alpha_t=alpha_t,
        binding=binding,
        eta_binding=eta_binding,
        alpha_u=fam_max.get("u"),
        alpha_udot=fam_max.get("udot"),
        alpha_x=fam_max.get("x"),
        beta=b,
        alpha_L=alpha_L,
        t_alpha_max=float(tt[kmax]),
        eta_min=float(eta_t.min()),
        eta0=e0,
        allocation=(
            "asymmetric (10.1), Thm 10.3.1 (over-saturating DA); states (10.4)"
            if relax
            else "symmetric (10.4)"
        ),
        alpha_u_t=fams["u"][1] if "u" in fams else None,
        alpha_udot_t=fams["udot"][1] if "udot" in fams else None,
        alpha_x_t=fams["x"][1] if "x" in fams else None,
        eta_u_t=fams["u"][0] if "u" in fams else None,
        eta_udot_t=fams["udot"][0] if "udot" in fams else None,
        eta_x_t=fams["x"][0] if "x" in fams else None,
        derivatives="; ".join(notes) if notes else "given",
        **out,  # type: ignore[arg-type]
    )


# -- numerical variant ----------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class NumericalLevel:
    """Sampled level values and their interpolation (Lemmas 10.2.2/10.2.4/10.2.6).

    ``t_k``, ``eta_k``, ``eta_dot_k``: the samples k Xi, the level searched
    there and its differences (10.8)/(10.9) ((K+1,) or, per input, (K+1, m)).
    ``t``, ``eta``, ``eta_dot``, ``alpha``: the interpolation (10.10)-(10.12)
    at the requested times; ``index`` the binding input (per input only, else 0).
    """

    t_k: Array
    eta_k: Array
    eta_dot_k: Array
    t: Array
    eta: Array
    eta_dot: Array
    alpha: Array
    index: Array
    alpha_max: float
    ends: str
    per_input: bool


def _differences(eta: Array, Xi: float, ends: str) -> Array:
    d = np.empty_like(eta)
    if eta.shape[0] == 1:
        d[:] = 0.0
        return d
    d[1:-1] = (eta[2:] - eta[:-2]) / (2.0 * Xi)  # (10.8)
    if ends == "one-sided":  # (10.9)
        d[0] = (eta[1] - eta[0]) / Xi
        d[-1] = (eta[-1] - eta[-2]) / Xi
    else:  # Assumption 10.2.2
        d[0] = 0.0
        d[-1] = 0.0
    return d


def eta_numerical(
    level: Callable[[Array], float],
    s: Array,
    s_max: Array | float,
    Xi: float,
    *,
    t0: float = 0.0,
    t: Array | None = None,
    ends: Literal["one-sided", "zero"] = "one-sided",
    per_input: bool = False,
    field: str = "u_T",
) -> NumericalLevel:
    """Level of the error DA along a sampled feedforward, numerically.

    Lemma 10.2.2 (amplitude, s = u_T), 10.2.4 (rate, s = u_dot_T; "(2.21)
    amplitude" read as rate saturation (3.9), L-10) and 10.2.6 (state, s = x_T).
    (10.7): s(k) = s(t0 + k Xi). At each k the caller's ``level`` returns the
    level of the error DA for the reduced limits zeta = s_max - |s(k)| (e.g. a
    level search of the Sec. 3.2 LMIs with zeta in (2.41)). Differences (10.8)
    inside, (10.9) one-sided at the ends or zero there (Assumption 10.2.2,
    ``ends="zero"``). Inside [k Xi, (k+1) Xi] the values are interpolated
    linearly (10.10) with the erratum L-7: eta(t) = mu eta(k) + (1 - mu) eta(k+1)
    with mu = 1 at k Xi (the printed mu(k Xi) = 0 gives the wrong end).

    ``per_input=True`` searches one level per input i, reducing only limit i,
    and aggregates by (10.11)/(10.12) (min over i, derivative min over the
    minimisers p); otherwise every limit is reduced at once and ``level``
    returns the joint level directly.

    Parameters
    ----------
    level : callable (m,) float -> float
        Reduced limits -> level value (> 0).
    s : (K+1, m) float
        The feedforward at t0 + k Xi ((K+1,) for m = 1).
    s_max : (m,) float or float
        The limits, > |s| everywhere.
    Xi : float
        Sampling period (> 0).
    t0 : float
        Time of the first sample.
    t : (N,) float, optional
        Where to interpolate, inside [t0, t0 + K Xi]; default the samples.
    ends : "one-sided" or "zero"
        (10.9) or Assumption 10.2.2.
    per_input : bool
        See above.
    field : str
        The name used in error messages.

    Returns
    -------
    NumericalLevel
    """
    if ends not in ("one-sided", "zero"):
        raise SpecError(
            f"ends = {ends!r}: must be 'one-sided' (10.9) or 'zero' (Ass. 10.2.2)"
        )
    if not callable(level):
        raise SpecError("level: must be a callable (reduced limits (m,)) -> level")
    xi = float(_finite("Xi", Xi))
    if xi <= 0:
        raise SpecError(f"Xi = {xi}: must be > 0 (sampling period, (10.7))")
    t_start = float(_finite("t0", t0))
    S = _signal(field, s)
    smax = _limit(_max_name(field), s_max, S.shape[1])
    _below_limit(field, S, smax)
    n_k, m = S.shape
    t_k = t_start + xi * np.arange(n_k)
    zeta = smax - np.abs(S)

    def call(z: Array, k: int) -> float:
        v = level(z.copy())
        try:
            val = float(v)
        except (TypeError, ValueError):
            raise SpecError(
                f"level({z}) at sample {k}: must return a number, got {v!r}"
            ) from None
        if not np.isfinite(val) or val <= 0:
            raise SpecError(
                f"level({z}) at sample {k} = {val}: must be a finite number > 0"
            )
        return val

    if per_input:
        eta_k = np.empty((n_k, m))
        for k in range(n_k):
            for i in range(m):
                z = smax.copy()
                z[i] = zeta[k, i]
                eta_k[k, i] = call(z, k)
    else:
        eta_k = np.array([call(zeta[k], k) for k in range(n_k)])
    eta_dot_k = _differences(eta_k, xi, ends)

    if t is None:
        tq = t_k.copy()
    else:
        tq = np.atleast_1d(_finite("t", t))
        if tq.ndim != 1:
            raise SpecError(f"t: must be a vector, got shape {tq.shape}")
        span = t_k[-1] - t_start
        if np.any(tq < t_start - 1e-12 * max(1.0, abs(t_start))) or np.any(
            tq > t_k[-1] + 1e-12 * max(1.0, abs(t_k[-1]))
        ):
            raise SpecError(
                f"t: must lie in [t0, t0 + K Xi] = [{t_start}, {t_start + span}]"
            )
    if n_k == 1:
        k = np.zeros(tq.size, dtype=int)
        mu = np.ones(tq.size)
        nxt = k
    else:
        k = np.clip(np.floor((tq - t_start) / xi).astype(int), 0, n_k - 2)
        mu = np.clip(1.0 - (tq - t_k[k]) / xi, 0.0, 1.0)  # mu = 1 at k Xi (L-7)
        nxt = k + 1
    if per_input:
        mu2 = mu[:, None]
        eta_i = mu2 * eta_k[k] + (1.0 - mu2) * eta_k[nxt]
        eta_dot_i = mu2 * eta_dot_k[k] + (1.0 - mu2) * eta_dot_k[nxt]
        eta, eta_dot, index = _aggregate(eta_i, eta_dot_i)  # (10.11)/(10.12)
    else:
        eta = mu * eta_k[k] + (1.0 - mu) * eta_k[nxt]
        eta_dot = mu * eta_dot_k[k] + (1.0 - mu) * eta_dot_k[nxt]
        index = np.zeros(tq.size, dtype=int)
    alpha = -eta_dot / eta
    return NumericalLevel(
        t_k=t_k,
        eta_k=eta_k,
        eta_dot_k=eta_dot_k,
        t=tq,
        eta=eta,
        eta_dot=eta_dot,
        alpha=alpha,
        index=index,
        alpha_max=float(np.max(alpha)),
        ends=ends,
        per_input=per_input,
    )


def linear_level(P: Array, F: Array) -> Callable[[Array], float]:
    """The level of a linear design limited by tangency, as a function of the limits.

    For u_e = F e (rows f_i) the ellipse {e^T P e <= eta} lies in every slab
    |f_i^T e| <= zeta_i iff eta <= zeta_i^2 / (f_i^T P^-1 f_i) ((2.41) with
    Q = eta P^-1), so the largest level is the minimum of these. A reference for
    ``eta_numerical``: with eta0 = level(s_max) it is exactly
    eta0 min_i (zeta_i / s_max,i)^2 when every input is tangent at eta0.

    Parameters
    ----------
    P : (n, n) float
        Positive definite.
    F : (m, n) float or (n,) float
        The linear gains.

    Returns
    -------
    callable (m,) float -> float
    """
    Pm = _finite("P", P)
    if Pm.ndim != 2 or Pm.shape[0] != Pm.shape[1]:
        raise SpecError(f"P: must be square (n, n), got {Pm.shape}")
    Fm = np.atleast_2d(_finite("F", F))
    if Fm.shape[1] != Pm.shape[0]:
        raise SpecError(f"F: must have {Pm.shape[0]} columns, got {Fm.shape}")
    if np.min(np.linalg.eigvalsh((Pm + Pm.T) / 2)) <= 0:
        raise SpecError("P: must be positive definite")
    w = np.einsum("ij,ij->i", Fm, np.linalg.solve(Pm, Fm.T).T)

    def level(zeta: Array) -> float:
        z = np.atleast_1d(np.asarray(zeta, dtype=float))
        return float(np.min(z**2 / w))

    return level


# -- the alpha-controller ------------------------------------------------------------
def alpha_controller(
    A: Array, b: Array, alpha: float, eps: float = 1e-6
) -> tuple[Array, Array]:
    """The alpha-controller of Remark 11.2.1, (12.5)/(12.6).

    P_alpha solves (A + alpha/2 I)^T P + P (A + alpha/2 I) - 2 P b b^T P
    = -eps I ((12.6) with the erratum C12-1 "b B^T" -> "b b^T", and eps I so
    that P_alpha > 0), i.e. ``solve_continuous_are(A + alpha/2 I, b, eps I, 1/2)``.
    The gain is f = -b^T P_alpha (12.5). The closed loop A_c = A + b f^T gives
    A_c^T P + P A_c = -alpha P - eps I, so V' = -alpha V - eps |e|^2 <= -alpha V,
    equality up to eps.

    Sign (G-1): the thesis writes u_e = f^T e with u_e = u_T - u (9.2). Under
    the project's u = u_T + u_e, e = x_T - x the same law is
    u_e = -f^T e = f^T (x - x_T) (``alpha_error_input``); f itself is the
    state-feedback gain of (12.5), u = u_T + f^T (x - x_T).

    Parameters
    ----------
    A : (n, n) float
        Error dynamics (for the linear plant (12.1), its A).
    b : (n,) or (n, m) float
        Input matrix.
    alpha : float
        Required decay rate of V (> 0), e.g. strictly above alpha_L.
    eps : float
        Regularisation (> 0).

    Returns
    -------
    f : (n,) float (single input) or (m, n) float
        The gain of (12.5).
    P : (n, n) float
        P_alpha > 0.

    Raises
    ------
    AlphaDecayError (a SpecError)
        The Riccati equation has no stabilising solution (an unstabilisable
        mode of A + alpha/2 I), P_alpha is not positive definite, or the decay
        check fails.
    """
    Am = _finite("A", A)
    if Am.ndim != 2 or Am.shape[0] != Am.shape[1]:
        raise SpecError(f"A: must be square (n, n), got shape {Am.shape}")
    n = Am.shape[0]
    bm = _finite("b", b)
    if not ((bm.ndim == 1 and bm.size == n) or (bm.ndim == 2 and bm.shape[0] == n)):
        raise SpecError(f"b: must have shape ({n},) or ({n}, m), got {bm.shape}")
    single = bm.ndim == 1 or bm.shape[1] == 1
    Bm = bm.reshape(n, -1)
    a = float(_finite("alpha", alpha))
    if a <= 0:
        raise SpecError(f"alpha = {a}: must be > 0")
    e = float(_finite("eps", eps))
    if e <= 0:
        raise SpecError(f"eps = {e}: must be > 0")
    m = Bm.shape[1]
    As = Am + 0.5 * a * np.eye(n)
    try:
        P = scipy.linalg.solve_continuous_are(As, Bm, e * np.eye(n), 0.5 * np.eye(m))
    except (np.linalg.LinAlgError, ValueError) as exc:
        ev = np.linalg.eigvals(As)
        raise AlphaDecayError(
            f"alpha = {a}: the alpha-controller (12.6) has no stabilising solution "
            f"({exc}); eigenvalues of A + alpha/2 I: {np.round(ev, 4)} - a mode with "
            "real part >= 0 that b cannot move makes V' = -alpha V impossible"
        ) from None
    P = 0.5 * (P + P.T)
    if not np.all(np.isfinite(P)):
        raise AlphaDecayError(
            f"alpha = {a}: the Riccati solution P_alpha is not finite"
        )
    lam = np.linalg.eigvalsh(P)
    if lam[0] <= 0:
        raise AlphaDecayError(
            f"alpha = {a}: P_alpha is not positive definite (smallest eigenvalue "
            f"{lam[0]:.3g}); raise eps (= {e})"
        )
    F = -Bm.T @ P
    Ac = Am + Bm @ F
    L = np.linalg.cholesky(P)
    Li = np.linalg.inv(L)
    S = Li @ (Ac.T @ P + P @ Ac) @ Li.T  # V'/V spectrum in coordinates with V = |y|^2
    rate = float(np.max(np.linalg.eigvalsh(0.5 * (S + S.T))))
    if not rate <= -a * (1.0 - 1e-7):
        raise AlphaDecayError(
            f"alpha = {a}: the closed loop reaches only V' <= {rate:.6g} V "
            "(numerically ill-posed Riccati solution)"
        )
    return (F[0] if single else F), P


def alpha_error_input(f: Array, e: Array) -> Array:
    """u_e of the alpha-controller under the project's convention (G-1).

    u_e = -f^T e for e = x_T - x and u = u_T + u_e (the thesis's u_e = f^T e
    uses u_e = u_T - u, (9.2)).

    Parameters
    ----------
    f : (n,) or (m, n) float
        From ``alpha_controller``.
    e : (n,) or (K, n) float
        Tracking errors.

    Returns
    -------
    (,) / (m,) / (K,) / (K, m) float
    """
    fm = np.asarray(f, dtype=float)
    em = np.asarray(e, dtype=float)
    return -(em @ fm.T) if fm.ndim == 2 else -(em @ fm)


# -- Example 10.2.1 -------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Example1021:
    """The three ellipses of Ex. 10.2.1 (Fig. 10.2), E(P, eta) = {e : e^T P e <= eta}.

    ``fix``: static allocation, u_e,max = (1 - rho) u_max = 1.75 in the LMIs;
    ``max``: u_e,max = u_max = 7; ``min``: P_max at the level (A.16) with
    u_T = rho u_max, eta_min = (1 - rho)^2 eta_max = 0.0625 eta_max.
    ``verdicts`` are the project's verification of the two LMI designs.
    """

    P_fix: Array
    eta_fix: float
    P_max: Array
    eta_max: float
    P_min: Array
    eta_min: float
    u_e_fix: float
    u_max: float
    rho: float
    alpha_u: float
    verdicts: tuple[str, str]

    def pairs(self) -> tuple[tuple[Array, float], ...]:
        """((P_fix, eta_fix), (P_max, eta_max), (P_min, eta_min))."""
        return (
            (self.P_fix, self.eta_fix),
            (self.P_max, self.eta_max),
            (self.P_min, self.eta_min),
        )


def example_10_2_1(
    alpha_u: float = 1.0,
    rho: float = 0.75,
    u_max: float = 7.0,
    *,
    samples: int = 20_000,
    mc_runs: int = 100,
) -> Example1021:
    """Ex. 10.2.1 (continues Ex. 2.2.3/3.2.1): P_fix, P_max and P_min.

    Error dynamics (10.13) = the plant of Ex. 2.2.3 with theta1 = e1^2 + 1, UoD
    |e1| <= 1.6, the PDC gains (2.47) fixed, decay alpha_u, and, as Ex. 3.2.1,
    an over-saturating DA with the UoD as an LMI (3.8), solved by the project's
    DA synthesis (``tsstudio.synthesis.pipeline.synthesize``) twice: with
    u_e,max = (1 - rho) u_max (static allocation (2.50)) and with u_max.
    P_min = P_max with eta = eta_max ((u_max - rho u_max)/u_max)^2 (A.16).
    The PDC gains are blended by theta1(e1) and the DA keeps the UoD box, so the
    homogeneity argument of ``eta_closed_form`` does not cover P_min: it is the
    thesis's construction, shown, not verified as a DA.

    Parameters
    ----------
    alpha_u : float
        Required decay rate (thesis 1.0).
    rho : float
        Feedforward share (thesis 0.75).
    u_max : float
        Input limit (thesis 7).
    samples, mc_runs : int
        Passed to the verification.

    Returns
    -------
    Example1021
    """
    from tsstudio.plants.textbook import PDC_GAINS_2_47
    from tsstudio.synthesis.design import DesignSpec
    from tsstudio.synthesis.pipeline import synthesize

    um = float(_limit("u_max", u_max)[0])
    a = float(_finite("alpha_u", alpha_u))
    if a < 0:
        raise SpecError(f"alpha_u = {a}: must be >= 0")
    u_fix = float(static_allocation(um, rho))

    def design(limit: float) -> tuple[Array, float, str]:
        spec = DesignSpec(
            plant="textbook/ex-2.2.3",
            uod={"x1": 1.6},
            u_max=np.array([limit]),
            uod_in_lmi=True,
            alpha=a,
            gains=PDC_GAINS_2_47,
            saturation="over",
            samples=samples,
            mc_runs=mc_runs,
        )
        d = synthesize(spec)
        return np.asarray(d.P, dtype=float), float(d.eta), str(d.verification.verdict)

    P_fix, eta_fix, v_fix = design(u_fix)
    P_max, eta_max, v_max = design(um)
    eta_u, _, _, _ = eta_closed_form(
        np.array([[rho * um]]), np.zeros((1, 1)), np.array([um]), eta_max, field="u_T"
    )
    return Example1021(
        P_fix=P_fix,
        eta_fix=eta_fix,
        P_max=P_max,
        eta_max=eta_max,
        P_min=P_max.copy(),
        eta_min=float(eta_u[0]),
        u_e_fix=u_fix,
        u_max=um,
        rho=float(rho),
        alpha_u=a,
        verdicts=(v_fix, v_max),
    )
