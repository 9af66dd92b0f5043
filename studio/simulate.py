"""Closed loops with the actuator (3.10), both saturations and a T-S controller.

One model code serves a single accurate run (LSODA, scipy) and batched runs
(vectorised fixed-step RK4 over a leading batch axis). The controller is the
T-S state feedback v = sum_j h_j(z_c) F_j x (2.16), (3.13), optionally about a
set point: v = u_t + sum_j h_j F_j (x - x_t) (Sec. 6.1).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from plants.base import Plant

__all__ = [
    "ClosedLoop",
    "Trace",
    "actuator_flow",
    "random_weights",
    "run_forked",
    "saturate",
    "simulate",
    "simulate_batch",
    "simulate_governed",
    "stable_step",
]

Array = NDArray[np.float64]
WeightsFn = Callable[[Array], Array]


def saturate(v: Array, limit: Array) -> Array:
    """sigma(v)_i = sign(v_i) min(|v_i|, limit_i), (2.21)."""
    return np.clip(v, -limit, limit)


@dataclass(frozen=True, slots=True)
class ClosedLoop:
    """The nonlinear closed loop of a design.

    Attributes
    ----------
    n : int
        Plant states; the loop state is [x; u] (n + m) when ``tau`` is set.
    m : int
    gains : (r, m, n_hat) float
        F_j of the controller.
    controller_weights : callable (N, n_hat) -> (N, r), or None
        Controller blending h_j(z_c); None means the per-sample weights ``w``
        passed to ``rhs`` (a vertex plant without membership functions).
    controller_blend : callable (x_hat (N, n_hat), G (N, r, m)) -> (N, m), optional
        The same blending applied directly, sum_j h_j G_j (faster for SE-NL).
    plant_field : callable (x (N, n), u (N, m), w) -> (N, n)
        The plant's own vector field (the original nonlinear system).
    u_max, tau, udot_max : (m,) float
        Amplitude limit, actuator inverse time constants and rate limit;
        ``tau`` None means no actuator model (amplitude saturation only).
    """

    n: int
    m: int
    gains: Array
    controller_weights: WeightsFn | None
    plant_field: Callable[[Array, Array, Array | None], Array]
    u_max: Array
    tau: Array | None = None
    udot_max: Array | None = None
    controller_blend: Callable[[Array, Array], Array] | None = None

    @property
    def n_hat(self) -> int:
        return self.n + (self.m if self.tau is not None else 0)

    @classmethod
    def for_plant(
        cls,
        plant: Plant,
        gains: Array,
        controller_weights: WeightsFn,
        u_max: Array,
        tau: Array | None = None,
        udot_max: Array | None = None,
        controller_blend: Callable[[Array, Array], Array] | None = None,
    ) -> ClosedLoop:
        """Closed loop of a Plant's own nonlinear vector field."""
        return cls(
            controller_blend=controller_blend,
            n=plant.n,
            m=plant.m,
            gains=np.asarray(gains, dtype=float),
            controller_weights=controller_weights,
            plant_field=lambda x, u, w: plant.vector_field(x, u),
            u_max=np.asarray(u_max, dtype=float),
            tau=None if tau is None else np.asarray(tau, dtype=float),
            udot_max=None if udot_max is None else np.asarray(udot_max, dtype=float),
        )

    @classmethod
    def for_vertices(
        cls,
        A: Array,
        B: Array,
        gains: Array,
        u_max: Array,
        tau: Array | None = None,
        udot_max: Array | None = None,
    ) -> ClosedLoop:
        """Loop of a vertex plant x' = sum_i w_i (A_i x + B_i u), w per sample."""
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float)

        def field(x: Array, u: Array, w: Array | None) -> Array:
            if w is None and A.shape[0] == 1:
                w = np.ones((x.shape[0], 1))  # a linear plant
            if w is None:
                raise ValueError("a vertex plant needs per-sample weights w")
            return np.einsum("nr,rij,nj->ni", w, A, x) + np.einsum(
                "nr,rij,nj->ni", w, B, u
            )

        return cls(
            n=A.shape[1],
            m=B.shape[2],
            gains=np.asarray(gains, dtype=float),
            controller_weights=None,
            plant_field=field,
            u_max=np.asarray(u_max, dtype=float),
            tau=None if tau is None else np.asarray(tau, dtype=float),
            udot_max=None if udot_max is None else np.asarray(udot_max, dtype=float),
        )

    def weights(self, xh: Array, w: Array | None = None) -> Array:
        if self.controller_weights is None:
            if w is None and self.gains.shape[0] == 1:
                return np.ones((xh.shape[0], 1))  # linear feedback
            if w is None:
                raise ValueError("controller weights w are required for this loop")
            return w
        return self.controller_weights(xh)

    def command(
        self,
        xh: Array,
        w: Array | None = None,
        x_t: Array | None = None,
        u_t: Array | None = None,
    ) -> Array:
        """Controller output v = u_t + sum_j h_j F_j (x_hat - x_t), (2.16)/(3.13)."""
        e = xh if x_t is None else xh - x_t
        r, m, nh = self.gains.shape
        g = (e @ self.gains.reshape(r * m, nh).T).reshape(-1, r, m)
        if self.controller_blend is not None and w is None:
            v = self.controller_blend(xh, g)
        else:
            v = np.einsum("nr,nrm->nm", self.weights(xh, w), g)
        return v if u_t is None else v + u_t

    def rhs(
        self,
        xh: Array,
        w: Array | None = None,
        x_t: Array | None = None,
        u_t: Array | None = None,
    ) -> Array:
        """Time derivative of the loop state, batched: (N, n_hat) -> (N, n_hat)."""
        v = self.command(xh, w, x_t, u_t)
        if self.tau is None:
            return self.plant_field(xh, saturate(v, self.u_max), w)
        x, u = xh[:, : self.n], xh[:, self.n :]
        udot = self.tau * (saturate(v, self.u_max) - u)
        if self.udot_max is not None:
            udot = saturate(udot, self.udot_max)
        return np.concatenate([self.plant_field(x, u, w), udot], axis=1)

    def input_of(self, xh: Array, w: Array | None = None) -> Array:
        """The plant input: the actuator state, or the saturated command."""
        if self.tau is not None:
            return xh[:, self.n :]
        return saturate(self.command(xh, w), self.u_max)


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
            K = np.hstack([np.zeros((loop.m, loop.n)), -np.diag(loop.tau)])
            mats.append(A[i] + B[i] @ (K + np.diag(loop.tau) @ F))
    rho = max(float(np.max(np.abs(np.linalg.eigvals(M)))) for M in mats)
    if loop.tau is not None:
        rho = max(rho, float(np.max(loop.tau)))
    return min(dt_max, 1.0 / rho) if rho > 0 else dt_max


@dataclass(frozen=True, slots=True)
class Trace:
    """A simulated run: t (K,), x (K, n_hat), u (K, m) plant input, v (K, m) command.

    With a governor also x_t (K, n_hat) the temporary set point, c (K,) its
    interpolation parameter and the governor's events (time, text).
    """

    t: Array
    x: Array
    u: Array
    v: Array
    state_names: tuple[str, ...]
    x_t: Array | None = None
    c: Array | None = None
    events: tuple[tuple[float, str], ...] = ()
    peaks: dict[str, Array] | None = None
    """Running maxima over every integration step: |x| (n_hat,), |u_dot| (m,)."""


def simulate(
    loop: ClosedLoop,
    x0: Array,
    t_end: float,
    state_names: tuple[str, ...],
    w: Array | None = None,
    n_points: int = 1001,
    rtol: float = 1e-7,
    atol: float = 1e-9,
) -> Trace:
    """One accurate run with LSODA."""
    x0 = np.asarray(x0, dtype=float)
    wb = None if w is None else np.atleast_2d(w)
    t_eval = np.linspace(0.0, t_end, n_points)
    sol = solve_ivp(
        lambda t, x: loop.rhs(x[None, :], wb)[0],
        (0.0, t_end),
        x0,
        method="LSODA",
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
    )
    X = sol.y.T
    wk = None if wb is None else np.repeat(wb, len(sol.t), axis=0)
    return Trace(
        t=sol.t,
        x=X,
        u=loop.input_of(X, wk),
        v=loop.command(X, wk),
        state_names=state_names,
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
    observe: Callable[[float, Array, Array], bool | None] | None = None,
    every: int = 1,
    method: str = "rk4",
    workers: int = 1,
) -> Array:
    """Batched fixed-step integration from x0 (N, n_hat); returns the final states.

    ``method="rk4"`` integrates the continuous loop (controller and actuator
    included) with classical RK4; ``dt`` must respect the stability limit
    (``stable_step``). ``method="sampled"`` is the digital implementation: the
    command is held over each step (sample time ``dt``), the actuator (3.10) is
    integrated exactly over the step (``actuator_flow``), the plant by RK4; it
    stays stable for any tau and allows dt = 10 ms on the pendulum.

    ``observe(t, x, xdot)`` is called every ``every`` steps (and at t = 0);
    returning True stops the run early. ``workers > 1`` splits the batch over
    forked processes (Linux; not from a multi-threaded server), only without
    ``observe``.
    """
    x = np.array(x0, dtype=float)
    if method not in ("rk4", "sampled"):
        raise ValueError(f"method = {method!r}: use 'rk4' or 'sampled'")
    if method == "sampled" and loop.tau is None:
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
                ),
                parts,
            )
        )
    run = _rk4 if method == "rk4" else _sampled
    with np.errstate(over="ignore", invalid="ignore"):
        return run(loop, x, w, steps, dt, observe, every)


def run_forked(
    fn: Callable[[Array], Array],
    parts: list[Array],
    parent: Callable[[Array], Array] | None = None,
) -> list[Array]:
    """fn over parts, the first in this process and the others in forked children.

    ``parent`` (default ``fn``) runs the first part, e.g. with progress reports.

    For the batch paths of scripts and workers (CLI, benchmarks, sweeps), not for
    a multi-threaded server: results come back through pipes as .npy data.
    """
    import io
    import os

    children = []
    for part in parts[1:]:
        r, wfd = os.pipe()
        pid = os.fork()
        if pid == 0:  # child: compute, write, leave without cleanup handlers
            os.close(r)
            code = 0
            try:
                buf = io.BytesIO()
                np.save(buf, fn(part))
                with os.fdopen(wfd, "wb") as fh:
                    fh.write(buf.getvalue())
            except BaseException:  # noqa: BLE001 - reported by the parent
                code = 1
            os._exit(code)
        os.close(wfd)
        children.append((pid, r))
    results = [(parent or fn)(parts[0])]
    for pid, r in children:
        with os.fdopen(r, "rb") as fh:
            data = fh.read()
        _, status = os.waitpid(pid, 0)
        if status != 0 or not data:
            raise RuntimeError("a forked simulation worker failed")
        results.append(np.load(io.BytesIO(data)))
    return results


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


def random_weights(r: int, count: int, rng: np.random.Generator) -> Array:
    """Convex weights for a vertex plant: half at vertices, half Dirichlet(1)."""
    w = rng.dirichlet(np.ones(r), size=count)
    corners = rng.integers(0, r, size=count // 2)
    w[: count // 2] = np.eye(r)[corners]
    return w


def simulate_governed(
    loop: ClosedLoop,
    x0: Array,
    t_end: float,
    dt: float,
    state_names: tuple[str, ...],
    governor: object | None = None,
    x_d: Array | None = None,
    u_d: Array | None = None,
    every: int = 1,
    record_dt: float = 1.0 / 30,
) -> Trace:
    """One run with a set point: a governor's temporary point (Sec. 6.1), or x_d.

    The governor (anything with ``step(x) -> (x_t, u_t, c, event)``) is sampled
    every ``every`` RK4 steps of ``dt`` and its set point held in between;
    without one the controller acts on x_d directly (the thesis's "without GINA").
    """
    x = np.array(x0, dtype=float)[None, :]
    steps = int(np.ceil(t_end / dt - 1e-9))
    rec_every = max(1, int(round(record_dt / dt)))
    T, X, XT, C, U, Vc = [], [], [], [], [], []
    events: list[tuple[float, str]] = []
    peak_x = np.abs(x[0]).copy()
    peak_udot = np.zeros(loop.m)
    x_t = np.zeros(loop.n_hat) if x_d is None else np.asarray(x_d, dtype=float)
    u_t = np.zeros(loop.m) if u_d is None else np.asarray(u_d, dtype=float)
    c = 1.0

    def f(z: Array) -> Array:
        return loop.rhs(z, None, x_t[None], u_t[None])

    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps + 1):
            if governor is not None and k % every == 0:
                st = governor.step(x[0])
                x_t, u_t, c = st.x_t, st.u_t, st.c
                if st.event:
                    events.append((k * dt, st.event))
            if k % rec_every == 0 or k == steps:
                T.append(k * dt)
                X.append(x[0].copy())
                XT.append(x_t.copy())
                C.append(c)
                U.append(loop.input_of(x, None)[0])
                Vc.append(loop.command(x, None, x_t[None], u_t[None])[0])
            if k == steps or not np.all(np.isfinite(x)):
                break
            k1 = f(x)
            if loop.tau is not None:
                peak_udot = np.fmax(peak_udot, np.abs(k1[0, loop.n :]))
            k2 = f(x + 0.5 * dt * k1)
            k3 = f(x + 0.5 * dt * k2)
            k4 = f(x + dt * k3)
            x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            peak_x = np.fmax(peak_x, np.abs(x[0]))
            if not np.all(np.isfinite(x)):
                peak_x = np.full_like(peak_x, np.inf)
    return Trace(
        t=np.array(T),
        x=np.array(X),
        u=np.array(U),
        v=np.array(Vc),
        state_names=state_names,
        x_t=np.array(XT),
        c=np.array(C),
        events=tuple(events),
        peaks={"x": peak_x, "udot": peak_udot},
    )
