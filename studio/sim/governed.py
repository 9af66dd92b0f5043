"""Closed-loop runs with a set point and a reference governor (Sec. 6.1).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tsstudio.arrays import Array
from tsstudio.sim.loop import ClosedLoop
from tsstudio.sim.trace import Trace

__all__ = ["simulate_governed"]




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
    progress: Callable[[str, float], None] | None = None,
) -> Trace:
    """One run with a set point: a governor's temporary point (Sec. 6.1), or x_d.

    The governor (anything with ``step(x) -> (x_t, u_t, c, event)``) is sampled
    every ``every`` RK4 steps of ``dt`` and its set point held in between;
    without one the controller acts on x_d directly (the thesis's "without GINA").
    ``progress(phase, fraction)``, if given, is called about every 1 % of the
    steps; an exception it raises (a job's Cancel) stops the run.
    """
    x = np.array(x0, dtype=float)[None, :]
    steps = int(np.ceil(t_end / dt - 1e-9))
    rec_every = max(1, int(round(record_dt / dt)))
    report_every = max(1, steps // 100)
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
            if progress is not None and k % report_every == 0:
                progress("simulating", k / max(steps, 1))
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
