"""The LISA-GINA framework (Ch. 11, Framework 11.2.1): the run-time loop.

A generic fixed-step RK4 simulator of a plant tracking a sampled trajectory
(t, x_T(t), u_T(t)) under the error controller u = u_T + sigma_t(u_e),
u_e = F (e - e_t*), e = x_T - x (architecture.md §3: u = u_T + u_e; G-1 of
methods-tracking §6.4). At each step (methods-tracking §3.4, run-time loop):

* the error share of every limit at time t: LISA's time-varying limits
  (10.4) symmetric or (10.1) asymmetric (``tsstudio.tracking.lisa.error_limits``),
  or the static allocation (2.50)/(2.51) (1 - rho) limit for comparison;
* the level eta0(t) of the error DA E(P, eta0(t)): the closed form
  (A.16)/(10.15) of ``tsstudio.tracking.lisa.eta_closed_form`` (LISA), or the
  constant level eta0 (1 - rho)^2 of the static allocation;
* GINA in the error domain (Alg. 6.3.1, ``tsstudio.setpoint.optimal.OptimalGovernor``
  on the error state): the reference error equilibrium e_r* in span(N) by (6.13),
  the temporary error set point e_t* = (1 - c) e_r* towards e_d* = 0, c the
  largest value with V(c) = (e - e_t*)^T P (e - e_t*) <= eta0(t); the displayed
  set point is x_T - e_t* (12.4);
* the saturations of ``tsstudio.sim.loop.saturate`` (2.21) on the error share,
  and with an actuator (3.10) the rate share (3.9) as well.

The level law scales a DA of one *linear* gain exactly: a saturated linear
loop is homogeneous (e -> s e maps the loop with limits u_max to the one with
limits s u_max), so E(P, s^2 eta0) is a DA, avoiding or over-saturating, for
the limits scaled by s = min_i (share_i / limit_i); (A.16)/(10.15) is that s^2.

``fixed_gain_da`` estimates (P, eta0) of a fixed gain with
the project's pipeline on the error model (``tsstudio.tracking.error.design_error``
with the gain fixed, so the DA comes with a verdict), avoiding saturation (2.41) or
over-saturating (3.24) with Remark 3.2.2, decay alpha (V' <= -alpha V).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError

__all__ = [
    "BALLBOT_E0",
    "Actuator",
    "ErrorDA",
    "TrackingTrace",
    "fixed_gain_da",
    "invariant_level",
    "lisa_level",
    "settling_time",
    "PENDULUM_Q",
    "PENDULUM_R",
    "TABLE_12_3",
    "THESIS_ALPHA_L",
    "THESIS_C_ONE_TIME",
    "TrackingScenario",
    "Controller",
    "ballbot_scenario",
    "run_switched",
    "pendulum_scenario",
    "simulate_tracking",
    "vtol_scenario",
]

Allocation = Literal["lisa", "lisa-asymmetric", "static"]
ALLOCATIONS: tuple[str, ...] = ("lisa", "lisa-asymmetric", "static")
"""``lisa``: (10.4) symmetric; ``lisa-asymmetric``: (10.1) (Thm 10.3.1, only
with an over-saturating DA); ``static``: (2.50)/(2.51), (1 - rho) limit."""



def _or_none(v: float) -> float | None:
    """A JSON number, or null for "never" (NaN / inf)."""
    return float(v) if np.isfinite(v) else None

@dataclass(frozen=True, slots=True)
class Actuator:
    """The actuator (3.10) u' = tau (v - u) with the rate limit |u'| <= udot_max (3.9).

    Its states are the last m entries of the plant state; the command is v.

    Attributes
    ----------
    tau : (m,) float
        Inverse time constants [1/s].
    udot_max : (m,) float
        Rate limits of u.
    """

    tau: Array
    udot_max: Array

    def __post_init__(self) -> None:
        for name in ("tau", "udot_max"):
            val = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if not np.all(np.isfinite(val)) or np.any(val <= 0):
                raise SpecError(
                    f"actuator.{name}: got {val.tolist()}, need finite values > 0"
                )
            object.__setattr__(self, name, val)


@dataclass(frozen=True)
class ErrorDA:
    """A DA E(P, eta0) of the error loop of one linear gain (u_e = F e), with the
    verdict of the project's pipeline on the error model.

    Attributes
    ----------
    P : (n, n) float
        In the run's coordinates e = x_T - x (with an actuator: [e; u_T - u]).
    eta0 : float
        The level at the full limits (u_max, udot_max).
    F : (m, n) float
        The gain, u_e = F e with u = u_T + u_e and e = x_T - x.
    alpha : float
        The decay rate of the LMIs, V' <= -alpha V.
    saturation : str
        ``"avoid"`` (2.41) or ``"over"`` (3.24), Remark 3.2.2.
    verdict : str
        certified / sample-backed / refuted (architecture.md §6a) on the error
        model, from ``tracking.error.design_error``.
    reasons : tuple of str
        The verdict's reasons and what the error model covers.
    kind : str
        The error model's kind: "lti", "lo-time" (exact at its samples only) or
        "se-nl" (exact along the trajectory's bounds).
    between_margin : float or None
        An LO model's smallest spare decay rate on the true A(t), B(t) between
        its samples (``tracking.error.between_margin``), None when not checked.
    """

    P: Array
    eta0: float
    F: Array
    alpha: float
    saturation: str
    verdict: str = ""
    reasons: tuple[str, ...] = ()
    kind: str = "lti"
    between_margin: float | None = None

    @property
    def plant_verdict(self) -> str:
        """The verdict for the plant the error model stands for (§6a: certified
        needs the DA where the model is exact). An LTI or SE-NL model keeps the
        model's verdict. An LO model is exact at its samples only: at best
        sample-backed (the decay claim checked between the samples), refuted
        when that check fails (negative ``between_margin``), unverified when it
        was not made."""
        if self.kind in ("lti", "se-nl") or self.verdict == "refuted":
            return self.verdict
        if self.between_margin is None:
            return "unverified"
        return "refuted" if self.between_margin < 0 else "sample-backed"


def fixed_gain_da(
    model: object,
    F: Array,
    u_max: Array,
    alpha: float,
    saturation: str = "avoid",
    udot_max: Array | None = None,
    A_of_t: Callable[[float], Array] | None = None,
    B_of_t: Callable[[float], Array] | None = None,
) -> ErrorDA:
    """The largest DA (max log det) of a fixed linear error gain, with its verdict.

    The DA is the project's pipeline on the error model
    (``tsstudio.tracking.error.design_error`` with ``gains`` fixed: the LMIs
    (2.41) or (3.24) with Remark 3.2.2, decay alpha, then the verification), so
    an error-domain design has one home and a verdict like every Design.

    Parameters
    ----------
    model : tsstudio.tracking.error.ErrorModel
        The error dynamics (LTI, LO over time or SE-NL); with an actuator
        (``model.tau``) the run's state is [e; u_T - u] (the thesis's, (12.20)),
        the model's [e; u - u_T], converted here.
    F : (m, n) or (m, n + m) float
        u_e = F e (v_e with an actuator), the run's convention.
    u_max : (m,) float
        The amplitude limits the DA keeps (the command's, with an actuator).
    alpha : float
        Decay rate, > 0.
    saturation : "avoid" or "over"
    udot_max : (m,) float or None
        Rate limits (required with an actuator).
    A_of_t, B_of_t : callables t -> (n, n), (n, m), or None
        An LO model's true Jacobians along the trajectory: the decay claim is
        then checked between the samples (``ErrorDA.between_margin``).

    Raises
    ------
    SpecError
        On bad shapes or values. InfeasibleError / NumericallyHardError from
        the LMI cascade (e.g. the gain cannot reach alpha).
    """
    from tsstudio.tracking.error import design_error

    n_hat, m = int(model.n_hat), int(model.m)  # type: ignore[attr-defined]
    F = np.atleast_2d(np.asarray(F, dtype=float))
    if F.shape != (m, n_hat):
        raise SpecError(f"F: shape {F.shape}, need ({m}, {n_hat}) for the error states")
    if not np.isfinite(alpha) or alpha <= 0:
        raise SpecError(f"alpha: got {alpha!r}, need a finite decay rate > 0")
    if saturation not in ("avoid", "over"):
        raise SpecError(f"saturation: got {saturation!r}, use 'avoid' or 'over'")
    D = np.ones(n_hat)
    D[model.n :] = -1.0  # type: ignore[attr-defined]  # [u_T - u] <-> [u - u_T]
    gains = np.repeat((F * D[None, :])[None], model.r, axis=0)  # type: ignore[attr-defined]
    ed = design_error(
        model,  # type: ignore[arg-type]
        u_max,
        udot_max,
        float(alpha),
        gains=gains,
        saturation=saturation,
        A_of_t=A_of_t,
        B_of_t=B_of_t,
    )
    return _error_da(model, ed, F, D, float(alpha), saturation)


def _error_da(
    model: object, ed: object, F: Array, D: Array, alpha: float, saturation: str
) -> ErrorDA:
    """An ErrorDA in the run's coordinates from ``design_error``'s result."""
    d = ed.design  # type: ignore[attr-defined]
    P = D[:, None] * np.asarray(d.P, dtype=float) * D[None, :]
    return ErrorDA(
        P=0.5 * (P + P.T),
        eta0=float(d.eta),
        F=F,
        alpha=alpha,
        saturation=saturation,
        verdict=ed.verdict,  # type: ignore[attr-defined]
        reasons=ed.reasons(),  # type: ignore[attr-defined]
        kind=str(model.kind),  # type: ignore[attr-defined]
        between_margin=ed.between_margin,  # type: ignore[attr-defined]
    )


def invariant_level(t: Array, eta: Array, alpha: float) -> Array:
    """The largest level below eta(t) that V' <= -alpha V keeps invariant.

    eta_inv(t) = min over s >= t of eta(s) e^(alpha (s - t)): it never shrinks
    faster than alpha, so V(t) <= eta_inv(t) implies V(s) <= eta_inv(t)
    e^(-alpha (s - t)) <= eta_inv(s) <= eta(s) for all s >= t, and the breathing
    E(P, eta_inv(t)) is a DA while every E(P, eta(t)) is one (Thm 11.2.1's
    argument, App. A.4). When the LISA condition alpha >= max alpha(t) holds
    (Thm 10.4.1), eta(s) >= eta(t) e^(-alpha (s - t)) and eta_inv = eta; when it
    fails (alpha < alpha_L) eta_inv is what GINA may use instead. Exact on the
    samples (backward recursion eta_inv(t_k) = min(eta(t_k), eta_inv(t_k+1)
    e^(alpha dt_k))); between samples eta is interpolated linearly.
    """
    t = np.asarray(t, dtype=float)
    eta = np.asarray(eta, dtype=float)
    if t.ndim != 1 or eta.shape != t.shape or np.any(np.diff(t) < 0):
        raise SpecError("t, eta: need one non-decreasing time grid and one level each")
    if not (np.isfinite(alpha) and alpha > 0):
        raise SpecError(f"alpha: got {alpha!r}, need a decay rate > 0")
    out = eta.copy()
    grow = np.exp(float(alpha) * np.diff(t))
    for k in range(t.size - 2, -1, -1):
        out[k] = min(out[k], out[k + 1] * grow[k])
    return out


def lisa_level(
    t: Array,
    eta0: float,
    u_T: Array,
    u_dot_T: Array,
    u_max: Array,
    rate_T: Array | None = None,
    rate_dot_T: Array | None = None,
    udot_max: Array | None = None,
) -> tuple[Array, Array, float]:
    """eta0(t) and alpha_L along a trajectory, by ``tsstudio.tracking.lisa.alpha_lisa``.

    The amplitude law (A.16) on the command u_T (v_T with an actuator) and,
    with an actuator, the rate law (10.15) on the actuator's rate
    u_dot_T = tau (v_T - u_T), which is a different signal from the command's
    derivative: ``alpha_lisa`` is called once per signal and the results are
    aggregated as (A.18): eta0(t) = min, alpha(t) of the minimiser,
    alpha_L = max of the two (Thm 10.4.1, (10.35)).

    Parameters
    ----------
    t : (K,) float
        Strictly increasing.
    eta0 : float
        The DA's level at the full limits.
    u_T, u_dot_T : (K, m) float
        The command feedforward and its derivative.
    u_max : (m,) float
    rate_T, rate_dot_T : (K, m) float or None
        The actuator rate feedforward and its derivative.
    udot_max : (m,) float or None

    Returns
    -------
    eta : (K,) float
    alpha_t : (K,) float
    alpha_L : float
    """
    from tsstudio.tracking.lisa import alpha_lisa

    amp = alpha_lisa(t, u_T=u_T, u_dot_T=u_dot_T, u_max=u_max, eta0=eta0)
    eta = np.asarray(amp.eta_t, dtype=float)
    alpha_t = np.asarray(amp.alpha_t, dtype=float)
    alpha_L = float(amp.alpha_L)
    if rate_T is not None and udot_max is not None:
        rate = alpha_lisa(
            t, u_T=rate_T, u_dot_T=rate_dot_T, u_max=udot_max, eta0=eta0
        )  # the rate signal with its own limit: (10.15) is (A.16) on u_dot_T
        eta_r = np.asarray(rate.eta_t, dtype=float)
        use = eta_r < eta
        eta = np.where(use, eta_r, eta)
        alpha_t = np.where(use, np.asarray(rate.alpha_t, dtype=float), alpha_t)
        alpha_L = max(alpha_L, float(rate.alpha_L))
    return eta, alpha_t, alpha_L


@dataclass(frozen=True)
class TrackingTrace:
    """A frozen tracking run (Framework 11.2.1), recorded every ``record_every`` steps.

    Arrays are (k, n) states or (k, m) inputs over the k recorded times.
    Input quantities are the commands (v for a plant with an actuator).

    Attributes
    ----------
    t : (k,)
    x, x_T, e : plant state, reference, error e = x_T - x
    e_t : temporary error set point e_t* (GINA), zero without it
    x_set : displayed set point x_T - e_t* (12.4)
    u : applied command u_T + sigma_t(u_e)
    u_T : feedforward
    u_e_demand : unsaturated demand F (e - e_t*)
    u_e : saturated error share
    lo, hi : the error-share limits at t
    rate_demand, rate : (k, m) or None: the error share of the actuator rate
        tau (sigma(u_e) - (u - u_T)) before and after its saturation
    c, eta, V : GINA's c (1 without GINA), eta0(t), V = (e - e_t)^T P (e - e_t)
    inside : (k,) bool, V <= eta0(t): the error lies in the DA around e_t*
    alpha_L : the computed LISA condition (nan when not given)
    events : (time, text)
    peaks : max |.| over EVERY integration step: u_e_demand, u_e, u_e_clip
        (|demand - share|: 0 when the error share was never exceeded), rate_demand,
        rate, u (applied command), u_state (actuator state), udot (actuator rate)
    failure : why the run stopped early, "" if it reached t_end
    allocation, governor : what ran
    """

    t: Array
    x: Array
    x_T: Array
    e: Array
    e_t: Array
    x_set: Array
    u: Array
    u_T: Array
    u_e_demand: Array
    u_e: Array
    lo: Array
    hi: Array
    rate_demand: Array | None
    rate: Array | None
    c: Array
    eta: Array
    V: Array
    inside: Array
    alpha_L: float
    events: tuple[tuple[float, str], ...]
    peaks: dict[str, Array]
    failure: str
    allocation: str
    governor: bool
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    extras: dict[str, object] = field(default_factory=dict)
    certified: Array | None = None
    """(k,) bool: GINA's certificate (6.4) held at the sample (the error in a DA
    the governor can reach); None without the governor."""

    def c_one_time(self) -> float:
        """The first recorded time at which c = 1 (nan if never)."""
        hit = np.flatnonzero(self.c >= 1.0 - 1e-12)
        return float(self.t[hit[0]]) if hit.size else float("nan")

    def outside_da(self) -> tuple[float, float]:
        """The run's DA check: (the last recorded time at which the error lay
        outside E(P, eta(t)) around e_t*, nan if never; max V / eta).

        The guarantees (Thm 10.4.1, Thm 11.2.1) cover an error inside that set
        only. With GINA it stays inside by construction (Alg. 6.3.1 in the
        error domain); a start outside it without GINA is covered by nothing,
        whatever the run then does.
        """
        out = np.flatnonzero(~np.asarray(self.inside, dtype=bool))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.asarray(self.V, dtype=float) / np.asarray(self.eta, dtype=float)
        worst = float(np.nanmax(ratio)) if ratio.size else float("nan")
        return (float(self.t[out[-1]]) if out.size else float("nan")), worst

    def to_json(self) -> dict:
        """Plain lists for ``tsstudio simulate`` and the studio."""

        def lst(a: Array | None) -> list | None:
            return None if a is None else np.asarray(a).tolist()

        return {
            "t": lst(self.t),
            "state_names": list(self.state_names),
            "input_names": list(self.input_names),
            "x": lst(self.x),
            "x_T": lst(self.x_T),
            "e": lst(self.e),
            "e_t": lst(self.e_t),
            "x_set": lst(self.x_set),
            "u": lst(self.u),
            "u_T": lst(self.u_T),
            "u_e_demand": lst(self.u_e_demand),
            "u_e": lst(self.u_e),
            "lo": lst(self.lo),
            "hi": lst(self.hi),
            "rate_demand": lst(self.rate_demand),
            "rate": lst(self.rate),
            "c": lst(self.c),
            "eta": lst(self.eta),
            "V": lst(self.V),
            "inside": lst(self.inside),
            "alpha_L": self.alpha_L,
            "c_one_time": _or_none(self.c_one_time()),
            "events": [[t, s] for t, s in self.events],
            "peaks": {k: lst(v) for k, v in self.peaks.items()},
            "failure": self.failure,
            "allocation": self.allocation,
            "governor": self.governor,
            "certified": lst(self.certified),
        }


def settling_time(t: Array, e: Array, tol: float) -> float:
    """The first time after which |e(t)| <= tol for good (nan if it never settles).

    Parameters
    ----------
    t : (k,) float
    e : (k,) float
    tol : float
    """
    out = np.flatnonzero(np.abs(np.asarray(e)) > tol)
    if out.size == 0:
        return float(t[0])
    if out[-1] == len(t) - 1:
        return float("nan")
    return float(t[out[-1] + 1])


def _check(name: str, a: Array, shape: tuple[int, ...]) -> Array:
    a = np.asarray(a, dtype=float)
    if a.shape != shape:
        raise SpecError(f"{name}: shape {a.shape}, need {shape}")
    if not np.all(np.isfinite(a)):
        raise SpecError(f"{name}: has non-finite entries; need finite numbers")
    return a


def _interp(t: float, ts: Array, Y: Array) -> Array:
    """Y (K, d) linearly interpolated at t, held at both ends."""
    if t <= ts[0]:
        return Y[0]
    if t >= ts[-1]:
        return Y[-1]
    k = int(np.searchsorted(ts, t, side="right")) - 1
    w = (t - ts[k]) / (ts[k + 1] - ts[k])
    return (1.0 - w) * Y[k] + w * Y[k + 1]


def simulate_tracking(  # noqa: PLR0913, PLR0915
    t_ref: Array,
    x_ref: Array,
    u_ref: Array,
    vector_field: Callable[[Array, Array], Array],
    F: Array,
    u_max: Array,
    e0: Array,
    t_end: float,
    dt: float,
    allocation: str = "lisa",
    rho: float | None = None,
    P: Array | None = None,
    eta: Array | float | None = None,
    N: Array | None = None,
    governor: bool = True,
    actuator: Actuator | None = None,
    rho_rate: float | None = None,
    alpha_L: float = float("nan"),
    record_every: int = 10,
    blowup: float = 1e6,
    state_names: tuple[str, ...] = (),
    input_names: tuple[str, ...] = (),
    gain_times: Array | None = None,
    state_bounds: Array | None = None,
    t_start: float | None = None,
    stop_when: Callable[[float, Array], str] | None = None,
    over_saturating: bool = False,
) -> TrackingTrace:
    """Run the LISA-GINA loop of Framework 11.2.1 (methods-tracking §3.4).

    The plant x' = f(x, v) is driven by v = u_T + sigma_t(u_e) with
    u_e = F (e - e_t*), e = x_T - x. With an actuator (its states the last m
    entries of x) the actuator rate error share tau (sigma_t(u_e) - (u - u_T))
    is saturated to its share of the rate limit too, and f receives the command
    that produces the limited rate.

    Parameters
    ----------
    t_ref : (K,) float
        Increasing sample times of the trajectory; held after the last one.
    x_ref : (K, n) float
        x_T(t) (with the actuator states u_T when ``actuator`` is given).
    u_ref : (K, m) float
        The feedforward command u_T(t) (v_T with an actuator).
    vector_field : callable (x (n,), v (m,)) -> (n,)
        The plant (with its actuator states, e.g. ``plants.vtol.augmented_field``).
    F : (m, n) float, or (r, m, n) with ``gain_times``
        Error gain, u_e = F e; or the gains F_i of an error model that is LO
        over time (Thm 9.2.1), blended by triangular memberships in t (Def.
        2.1.2): F(t) = sum_i h_i(t) F_i, the PDC controller of premise z = t.
    u_max : (m,) float
        Amplitude limits of the command.
    e0 : (n,) float
        Initial error x_T(t0) - x(t0).
    t_end, dt : float
        Horizon and RK4 step [s].
    allocation : "lisa", "lisa-asymmetric" or "static"
        The error-share limits: (10.4), (10.1), or (1 - rho) u_max (2.50)/(2.51).
    rho : float or None
        The static share, needed for ``static``.
    P : (n, n) float or None
        The error DA's P; needed for GINA and for V.
    eta : (K,) float, float or None
        eta0(t) on t_ref (LISA, e.g. :func:`lisa_level`) or a constant level.
    N : (n, l) float or None
        Basis of the reference error equilibria (e.g. the cart-position error).
    governor : bool
        GINA in the error domain (Alg. 6.3.1); False: "no governor".
    actuator : Actuator or None
    rho_rate : float or None
        Static share of the rate limit (``static`` with an actuator); defaults to rho.
    alpha_L : float
        The computed LISA condition, stored with the trace.
    record_every : int
        Record every this many steps (and the last).
    blowup : float
        The run stops ("diverged") when max |e| exceeds this.
    state_names, input_names : tuple of str
    gain_times : (r,) float or None
        The sample times t_i of the gains F_i (increasing); F(t) is held
        outside [t_1, t_r].
    state_bounds : (n,) float or None
        |x_i| beyond which the plant has failed (the VTOL rolled over, the
        Ballbot fell; inf: no bound): the run stops there with ``failure``.
    t_start : float or None
        Start time (default t_ref[0]); the error e0 is at that time.
    over_saturating : bool
        The DA over-saturates (3.24) (``ErrorDA.saturation == "over"``): only
        then may ``"lisa-asymmetric"`` use (10.1) (Thm 10.3.1).
    stop_when : callable (t, e) -> str, or None
        Checked at every step; a non-empty reason ends the run there (the last
        sample is recorded, ``failure`` stays empty): the switching condition of
        a switched run (``run_switched``).

    Returns
    -------
    TrackingTrace

    Raises
    ------
    SpecError
        On bad shapes, values or a missing P / eta / N for GINA.
    """
    from tsstudio.sim.loop import saturate  # (2.21); the sim package is heavy

    t_ref = np.asarray(t_ref, dtype=float)
    K = t_ref.shape[0]
    if t_ref.ndim != 1 or K < 2 or np.any(np.diff(t_ref) <= 0):
        raise SpecError("t_ref: need an increasing (K,) time grid with K >= 2")
    x_ref = np.asarray(x_ref, dtype=float)
    if x_ref.ndim != 2 or x_ref.shape[0] != K:
        raise SpecError(f"x_ref: shape {x_ref.shape}, need ({K}, n)")
    n = x_ref.shape[1]
    u_ref = np.asarray(u_ref, dtype=float)
    if u_ref.ndim != 2 or u_ref.shape[0] != K:
        raise SpecError(f"u_ref: shape {u_ref.shape}, need ({K}, m)")
    m = u_ref.shape[1]
    F = np.asarray(F, dtype=float)
    if gain_times is None:
        F = _check("F", np.atleast_2d(F), (m, n))
        F_of: Callable[[float], Array] = lambda _t: F  # noqa: E731
    else:
        tg = np.asarray(gain_times, dtype=float)
        if tg.ndim != 1 or tg.size < 2 or np.any(np.diff(tg) <= 0):
            raise SpecError("gain_times: need an increasing (r,) grid with r >= 2")
        F = _check("F", F, (tg.size, m, n))
        Fflat = F.reshape(tg.size, -1)

        def F_of(t: float) -> Array:  # triangular memberships in t (Def. 2.1.2)
            return _interp(t, tg, Fflat).reshape(m, n)

    u_max = _check("u_max", np.atleast_1d(u_max), (m,))
    if np.any(u_max <= 0):
        raise SpecError(f"u_max: got {u_max.tolist()}, need values > 0")
    e0 = _check("e0", np.atleast_1d(e0), (n,))
    if not np.isfinite(t_end) or t_end <= t_ref[0]:
        raise SpecError(f"t_end: got {t_end!r}, need a time after t_ref[0]")
    if not np.isfinite(dt) or dt <= 0:
        raise SpecError(f"dt: got {dt!r}, need a step > 0 s")
    if allocation not in ALLOCATIONS:
        raise SpecError(
            f"allocation: got {allocation!r}, use one of {', '.join(ALLOCATIONS)}"
        )
    if allocation == "static" and (rho is None or not 0.0 <= rho < 1.0):
        raise SpecError(f"rho: got {rho!r}, need 0 <= rho < 1 for 'static'")
    if governor and (P is None or eta is None or N is None):
        raise SpecError("governor: GINA needs P, eta and N (the error equilibria)")
    if P is not None:
        P = _check("P", P, (n, n))
    if eta is None:
        eta_ref = np.full(K, np.nan)
    elif np.ndim(eta) == 0:
        eta_ref = np.full(K, float(eta))
    else:
        eta_ref = _check("eta", eta, (K,))
    if governor and np.any(eta_ref <= 0):
        raise SpecError("eta: need levels > 0 along the trajectory")
    bounds = None
    if state_bounds is not None:
        bounds = np.atleast_1d(np.asarray(state_bounds, dtype=float))
        if bounds.shape != (n,):
            raise SpecError(f"state_bounds: shape {bounds.shape}, need ({n},)")
        if np.any(~(bounds > 0)):
            raise SpecError("state_bounds: need values > 0 (inf: no bound)")
    act_sl = slice(n - m, n)
    tau = udot_max = None
    if actuator is not None:
        tau, udot_max = actuator.tau, actuator.udot_max
        if tau.shape != (m,) or udot_max.shape != (m,):
            raise SpecError(f"actuator: need tau and udot_max of length {m}")

    def bands(limit: Array, signal: Array, share: float | None, kind: str):  # noqa: ANN202
        """Error-share band on the trajectory grid: (10.4)/(10.1), or the static
        share (1 - rho) limit (2.50)/(2.51)."""
        if allocation == "static":
            lo = np.broadcast_to(-(1.0 - float(share)) * limit, (K, m))  # type: ignore[arg-type]
            return lo, -lo
        from tsstudio.tracking.lisa import error_limits

        lo, hi = error_limits(
            limit,
            signal,
            symmetric=allocation == "lisa",
            over_saturating=over_saturating,
            kind=kind,
        )
        return (
            np.broadcast_to(np.asarray(lo, dtype=float), (K, m)),
            np.broadcast_to(np.asarray(hi, dtype=float), (K, m)),
        )

    lo_ref, hi_ref = bands(u_max, u_ref, rho, "input")
    rate_T_ref = None
    if actuator is not None:
        rate_T_ref = tau * (u_ref - x_ref[:, act_sl])  # u_T' = tau (v_T - u_T)
        rr = rho if rho_rate is None else rho_rate
        rlo_ref, rhi_ref = bands(udot_max, rate_T_ref, rr, "rate")
        table = np.concatenate(
            [x_ref, u_ref, lo_ref, hi_ref, rate_T_ref, rlo_ref, rhi_ref], axis=1
        )
    else:
        table = np.concatenate([x_ref, u_ref, lo_ref, hi_ref], axis=1)

    def at(t: float) -> tuple[Array, ...]:
        row = _interp(t, t_ref, table)
        xT, uT = row[:n], row[n : n + m]
        lo, hi = row[n + m : n + 2 * m], row[n + 2 * m : n + 3 * m]
        if actuator is None:
            return xT, uT, lo, hi, None, None, None
        k = n + 3 * m
        return (
            xT,
            uT,
            lo,
            hi,
            row[k : k + m],
            row[k + m : k + 2 * m],
            row[k + 2 * m : k + 3 * m],
        )

    def control(t: float, x: Array, e_t: Array) -> tuple[Array, ...]:
        xT, uT, lo, hi, rT, rlo, rhi = at(t)
        e = xT - x
        dem = F_of(t) @ (e - e_t)
        ue = np.clip(dem, lo, hi)  # sigma_t, (10.2); (2.21) when symmetric
        v = saturate(uT + ue, u_max)  # the physical limit (no-op within the share)
        if actuator is None:
            return v, v, e, dem, ue, lo, hi, None, None
        u = x[act_sl]
        rdem = tau * (v - u) - rT  # = tau (sigma(u_e) - (u - u_T))
        rate = np.clip(rdem, rlo, rhi)
        udot = saturate(rT + rate, udot_max)
        v_eff = u + udot / tau  # the command that gives the limited rate (3.10)
        return v_eff, v, e, dem, ue, lo, hi, rdem, rate

    gov = None
    if governor:
        # the set-point package is heavy to import: only when GINA runs
        from tsstudio.setpoint.equilibria import Equilibria
        from tsstudio.setpoint.optimal import OptimalGovernor

        l = np.atleast_2d(np.asarray(N, dtype=float))
        if l.shape[0] != n:
            raise SpecError(f"N: shape {l.shape}, need ({n}, l)")
        eq = Equilibria(N=l, U=np.zeros((m, l.shape[1])), n_plant=n)
        gov = OptimalGovernor(
            P=P, eta0=float(eta_ref[0]), equilibria=eq, x_d=np.zeros(n)
        )

    t0 = float(t_ref[0]) if t_start is None else float(t_start)
    if not (np.isfinite(t0) and t_ref[0] <= t0 < t_end):
        raise SpecError(
            f"t_start: got {t_start!r}, need a time in [{t_ref[0]:g}, t_end)"
        )
    x = _interp(t0, t_ref, x_ref) - e0
    steps = int(np.ceil((t_end - t0) / dt - 1e-9))
    rec: dict[str, list] = {
        k: []
        for k in (
            "t",
            "x",
            "x_T",
            "e",
            "e_t",
            "u",
            "u_T",
            "dem",
            "ue",
            "lo",
            "hi",
            "rdem",
            "rate",
            "c",
            "eta",
            "V",
            "cert",
        )
    }
    pk = {
        k: np.zeros(m)
        for k in ("u_e_demand", "u_e", "u_e_clip", "rate_demand", "rate", "u", "udot")
    }
    pk["u_state"] = np.zeros(m)
    events: list[tuple[float, str]] = []
    e_t = np.zeros(n)
    c = 1.0
    cert = True
    failure = ""
    c_one = False
    eta_of = lambda t: float(np.interp(t, t_ref, eta_ref))  # noqa: E731
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps + 1):
            t = t0 + k * dt
            xT = _interp(t, t_ref, x_ref)
            e = xT - x
            stop = stop_when(t, e) if stop_when is not None and k > 0 else ""
            lvl = eta_of(t)
            if gov is not None:
                gov.eta0 = lvl  # LISA: the level of the DA at time t
                st = gov.step(e)
                e_t, c = np.asarray(st.x_t, dtype=float), float(st.c)
                cert = bool(st.certified)
                if st.event:
                    events.append((t, st.event))
                if c >= 1.0 and not c_one:
                    c_one = True
                    events.append((t, "c = 1: GINA off"))
            v_eff, v, e, dem, ue, lo, hi, rdem, rate = control(t, x, e_t)
            pk["u_e_demand"] = np.fmax(pk["u_e_demand"], np.abs(dem))
            pk["u_e"] = np.fmax(pk["u_e"], np.abs(ue))
            pk["u_e_clip"] = np.fmax(pk["u_e_clip"], np.abs(dem - ue))
            pk["u"] = np.fmax(pk["u"], np.abs(v))
            if actuator is not None:
                pk["rate_demand"] = np.fmax(pk["rate_demand"], np.abs(rdem))
                pk["rate"] = np.fmax(pk["rate"], np.abs(rate))
                pk["u_state"] = np.fmax(pk["u_state"], np.abs(x[act_sl]))
                pk["udot"] = np.fmax(pk["udot"], np.abs(tau * (v_eff - x[act_sl])))
            if k % record_every == 0 or k == steps or stop:
                rec["t"].append(t)
                rec["x"].append(x.copy())
                rec["x_T"].append(xT)
                rec["e"].append(e)
                rec["e_t"].append(e_t.copy())
                rec["u"].append(v)
                rec["u_T"].append(_interp(t, t_ref, u_ref))
                rec["dem"].append(dem)
                rec["ue"].append(ue)
                rec["lo"].append(lo)
                rec["hi"].append(hi)
                rec["rdem"].append(rdem if rdem is not None else np.zeros(m))
                rec["rate"].append(rate if rate is not None else np.zeros(m))
                rec["c"].append(c)
                rec["eta"].append(lvl)
                rec["cert"].append(cert)
                d = e - e_t
                rec["V"].append(float(d @ P @ d) if P is not None else np.nan)
            if stop:
                events.append((t, stop))
                break
            if k == steps:
                break
            if not np.all(np.isfinite(x)) or np.max(np.abs(e)) > blowup:
                failure = f"diverged at t = {t:.3f} s (max |e| > {blowup:g})"
                events.append((t, failure))
                break
            if bounds is not None and np.any(np.abs(x) > bounds):
                i = int(np.argmax(np.abs(x) - bounds))
                name = state_names[i] if len(state_names) == n else f"x[{i}]"
                failure = (
                    f"failed at t = {t:.3f} s: |{name}| = {abs(x[i]):.4g} > "
                    f"{bounds[i]:.4g}"
                )
                events.append((t, failure))
                break

            def f(tt: float, xx: Array, et: Array = e_t) -> Array:
                return np.asarray(vector_field(xx, control(tt, xx, et)[0]), float)

            k1 = f(t, x)
            k2 = f(t + 0.5 * dt, x + 0.5 * dt * k1)
            k3 = f(t + 0.5 * dt, x + 0.5 * dt * k2)
            k4 = f(t + dt, x + dt * k3)
            x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    arr = {k: np.array(v_) for k, v_ in rec.items()}
    has_act = actuator is not None
    return TrackingTrace(
        t=arr["t"],
        x=arr["x"],
        x_T=arr["x_T"],
        e=arr["e"],
        e_t=arr["e_t"],
        x_set=arr["x_T"] - arr["e_t"],
        u=arr["u"],
        u_T=arr["u_T"],
        u_e_demand=arr["dem"],
        u_e=arr["ue"],
        lo=arr["lo"],
        hi=arr["hi"],
        rate_demand=arr["rdem"] if has_act else None,
        rate=arr["rate"] if has_act else None,
        c=arr["c"],
        eta=arr["eta"],
        V=arr["V"],
        inside=arr["V"] <= arr["eta"] * (1.0 + 1e-9),
        alpha_L=float(alpha_L),
        events=tuple(events),
        peaks={
            k: v_
            for k, v_ in pk.items()
            if has_act or "rate" not in k and k not in ("udot", "u_state")
        },
        failure=failure,
        allocation=allocation,
        governor=bool(governor),
        state_names=tuple(state_names),
        input_names=tuple(input_names),
        certified=arr["cert"].astype(bool) if governor else None,
    )


# -- the Ch. 12 scenarios ---------------------------------------------------------
PENDULUM_Q = np.diag([67680.0, 24770.0, 0.0, 0.0])
"""Q_LQR,2 of Table 7.1 (the angle-error oriented controller), used in Sec. 12.1."""
PENDULUM_R = 10.0
"""R_LQR of Table 7.1."""
TABLE_12_3 = {
    "u_e_demand": ("unsaturated amplitude", (30.0, 93.0)),
    "u_e": ("saturated amplitude", (25.0, 25.0)),
    "rate_demand": ("unsaturated rate", (152.0, 250.0)),
    "rate": ("saturated rate", (45.0, 45.0)),
}
"""Thesis-reported Table 12.3: maxima of |.| of the VTOL's error-compensation
inputs [v1, v2] from e0 = [-50, 0, -20, 0, ...], keyed by ``TrackingTrace.peaks``:
all four read as the error shares (the demand F e_hat and its amplitude /
rate share after LISA's saturation). Under (10.4) the saturated amplitude
share of v1 is at most 25 - |v_T1| (v_T1 is about g), so its 25 cannot be
reached on this reading; the thesis may have tabulated the total command."""
THESIS_C_ONE_TIME = {"vtol": 9.6}
"""Thesis-reported (Fig. 12.8): c reaches 1 at about 9.6 s [s]."""
THESIS_ALPHA_L = {"pendulum": 1.0, "vtol": 0.33}
"""alpha_L as the thesis prints it (Sec. 12.1, 12.3): shown beside the computed
value, never used (methods-tracking O21)."""


@dataclass(frozen=True)
class TrackingScenario:
    """A prepared Ch. 12 tracking case: trajectory, plant, gain, DA and LISA level.

    ``run`` simulates it with the chosen allocation and with or without GINA.

    Attributes
    ----------
    name : str
    t : (K,) trajectory samples; x_T : (K, n); u_T : (K, m) command feedforward
    vector_field : the plant x' = f(x, v)
    F : (m, n) error gain, u_e = F e
    u_max : (m,)
    da : ErrorDA at the full limits
    eta_t, alpha_t : (K,) LISA level eta0(t) and alpha(t)
    alpha_L : computed (Thm 10.4.1); alpha_L_thesis : printed value (display only)
    N : (n, l) reference error equilibria
    actuator : Actuator or None
    rho : the static share of the comparison
    e0 : (n,) default initial error
    t_end, dt : default horizon and step
    lisa_allocation : "lisa" or "lisa-asymmetric" (Thm 10.3.1 for an over-saturating DA)
    notes : what was decided while building it
    """

    name: str
    t: Array
    x_T: Array
    u_T: Array
    vector_field: Callable[[Array, Array], Array]
    F: Array
    u_max: Array
    da: ErrorDA
    eta_t: Array
    alpha_t: Array
    alpha_L: float
    alpha_L_thesis: float
    N: Array
    actuator: Actuator | None
    rho: float
    e0: Array
    t_end: float
    dt: float
    lisa_allocation: str = "lisa"
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    gain_times: Array | None = None
    """The sample times of the gains when ``F`` is (r, m, n) (LO over time)."""
    state_bounds: Array | None = None
    """(n,) |x_i| beyond which the plant has failed (inf: no bound)."""

    @property
    def error_names(self) -> tuple[str, ...]:
        """The error states e = x_T - x by name ("e_<state>"), in state order."""
        return tuple(n if n.startswith("e_") else f"e_{n}" for n in self.state_names)

    def check_e0(self, e0: Array) -> None:
        """SpecError naming ``e0['e_<state>']`` and its range when the start
        x = x_T(0) - e0 lies beyond a failure bound ``state_bounds`` (the VTOL
        rolled over, the rod fell): such a run fails at t = 0 and says nothing
        about the controller or GINA."""
        if self.state_bounds is None:
            return
        e0 = np.asarray(e0, dtype=float)
        x0 = self.x_T[0] - e0
        bounds = np.asarray(self.state_bounds, dtype=float)
        for i in np.flatnonzero(~(np.abs(x0) <= bounds)):
            b, xt = float(bounds[i]), float(self.x_T[0, i])
            raise SpecError(
                f"e0['{self.error_names[i]}'] = {e0[i]:g}: must lie in "
                f"[{xt - b:.4g}, {xt + b:.4g}] (the start x = x_T(0) - e0 within the "
                f"plant's bound |x| <= {b:.4g}, beyond which the run fails at once)"
            )

    @property
    def lisa_condition(self) -> bool:
        """Thm 11.2.1: the DA's decay is strictly above alpha_L."""
        return bool(self.da.alpha > self.alpha_L)

    @property
    def verdict(self) -> str:
        """The tracking design's verdict: the error DA's verdict on the plant
        (``ErrorDA.plant_verdict``), at most sample-backed when the LISA
        condition fails (the breathing DA E(P, eta0(t)) is then not proven;
        GINA runs on ``eta_gina`` instead, which is)."""
        v = self.da.plant_verdict
        if v == "certified" and not self.lisa_condition:
            return "sample-backed"
        return v

    @property
    def eta_gina(self) -> Array:
        """The level GINA and the DA use on the LISA limits:
        ``invariant_level(t, eta_t, da.alpha)``, equal to LISA's eta0(t) when the
        LISA condition alpha > alpha_L holds and the largest provably invariant
        level below it otherwise."""
        return invariant_level(self.t, self.eta_t, self.da.alpha)

    def controller(self, allocation: str = "lisa") -> Controller:
        """The scenario's controller with ``allocation`` "lisa" (LISA's limits,
        the level ``eta_gina``) or "static" (u_e,max = (1 - rho) u_max with the
        constant level eta0 (1 - rho)^2 of the same DA, by homogeneity)."""
        if allocation not in ("lisa", "static"):
            raise SpecError(f"allocation: got {allocation!r}, use 'lisa' or 'static'")
        if allocation == "static":
            level = self.da.eta0 * (1.0 - self.rho) ** 2
            return Controller(
                "static", self.F, self.da, level, "static", self.gain_times
            )
        return Controller(
            "LISA",
            self.F,
            self.da,
            self.eta_gina,
            self.lisa_allocation,
            self.gain_times,
        )

    def run(
        self,
        allocation: str = "lisa",
        governor: bool = True,
        e0: Array | None = None,
        t_end: float | None = None,
        dt: float | None = None,
        record_every: int = 10,
    ) -> TrackingTrace:
        """Simulate with ``controller(allocation)``; ``governor`` False is "no
        governor"."""
        return self.simulate(
            self.controller(allocation), governor, e0, t_end, dt, record_every
        )

    def simulate(
        self,
        ctl: Controller,
        governor: bool = True,
        e0: Array | None = None,
        t_end: float | None = None,
        dt: float | None = None,
        record_every: int = 10,
        t_start: float | None = None,
        stop_when: Callable[[float, Array], str] | None = None,
    ) -> TrackingTrace:
        """``simulate_tracking`` of this scenario's plant and trajectory with the
        controller ``ctl`` (its gain, DA, level and limits)."""
        return simulate_tracking(
            self.t,
            self.x_T,
            self.u_T,
            self.vector_field,
            ctl.F,
            self.u_max,
            self.e0 if e0 is None else e0,
            self.t_end if t_end is None else t_end,
            self.dt if dt is None else dt,
            allocation=ctl.allocation,
            rho=self.rho,
            P=ctl.da.P,
            eta=ctl.eta,
            N=self.N,
            governor=governor,
            actuator=self.actuator,
            alpha_L=self.alpha_L,
            record_every=record_every,
            state_names=self.state_names,
            input_names=self.input_names,
            gain_times=ctl.gain_times,
            state_bounds=self.state_bounds,
            over_saturating=ctl.da.saturation == "over",
            t_start=t_start,
            stop_when=stop_when,
        )


@dataclass(frozen=True)
class Controller:
    """One controller of a switched LISA-GINA run (Prop. 11.2.1, Cor. 11.3.1).

    Attributes
    ----------
    name : str
    F : (m, n) or (r, m, n) float
        Its error gain (time-blended with ``gain_times``).
    da : ErrorDA
        Its DA design (P, eta0, verdict).
    eta : (K,) float or float
        Its level on the scenario's time grid: LISA's eta0(t) or a static level.
    allocation : "lisa", "lisa-asymmetric" or "static"
        Its limits: switched together with the controller (Prop. 11.2.1).
    gain_times : (r,) float or None
    t_start : float or None
        Cor. 11.3.1: the start t_0,q of its time interval T_q.
    """

    name: str
    F: Array
    da: ErrorDA
    eta: Array | float
    allocation: str = "lisa"
    gain_times: Array | None = None
    t_start: float | None = None

    def level(self, t: float, t_ref: Array) -> float:
        """eta at time t."""
        if np.ndim(self.eta) == 0:
            return float(self.eta)
        return float(np.interp(t, t_ref, np.asarray(self.eta, dtype=float)))


def run_switched(
    sc: TrackingScenario,
    controllers: tuple[Controller, ...],
    rule: str = "once",
    governor: bool = True,
    e0: Array | None = None,
    t_end: float | None = None,
    dt: float | None = None,
    record_every: int = 10,
) -> TrackingTrace:
    """A switched LISA-GINA run: Prop. 11.2.1 (``rule="once"``) or Cor. 11.3.1
    (``rule="time"``), each controller with its own DA, level and limits.

    ``"once"`` (11.1): two controllers, a static allocation first and a LISA one;
    the run switches once, at the first time e(t) lies in E(P_2, eta_2(t)), and
    the limits switch with the controller. ``"time"`` (11.4): the controllers are
    active on consecutive time intervals [t_start_q, t_start_{q+1}) in the order
    given (the thesis numbers them backwards, q = y first; K-1); at each switch
    GINA starts again with the new DA and computes a new reference error
    equilibrium, so the error may jump (Fig. 11.2). Each piece is a
    ``simulate_tracking`` run from the previous one's last state.

    Returns
    -------
    TrackingTrace
        The pieces joined; ``extras["controller"]`` (k,) the active controller's
        index per sample, ``extras["switches"]`` the (time, name) switches,
        ``allocation`` "switched-once" or "switched-time".
    """
    if rule not in ("once", "time"):
        raise SpecError(f"rule: got {rule!r}, use 'once' (Prop. 11.2.1) or 'time'")
    ctrls = tuple(controllers)
    if rule == "once" and len(ctrls) != 2:
        raise SpecError(
            f"controllers: Prop. 11.2.1 switches once between two (static, LISA), "
            f"got {len(ctrls)}"
        )
    if rule == "time":
        starts = [c.t_start for c in ctrls]
        if len(ctrls) < 1 or any(s is None for s in starts):
            raise SpecError("controllers: rule 'time' needs a t_start for each")
        if np.any(np.diff(np.asarray(starts, dtype=float)) <= 0):
            raise SpecError(
                f"controllers: t_start must increase, got {list(map(float, starts))}"
            )
    t_final = sc.t_end if t_end is None else float(t_end)
    e = np.asarray(sc.e0 if e0 is None else e0, dtype=float)
    t_now = float(sc.t[0]) if rule == "once" else float(ctrls[0].t_start)  # type: ignore[arg-type]
    pieces: list[tuple[int, TrackingTrace]] = []
    switches: list[tuple[float, str]] = []
    for q, ctl in enumerate(ctrls):
        stop = None
        end = t_final
        if rule == "once" and q == 0:
            nxt = ctrls[1]
            Pn = np.asarray(nxt.da.P, dtype=float)

            def stop(
                t: float, err: Array, nxt: Controller = nxt, Pn: Array = Pn
            ) -> str:
                if float(err @ Pn @ err) <= nxt.level(t, sc.t):
                    return f"e in E(P, eta(t)) of {nxt.name}: switch (Prop. 11.2.1)"
                return ""

        if rule == "time" and q + 1 < len(ctrls):
            end = min(t_final, float(ctrls[q + 1].t_start))  # type: ignore[arg-type]
        if end <= t_now:
            continue
        tr = sc.simulate(
            ctl, governor, e, end, dt, record_every, t_start=t_now, stop_when=stop
        )
        pieces.append((q, tr))
        switches.append((t_now, ctl.name))
        if tr.failure:
            break
        t_now, e = float(tr.t[-1]), np.asarray(tr.e[-1], dtype=float)
        if (
            rule == "once"
            and q == 0
            and not (tr.events and "switch" in tr.events[-1][1])
        ):
            break  # never entered the LISA DA before t_end
        if t_now >= t_final - 1e-12:
            break
    return _join(pieces, switches, f"switched-{rule}", governor)


def _join(
    pieces: list[tuple[int, TrackingTrace]],
    switches: list[tuple[float, str]],
    allocation: str,
    governor: bool,
) -> TrackingTrace:
    """Concatenate the pieces of a switched run (each next piece's first sample
    repeats the previous one's last, and is dropped)."""
    first = pieces[0][1]
    arrays = {}
    names = [
        "t",
        "x",
        "x_T",
        "e",
        "e_t",
        "x_set",
        "u",
        "u_T",
        "u_e_demand",
        "u_e",
        "lo",
        "hi",
        "c",
        "eta",
        "V",
        "inside",
    ]
    has_rate = first.rate is not None
    if has_rate:
        names += ["rate_demand", "rate"]
    owner = []
    for j, (q, tr) in enumerate(pieces):
        sl = slice(0 if j == 0 else 1, None)
        owner.append(np.full(len(tr.t[sl]), q))
        for k in names:
            arrays.setdefault(k, []).append(np.asarray(getattr(tr, k))[sl])
    arr = {k: np.concatenate(v) for k, v in arrays.items()}
    peaks = {
        k: np.max(np.vstack([tr.peaks[k] for _, tr in pieces]), axis=0)
        for k in first.peaks
    }
    events = tuple(ev for _, tr in pieces for ev in tr.events)
    last = pieces[-1][1]
    return TrackingTrace(
        t=arr["t"],
        x=arr["x"],
        x_T=arr["x_T"],
        e=arr["e"],
        e_t=arr["e_t"],
        x_set=arr["x_set"],
        u=arr["u"],
        u_T=arr["u_T"],
        u_e_demand=arr["u_e_demand"],
        u_e=arr["u_e"],
        lo=arr["lo"],
        hi=arr["hi"],
        rate_demand=arr.get("rate_demand"),
        rate=arr.get("rate"),
        c=arr["c"],
        eta=arr["eta"],
        V=arr["V"],
        inside=arr["inside"],
        alpha_L=first.alpha_L,
        events=events,
        peaks=peaks,
        failure=last.failure,
        allocation=allocation,
        governor=governor,
        state_names=first.state_names,
        input_names=first.input_names,
        extras={"controller": np.concatenate(owner), "switches": tuple(switches)},
        certified=None
        if first.certified is None
        else np.concatenate(
            [
                np.asarray(tr.certified)[0 if j == 0 else 1 :]
                for j, (_, tr) in enumerate(pieces)
            ]
        ),
    )


def pendulum_scenario(
    alpha_factor: float = 2.0,
    e0_cart: float = 1.2,
    t_end: float = 24.0,
    dt: float = 1e-3,
) -> TrackingScenario:
    """Sec. 12.1: the linear pendulum (12.1) on ``pendulum/trajectory``, 12 V.

    The error LQR with Q_LQR,2 and R = 10 (Table 7.1) on (12.1); the DA of that
    fixed gain avoiding saturation (2.41) at 12 V with decay
    alpha = ``alpha_factor`` * alpha_L (strictly above alpha_L, Thm 11.2.1;
    the thesis does not print the pendulum's alpha: the VTOL's factor 2 is
    used); eta0(t) by (A.16); the reference error equilibria are cart-position
    errors, N = [0, 1, 0, 0]^T. The comparison is the static allocation
    (1 - 0.7) 12 V = 3.6 V.

    Parameters
    ----------
    alpha_factor : float
        alpha / alpha_L, > 1.
    e0_cart : float
        The initial cart-position error x_T - x [m] (1.2 m).
    t_end, dt : float
        Horizon and RK4 step [s].
    """
    import scipy.linalg

    from tsstudio.plants.pendulum import linearised
    from tsstudio.tracking.error import pendulum_error_model
    from tsstudio.tracking.plan import PENDULUM_TRAJECTORY, plan

    if not np.isfinite(alpha_factor) or alpha_factor <= 1.0:
        raise SpecError(f"alpha_factor: got {alpha_factor!r}, need > 1 (Thm 11.2.1)")
    p = plan(PENDULUM_TRAJECTORY)
    rho = 0.7
    A, b = linearised()
    S = scipy.linalg.solve_continuous_are(A, b, PENDULUM_Q, np.array([[PENDULUM_R]]))
    K = (b.T @ S) / PENDULUM_R  # u = -K x; u_e = K e for e = x_T - x
    return _linear_scenario(
        "pendulum/tracking",
        p,
        pendulum_error_model(),
        lambda _a_L: K,
        np.array([12.0]),
        lambda a_L: alpha_factor * a_L,
        np.array([[0.0], [1.0], [0.0], [0.0]]),
        rho,
        np.array([0.0, float(e0_cart), 0.0, 0.0]),
        float(t_end),
        float(dt),
        THESIS_ALPHA_L["pendulum"],
        np.array([np.pi / 2, np.inf, np.inf, np.inf]),  # the rod fell
        lambda _a_L, a, t, _K: (
            f"trajectory: {p.method}, {t[-1]:.3g} s, max |u_T| = "
            f"{float(np.max(np.abs(p.u))):.4g} V (rho u_max = {rho * 12:.3g} V)",
            f"alpha = {alpha_factor:g} alpha_L = {a:.4g} (the thesis prints no "
            "alpha for Sec. 12.1)",
        ),
    )


def _samples(p: object) -> tuple[Array, Array, Array, Array]:
    """(t, x_T, u_T, u_dot_T) of a ``tracking.plan.Plan`` on strictly increasing
    times (a piece's end sample repeats the next one's start: dropped)."""
    t, keep = np.unique(np.asarray(p.t, dtype=float), return_index=True)  # type: ignore[attr-defined]
    return (
        t,
        np.asarray(p.x, dtype=float).T[keep],  # type: ignore[attr-defined]
        np.asarray(p.u, dtype=float).T[keep],  # type: ignore[attr-defined]
        np.asarray(p.u_dot, dtype=float).T[keep],  # type: ignore[attr-defined]
    )


def _linear_scenario(
    name: str,
    p: object,
    model: object,
    gain_of: Callable[[float], Array],
    u_max: Array,
    alpha_of: Callable[[float], float],
    N: Array,
    rho: float,
    e0: Array,
    t_end: float,
    dt: float,
    alpha_L_thesis: float,
    state_bounds: Array,
    notes_of: Callable[[float, float, Array, Array], tuple[str, ...]],
) -> TrackingScenario:
    """A linear plant (the LTI error ``model``'s A, B_plant) tracking a planned
    trajectory ``p`` with a fixed gain u_e = K e, K = ``gain_of(alpha_L)``:
    alpha_L from (A.16) on u_T, the DA avoiding saturation at decay
    ``alpha_of(alpha_L)``, eta0(t) (A.16); ``notes_of(alpha_L, alpha, t, K)``."""
    t, x_T, u_T, u_dot = _samples(p)
    A = np.asarray(model.A, dtype=float)[0]  # type: ignore[attr-defined]
    B = np.asarray(model.B_plant, dtype=float)[0]  # type: ignore[attr-defined]
    _, _, alpha_L = lisa_level(t, 1.0, u_T, u_dot, u_max)
    K = np.atleast_2d(np.asarray(gain_of(alpha_L), dtype=float))
    alpha = float(alpha_of(alpha_L))
    da = fixed_gain_da(model, K, u_max, alpha, "avoid")
    eta_t, alpha_t, _ = lisa_level(t, da.eta0, u_T, u_dot, u_max)

    def field(x: Array, u: Array) -> Array:
        return A @ x + B @ u

    return TrackingScenario(
        name=name,
        t=t,
        x_T=x_T,
        u_T=u_T,
        vector_field=field,
        F=K,
        u_max=u_max,
        da=da,
        eta_t=eta_t,
        alpha_t=alpha_t,
        alpha_L=alpha_L,
        alpha_L_thesis=alpha_L_thesis,
        N=N,
        actuator=None,
        rho=rho,
        e0=np.asarray(e0, dtype=float),
        t_end=t_end,
        dt=dt,
        state_names=tuple(p.state_names),  # type: ignore[attr-defined]
        input_names=tuple(p.input_names),  # type: ignore[attr-defined]
        state_bounds=state_bounds,
        notes=notes_of(alpha_L, alpha, t, K),
    )


def vtol_scenario(
    alpha: float | None = None,
    e0: Array = (-50.0, 0.0, -20.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    t_end: float = 20.0,
    dt: float = 2e-3,
    r: int = 11,
    allocation: str = "lisa",
    gains: str = "printed",
) -> TrackingScenario:
    """Sec. 12.3: the VTOL (12.14) with its actuator on ``evasive_trajectory``.

    The printed gain (12.21) as v = v_T + F (x_hat_T - x_hat) (C12-4, O6), i.e.
    u_e = F e in the studio's u = u_T + u_e on e = x_hat_T - x_hat (the actuator
    error u_T - u last). The over-saturating DA (3.24), Remark 3.2.2, of that
    fixed gain on the r = 11 LO error model (``tracking.error.vtol_error_model``,
    (12.19)) augmented by the actuator (3.12), with the limits 25 / 45 of
    Table 12.2. The decay rate: 2 alpha_L (Sec. 12.3) when the fixed gain can
    reach it; otherwise (the eigenvalue bound of every vertex's unsaturated
    loop, the proof ``synthesis.solve.diagnose`` uses) 0.75 of that bound, said
    in ``notes``. eta0(t): (A.16) on v_T and (10.15) on the actuator rate.
    Limits: the symmetric (10.4) by default (Table 12.3's unsaturated rate
    [152, 250] is tau (25 - g, 25), the rate demand at t = 0 under (10.4) with
    v_T = [g, 0] and u_e = 0: a reconstruction, docs/decisions.md §11.g);
    ``allocation="lisa-asymmetric"`` gives (10.1) of Thm 10.3.1, allowed since
    the DA over-saturates. Reference error equilibria: position errors e_x, e_y.

    Parameters
    ----------
    alpha : float or None
        The decay rate; None: as above.
    e0 : (8,) float
        Initial error x_hat_T - x_hat (Sec. 12.3: [-50, 0, -20, 0, ...] or
        [-5, 0, -0.5, 0, ...]).
    t_end, dt : float
    r : int
        LO samples (Thm 9.2.1).
    allocation : "lisa" or "lisa-asymmetric"
    gains : "printed", "co-design" or "linear"
        "printed": the one gain (12.21) as above. "co-design": one gain per LO
        sample, designed with the DA by the pipeline (over-saturating (3.24),
        decay 2 alpha_L, the full limits 25 / 45 that LISA allocates), blended
        by the triangular memberships in t (the PDC controller of Thm 9.2.1's
        model); the level law holds for it by the same homogeneity (the blend
        depends on t, not on e). "linear": one gain for every LO sample
        designed with the DA the same way (Sec. 12.3's "linear control law",
        ``DesignSpec.gains = "linear"``), the search that gave (12.21).
    """
    from tsstudio.plants.vtol import STATE_NAMES as VTOL_STATE_NAMES
    from tsstudio.plants.vtol import VtolParams, augmented_field
    from tsstudio.tracking.error import (
        VTOL_F_12_21,
        project_gain,
        vtol_error_model,
        vtol_jacobians,
    )
    from tsstudio.tracking.vtol import evaluate, evasive_trajectory

    if allocation not in ("lisa", "lisa-asymmetric"):
        raise SpecError(
            f"allocation: got {allocation!r}, use 'lisa' (10.4) or "
            "'lisa-asymmetric' (10.1)"
        )
    p = VtolParams()
    traj = evasive_trajectory()
    t = np.asarray(traj.t, dtype=float)
    out = evaluate(traj.coefficients, traj.t_e, t, p)
    tau = np.full(2, p.tau)
    x_T = np.concatenate([out["x"].T, out["u"].T], axis=1)
    v_T = out["v"].T
    u_dot = out["u_dot"].T
    u_ddot = tau * (out["v_dot"].T - u_dot)  # v' = u' + u''/tau
    u_max = np.array([p.u1_max, p.u2_max])
    udot_max = np.array([p.u1dot_max, p.u2dot_max])
    actuator = Actuator(tau, udot_max)
    _, _, alpha_L = lisa_level(
        t, 1.0, v_T, out["v_dot"].T, u_max, u_dot, u_ddot, udot_max
    )
    em = vtol_error_model(traj, r)
    F = np.asarray(VTOL_F_12_21, dtype=float)
    # the fixed gain's unsaturated loop per vertex: alpha < 2 min_i |max Re lambda|
    abscissa = em.abscissae(project_gain(F))
    bound = float(-2.0 * np.max(abscissa))
    notes = [
        f"alpha_L = {alpha_L:.4g} computed (thesis-reported {THESIS_ALPHA_L['vtol']}); "
        f"the fixed gain (12.21) reaches at most alpha < {bound:.4g} on the LO "
        f"model (vertex {int(np.argmax(abscissa)) + 1} of {r}, t = "
        f"{float(em.t[int(np.argmax(abscissa))]):.3g} s, spectral abscissa "
        f"{float(np.max(abscissa)):.4g})"
    ]
    if gains not in ("printed", "co-design", "linear"):
        raise SpecError(
            f"gains: got {gains!r}, use 'printed', 'co-design' or 'linear'"
        )
    gain_times = None

    def jac(tt: float) -> tuple[Array, Array]:
        o = evaluate(traj.coefficients, traj.t_e, np.array([tt]), p)
        return vtol_jacobians(o["x"][:, 0], o["u"][:, 0], p.eps)

    def A_of_t(tt: float) -> Array:
        return jac(tt)[0]

    def B_of_t(tt: float) -> Array:
        return jac(tt)[1]

    if gains in ("co-design", "linear"):
        alpha = 2.0 * alpha_L if alpha is None else float(alpha)
        da, F, gain_times = _codesigned_da(
            em, u_max, udot_max, alpha, A_of_t, B_of_t, linear=gains == "linear"
        )
        what = "one linear gain" if gains == "linear" else "gains per LO sample"
        notes = [
            f"alpha_L = {alpha_L:.4g} computed (thesis-reported "
            f"{THESIS_ALPHA_L['vtol']}); {what} co-designed with the DA at "
            f"alpha = {alpha:.4g} (the printed (12.21) reaches at most {bound:.4g})"
        ]
    elif alpha is None:
        want = 2.0 * alpha_L
        if want < bound:
            alpha = want
        else:
            alpha = 0.75 * bound
            notes.append(
                f"alpha = 2 alpha_L = {want:.4g} is infeasible for the fixed gain "
                f"(also the thesis's 0.66); used alpha = 0.75 * {bound:.4g} = "
                f"{alpha:.4g} < alpha_L: the LISA condition (Thm 10.4.1) is NOT "
                "certified, the run shows what happens"
            )
    if gains == "printed":
        da = fixed_gain_da(em, F, u_max, float(alpha), "over", udot_max, A_of_t, B_of_t)
    eta_t, alpha_t, _ = lisa_level(
        t, da.eta0, v_T, out["v_dot"].T, u_max, u_dot, u_ddot, udot_max
    )
    N = np.zeros((8, 2))
    N[0, 0] = N[2, 1] = 1.0

    def field(x: Array, v: Array) -> Array:
        return augmented_field(x, v, p)

    return TrackingScenario(
        name="vtol/evasive",
        t=t,
        x_T=x_T,
        u_T=v_T,
        vector_field=field,
        F=F,
        u_max=u_max,
        da=da,
        eta_t=eta_t,
        alpha_t=alpha_t,
        alpha_L=alpha_L,
        alpha_L_thesis=THESIS_ALPHA_L["vtol"],
        N=N,
        actuator=actuator,
        rho=0.6,
        e0=np.asarray(e0, dtype=float),
        t_end=float(t_end),
        dt=float(dt),
        lisa_allocation=allocation,
        state_names=(*VTOL_STATE_NAMES, "u1", "u2"),
        input_names=("v1", "v2"),
        notes=tuple(notes),
        gain_times=gain_times,
        # |theta| > pi/2: rolled past the horizontal, the thrust points down
        state_bounds=np.array([np.inf] * 4 + [np.pi / 2] + [np.inf] * 3),
    )


def _codesigned_da(
    model: object,
    u_max: Array,
    udot_max: Array,
    alpha: float,
    A_of_t: Callable[[float], Array] | None = None,
    B_of_t: Callable[[float], Array] | None = None,
    linear: bool = False,
) -> tuple[ErrorDA, Array, Array | None]:
    """One gain per LO sample (or, ``linear``, one for all) with a common P (the
    pipeline, over-saturating), in the run's coordinates [e; u_T - u]: (DA,
    gains (r, m, n) with their sample times, or (m, n) and None)."""
    from tsstudio.tracking.error import design_error

    ed = design_error(
        model,  # type: ignore[arg-type]
        u_max,
        udot_max,
        float(alpha),
        saturation="over",
        A_of_t=A_of_t,
        B_of_t=B_of_t,
        gains="linear" if linear else "co-design",
    )
    D = np.ones(model.n_hat)  # type: ignore[attr-defined]
    D[model.n :] = -1.0  # type: ignore[attr-defined]
    G = np.asarray(ed.design.gains, dtype=float) * D[None, None, :]
    F = G[0] if linear else G
    times = None if linear else np.asarray(model.t, dtype=float)  # type: ignore[attr-defined]
    return _error_da(model, ed, F, D, float(alpha), "over"), F, times


BALLBOT_E0 = (0.5, 0.0, 0.0, 0.0, -0.5, 0.0, 0.0, 0.0)
"""Default initial error of ``ballbot_scenario`` in the trajectory's state order
[x, beta, x_dot, beta_dot, y, alpha, y_dot, alpha_dot]: 0.5 m off in x and y
(Sec. 12.2 tracks nothing; the case is the issue's, not the thesis's)."""


def ballbot_scenario(
    decay_factor: float = 1.5,
    shift_factor: float = 2.0,
    e0: Array = BALLBOT_E0,
    t_end: float | None = None,
    dt: float = 5e-3,
) -> TrackingScenario:
    """The Ballbot tracking its waypoint trajectory (Sec. 12.2 with Ch. 10-11).

    The trajectory is ``ballbot/waypoints`` (Algorithm 8.2.1 on (12.11) with
    (12.12), |u_k,T| <= 8 V = (2/3) 12 V); the plant is the planar model it was
    planned on (``plants.ballbot.planar_matrices(0.1)``, VCU damping, in the
    trajectory's order), so the feedforward is exact and only the error is
    controlled. Sec. 12.2 only plans; the controller is this module's choice:
    the PCU's LQR weights (7.31) with a prescribed degree of stability,
    ``solve_continuous_are(A + a_c/2 I, B, Q, R)`` with a_c = ``shift_factor``
    alpha_L, so every closed-loop pole has Re < -a_c/2 (the alpha-controller of
    Remark 11.2.1 with Q = eps I leaves the Ballbot's stable modes at -85 and
    -2.6 untouched and a P_alpha of condition 1e11, too ill-posed for the DA
    LMIs); the DA avoiding saturation (2.41) at 12 V with decay
    alpha = ``decay_factor`` alpha_L > alpha_L (Thm 11.2.1); eta0(t) by (A.16)
    on the three motor voltages; GINA's error equilibria are the position
    errors e_x, e_y. The comparison is the static allocation 12 - 8 = 4 V
    (rho = 2/3).
    """
    import scipy.linalg

    from tsstudio.plants.ballbot import PCU_STATES, planar_matrices
    from tsstudio.setpoint.ballbot import PCU_LQR_Q, PCU_LQR_R, BallbotSettings
    from tsstudio.tracking.error import ErrorModel
    from tsstudio.tracking.plan import BALLBOT_WAYPOINTS_SCENE, plan

    if not (np.isfinite(decay_factor) and decay_factor > 1.0):
        raise SpecError(
            f"decay_factor: got {decay_factor!r}, need > 1 (alpha > alpha_L, "
            "Thm 11.2.1)"
        )
    if not (np.isfinite(shift_factor) and shift_factor >= decay_factor):
        raise SpecError(
            f"shift_factor: got {shift_factor!r}, need >= decay_factor "
            f"({decay_factor:g}): the poles must be faster than the DA's decay"
        )
    scene = BALLBOT_WAYPOINTS_SCENE
    p = plan(scene)
    A0, B0 = planar_matrices(scene.d_rot)
    perm = [PCU_STATES.index(name) for name in p.state_names]
    A = A0[np.ix_(perm, perm)]
    B = B0[perm]
    Q = PCU_LQR_Q[np.ix_(perm, perm)]

    def gain(alpha_L: float) -> Array:  # prescribed stability a_c/2
        a_c = shift_factor * alpha_L
        S = scipy.linalg.solve_continuous_are(
            A + 0.5 * a_c * np.eye(8), B, Q, PCU_LQR_R
        )
        return np.linalg.solve(PCU_LQR_R, B.T @ S)  # u = -K x, so u_e = K e

    model = ErrorModel(
        A=A[None],
        B_plant=B[None],
        state_names=tuple(f"e_{name}" for name in p.state_names),
        input_names=tuple(f"{name}_e" for name in p.input_names),
        kind="lti",
        covers=(
            "the planar linear model (C.4) with VCU damping the trajectory was "
            "planned on (the yaw held at 0): exact for that model"
        ),
        source="Sec. 12.2, (12.7)-(12.9)",
    )
    N = np.zeros((8, 2))
    N[p.state_names.index("x"), 0] = N[p.state_names.index("y"), 1] = 1.0

    def notes(alpha_L: float, alpha: float, t: Array, K: Array) -> tuple[str, ...]:
        poles = np.linalg.eigvals(A - B @ K)
        return (
            f"trajectory: {p.method}, {t[-1]:.4g} s, max |u_T| = "
            f"{float(np.max(np.abs(p.u))):.4g} V (limit 8 V of 12 V)",
            f"controller: LQR (7.31) with prescribed stability a_c/2, a_c = "
            f"{shift_factor:g} alpha_L = {shift_factor * alpha_L:.4g}; slowest pole "
            f"{float(np.max(poles.real)):.4g} 1/s; DA decay alpha = "
            f"{decay_factor:g} alpha_L = {alpha:.4g} (the thesis tracks nothing "
            "on the Ballbot: no thesis value)",
        )

    tilt = BallbotSettings().tilt_limit  # fallen: the set-point runs' bound
    return _linear_scenario(
        "ballbot/tracking",
        p,
        model,
        gain,
        np.full(3, 12.0),
        lambda a_L: decay_factor * a_L,
        N,
        2.0 / 3.0,
        np.asarray(e0, dtype=float),
        float(p.t[-1]) + 5.0 if t_end is None else float(t_end),
        float(dt),
        float("nan"),
        np.array([tilt if n in ("alpha", "beta") else np.inf for n in p.state_names]),
        notes,
    )
