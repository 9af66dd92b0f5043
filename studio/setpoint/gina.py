"""GINA reference governor (Ch. 6): a temporary set point moved along the equilibria.

One interface, ``Governor.step(x) -> GovernorStep(x_t, u_t, c)``, with the
strategies of the thesis:

* ``"optimal"``: Algorithm 6.3.1, the largest c in [0, 1] with
  V_{x_t(c)}(x) <= eta_{u_t(c)} solved in closed form (App. A.2: V(c) and each
  eta_i(c) are quadratics in c, (A.9)-(A.10));
* ``"single-level"``: Thm 6.4.2 with Cor. 6.4.1/6.4.2: x_r* = 0 (or x_d* = 0),
  one quadratic for the binding input i* = argmax |u_d,i| / u_max,i;
* ``"fuzzy"``: Algorithm 6.4.1, implicit recurrent fuzzy interpolation (6.16)-(6.18),
  rule base Table 6.1 with the parameters (7.5) (reconstruction: product
  inference, Delta = 0.5 (mu_S - mu_L)(mu_R - mu_F), methods-setpoint.md §5.3);
* ``"curve"``: Algorithm 6.5.1 on a sampled equilibrium curve (6.3) with the
  tabulated equilibria, levels and neighbour check of Assumption 6.5.1 (App. B.1).

Equilibria come from the plant (Assumption 6.1.1): x* = N z on the subspace N
of Thm 6.4.1, u* by (6.10a). The level of a temporary set point is (6.9) for
linear feedback and eta_0 when u* = 0 at every equilibrium (Lemma 6.3.2).
Conventions: a temporary set point (x_t*, u_t*) enters the controller as
v = u_t* + sum_j h_j F_j (x - x_t*).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError

if TYPE_CHECKING:
    from tsstudio.model.tsmodel import TSModel

__all__ = [
    "STRATEGIES",
    "Equilibria",
    "Governor",
    "GovernorStep",
    "binding_input",
    "equilibria_of",
    "governor_for",
    "input_level",
    "largest_feasible_c",
    "reference_equilibrium",
]

STRATEGIES = ("optimal", "single-level", "fuzzy", "curve")


def reference_equilibrium(P: Array, N: Array, x0: Array) -> Array:
    """Energy-optimal reference x_r* = N (N^T P N)^-1 N^T P x0, (6.13), Thm 6.4.1."""
    NP = N.T @ P
    return N @ np.linalg.solve(NP @ N, NP @ x0)


def input_level(u_t: Array, u_max: Array, eta0: float = 1.0) -> Array:
    """Level of a temporary set point under linear feedback, (6.9) from (2.49).

    u_t (..., m), |u_t| < u_max (Assumption 6.1.1) -> eta (...,).
    """
    return eta0 * np.min(((u_max - np.abs(u_t)) / u_max) ** 2, axis=-1)


def binding_input(u_d: Array, u_max: Array) -> int:
    """Thm 6.4.2: the input whose level is smallest for every c in [0, 1].

    i* = argmin_i s_i with s_i = u_max,i / |u_d,i| (A.12)-(A.15).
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
    """max{c in [c_min, 1] : V(c) <= eta(c)} in closed form (Alg. 6.3.1, App. A.2).

    V(c) = (e - c d)^T P (e - c d) with e = x - x_r*, d = x_d* - x_r* (A.9);
    eta(c) = min_i eta_0 (u_max,i - |u_r,i + c du_i|)^2 / u_max,i^2 (A.10), or
    eta_0 when ``u_max`` is None (u* = 0 everywhere, Lemma 6.3.2). Every
    piece is a quadratic in c; the candidates are the roots of V - eta_i in
    each sign branch, the kinks of |u_t,i(c)| and the ends. Returns None when
    no c in the range is feasible.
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


@dataclass(frozen=True, slots=True)
class Equilibria:
    """The allowed equilibria x* = N z (Assumption 6.1.1, Thm 6.4.1).

    Attributes
    ----------
    N : (n, l) float
        Basis of the equilibrium subspace of the loop state (augmented: [N; U]).
    U : (m, l) float
        u* = U z, the stationary input (6.10a), zero under Lemma 6.3.2.
    n_input : slice or None
        Where u sits in the loop state (the actuator state), None without actuator.
    """

    N: Array
    U: Array
    n_plant: int

    def at(self, z: Array) -> tuple[Array, Array]:
        return self.N @ z, self.U @ z

    def coordinate(self, x: Array) -> Array:
        """z of an equilibrium x* (least squares on N)."""
        return np.linalg.lstsq(self.N, x, rcond=None)[0]


@dataclass(frozen=True, slots=True)
class GovernorStep:
    x_t: Array
    u_t: Array
    c: float
    event: str = ""


@dataclass
class Governor:
    """GINA for one design: ``step(x)`` returns the temporary set point to apply.

    Parameters
    ----------
    P : (n, n) float   the design's P (common to all equilibria, Assumption 6.3.1)
    eta0 : float       the nominal level
    equilibria : Equilibria
    x_d : (n,) float   the desired equilibrium x_d*
    u_max : (m,) float or None
        Amplitude limits for the level (6.9); None when u* = 0 everywhere
        (Lemma 6.3.2: eta = eta0).
    strategy : one of STRATEGIES
    """

    P: Array
    eta0: float
    equilibria: Equilibria
    x_d: Array
    u_max: Array | None = None
    strategy: str = "optimal"
    iterations: int = 10
    s_cores: tuple[float, float] = (0.8, 1.2)
    delta_out: tuple[float, float] = (-0.5, 0.5)
    iota: float = 0.99
    probe: float = 1e-3
    rising_width: float = 0.05
    curve_step: float = 0.02
    x_r: Array = field(init=False)
    u_r: Array = field(init=False)
    c: float = field(init=False, default=0.0)
    _shrink: float = field(init=False, default=1.0)
    _cand: float = field(init=False, default=0.0)
    _curve: Array | None = field(init=False, default=None)
    _k: int = field(init=False, default=0)
    started: bool = field(init=False, default=False)

    def __post_init__(self) -> None:
        if self.strategy not in STRATEGIES:
            raise SpecError(
                f"governor = {self.strategy!r}: use one of {', '.join(STRATEGIES)}"
            )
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
        self._curve = None

    # -- levels -----------------------------------------------------------------
    def level(self, u_t: Array) -> float:
        """eta_{u_t*}: (6.9), or eta0 when u* = 0 at every equilibrium."""
        if self.u_max is None:
            return self.eta0
        return float(input_level(u_t, self.u_max, self.eta0))

    def V(self, x: Array, x_t: Array) -> float:
        e = x - x_t
        return float(e @ self.P @ e)

    def point(self, c: float) -> tuple[Array, Array]:
        """(6.14): x_t = x_r + c (x_d - x_r), u_t = u_r + c (u_d - u_r)."""
        return self.x_r + c * (self.x_d - self.x_r), self.u_r + c * (
            self.u_d - self.u_r
        )

    # -- reference ----------------------------------------------------------------
    def _reference(self, x: Array) -> str:
        """(6.8)/(6.13); for "single-level" the origin if it is valid (Thm 6.4.2)."""
        note = ""
        origin_ok = self.V(x, np.zeros_like(x)) <= self.level(np.zeros_like(self.u_d))
        if self.strategy == "single-level" and origin_ok:
            self.x_r = np.zeros_like(x)
            self.u_r = np.zeros_like(self.u_d)
        else:
            if self.strategy == "single-level":
                note = "x_r* = 0 not valid (Thm 6.4.2): reference by (6.13)"
            self.x_r = reference_equilibrium(self.P, self.equilibria.N, x)
            self.u_r = self.equilibria.at(self.equilibria.coordinate(self.x_r))[1]
        self.c = 0.0
        self._cand = 0.0
        self._shrink = 1.0
        if self.strategy == "curve":
            self._build_curve()
        return note

    def _build_curve(self) -> None:
        """Sampled equilibria from x_r* to x_d* (6.3), refined until each DA
        contains its neighbours (Assumption 6.5.1, (6.19) with Q fixed)."""
        cs = np.linspace(0.0, 1.0, max(2, int(np.ceil(1.0 / self.curve_step)) + 1))
        while True:
            pts = [self.point(c) for c in cs]
            bad = [
                k
                for k in range(len(cs) - 1)
                if self.V(pts[k + 1][0], pts[k][0]) > self.level(pts[k][1])
                or self.V(pts[k][0], pts[k + 1][0]) > self.level(pts[k + 1][1])
            ]
            if not bad or len(cs) > 100_000:
                break
            mids = [(cs[k] + cs[k + 1]) / 2 for k in bad]
            cs = np.sort(np.concatenate([cs, mids]))
        self._curve = cs

    # -- the strategies -------------------------------------------------------------
    def step(self, x: Array) -> GovernorStep:
        """One governor sample at state x."""
        x = np.asarray(x, dtype=float)
        event = ""
        if not self.started:
            event = self._reference(x) or "reference"
            self.started = True
        if self.u_max is None and self.strategy in ("optimal", "single-level"):
            fast = self._optimal_constant_level(x, event)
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
        if self.strategy in ("optimal", "single-level"):
            self._optimal(x)
        elif self.strategy == "fuzzy":
            self._fuzzy(x)
        else:
            self._curve_step(x)
        x_t, u_t = self.point(self.c)
        return GovernorStep(x_t, u_t, self.c, event)

    def _optimal_constant_level(self, x: Array, event: str) -> GovernorStep | None:
        """Alg. 6.3.1 when eta = eta0 everywhere (Cor. 6.4.1): V(c) = eta0 is one
        quadratic, c+ = (b + sqrt(b^2 - a (e'Pe - eta0))) / a with e = x - x_r*,
        d = x_d* - x_r*, a = d'Pd, b = d'Pe (A.9). None: handled by the general path."""
        if self.c >= 1.0:
            return GovernorStep(self.x_d, self.u_d, 1.0, event)
        d = self.x_d - self.x_r
        e = x - self.x_r
        Pe = self.P @ e
        ePe = float(e @ Pe)
        b = float(d @ Pe)
        a = float(d @ self.P @ d)
        eta = self.eta0
        if ePe - 2 * b + a <= eta:  # V_{x_d*}(x) <= eta: GINA inactive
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

    def _optimal(self, x: Array) -> None:
        """Alg. 6.3.1 / Thm 6.4.2: c := max feasible c >= current c."""
        u_max = self.u_max
        du = self.u_d - self.u_r
        if (
            self.strategy == "single-level"
            and u_max is not None
            and np.allclose(self.u_r, 0.0)
        ):
            i = binding_input(self.u_d, u_max)  # one input decides for all c
            u_max = u_max[i : i + 1]
            du, u_r = du[i : i + 1], self.u_r[i : i + 1]
        else:
            u_r = self.u_r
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

    def _nu(self, x: Array, c: float) -> float:
        """nu_t of (6.18) for the candidate at c."""
        x_t, u_t = self.point(c)
        return self.V(x, x_t) / self.level(u_t)

    def _fuzzy(self, x: Array) -> None:
        """Alg. 6.4.1: iterate the candidate c(k) by (6.16) and Table 6.1.

        Reconstruction (the thesis leaves the scale open): the rule base's
        singleton output (reduce, enlarge) is scaled by a step h that the
        factor iota shrinks after every rejected candidate ("to reduce the
        iteration step", Sec. 6.4.2) and 1/iota regrows after an acceptance.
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
            if self.V(x, x_c) <= self.level(u_c):
                if cand > self.c:  # valid and closer to x_d*: activate (line 13)
                    self.c = cand
                self._shrink = min(1.0, self._shrink / self.iota)
            else:
                self._shrink *= self.iota
            self._cand = max(cand, self.c)

    def _curve_step(self, x: Array) -> None:
        """Alg. 6.5.1: advance along the stored curve while the next point is valid."""
        cs = self._curve
        k = int(np.searchsorted(cs, self.c - 1e-12))
        for _ in range(self.iterations * 100):
            if k + 1 >= len(cs):
                break
            x_c, u_c = self.point(float(cs[k + 1]))
            if self.V(x, x_c) <= self.level(u_c):
                k += 1
                self.c = float(cs[k])
            else:
                break


def equilibria_of(model: TSModel) -> Equilibria:
    """Equilibria shared by every vertex: A_i x* + B_i u* = 0 for all i.

    On these the T-S model rests whatever the blending (so the nonlinear plant
    does inside the UoD). The plant's own basis (Thm 6.4.1's N) is used when it
    has one; u* then follows from (6.10a) on the vertices. For the augmented
    model the actuator state equals u* at rest: x_hat* = [x*; u*].
    """
    plant_basis = model.plant.equilibrium_basis if model.plant is not None else None
    act = model.actuator
    n = act.n_plant if act is not None else model.n
    if act is not None:
        A, B = model.A[:, :n, :n], model.A[:, :n, n:]
    else:
        A, B = model.A, model.B
    M = np.concatenate([np.concatenate([A[i], B[i]], axis=1) for i in range(len(A))])
    if plant_basis is not None:
        N = np.asarray(plant_basis, dtype=float)
        AN = M[:, :n] @ N
        Bs = M[:, n:]
        U = -np.linalg.lstsq(Bs, AN, rcond=None)[0]  # (6.10a), least squares
        if np.linalg.norm(AN + Bs @ U) > 1e-8 * max(1.0, np.linalg.norm(AN)):
            raise SpecError(
                "the plant's equilibrium basis is not an equilibrium of "
                "every vertex (Assumption 6.1.1)"
            )
    else:
        _, s, Vt = np.linalg.svd(M)
        rank = int(np.sum(s > 1e-10 * max(1.0, s[0])))
        null = Vt[rank:].T
        if null.shape[1] == 0:
            raise SpecError("the model has no equilibrium besides the origin (6.2)")
        N, U = null[:n], null[n:]
    if act is not None:
        N = np.concatenate([N, U], axis=0)
    return Equilibria(N=N, U=U, n_plant=n)


def governor_for(design, x_d: Array, strategy: str, **params: object) -> Governor:  # noqa: ANN001
    """A Governor for a Design: its P and eta, the model's equilibria.

    The level of a temporary set point is eta0 when every equilibrium has
    u* = 0 (Lemma 6.3.2, e.g. the pendulum), and (6.9) otherwise, which holds
    for a linear controller whose DA avoids saturation (2.49).
    """
    eq = equilibria_of(design.model)
    zero_u = bool(np.allclose(eq.U, 0.0))
    if not zero_u and design.spec.saturation != "avoid":
        raise SpecError(
            "governor: equilibria need u* != 0 and the DA over-saturates; the level "
            "(6.9) holds only for a DA that avoids saturation (2.49): use saturation "
            "'avoid' or re-estimate the DA per equilibrium"
        )
    return Governor(
        P=design.P,
        eta0=design.eta,
        equilibria=eq,
        x_d=np.asarray(x_d, dtype=float),
        u_max=None if zero_u else np.asarray(design.spec.u_max, dtype=float),
        strategy=strategy,
        **params,
    )
