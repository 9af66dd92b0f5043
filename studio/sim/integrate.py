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

from tsstudio.arrays import Array
from tsstudio.model.tsmodel import actuator_gain
from tsstudio.sim.loop import ClosedLoop, saturate
from tsstudio.sim.parallel import run_forked
from tsstudio.sim.trace import Trace

__all__ = ["actuator_flow", "simulate", "simulate_batch", "stable_step"]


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
