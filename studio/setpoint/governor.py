"""GINA's shared pieces (Ch. 6): the governor protocol and the closed forms.

Every strategy moves a temporary set point (x_t*, u_t*) along the allowed
equilibria between a reference x_r* and the desired x_d* (6.5), here the
linear functions (6.14) on the subspace of Thm 6.4.1, and keeps the state in
its DA, V_{x_t*}(x) <= eta_{u_t*} (6.4). What they share lives here, once:

* the protocol :class:`Governor`, ``step(x) -> GovernorStep``, which the
  simulator (``tsstudio.sim.governed``) and the scenarios use;
* the closed forms: the reference (6.13), the level (6.9), the binding input of
  Thm 6.4.2 and the largest feasible c of Alg. 6.3.1 (App. A.2);
* :class:`SegmentGovernor`, the real-time loop common to Alg. 6.3.1, 6.4.1 and
  6.5.1 (activate x_d* when valid, recover when lost), with the level function
  and point(c) (6.14); a strategy gives only its update of c.

Conventions: a temporary set point (x_t*, u_t*) enters the controller as
v = u_t* + sum_j h_j F_j (x - x_t*).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.setpoint.equilibria import Equilibria

__all__ = [
    "Governor",
    "GovernorStep",
    "SegmentGovernor",
    "binding_input",
    "input_level",
    "largest_feasible_c",
    "reference_equilibrium",
    "state_level",
]

NO_REFERENCE = "no valid reference: x outside every DA"
"""Event text while x lies outside the DA of every point the governor can reach
(Sec. 6.3: the reference needs V_{x_r*}(x) <= eta_{u_r*}); no certificate then."""
CERTIFICATE_RESTORED = "valid reference found: certificate restored"
"""Event text when a run without a certificate gets one again."""
RE_ENGAGED = "x left the DA of x_d*: governor re-engaged (Alg. 6.3.1, line 4)"
"""Event text when a disturbance pushes x out of X_{x_d*} after c = 1."""


# -- closed forms ------------------------------------------------------------------
def reference_equilibrium(P: Array, N: Array, x0: Array) -> Array:
    """Energy-optimal reference equilibrium, the P-weighted projection on N.

    Eq. (6.13), Thm 6.4.1 (the closed form of (6.8)).

    Parameters
    ----------
    P : (n, n) float
        The design's P.
    N : (n, l) float
        Basis of the equilibria x* = N z.
    x0 : (n,) float
        The state to project.

    Returns
    -------
    x_r : (n,) float
        x_r* = N (N^T P N)^-1 N^T P x0.
    """
    NP = N.T @ P
    return N @ np.linalg.solve(NP @ N, NP @ x0)


def input_level(u_t: Array, u_max: Array, eta0: float = 1.0) -> Array:
    """Level of a temporary set point under linear feedback.

    Eq. (6.9), from (2.49); Sec. 6.3.

    Parameters
    ----------
    u_t : (..., m) float
        Stationary inputs, |u_t| < u_max (Assumption 6.1.1).
    u_max : (m,) float
        Input amplitude limits, > 0.
    eta0 : float
        The nominal level.

    Returns
    -------
    eta : (...,) float
        min_i eta0 (u_max,i - |u_t,i|)_+^2 / u_max,i^2; zero where some
        |u_t,i| >= u_max,i (no DA: the set point itself saturates).

    Valid only for ONE linear controller (all F_j equal) at the LMI level
    eta0 of a DA that avoids saturation (2.49); ``governor_for`` refuses other
    designs (Sec. 6.3: "Concerning a T-S controller ... (6.9) is not valid").
    """
    return eta0 * np.min(
        (np.maximum(u_max - np.abs(u_t), 0.0) / u_max) ** 2, axis=-1
    )


def state_level(x_t: Array, x_max: Array, P_inv_diag: Array) -> Array:
    """The largest level whose DA around x_t* keeps the state limits (3.5a).

    The ellipsoid {x : (x - x_t)^T P (x - x_t) <= eta} spans
    |x_i - x_t,i| <= sqrt(eta (P^-1)_ii), so |x_i| <= x_max,i on it iff
    eta <= (x_max,i - |x_t,i|)_+^2 / (P^-1)_ii. (3.5a) re-checked at a
    shifted set point (Alg. 6.5.1, "DAs of the sampled equilibria").

    Parameters
    ----------
    x_t : (..., n) float
    x_max : (n,) float
        The limits, inf where a state has none.
    P_inv_diag : (n,) float
        diag(P^-1).

    Returns
    -------
    eta : (...,) float
        min_i over the limited states; inf when no state is limited.
    """
    lim = np.isfinite(x_max)
    if not np.any(lim):
        return np.full(np.shape(x_t)[:-1], np.inf)
    x_t = np.asarray(x_t, dtype=float)[..., lim]
    room = np.maximum(x_max[lim] - np.abs(x_t), 0.0)
    return np.min(room**2 / P_inv_diag[lim], axis=-1)


def binding_input(u_d: Array, u_max: Array) -> int:
    """The input whose level is smallest for every c in [0, 1] when u_r* = 0.

    Thm 6.4.2, (A.12)-(A.15): i* = argmin_i s_i with s_i = u_max,i / |u_d,i|.

    Parameters
    ----------
    u_d : (m,) float
        Stationary input of x_d*.
    u_max : (m,) float
        Input amplitude limits.
    """
    return int(np.argmax(np.abs(u_d) / u_max))


def largest_feasible_c(
    e: Array,
    d: Array,
    P: Array,
    u_r: Array,
    du: Array,
    u_max: Array | None,
    eta0: float,
    c_min: float = 0.0,
    limits: tuple[Array, Array, Array, Array] | None = None,
) -> float | None:
    """max{c in [c_min, 1] : V(c) <= eta(c)} in closed form.

    Alg. 6.3.1, lines 7-8; App. A.2, (A.9)-(A.10).

    V(c) = (e - c d)^T P (e - c d) with e = x - x_r*, d = x_d* - x_r* (A.9);
    eta(c) = min_i eta_0 (u_max,i - |u_r,i + c du_i|)^2 / u_max,i^2 (A.10), or
    eta_0 when ``u_max`` is None (u* = 0 everywhere, Lemma 6.3.2). Further
    rows of the same form w_k (b_k - |a_k + c g_k|)_+^2 (``limits``) enter the
    min: the state limits (3.5a) at x_t*(c), see :func:`state_level`. Every
    piece is a quadratic in c; the candidates are the roots of V - eta_k in
    each sign branch, the kinks of |a_k + c g_k| and the ends.

    Parameters
    ----------
    e, d : (n,) float
        x - x_r* and x_d* - x_r*.
    P : (n, n) float
    u_r, du : (m,) float
        u_r* and u_d* - u_r*.
    u_max : (m,) float or None
    eta0 : float
    c_min : float
        The smallest c of interest (the current one: c never decreases
        while the reference holds).
    limits : (w, b, a, g), each (k,) float, or None
        Extra level rows eta_k(c) = w_k (b_k - |a_k + c g_k|)_+^2.

    Returns
    -------
    c : float or None
        None when no c in the range is feasible.
    """
    a2 = float(d @ P @ d)
    a1 = -2.0 * float(d @ P @ e)
    a0 = float(e @ P @ e)
    rows: list[tuple[float, float, float, float]] = []
    if u_max is not None:
        rows += [
            (eta0 / u_max[i] ** 2, float(u_max[i]), float(u_r[i]), float(du[i]))
            for i in range(len(u_max))
        ]
    if limits is not None:
        rows += [tuple(map(float, r)) for r in zip(*limits, strict=True)]  # type: ignore[misc]
    cands = [c_min, 1.0]
    polys = []
    if u_max is None:
        polys.append((a2, a1, a0 - eta0))
    for k, b, a, g in rows:
        for sgn in (1.0, -1.0):
            # eta_k = k (b - sgn (a + c g))^2 in the branch sgn (a + c g) >= 0
            b0 = b - sgn * a
            b1 = -sgn * g
            polys.append((a2 - k * b1 * b1, a1 - 2 * k * b0 * b1, a0 - k * b0 * b0))
        if g != 0:
            cands.append(-a / g)
    for q2, q1, q0 in polys:
        if abs(q2) > 1e-14:
            disc = q1 * q1 - 4 * q2 * q0
            if disc >= 0:
                r = np.sqrt(disc)
                cands += [(-q1 - r) / (2 * q2), (-q1 + r) / (2 * q2)]
        elif abs(q1) > 1e-14:
            cands.append(-q0 / q1)
    cs = np.array(sorted(c for c in cands if c_min - 1e-12 <= c <= 1.0 + 1e-12))
    cs = np.clip(cs, c_min, 1.0)
    W = np.array([r[0] for r in rows])
    B = np.array([r[1] for r in rows])
    A0 = np.array([r[2] for r in rows])
    G = np.array([r[3] for r in rows])

    def g(c: Array) -> Array:
        V = a2 * c * c + a1 * c + a0
        lvl = np.full_like(c, eta0 if u_max is None else np.inf)
        if rows:
            room = np.maximum(B[None, :] - np.abs(A0[None, :] + c[:, None] * G), 0.0)
            lvl = np.minimum(lvl, np.min(W * room**2, axis=1))
        return V - lvl

    tol = 1e-12 * max(1.0, eta0)
    gv = g(cs)
    ok = np.flatnonzero(gv <= tol)
    if ok.size == 0:
        return None
    return float(cs[ok[-1]])


# -- the protocol ------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class GovernorStep:
    """One governor sample: the temporary set point to apply (Sec. 6.1, Fig. 6.1)."""

    x_t: Array
    """(n,) float: the temporary equilibrium x_t* (loop state, augmented if so)."""
    u_t: Array
    """(m,) float: its stationary input u_t*, (6.10)."""
    c: float
    """The interpolation parameter of (6.5)/(6.14), in [0, 1]."""
    event: str = ""
    """What happened at this sample ("reference", "desired set point active", ...)."""
    certified: bool = True
    """V_{x_t*}(x) <= eta_{u_t*} (6.4) holds at this sample; False while x lies
    outside every DA the governor can reach (no certificate, Sec. 6.3)."""


@runtime_checkable
class Governor(Protocol):
    """A GINA reference governor: ``step(x)`` gives the set point to apply.

    Sec. 6.1, Fig. 6.1: the governor sits in the feedback loop, sees x and
    outputs (x_t*, u_t*) with V_{x_t*}(x) <= eta_{u_t*} (6.4).
    """

    x_d: Array
    """(n,) float: the desired equilibrium x_d*."""
    u_d: Array
    """(m,) float: its stationary input u_d* (6.10a)."""
    equilibria: Equilibria
    """The allowed equilibria (Assumption 6.1.1)."""

    def level(self, u_t: Array, x_t: Array | None = None) -> float:
        """eta of the DA of a temporary set point: (6.9) or eta0, within (3.5a)."""
        ...

    def step(self, x: Array) -> GovernorStep:
        """One governor sample at the state x, (n,) float."""
        ...


# -- the shared loop ---------------------------------------------------------------
@dataclass
class SegmentGovernor(ABC):
    """GINA on the linear equilibrium functions (6.14) between x_r* and x_d*.

    The real-time part common to Alg. 6.3.1 (lines 4-5, 9-11), Alg. 6.4.1
    (lines 8-10, 17-21) and Alg. 6.5.1 (lines 8-10, 16-18), at EVERY sample:
    activate x_d* while V_{x_d*}(x) <= eta_{u_d*} (line 4; when a disturbance
    pushes x out of X_{x_d*} afterwards, the reference is recomputed from x and
    the governor re-engages), recompute the reference when x has left the DA
    of the temporary set point, and otherwise let the strategy advance c
    (``_advance``). When x lies outside every DA it can reach the sample is
    marked uncertified (``GovernorStep.certified``) and the event
    :data:`NO_REFERENCE` is logged once.

    The segment runs from x_r* to a goal (x_g*, u_g*), which is x_d* except
    in the staged Cor. 6.4.2 of :class:`SingleLevelGovernor`. Subclasses set
    ``strategy`` and may override ``_reference_point`` (x_r* and the goal),
    ``_restart`` (their own state after a new reference) and ``_stage`` (a
    change of goal).

    Parameters
    ----------
    P : (n, n) float
        The design's P (common to all equilibria, Assumption 6.3.1).
    eta0 : float
        The level: of (6.9) when ``u_max`` is given (the LMI level of a DA
        that avoids saturation, (2.49)), the constant level of every DA
        otherwise (Lemma 6.3.2, Cor. 6.4.1).
    equilibria : Equilibria
    x_d : (n,) float
        The desired equilibrium x_d*.
    u_max : (m,) float or None
        Amplitude limits for the level (6.9); None when u* = 0 everywhere
        (Lemma 6.3.2: eta = eta0).
    x_max : (n,) float or None
        State limits (3.5a), inf where none: the DA around every temporary
        set point is shrunk to keep them (:func:`state_level`).
    iterations : int
        Inner iterations per sample where a strategy iterates (Alg. 6.4.1 and
        6.5.1, line 7); the closed forms need none.
    """

    strategy: ClassVar[str]

    P: Array
    eta0: float
    equilibria: Equilibria
    x_d: Array
    u_max: Array | None = None
    x_max: Array | None = None
    iterations: int = 10
    u_d: Array = field(init=False)
    x_r: Array = field(init=False)
    u_r: Array = field(init=False)
    x_g: Array = field(init=False)
    u_g: Array = field(init=False)
    c: float = field(init=False, default=0.0)
    started: bool = field(init=False, default=False)
    active: bool = field(init=False, default=False)
    """x_t* = x_d* (Alg. 6.3.1, line 5) at the last sample."""
    certified: bool = field(init=False, default=True)
    """(6.4) held at the last sample."""
    _p_inv_diag: Array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.x_d = np.asarray(self.x_d, dtype=float)
        self._p_inv_diag = np.diag(np.linalg.inv(self.P)).copy()
        if self.x_max is not None:
            self.x_max = np.asarray(self.x_max, dtype=float)
            if not np.any(np.isfinite(self.x_max)):
                self.x_max = None
        z_d = self.equilibria.coordinate(self.x_d)
        x_on, self.u_d = self.equilibria.at(z_d)
        if np.linalg.norm(x_on - self.x_d) > 1e-9 * max(1.0, np.linalg.norm(self.x_d)):
            raise SpecError(
                "scenario.x_d: not an allowed equilibrium of the plant (6.2)"
            )
        if self.u_max is not None and np.any(np.abs(self.u_d) >= self.u_max):
            raise SpecError(
                "scenario.x_d: its stationary input reaches u_max "
                "(Assumption 6.1.1 needs |u*| < u_max)"
            )
        if self.x_max is not None and float(
            state_level(self.x_d, self.x_max, self._p_inv_diag)
        ) <= 0.0:
            raise SpecError(
                "scenario.x_d: on or beyond a state limit x_max (3.5a); no DA "
                "around it keeps the limits"
            )
        self.x_r = np.zeros_like(self.x_d)
        self.u_r = np.zeros_like(self.u_d)
        self.x_g, self.u_g = self.x_d, self.u_d

    # -- levels and the segment ----------------------------------------------------
    def level(self, u_t: Array, x_t: Array | None = None) -> float:
        """eta_{u_t*}: (6.9), or eta0 when u* = 0 at every equilibrium
        (Lemma 6.3.2, Cor. 6.4.1); with ``x_t`` also shrunk to keep the state
        limits (3.5a) on the DA around x_t* (:func:`state_level`)."""
        if self.u_max is None:
            lvl = self.eta0
        else:
            lvl = float(input_level(u_t, self.u_max, self.eta0))
        if x_t is not None and self.x_max is not None:
            lvl = min(lvl, float(state_level(x_t, self.x_max, self._p_inv_diag)))
        return lvl

    def V(self, x: Array, x_t: Array) -> float:
        """V_{x_t*}(x) = (x - x_t*)^T P (x - x_t*), (6.4)."""
        e = x - x_t
        return float(e @ self.P @ e)

    def valid(self, x: Array, x_t: Array, u_t: Array) -> bool:
        """x in X_{x_t*}(P, eta_{u_t*}), (6.4), with the state limits (3.5a)."""
        return self.V(x, x_t) <= self.level(u_t, x_t) * (1 + 1e-9)

    def point(self, c: float) -> tuple[Array, Array]:
        """(6.14): x_t = x_r + c (x_g - x_r), u_t = u_r + c (u_g - u_r)."""
        return self.x_r + c * (self.x_g - self.x_r), self.u_r + c * (
            self.u_g - self.u_r
        )

    def _limit_rows(self) -> tuple[Array, Array, Array, Array] | None:
        """The state limits (3.5a) at x_t*(c) as rows w (b - |a + c g|)^2 of
        :func:`largest_feasible_c`."""
        if self.x_max is None:
            return None
        lim = np.flatnonzero(np.isfinite(self.x_max))
        return (
            1.0 / self._p_inv_diag[lim],
            self.x_max[lim],
            self.x_r[lim],
            (self.x_g - self.x_r)[lim],
        )

    # -- reference -----------------------------------------------------------------
    def _reference(self, x: Array) -> str:
        """A new reference for the state x, c := 0 (Alg. 6.3.1 lines 2 and 10).

        Returns a note for the event log ("" when there is nothing to say).
        """
        note = self._reference_point(x)
        self.c = 0.0
        self._restart()
        return note

    def _reference_point(self, x: Array) -> str:
        """x_r* by (6.13) (Thm 6.4.1), u_r* by (6.10a), the goal x_d*."""
        self.x_r = reference_equilibrium(self.P, self.equilibria.N, x)
        self.u_r = self.equilibria.at(self.equilibria.coordinate(self.x_r))[1]
        self.x_g, self.u_g = self.x_d, self.u_d
        return ""

    def _restart(self) -> None:  # noqa: B027 (a hook, empty by default)
        """The strategy's own state after a new reference (none here)."""

    def _stage(self, x: Array) -> str:
        """A change of goal before the sample (Cor. 6.4.2); a note or ""."""
        return ""

    # -- the real-time loop --------------------------------------------------------
    def step(self, x: Array) -> GovernorStep:
        """One governor sample at state x, (n,) float (Alg. 6.3.1, lines 4-11)."""
        x = np.asarray(x, dtype=float)
        notes: list[str] = []
        fresh = not self.started  # the reference is computed for this x
        if fresh:
            notes.append(self._reference(x) or "reference")
            self.started = True
        # line 4, evaluated at every sample
        if self.valid(x, self.x_d, self.u_d):
            if not self.active:
                notes.append("desired set point active")
            if not self.certified:
                notes.append(CERTIFICATE_RESTORED)
            self.active, self.certified, self.c = True, True, 1.0
            return GovernorStep(self.x_d, self.u_d, 1.0, "; ".join(notes), True)
        if self.active:
            # x_t* = x_d* but x has left X_{x_d*}: recompute the reference from x
            # (line 10) and re-engage
            self.active = False
            note = self._reference(x)
            notes.append(RE_ENGAGED + (f"; {note}" if note else ""))
        else:
            note = self._stage(x)
            if note:
                notes.append(note)
            x_t, u_t = self.point(self.c)
            if not fresh and not self.valid(x, x_t, u_t):
                # lost (disturbance, or x outside every DA): recover (line 10)
                note = self._reference(x)
                if self.certified:
                    notes.append(note or "reference recomputed")
        self._advance(x)
        x_t, u_t = self.point(self.c)
        ok = self.valid(x, x_t, u_t)
        if ok and not self.certified:
            notes.append(CERTIFICATE_RESTORED)
        elif not ok and self.certified:
            notes.append(NO_REFERENCE)
        self.certified = ok
        return GovernorStep(x_t, u_t, self.c, "; ".join(notes), ok)

    @abstractmethod
    def _advance(self, x: Array) -> None:
        """The strategy's update of c at the state x (c never decreases while
        the reference holds)."""
