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
]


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
        min_i eta0 (u_max,i - |u_t,i|)^2 / u_max,i^2.
    """
    return eta0 * np.min(((u_max - np.abs(u_t)) / u_max) ** 2, axis=-1)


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
) -> float | None:
    """max{c in [c_min, 1] : V(c) <= eta(c)} in closed form.

    Alg. 6.3.1, lines 7-8; App. A.2, (A.9)-(A.10).

    V(c) = (e - c d)^T P (e - c d) with e = x - x_r*, d = x_d* - x_r* (A.9);
    eta(c) = min_i eta_0 (u_max,i - |u_r,i + c du_i|)^2 / u_max,i^2 (A.10), or
    eta_0 when ``u_max`` is None (u* = 0 everywhere, Lemma 6.3.2). Every
    piece is a quadratic in c; the candidates are the roots of V - eta_i in
    each sign branch, the kinks of |u_t,i(c)| and the ends.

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
        The smallest c of interest (the current one: c never decreases).

    Returns
    -------
    c : float or None
        None when no c in the range is feasible.
    """
    a2 = float(d @ P @ d)
    a1 = -2.0 * float(d @ P @ e)
    a0 = float(e @ P @ e)
    cands = [c_min, 1.0]
    polys = []
    if u_max is None:
        polys.append((a2, a1, a0 - eta0))
    else:
        for i in range(len(u_max)):
            k = eta0 / u_max[i] ** 2
            for sgn in (1.0, -1.0):
                # eta_i = k (u_max - sgn (u_r + c du))^2 in the branch sgn u_t >= 0
                b0 = u_max[i] - sgn * u_r[i]
                b1 = -sgn * du[i]
                polys.append((a2 - k * b1 * b1, a1 - 2 * k * b0 * b1, a0 - k * b0 * b0))
            if du[i] != 0:
                cands.append(-u_r[i] / du[i])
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

    def g(c: Array) -> Array:
        V = a2 * c * c + a1 * c + a0
        if u_max is None:
            return V - eta0
        ut = u_r[None, :] + c[:, None] * du[None, :]
        return V - input_level(ut, u_max, eta0)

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

    def level(self, u_t: Array) -> float:
        """eta_{u_t*}, the level of the DA of a temporary set point, (6.9)."""
        ...

    def step(self, x: Array) -> GovernorStep:
        """One governor sample at the state x, (n,) float."""
        ...


# -- the shared loop ---------------------------------------------------------------
@dataclass
class SegmentGovernor(ABC):
    """GINA on the linear equilibrium functions (6.14) between x_r* and x_d*.

    The real-time part common to Alg. 6.3.1 (lines 4-5, 9-11), Alg. 6.4.1
    (lines 8-10, 17-21) and Alg. 6.5.1 (lines 8-10, 16-18): activate x_d* once
    V_{x_d*}(x) <= eta_{u_d*}, recompute the reference when x has left the DA
    of the temporary set point, and otherwise let the strategy advance c
    (``_advance``). Subclasses set ``strategy`` and may override
    ``_reference_point`` (the choice of x_r*), ``_restart`` (their own state
    after a new reference) and ``_shortcut`` (a faster path for a sample).

    Parameters
    ----------
    P : (n, n) float
        The design's P (common to all equilibria, Assumption 6.3.1).
    eta0 : float
        The nominal level.
    equilibria : Equilibria
    x_d : (n,) float
        The desired equilibrium x_d*.
    u_max : (m,) float or None
        Amplitude limits for the level (6.9); None when u* = 0 everywhere
        (Lemma 6.3.2: eta = eta0).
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
    iterations: int = 10
    u_d: Array = field(init=False)
    x_r: Array = field(init=False)
    u_r: Array = field(init=False)
    c: float = field(init=False, default=0.0)
    started: bool = field(init=False, default=False)

    def __post_init__(self) -> None:
        self.x_d = np.asarray(self.x_d, dtype=float)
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
        self.x_r = np.zeros_like(self.x_d)
        self.u_r = np.zeros_like(self.u_d)

    # -- levels and the segment ----------------------------------------------------
    def level(self, u_t: Array) -> float:
        """eta_{u_t*}: (6.9), or eta0 when u* = 0 at every equilibrium (Lemma 6.3.2)."""
        if self.u_max is None:
            return self.eta0
        return float(input_level(u_t, self.u_max, self.eta0))

    def V(self, x: Array, x_t: Array) -> float:
        """V_{x_t*}(x) = (x - x_t*)^T P (x - x_t*), (6.4)."""
        e = x - x_t
        return float(e @ self.P @ e)

    def point(self, c: float) -> tuple[Array, Array]:
        """(6.14): x_t = x_r + c (x_d - x_r), u_t = u_r + c (u_d - u_r)."""
        return self.x_r + c * (self.x_d - self.x_r), self.u_r + c * (
            self.u_d - self.u_r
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
        """x_r* by (6.13) (Thm 6.4.1) and u_r* by (6.10a); sets x_r, u_r."""
        self.x_r = reference_equilibrium(self.P, self.equilibria.N, x)
        self.u_r = self.equilibria.at(self.equilibria.coordinate(self.x_r))[1]
        return ""

    def _restart(self) -> None:  # noqa: B027 (a hook, empty by default)
        """The strategy's own state after a new reference (none here)."""

    # -- the real-time loop --------------------------------------------------------
    def step(self, x: Array) -> GovernorStep:
        """One governor sample at state x, (n,) float."""
        x = np.asarray(x, dtype=float)
        event = ""
        if not self.started:
            event = self._reference(x) or "reference"
            self.started = True
        fast = self._shortcut(x, event)
        if fast is not None:
            return fast
        if self.c >= 1.0 or self.V(x, self.x_d) <= self.level(self.u_d):
            if self.c < 1.0:
                event = "desired set point active"
            self.c = 1.0
            return GovernorStep(self.x_d, self.u_d, 1.0, event)
        x_t, u_t = self.point(self.c)
        if self.V(x, x_t) > self.level(u_t) * (1 + 1e-9):
            # lost (disturbance, or x0 outside every DA): recover (Alg. 6.3.1)
            event = self._reference(x) or "reference recomputed"
        self._advance(x)
        x_t, u_t = self.point(self.c)
        return GovernorStep(x_t, u_t, self.c, event)

    def _shortcut(self, x: Array, event: str) -> GovernorStep | None:
        """A complete sample by a faster path, or None for the general loop."""
        return None

    @abstractmethod
    def _advance(self, x: Array) -> None:
        """The strategy's update of c at the state x (c never decreases)."""
