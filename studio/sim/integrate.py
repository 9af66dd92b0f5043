"""Integrators of the closed loop: LSODA single runs, batched RK4, sampled data.

One model code serves a single accurate run (LSODA, scipy) and batched runs
(vectorised fixed-step RK4 over a leading batch axis); the sampled-data path holds
the command over a step and integrates the actuator (3.10) exactly.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from threadpoolctl import threadpool_limits

from tsstudio.arrays import Array
from tsstudio.model.tsmodel import actuator_gain
from tsstudio.sim.loop import ClosedLoop, saturate
from tsstudio.sim.parallel import run_forked
from tsstudio.sim.trace import Trace

__all__ = [
    "actuator_flow",
    "plant_step",
    "simulate",
    "simulate_batch",
    "stable_step",
]


def stable_step(loop: ClosedLoop, A: Array, B: Array, dt_max: float = 0.01) -> float:
    """A fixed RK4 step inside the stability region: 1 / spectral radius.

    The radius is taken over the open-loop vertices A_i, the unsaturated closed
    loops A_i + B_i (K + T F_i) and the actuator's tau (the RK4 region reaches
    2.78 on the negative real axis, so 1/rho keeps a margin).
    """
    r = loop.gains.shape[0]
    mats = list(A)
    for i in range(A.shape[0]):
        F = loop.gains[i % r]
        if loop.tau is None:
            mats.append(A[i] + B[i] @ F)
        else:
            K = actuator_gain(loop.n, loop.tau)
            mats.append(A[i] + B[i] @ (K + np.diag(loop.tau) @ F))
    rho = max(float(np.max(np.abs(np.linalg.eigvals(M)))) for M in mats)
    if loop.tau is not None:
        rho = max(rho, float(np.max(loop.tau)))
    return min(dt_max, 1.0 / rho) if rho > 0 else dt_max


DIVERGED = 1e6
"""A single run stops once |x| exceeds this times max(1, |x0|) (it diverges)."""
SUB = 4
"""Sub-steps per redone step of "exact-actuator" (and its ``span`` > 1)."""
DEPTH = 5
"""Its refinement levels below the observation step: the finest sub-step dt / 4^5
(9.8 us at the pendulum's 10 ms; with 4 levels, 39 us, a rate-limit kink left
2.6e-6 of V(0) on a two-input loop, docs/decisions.md §14.10)."""
RICHARDSON: float | None = (SUB**4 - 1) / 64
"""Richardson's test of a group of sub-steps (``_ExactActuator.advance``): the
SUB sub-steps that redo a step rejected for its error estimate alone are kept
when their end lies within this times the tolerance of that step's end. ETDRK4
is of order 4, so their error is about 1 / (SUB^4 - 1) of the difference: about
1/64 of the tolerance (1/16 put V 9.5e-7 of V(0) off LSODA on pendulum exp-1,
docs/decisions.md §14.13). None: no groups, every sub-step on its own estimate."""
ROUGH, KINK = 1, 2
"""Bits of a step's redo code: the error estimate too large; a mode switched."""
SPANS = (1, SUB, SUB**2)
"""``simulate_batch``'s ``span``: observation steps per integration step."""
ETOL = 3e-7
"""Its error tolerance, largest entry of |y_ETDRK4 - y_ETD2| per row size."""
WEIGHTED_ETOL = 5e-6
"""The same in a ``weight``'s norm (the DA's P): ||y_4 - y_2||_W <= this times
max(||y0||_W, ||y1||_W). Measured on pendulum exp-1 at span 16 (docs/decisions.md
§14.10): V within 4e-7 of V(0) of LSODA along 64 runs of 10 s."""


def simulate(
    loop: ClosedLoop,
    x0: Array,
    t_end: float,
    state_names: tuple[str, ...],
    w: Array | None = None,
    n_points: int = 1001,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    progress: Callable[[str, float], None] | None = None,
) -> Trace:
    """One accurate run with LSODA.

    ``progress(phase, fraction)``, if given, is called at the start and then at
    most every 50 ms of wall time with the fraction of ``t_end`` integrated; an
    exception it raises (a job's Cancel) stops the run.
    """
    x0 = np.asarray(x0, dtype=float)
    wb = None if w is None else np.atleast_2d(w)
    t_eval = np.linspace(0.0, t_end, n_points)

    last = [time.monotonic()]
    if progress is not None:
        progress("integrating", 0.0)

    def rhs(t: float, x: Array) -> Array:
        if progress is not None and time.monotonic() - last[0] > 0.05:
            last[0] = time.monotonic()
            progress("integrating", min(1.0, t / t_end))
        return loop.rhs(x[None, :], wb)[0]

    bound = DIVERGED * max(1.0, float(np.max(np.abs(x0))))

    def diverged(t: float, x: Array) -> float:  # a run that blows up stops here
        return bound - float(np.max(np.abs(x))) if np.all(np.isfinite(x)) else -1.0

    diverged.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        x0,
        method="LSODA",
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
        events=diverged,
    )
    X = sol.y.T
    wk = None if wb is None else np.repeat(wb, len(sol.t), axis=0)
    failure = ""
    if not sol.success or len(sol.t) < n_points:
        t_stop = float(sol.t[-1]) if len(sol.t) else 0.0
        why = (
            f"|x| passed {bound:.3g} (diverging)" if sol.status == 1 else sol.message
        )
        failure = (
            f"LSODA stopped at t = {t_stop:.4g} s of {t_end:g} s: {why} "
            "(the trace ends there)"
        )
    return Trace(
        t=sol.t,
        x=X,
        u=loop.input_of(X, wk),
        v=loop.command(X, wk),
        state_names=state_names,
        events=((float(sol.t[-1]) if len(sol.t) else 0.0, failure),) if failure else (),
        failure=failure,
    )


def actuator_flow(
    u0: Array, w: Array, s: float, tau: Array, udot_max: Array | None
) -> Array:
    """Exact solution of the actuator (3.10) for a held command w over time s.

    u' = sat_rate(tau (w - u)): a ramp at the rate limit until |w - u| reaches
    udot_max / tau, then exponential convergence with rate tau.
    """
    d = w - u0
    if udot_max is None:
        return w - d * np.exp(-tau * s)
    c = udot_max / tau
    ad = np.abs(d)
    sg = np.sign(d)
    t1 = np.maximum(ad - c, 0.0) / udot_max
    ramp = u0 + sg * udot_max * np.minimum(s, t1)
    lin = w - np.where(ad > c, sg * c, d) * np.exp(-tau * np.maximum(s - t1, 0.0))
    return np.where(s <= t1, ramp, lin)


def simulate_batch(
    loop: ClosedLoop,
    x0: Array,
    t_end: float,
    dt: float,
    w: Array | None = None,
    observe: Callable[[float, Array, Array | None], bool | None] | None = None,
    every: int = 1,
    method: str = "rk4",
    workers: int = 1,
    weight: Array | None = None,
    span: int = 1,
) -> Array:
    """Batched fixed-step integration from x0 (N, n_hat); returns the final states.

    ``method="rk4"`` integrates the continuous loop (controller and actuator
    included) with classical RK4; ``dt`` must respect the stability limit
    (``stable_step``). ``method="sampled"`` is the digital implementation: the
    command is held over each step (sample time ``dt``), the actuator (3.10) is
    integrated exactly over the step (``actuator_flow``), the plant by RK4; it
    stays stable for any tau and allows dt = 10 ms on the pendulum.
    ``method="exact-actuator"`` integrates the same continuous loop as "rk4"
    (command evaluated continuously, not held) with an exponential integrator
    that solves the actuator and the plant's linear part exactly
    (``_ExactActuator``), at the plant's own step (``plant_step``).

    ``observe(t, x, xdot)`` is called every ``every`` steps (and at t = 0);
    returning True stops the run early. ``workers > 1`` splits the batch over
    forked processes (Linux; not from a multi-threaded server), only without
    ``observe``.

    Two options of "exact-actuator" (the verification's Monte-Carlo uses both,
    docs/decisions.md §14.10): ``weight`` (an SPD (n_hat, n_hat) matrix, the
    DA's P) measures the error estimate in its norm instead of the largest
    entry, relative to the state's own norm, with its own tolerance
    ``WEIGHTED_ETOL``; ``span`` (1, 4 or 16) integrates ``span`` observation steps
    ``dt`` at a time and gives the states in between by the method's continuous
    extension (or, for a run that is sub-stepped, from its sub-steps); there
    ``observe`` gets ``xdot = None``. Both only act on "exact-actuator" (and a
    loop with an actuator); the other methods ignore them.
    """
    x = np.array(x0, dtype=float)
    if method not in ("rk4", "sampled", "exact-actuator"):
        raise ValueError(
            f"method = {method!r}: use 'rk4', 'sampled' or 'exact-actuator'"
        )
    if span not in SPANS:
        raise ValueError(f"span = {span}: must be one of {SPANS}")
    if weight is not None:
        weight = np.asarray(weight, dtype=float)
        if weight.shape != (x.shape[1], x.shape[1]):
            raise ValueError(
                f"weight: shape {weight.shape}, need ({x.shape[1]}, {x.shape[1]})"
            )
        if not (np.allclose(weight, weight.T) and np.linalg.eigvalsh(weight)[0] > 0):
            raise ValueError("weight: must be symmetric positive definite")
    if method != "rk4" and loop.tau is None:
        method = "rk4"  # no actuator state: the continuous loop is not stiff from it
    steps = int(np.ceil(t_end / dt - 1e-9))
    if workers > 1 and observe is None and len(x) >= 2 * workers:
        parts = np.array_split(np.arange(len(x)), workers)
        return np.concatenate(
            run_forked(
                lambda p: simulate_batch(
                    loop,
                    x[p],
                    t_end,
                    dt,
                    None if w is None else w[p],
                    None,
                    1,
                    method,
                    1,
                    weight,
                    span,
                ),
                parts,
            )
        )
    # the per-step matmuls are small ((N, 5) @ (5, 5)): BLAS threads only fight
    # over the cores (and with the forked or dask workers), one thread is fastest
    with np.errstate(over="ignore", invalid="ignore"), threadpool_limits(1, "blas"):
        if method == "exact-actuator":
            return _exact(loop, x, w, steps, dt, observe, every, weight, span)
        run = _rk4 if method == "rk4" else _sampled
        return run(loop, x, w, steps, dt, observe, every)


def _rk4(loop, x, w, steps, dt, observe, every):  # noqa: ANN001, ANN202
    f = loop.rhs
    for k in range(steps):
        k1 = f(x, w)
        if observe is not None and k % every == 0 and observe(k * dt, x, k1):
            return x
        k2 = f(x + 0.5 * dt * k1, w)
        k3 = f(x + 0.5 * dt * k2, w)
        k4 = f(x + dt * k3, w)
        x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    if observe is not None:
        observe(steps * dt, x, f(x, w))
    return x


def _sampled(loop, x, w, steps, dt, observe, every):  # noqa: ANN001, ANN202
    n, tau, rate = loop.n, loop.tau, loop.udot_max
    field = loop.plant_field
    xp, u = x[:, :n].copy(), x[:, n:].copy()
    for k in range(steps):
        cmd = saturate(loop.command(np.concatenate([xp, u], axis=1), w), loop.u_max)
        if observe is not None and k % every == 0:
            udot = (
                np.clip(tau * (cmd - u), -rate, rate)
                if rate is not None
                else tau * (cmd - u)
            )
            xh = np.concatenate([xp, u], axis=1)
            if observe(k * dt, xh, np.concatenate([field(xp, u, w), udot], axis=1)):
                return xh
        um = actuator_flow(u, cmd, 0.5 * dt, tau, rate)
        ue = actuator_flow(u, cmd, dt, tau, rate)
        k1 = field(xp, u, w)
        k2 = field(xp + 0.5 * dt * k1, um, w)
        k3 = field(xp + 0.5 * dt * k2, um, w)
        k4 = field(xp + dt * k3, ue, w)
        xp = xp + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        u = ue
    xh = np.concatenate([xp, u], axis=1)
    if observe is not None:
        observe(steps * dt, xh, loop.rhs(xh, w))
    return xh


def plant_step(
    loop: ClosedLoop, A: Array, B: Array, dt_max: float = 0.01, z: float = 1.5
) -> float:
    """The step of ``method="exact-actuator"``: z / spectral radius of the plant part.

    The actuator (3.10) is integrated exactly, so tau does not limit the step;
    the radius is taken over the plant blocks of the vertices and their loops
    closed through an ideal actuator (u = F x), A_i + B_i F_j on the plant
    states (A, B of the augmented model (3.11), or of the plant itself). On
    the pendulum (friction pole -142 1/s) this gives 10 ms; the
    pole itself is in the exact linear part, z bounds what the remainder sees.
    """
    if loop.tau is None:
        return stable_step(loop, A, B, dt_max)
    n = loop.n
    r = loop.gains.shape[0]
    mats = []
    for i in range(A.shape[0]):
        Ap = A[i][:n, :n]
        Bp = A[i][:n, n:] if A.shape[1] > n else B[i]  # augmented (3.11) or plant
        mats.append(Ap)
        mats.append(Ap + Bp @ loop.gains[i % r][:, :n])
    rho = max(float(np.max(np.abs(np.linalg.eigvals(M)))) for M in mats)
    return min(dt_max, z / rho) if rho > 0 else dt_max


def _row_max_abs(a: Array) -> Array:
    """max_j |a_ij| per row, column by column.

    The same values as np.max(np.abs(a), axis=1), ~10x faster on (N, 5) rows
    (a reduction along the short, contiguous axis is slow in numpy). NaN
    propagates as there (np.maximum).
    """
    out = np.abs(a[:, 0])
    for j in range(1, a.shape[1]):
        np.maximum(out, np.abs(a[:, j]), out=out)
    return out


def _phi(hL: Array) -> tuple[Array, Array, Array, Array]:
    """exp(hL) and phi_1..3(hL) from one matrix exponential (Sidje's block trick)."""
    k = hL.shape[0]
    M = np.zeros((4 * k, 4 * k))
    M[:k, :k] = hL
    for j in range(3):
        M[j * k : (j + 1) * k, (j + 1) * k : (j + 2) * k] = np.eye(k)
    E = expm(M)
    return E[:k, :k], E[:k, k : 2 * k], E[:k, 2 * k : 3 * k], E[:k, 3 * k :]


def _etd_coeffs(L: Array, h: float) -> dict[str, Array]:
    """Hochbruck-Ostermann ETDRK4 (stiff order 4) coefficients, transposed for rows.

    Stages at c = (0, 1/2, 1/2, 1, 1/2); phi_{j,i} = phi_j(c_i h L).
    """
    E, p1, p2, p3 = _phi(h * L)
    E2, q1, q2, q3 = _phi(0.5 * h * L)
    a52 = 0.5 * q2 - p3 + 0.25 * p2 - 0.5 * q3
    a54 = 0.25 * q2 - a52
    c = {
        "E": E,
        "E2": E2,
        "a21": 0.5 * q1,
        "a31": 0.5 * q1 - q2,
        "a32": q2,
        "a41": p1 - 2 * p2,
        "a42": p2,
        "a51": 0.5 * q1 - 2 * a52 - a54,
        "a52": a52,
        "a54": a54,
        "b1": p1 - 3 * p2 + 4 * p3,
        "b4": -p2 + 4 * p3,
        "b5": 4 * p2 - 8 * p3,
        "l1": p1 - p2,  # ETD2 from the end stage: the embedded error estimate
        "l4": p2,
    }
    return {k: (v if k in ("E", "E2") else h * v).T.copy() for k, v in c.items()}


def _dense_coeffs(L: Array, h: float, theta: float) -> dict[str, Array]:
    """The continuous extension of ``_etd_coeffs``'s method at t0 + theta h.

    y(theta h) = exp(theta h L) y0 + h (b1(theta) N0 + b4(theta) N4 + b5(theta) N5)
    with b1 = theta phi1 - 3 theta^2 phi2 + 4 theta^3 phi3, b4 = -theta^2 phi2 +
    4 theta^3 phi3, b5 = 4 theta^2 phi2 - 8 theta^3 phi3, phi_j = phi_j(theta h L):
    the exponential order conditions up to order 3 on the stages c = 0, 1, 1/2
    (at theta = 1 the method's own weights), transposed for rows; "l1", "l4"
    give ETD2's extension from stages 0 and 1, for the error estimate.
    """
    E, p1, p2, p3 = _phi(theta * h * L)
    t1, t2, t3 = theta, theta**2, theta**3
    c = {
        "b1": t1 * p1 - 3 * t2 * p2 + 4 * t3 * p3,
        "b4": -t2 * p2 + 4 * t3 * p3,
        "b5": 4 * t2 * p2 - 8 * t3 * p3,
        "l1": t1 * p1 - t2 * p2,  # ETD2's extension: the error estimate
        "l4": t2 * p2,
    }
    out = {k: (h * v).T.copy() for k, v in c.items()}
    out["E"] = E.T.copy()
    return out


class _ExactActuator:
    """Exponential integrator of a loop with an actuator (3.10): "exact-actuator".

    The loop is split x_hat' = L_k x_hat + N(x_hat) with L_k linear and exact
    (ETD, matrix exponentials): the plant's Jacobian at the origin and the
    actuator's own dynamics in the mode k of each run and input channel:

    * k = 0 (command unsaturated, rate free): u' = T (F_0 x_hat - u) + remainder;
    * k = 1 (command saturated, rate free): u' = -T u + T sat(v);
    * k = 2 (rate limited): u' = +-udot_max, L has no u row.

    N = f - L_k x_hat is the exact remainder, so the split changes nothing but
    the stiffness N carries. A run whose mode (or the sign of its saturation)
    changes inside a step (a kink: saturation or rate limit switching), or
    whose embedded error estimate |y_4 - y_ETD2| exceeds ``etol`` times its
    size (the fast start of a run), is redone from the step's start in ``sub``
    sub-steps, recursively ``depth`` levels deep (finest step dt / sub^depth).
    Sub-steps that redo a sub-step rejected for its estimate alone are kept
    without their own estimates when they end within ``RICHARDSON`` x etol of
    it (Richardson's test of the order-4 method, ``advance``).
    """

    def __init__(
        self,
        loop: ClosedLoop,
        dt: float,
        w: Array | None,
        sub: int = SUB,
        depth: int = DEPTH,
        etol: float | None = None,
        weight: Array | None = None,
    ) -> None:
        if etol is None:
            etol = ETOL if weight is None else WEIGHTED_ETOL
        self.loop, self.dt, self.sub, self.depth, self.etol = loop, dt, sub, depth, etol
        # ||z||_W = |z @ chol| with W = chol chol^T
        self.chol = None if weight is None else np.linalg.cholesky(weight)
        n, m = loop.n, loop.m
        self.n, self.m = n, m
        nh = n + m
        self.tau = np.asarray(loop.tau, dtype=float)
        self.rate = None if loop.udot_max is None else np.asarray(loop.udot_max, float)
        w0 = None if w is None else np.full((1, w.shape[1]), 1.0 / w.shape[1])
        eps = 1e-6
        J = np.zeros((n, nh))
        F0 = np.zeros((m, nh))
        for j in range(nh):
            e = np.zeros((1, nh))
            e[0, j] = eps
            J[:, j] = (
                loop.plant_field(e[:, :n], e[:, n:], w0)
                - loop.plant_field(-e[:, :n], -e[:, n:], w0)
            )[0] / (2 * eps)
            F0[:, j] = (loop.command(e, w0) - loop.command(-e, w0))[0] / (2 * eps)
        self.J, self.F0 = J, F0
        self._L: dict[tuple[int, ...], Array] = {}
        self._C: dict[tuple[tuple[int, ...], float], dict[str, Array]] = {}
        self._D: dict[tuple[tuple[int, ...], float, int], list[dict[str, Array]]] = {}

    def L(self, kinds: tuple[int, ...]) -> Array:
        if kinds not in self._L:
            n, m = self.n, self.m
            L = np.zeros((n + m, n + m))
            L[:n] = self.J
            for c, k in enumerate(kinds):
                if k == 0:
                    L[n + c] = self.tau[c] * self.F0[c]
                    L[n + c, n + c] -= self.tau[c]
                elif k == 1:
                    L[n + c, n + c] = -self.tau[c]
            self._L[kinds] = L
        return self._L[kinds]

    def coeffs(self, kinds: tuple[int, ...], h: float) -> dict[str, Array]:
        key = (kinds, h)
        if key not in self._C:
            C = _etd_coeffs(self.L(kinds), h)
            LT = np.ascontiguousarray(self.L(kinds).T)  # no views in matmuls
            C["LT"] = LT
            self._C[key] = C
        return self._C[key]

    def dense(
        self, kinds: tuple[int, ...], h: float, marks: int
    ) -> list[dict[str, Array]]:
        """The continuous extension's coefficients at theta = j / marks, j < marks."""
        key = (kinds, h, marks)
        if key not in self._D:
            L = self.L(kinds)
            self._D[key] = [_dense_coeffs(L, h, j / marks) for j in range(1, marks)]
        return self._D[key]

    def field(self, y: Array, w: Array | None) -> tuple[Array, Array]:
        """(x_hat', mode class (N, m) int8): rate-limited +-3, saturated +-1, else 0.

        Written into one output array (no concatenate); the class comes from
        comparisons (no sign, abs or where).
        """
        loop, n = self.loop, self.n
        v = loop.command(y, w)
        out = np.empty_like(y)
        cls = np.empty(v.shape, np.int8)
        # input by input on 1-D columns: numpy's ops over (N, m) rows with a
        # (m,) row broadcast run several times slower
        for c in range(self.m):
            vc, umax = v[:, c], float(loop.u_max[c])
            d = np.maximum(vc, -umax)  # contiguous, written to out once
            np.minimum(d, umax, out=d)  # = np.clip(v, -u_max, u_max)
            d -= y[:, n + c]
            d *= self.tau[c]
            k = cls[:, c]
            np.subtract((vc > umax).view(np.int8), (vc < -umax).view(np.int8), out=k)
            if self.rate is not None:
                rate = float(self.rate[c])
                np.copyto(k, 3, where=d > rate)
                np.copyto(k, -3, where=d < -rate)
                np.minimum(d, rate, out=d)
                np.maximum(d, -rate, out=d)
            out[:, n + c] = d
        out[:, :n] = loop.plant_field(y[:, :n], y[:, n:], w)
        return out, cls

    def step(self, y, f0, c0, w, h, dense=0, level=None):  # noqa: ANN001, ANN201, PLR0913
        """One ETDRK4 step of every row: (y1, f(y1), class(y1), redo code), and
        with ``dense`` = k > 1 the states at t0 + j h / k, j < k ((k - 1, N, n_hat)).

        ``level`` (N,) int: row i steps h / sub^level[i] (None: every row h).
        Rows of one mode and level are one group of the same coefficients; all
        groups go through one ``_group`` call (one field evaluation per stage
        for every row, whatever its group)."""
        a = np.abs(c0)
        if self.m == 1 and level is None:
            k0 = int(a[0, 0])
            if np.all(a[:, 0] == k0):  # one mode for all rows (the common case)
                kinds = (2 if k0 == 3 else k0,)
                return self._group(y, f0, c0, w, ((0, len(y), kinds, h),), dense)
        kind = np.where(a == 3, 2, a).astype(np.int64)
        key = kind[:, 0] if self.m == 1 else kind @ (3 ** np.arange(self.m))
        if level is not None:
            key = key + 3**self.m * level
        lv0 = 0 if level is None else int(level[0])
        if np.all(key == key[0]):
            kinds = tuple(int(k) for k in kind[0])
            return self._group(
                y, f0, c0, w, ((0, len(y), kinds, h / self.sub**lv0),), dense
            )
        order = np.argsort(key, kind="stable")
        ks = key[order]
        cuts = [0, *(np.flatnonzero(ks[1:] != ks[:-1]) + 1).tolist(), len(y)]
        plan = []
        for s, e in zip(cuts[:-1], cuts[1:], strict=True):
            i = order[s]
            lv = 0 if level is None else int(level[i])
            plan.append((s, e, tuple(int(k) for k in kind[i]), h / self.sub**lv))
        out = self._group(
            y[order], f0[order], c0[order], None if w is None else w[order], plan, dense
        )
        res = []
        for k, part in enumerate(out):
            back = np.empty_like(part)
            if k == 4:  # mids: (dense - 1, N, n_hat)
                back[:, order] = part
            else:
                back[order] = part
            res.append(back)
        return tuple(res)

    def _group(self, y, f0, c0, w, plan, dense=0):  # noqa: ANN001, ANN202, PLR0913
        """The step of rows grouped by ``plan`` (Hochbruck-Ostermann ETDRK4):
        ((start, end, kinds, h), ...), each group a contiguous run of rows in
        one mode ``kinds`` with its own step h; the field is evaluated once per
        stage for all of them."""
        if dense and any(g[3] != plan[0][3] for g in plan):
            raise ValueError("dense output needs one step h for every row")
        groups = [(slice(s, e), self.coeffs(k, hh)) for s, e, k, hh in plan]
        if dense:
            denses = [self.dense(k, hh, dense) for s, e, k, hh in plan]
        if len(groups) == 1:
            C0 = groups[0][1]

            def mm(z: Array, name: str, j: int | None = None) -> Array:
                return z @ (C0[name] if j is None else denses[0][j][name])
        else:

            def mm(z: Array, name: str, j: int | None = None) -> Array:
                out = np.empty_like(z)
                for g, (sl, C) in enumerate(groups):
                    M = C[name] if j is None else denses[g][j][name]
                    np.matmul(z[sl], M, out=out[sl])
                return out

        one = c0.shape[1] == 1
        kink = np.zeros(len(y), bool)

        def switched(cz: Array) -> Array:
            return (cz[:, 0] != c0[:, 0]) if one else np.any(cz != c0, axis=1)

        def rem(z: Array) -> Array:
            fz, cz = self.field(z, w)
            kink[:] |= switched(cz)
            fz -= mm(z, "LT")
            return fz

        N0 = f0 - mm(y, "LT")
        yE2 = mm(y, "E2")
        Na = rem(yE2 + mm(N0, "a21"))
        Nb = rem(yE2 + mm(N0, "a31") + mm(Na, "a32"))
        yE = mm(y, "E")
        Nab = Na + Nb
        Nc = rem(yE + mm(N0, "a41") + mm(Nab, "a42"))
        Nd = rem(yE2 + mm(N0, "a51") + mm(Nab, "a52") + mm(Nc, "a54"))
        yn = yE + mm(N0, "b1") + mm(Nc, "b4") + mm(Nd, "b5")
        low = yE + mm(N0, "l1") + mm(Nc, "l4")  # ETD2: the error estimate
        fn, cn = self.field(yn, w)
        kink |= switched(cn)
        size0 = self._size(y)
        rough = self._rejects(yn, low, size0)
        if not dense:
            return yn, fn, cn, _redo_code(kink, rough)
        # the states inside the step, each held to the same error estimate
        mids = np.empty((dense - 1, *y.shape))
        for j in range(dense - 1):
            yEt = mm(y, "E", j)
            mids[j] = yEt + mm(N0, "b1", j) + mm(Nc, "b4", j) + mm(Nd, "b5", j)
            est = yEt + mm(N0, "l1", j) + mm(Nc, "l4", j)
            rough |= self._rejects(mids[j], est, size0)
        return yn, fn, cn, _redo_code(kink, rough), mids

    def _size(self, y: Array) -> Array:
        """Each row's size for ``_rejects``: its largest entry, or its squared
        ``weight`` norm."""
        return _row_max_abs(y) if self.chol is None else _row_sq(y @ self.chol)

    def _rejects(
        self, y1: Array, low: Array, size0: Array, factor: float = 1.0
    ) -> Array:
        """Rows whose error estimate |y1 - low| exceeds etol of their size (the
        largest entry, or the ``weight``'s norm, of the step's start, ``size0``
        from ``_size``, and of y1)."""
        tol = self.etol * factor
        if self.chol is None:
            scale = size0 + _row_max_abs(y1)
            return ~(_row_max_abs(y1 - low) <= tol * scale)
        size = np.maximum(size0, _row_sq(y1 @ self.chol))
        return ~(_row_sq((y1 - low) @ self.chol) <= tol**2 * size)

    def advance(self, y, f0, c0, w, h=None, depth=None, marks=0):  # noqa: ANN001, ANN201, PLR0913
        """One step h (default dt) of every row: (y1, f(y1), class(y1), mids),
        mids None, or with ``marks`` = k > 1 (a power of sub, at most sub^depth)
        the states at h / k, 2 h / k, ... ((k - 1, N, n_hat): the continuous
        extension where the step is accepted, the sub-steps' ends where it is
        redone).

        A row with a kink (or a large error estimate) is redone from the step's
        start in ``sub`` sub-steps, recursively down to ``depth`` levels: the
        sub-step that holds the kink is split again, the others are accepted.
        The recursion is walked for every redone row at once, in rounds: each
        row keeps its own offset and level, and a round steps every unfinished
        row once, at its own level and in its own mode, in one ``step`` call
        (one field evaluation per stage for all of them, whatever their offset:
        the loop is autonomous, so the coefficients depend on the step only).
        Per row this is the depth-first order: a rejected sub-step goes one
        level down, an accepted one that completes its parent's goes back up.

        A sub-step rejected for its error estimate alone (no kink) opens a
        group: its ``sub`` sub-steps are kept without their own estimates (a
        kink in one still refines it) if their end lies within ``RICHARDSON`` x
        etol of the rejected sub-step's end. ETDRK4 is of order 4, so their
        error is about 1 / (sub^4 - 1) of that difference: below etol / 64. If
        not, the row goes back to the group's start and takes the sub-steps on
        their own estimates, as without groups (docs/decisions.md §14.13).
        """
        h = self.dt if h is None else h
        depth = self.depth if depth is None else depth
        sub = self.sub
        out = self.step(y, f0, c0, w, h, dense=marks)
        y1, f1, c1 = out[:3]
        mids = out[4] if marks else None
        # the start, not the end: a long step can blow up where its sub-steps
        # do not (a far start across the rate-limited ramp, at span 16)
        redo = (out[3] != 0) & (_row_max_abs(y) < DIVERGED)
        if depth == 0 or not redo.any():
            return y1, f1, c1, mids
        idx = np.flatnonzero(redo)
        ys, fs, cs = y[idx], f0[idx], c0[idx]
        ws = None if w is None else w[idx]
        unit = sub**depth  # the finest sub-steps in h
        at = np.zeros(len(idx), np.int64)  # offset, in finest sub-steps
        # with marks, a redone row starts at the marks' level (no step across one)
        first = max(1, round(np.log(marks) / np.log(sub))) if marks else 1
        if marks and (sub**first != marks or marks > unit):
            raise ValueError(f"marks = {marks}: must be sub^k <= sub^depth")
        level = np.full(len(idx), first, np.int64)
        todo = np.ones(len(idx), bool)
        # a sub-step rejected for its error estimate alone opens a group: its
        # sub sub-steps are kept without their own estimates (kinks still
        # refine) if at its end they agree with it (Richardson); else the row
        # goes back to the group's start and steps them on their own estimates
        group = np.full(len(idx), -1, np.int64)  # the group's level, -1: none
        g_at = np.zeros(len(idx), np.int64)  # its start (its end: one step up)
        g_ref, g_y, g_f, g_c = (np.empty_like(a) for a in (ys, ys, fs, cs))
        while todo.any():
            # every unfinished row one sub-step at its own level, in one call
            sel = np.flatnonzero(todo)
            lv = level[sel]
            wsel = None if ws is None else ws[sel]
            y2, f2, c2, code = self.step(ys[sel], fs[sel], cs[sel], wsel, h, level=lv)
            rough = code == ROUGH
            bad = ((code & KINK) != 0) | (rough & (group[sel] != lv))
            bad &= _row_max_abs(ys[sel]) < DIVERGED
            bad[lv == depth] = False
            # (not above the finest level: its sub-steps are kept anyway)
            opens = bad & rough & (group[sel] < 0) & (lv + 1 < depth)
            if RICHARDSON is not None and opens.any():
                o = sel[opens]
                group[o] = lv[opens] + 1
                g_at[o] = at[o]
                g_ref[o], g_y[o], g_f[o], g_c[o] = y2[opens], ys[o], fs[o], cs[o]
            ok = sel[~bad]
            ys[ok], fs[ok], cs[ok] = y2[~bad], f2[~bad], c2[~bad]
            at[ok] += unit // sub ** level[ok]
            level[sel[bad]] += 1
            if marks:
                done = ok[(at[ok] % (unit // marks) == 0) & (at[ok] < unit)]
                mids[at[done] * marks // unit - 1, idx[done]] = ys[done]
            e = ok[group[ok] >= 0]
            e = e[at[e] == g_at[e] + unit // sub ** (group[e] - 1)]  # groups' ends
            if len(e):
                far = self._rejects(ys[e], g_ref[e], self._size(g_y[e]), RICHARDSON)
                back = e[far]
                ys[back], fs[back], cs[back] = g_y[back], g_f[back], g_c[back]
                at[back], level[back] = g_at[back], group[back]
                group[e] = -1
                ok = np.setdiff1d(ok, back, assume_unique=True)
            for _ in range(depth - first):  # completed parents: levels up
                lo = level[ok]
                up = ok[(lo > first) & (at[ok] % (unit // sub ** (lo - 1)) == 0)]
                if len(up) == 0:
                    break
                level[up] -= 1
            todo[ok[at[ok] >= unit]] = False
        y1[idx], f1[idx], c1[idx] = ys, fs, cs
        return y1, f1, c1, mids


def _redo_code(kink: Array, rough: Array) -> Array:
    """Each row's redo code (uint8): ``KINK`` | ``ROUGH`` bits, 0 to keep."""
    code = rough.astype(np.uint8)
    code[kink] |= KINK
    return code


def span_depth(span: int) -> int:
    """Refinement levels of a step of ``span`` observation steps: the finest
    sub-step stays dt / SUB^DEPTH whatever the span."""
    return DEPTH + round(np.log(span) / np.log(SUB))


def _row_sq(a: Array) -> Array:
    """sum_j a_ij^2 per row, column by column (see ``_row_max_abs``)."""
    out = np.square(a[:, 0])
    for j in range(1, a.shape[1]):
        out += np.square(a[:, j])
    return out


def _exact(loop, x, w, steps, dt, observe, every, weight=None, span=1):  # noqa: ANN001, ANN202, PLR0913
    """The "exact-actuator" run: one step per observation step dt, or (span > 1)
    one step per ``span`` of them, the states between from ``advance(marks=)``."""
    ea = _ExactActuator(loop, dt * span, w, depth=span_depth(span), weight=weight)
    f, c = ea.field(x, w)
    k = 0
    while k + span <= steps and span > 1:
        if observe is not None and k % every == 0 and observe(k * dt, x, f):
            return x
        x1, f, c, mids = ea.advance(x, f, c, w, marks=span)
        for j in range(1, span):
            seen = observe is not None and (k + j) % every == 0
            if seen and observe((k + j) * dt, mids[j - 1], None):
                return mids[j - 1]
        x, k = x1, k + span
    for i in range(k, steps):  # span 1, or the last steps short of a span
        if observe is not None and i % every == 0 and observe(i * dt, x, f):
            return x
        x, f, c, _ = ea.advance(x, f, c, w, dt, DEPTH)
    if observe is not None:
        observe(steps * dt, x, f)
    return x
