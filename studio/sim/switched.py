"""Switched closed-loop runs (Ch. 4-5): one plant, several controllers, a law.

The controllers are ClosedLoop objects of one plant that differ in their gains
and controller blending. The command is v = u_t + sum_l w_l(t) v_l(x - x_t),
v_l = sum_j h_j^l(z_c) F_{j,l} (x - x_t) (4.6), with w one-hot for hard
switching, time ramps for smoothing (5.1)-(5.4) (a bridge controller in between
when given) or the RFS weights (5.8). The actuator (3.10) and the saturations
are those of ``ClosedLoop.rhs``: the blended controllers form one composite
ClosedLoop, integrated by the project's integrator (``simulate_batch``, RK4 or
the exact-actuator method) with the law evaluated in its ``observe`` hook.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.sim.integrate import simulate_batch
from tsstudio.sim.loop import ClosedLoop
from tsstudio.sim.trace import Trace

__all__ = ["composite_loop", "simulate_switched"]

SetPoint = Callable[[float, Array, int], tuple[Array, Array | None]]


class _Blend:
    """The mutable part of the composite controller: weights and the set point."""

    def __init__(self, count: int, n_hat: int, m: int, M: Array) -> None:
        self.w = np.zeros(count)
        self.x_t = np.zeros(n_hat)
        self.u_t = np.zeros(m)
        self.M = M
        self.g_t = np.zeros(M.shape[1])

    def set_point(self, x_t: Array, u_t: Array | None) -> None:
        self.x_t = np.asarray(x_t, dtype=float)
        self.u_t = np.zeros_like(self.u_t) if u_t is None else np.asarray(u_t, float)
        self.g_t = self.x_t @ self.M


def _check_loops(loops: Sequence[ClosedLoop]) -> None:
    if len(loops) < 1:
        raise SpecError("loops: at least one controller is needed")
    a = loops[0]
    for k, lp in enumerate(loops):
        same = (
            lp.n == a.n
            and lp.m == a.m
            and lp.n_hat == a.n_hat
            and np.array_equal(lp.u_max, a.u_max)
            and (lp.tau is None) == (a.tau is None)
            and (lp.tau is None or np.array_equal(lp.tau, a.tau))
            and (lp.udot_max is None) == (a.udot_max is None)
            and (lp.udot_max is None or np.array_equal(lp.udot_max, a.udot_max))
        )
        if not same:
            raise SpecError(
                f"loops[{k}]: differs from loops[0] in n, m, n_hat, u_max, tau or "
                "udot_max (the switched loops share one plant and actuator)"
            )
        if lp.controller_weights is None and lp.gains.shape[0] > 1:
            raise SpecError(
                f"loops[{k}]: a vertex plant without membership functions has no "
                "controller blending to switch; build the loops from a Plant"
            )


def composite_loop(
    loops: Sequence[ClosedLoop],
) -> tuple[ClosedLoop, _Blend]:
    """One ClosedLoop whose controller is the weighted sum of ``loops``'s.

    Its gains are all F_{j,l} stacked; its ``controller_blend`` applies
    sum_l w_l sum_j h_j^l F_{j,l} (x - x_t) + u_t with w, x_t, u_t held in the
    returned ``_Blend`` (set between integration steps).
    """
    _check_loops(loops)
    a = loops[0]
    sizes = [lp.gains.shape[0] for lp in loops]
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    gains = np.concatenate([lp.gains for lp in loops], axis=0)
    r_all, m, nh = gains.shape
    M = np.ascontiguousarray(np.reshape(gains, (r_all * m, nh)).T)
    state = _Blend(len(loops), nh, m, M)

    def blend(xh: Array, g: Array) -> Array:
        g = g - state.g_t.reshape(1, r_all, m)
        v = np.broadcast_to(state.u_t, (xh.shape[0], m)).copy()
        for c, wc in enumerate(state.w):
            if wc == 0.0:
                continue
            lp = loops[c]
            gc = g[:, starts[c] : starts[c + 1]]
            if lp.controller_blend is not None:
                v += wc * lp.controller_blend(xh, gc)
            else:
                v += wc * np.einsum("nr,nrm->nm", lp.weights(xh, None), gc)
        return v

    loop = ClosedLoop(
        n=a.n,
        m=a.m,
        gains=gains,
        controller_weights=None,
        plant_field=a.plant_field,
        u_max=a.u_max,
        tau=a.tau,
        udot_max=a.udot_max,
        controller_blend=blend,
    )
    return loop, state


def simulate_switched(
    loops: Sequence[ClosedLoop],
    law: object,
    x0: Array,
    t_end: float,
    dt: float,
    state_names: tuple[str, ...],
    smoothing: object | None = None,
    x_t: SetPoint | None = None,
    progress: Callable[[str, float], None] | None = None,
    every: int = 1,
    method: str = "rk4",
    record_dt: float | None = None,
    mode_names: tuple[str, ...] = (),
) -> Trace:
    """One switched run: the law picks the controller every ``every`` steps.

    Parameters
    ----------
    loops : ClosedLoop per level/controller (index 0 = innermost, q = 1)
    law : a SwitchingLaw (``tsstudio.setpoint.switching``): ``reset()``,
        ``select(t, x, active) -> int``; a blending law (RFS) also has
        ``weights`` (zeta,), applied as they are.
    x0 : (n_hat,) start; t_end, dt : horizon and integration step
        (``stable_step`` / ``plant_step`` of the loops).
    smoothing : a ``Smoothing`` (delta_t, bridges, proven) or None (hard
        switching); its ``proven`` levels are handed to the law
        (``law.use_bridges``): a bridged switch starts only inside the sets
        its bridge is proven on (Thm 5.2.1 with the box LMIs).
    x_t : optional set-point hook (t, x, mode) -> (x_t, u_t or None), evaluated
        every ``every`` steps and held in between (a schedule or a governor).
    every : the law's (and the hook's) sample period in steps.
    method : "rk4" or "exact-actuator" (``simulate_batch``).
    record_dt : recording period (default every step); switches are always
        recorded at the sample where they happen.
    mode_names : names of the controllers (default the law's ``mode_names``).

    Returns
    -------
    Trace with mode, blend (K, zeta) (during a bridge phase of (5.1) the row
    sums to less than 1; the bridge has the rest), switches (t, from, to).
    """
    zeta = len(loops)
    if every < 1:
        raise SpecError(f"every = {every}: must be >= 1 step")
    if not dt > 0 or not t_end > 0:
        raise SpecError(f"dt = {dt}, t_end = {t_end}: both must be > 0")
    soft = hasattr(law, "weights")
    bridges: dict[tuple[int, int], int] = {}
    comps = list(loops)
    delta = 0.0
    if smoothing is not None:
        if soft:
            raise SpecError(
                "smoothing: an RFS law blends by its own weights; use no smoothing"
            )
        delta = float(smoothing.delta_t)  # type: ignore[attr-defined]
        for (a, b), F in smoothing.bridges.items():  # type: ignore[attr-defined]
            if not (0 <= a < zeta and 0 <= b < zeta):
                raise SpecError(f"smoothing.bridges key {(a, b)}: levels 0..{zeta - 1}")
            F = np.asarray(F, dtype=float)
            if F.shape != loops[b].gains.shape:
                raise SpecError(
                    f"smoothing.bridges[{(a, b)}]: gains must have the shape "
                    f"{loops[b].gains.shape} of level {b + 1}'s (its premise blends "
                    f"the bridge), got {F.shape}"
                )
            bridges[(a, b)] = len(comps)
            comps.append(dataclasses.replace(loops[b], gains=F))
        proven = getattr(smoothing, "proven", None)
        if proven and hasattr(law, "use_bridges"):
            law.use_bridges(proven)  # bridged switches only inside the proven sets
    loop, state = composite_loop(comps)
    x = np.array(x0, dtype=float).reshape(1, -1)
    if x.shape[1] != loop.n_hat:
        raise SpecError(f"x0: expected {loop.n_hat} values, got {x.shape[1]}")
    names = (
        mode_names
        or tuple(getattr(law, "mode_names", ()))
        or tuple(f"level {q + 1}" for q in range(zeta))
    )
    steps = int(np.ceil(t_end / dt - 1e-9))
    rec_every = 1 if record_dt is None else max(1, int(round(record_dt / dt)))
    report_every = max(1, steps // 100)
    law.reset()  # type: ignore[attr-defined]

    T: list[float] = []
    X: list[Array] = []
    U: list[Array] = []
    Vc: list[Array] = []
    XT: list[Array] = []
    MODE: list[int] = []
    BL: list[Array] = []
    switches: list[tuple[float, int, int]] = []
    events: list[tuple[float, str]] = []
    peak_x = np.abs(x[0]).copy()
    peak_udot = np.zeros(loop.m)
    ctx = {"active": -1, "ramp": None, "done": -1, "k0": 0, "failure": ""}

    def weights_at(t: float) -> None:
        ramp = ctx["ramp"]
        w = np.zeros(len(comps))
        if ramp is None:
            if soft:
                w[:zeta] = law.weights  # type: ignore[attr-defined]
            else:
                w[ctx["active"]] = 1.0
            state.w = w
            return
        t_s, a, b, c = ramp
        s = (t - t_s) / delta
        if c is None:
            mu = min(max(s, 0.0), 1.0)
            w[a], w[b] = 1.0 - mu, mu
            done = s >= 1.0
        elif s < 1.0:
            mu = max(s, 0.0)
            w[a], w[c] = 1.0 - mu, mu
            done = False
        else:
            mu = min(s - 1.0, 1.0)
            w[c], w[b] = 1.0 - mu, mu
            done = s >= 2.0
        if done:
            w[:] = 0.0
            w[b] = 1.0
            ctx["ramp"] = None
        state.w = w

    def record(k: int, xs: Array) -> None:
        T.append(k * dt)
        X.append(xs[0].copy())
        U.append(loop.input_of(xs, None)[0])
        Vc.append(loop.command(xs, None)[0])
        XT.append(state.x_t.copy())
        MODE.append(int(ctx["active"]))
        BL.append(state.w[:zeta].copy())

    def observe(t_local: float, xs: Array, xdot: Array) -> bool:
        nonlocal peak_x, peak_udot
        k = ctx["k0"] + int(round(t_local / dt))
        if k <= ctx["done"]:
            return False  # a resumed segment starts at an already handled step
        ctx["done"] = k
        t = k * dt
        if progress is not None and k % report_every == 0:
            progress("simulating", k / max(steps, 1))
        if not np.all(np.isfinite(xs)):
            ctx["failure"] = f"the state is not finite at t = {t:.4g} s (diverging)"
            peak_x = np.full_like(peak_x, np.inf)
            record(k, xs)
            return True
        peak_x = np.fmax(peak_x, np.abs(xs[0]))
        if loop.tau is not None:
            peak_udot = np.fmax(peak_udot, np.abs(xdot[0, loop.n :]))
        restart = False
        was_ramping = ctx["ramp"] is not None
        if k % every == 0:
            if x_t is not None:
                xt, ut = x_t(t, xs[0], max(int(ctx["active"]), 0))
                state.set_point(xt, ut)
            if ctx["ramp"] is None or soft:
                new = int(law.select(t, xs[0], int(ctx["active"])))  # type: ignore[attr-defined]
                if not 0 <= new < zeta:
                    raise SpecError(f"law.select returned {new}: not in 0..{zeta - 1}")
                old = int(ctx["active"])
                if old >= 0 and new != old:
                    switches.append((t, old, new))
                    events.append((t, f"switch {names[old]} -> {names[new]}"))
                    if smoothing is not None:
                        ctx["ramp"] = (t, old, new, bridges.get((old, new)))
                    restart = True
                ctx["active"] = new
        weights_at(t)
        if was_ramping and ctx["ramp"] is None:
            restart = True  # the ramp ended: a fresh segment for the integrator
        if k == 0:
            restart = True  # the first step's stage 1 saw no controller yet
        if k % rec_every == 0 or k == steps or restart:
            record(k, xs)
        return restart and k < steps

    while True:
        k_start = ctx["k0"]
        remaining = (steps - k_start) * dt
        if remaining <= 0:
            if ctx["done"] < steps:
                observe(0.0, x, loop.rhs(x, None))
            break
        x_end = simulate_batch(
            loop, x, remaining, dt, observe=observe, every=1, method=method
        )
        stopped = ctx["done"]
        x = x_end
        if ctx["failure"] or stopped >= steps:
            break
        ctx["k0"] = stopped  # resume at the step that asked for a restart
    if ctx["failure"]:
        events.append((T[-1], ctx["failure"]))
    return Trace(
        t=np.array(T),
        x=np.array(X),
        u=np.array(U),
        v=np.array(Vc),
        state_names=state_names,
        x_t=np.array(XT) if x_t is not None else None,
        events=tuple(events),
        peaks={"x": peak_x, "udot": peak_udot},
        failure=ctx["failure"],
        mode=np.array(MODE, dtype=int),
        blend=np.array(BL),
        mode_names=tuple(names),
        switches=tuple(switches),
    )
