"""Hybrid automata and region stability (Sec. 2.3, Def. 2.3.1).

A hybrid automaton has control modes (flow and invariant conditions), control
switches (edges with switch conditions, "guards") and state variables. A
switch may be taken while its guard holds; a jump is forced when the active
mode's invariant is violated, and it must be allowed by a guard. Events
(resets) are not used by the thesis; an edge may carry a ``reset`` only to
clamp a state onto a boundary after the numerical event location.

``HybridAutomaton.simulate`` integrates the active mode's flow with RK4 at a
fixed step and locates every switch inside a step by bisection, so a switch
happens at its boundary, not at the next sample. Runs are one initial state at
a time (the event location is per run; a batch would need per-row step
splitting, not worth it for these two- and four-mode examples).

Why its own RK4 step (``HybridAutomaton._rk4``) and not the project's
integrator: ``tsstudio.sim.integrate.simulate_batch``
integrates a ``ClosedLoop`` (plant, controller, actuator, saturation) over a
whole number of fixed steps from t = 0; the event location here needs one
step of arbitrary length h (the bisection's trial steps and the rest of a
step after a switch) of a bare mode flow f(x) with no controller. Wrapping a
flow as a ClosedLoop (a zero-input plant with a dummy gain) and calling it once
per bisection trial would add a controller evaluation and the batch set-up to
every trial step for the same classical RK4 formula; so the six-line step is
kept: the same classical RK4 formula (test_hybrid.py checks it against
expm on a linear flow: error / 16 when h halves).

``region_stable`` checks Def. 2.3.1 on a finite run. ``temperature_controller``
builds Example 2.3.1 (the flows are only in Fig. 2.6, so they are authored here:
a reconstruction).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.sim.trace import Trace

__all__ = [
    "Edge",
    "HybridAutomaton",
    "HybridRun",
    "Mode",
    "make_trace",
    "region_stable",
    "temperature_controller",
]

Flow = Callable[[Array], Array]
Predicate = Callable[[Array], bool]

_BISECT = 48
"""Bisection steps of the event location (dt / 2^48: below float resolution)."""


@dataclass(frozen=True)
class Mode:
    """A control mode: flow x' = flow(x), invariant(x) True while the mode may stay."""

    name: str
    flow: Flow
    invariant: Predicate | None = None
    flow_text: str = ""
    invariant_text: str = ""


@dataclass(frozen=True)
class Edge:
    """A control switch source -> target, allowed while guard(x) holds."""

    source: str
    target: str
    guard: Predicate
    text: str = ""
    reset: Callable[[Array], Array] | None = None


@dataclass(frozen=True)
class HybridRun:
    """A simulated run: t (K,), x (K, n), mode (K,) int, switches (t, from, to)."""

    t: Array
    x: Array
    mode: Array
    switches: tuple[tuple[float, int, int], ...]
    failure: str = ""


def make_trace(
    t: Array,
    x: Array,
    u: Array,
    state_names: Sequence[str],
    mode: Array | None = None,
    blend: Array | None = None,
    mode_names: Sequence[str] = (),
    switches: Sequence[tuple[float, int, int]] = (),
    failure: str = "",
) -> Trace:
    """A Trace of a switched or hybrid run (u is also the command v)."""
    return Trace(
        t=t,
        x=x,
        u=u,
        v=u,
        state_names=tuple(state_names),
        failure=failure,
        mode=None if mode is None else np.asarray(mode, dtype=int),
        blend=blend,
        mode_names=tuple(mode_names),
        switches=tuple(switches),
    )


@dataclass(frozen=True)
class HybridAutomaton:
    """Control graph, flows, invariants and guards (Sec. 2.3) with an epsilon-region.

    ``epsilon_lo`` / ``epsilon_hi`` bound the box-shaped epsilon-region of
    Def. 2.3.1 (+-inf for an unbounded side).
    """

    modes: tuple[Mode, ...]
    edges: tuple[Edge, ...]
    state_names: tuple[str, ...]
    epsilon_lo: tuple[float, ...]
    epsilon_hi: tuple[float, ...]
    title: str = ""
    note: str = ""

    def __post_init__(self) -> None:
        for name in ("modes", "edges", "state_names", "epsilon_lo", "epsilon_hi"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        names = [m.name for m in self.modes]
        if not names or len(set(names)) != len(names):
            raise SpecError(f"hybrid automaton: modes {names} must be distinct, >= 1")
        for i, e in enumerate(self.edges):
            for end in (e.source, e.target):
                if end not in names:
                    raise SpecError(
                        f"hybrid automaton: edge {i + 1} ({e.source} -> {e.target}): "
                        f"unknown mode {end!r}; modes: {', '.join(names)}"
                    )
        n = len(self.state_names)
        if len(self.epsilon_lo) != n or len(self.epsilon_hi) != n:
            raise SpecError(
                f"hybrid automaton: epsilon_lo/epsilon_hi need {n} entries "
                f"({', '.join(self.state_names)})"
            )
        if any(
            lo > hi for lo, hi in zip(self.epsilon_lo, self.epsilon_hi, strict=True)
        ):
            raise SpecError("hybrid automaton: epsilon_lo must be <= epsilon_hi")

    @property
    def mode_names(self) -> tuple[str, ...]:
        """The mode names in index order (Trace.mode indexes them)."""
        return tuple(m.name for m in self.modes)

    def mode_index(self, mode: str | int) -> int:
        """Index of a mode given by name or index; SpecError naming the modes."""
        names = self.mode_names
        if isinstance(mode, str):
            if mode not in names:
                raise SpecError(
                    f"hybrid automaton: unknown mode {mode!r}; "
                    f"modes: {', '.join(names)}"
                )
            return names.index(mode)
        i = int(mode)
        if not 0 <= i < len(names):
            raise SpecError(
                f"hybrid automaton: mode index {i} not in [0, {len(names)})"
            )
        return i

    def _inside(self, mi: int, x: Array) -> bool:
        inv = self.modes[mi].invariant
        return True if inv is None else bool(inv(x))

    def _enabled(self, mi: int, x: Array) -> Edge | None:
        name = self.modes[mi].name
        for e in self.edges:
            if e.source == name and e.guard(x):
                return e
        return None

    def _rk4(self, mi: int, x: Array, h: float) -> Array:
        f = self.modes[mi].flow
        k1 = np.asarray(f(x), dtype=float)
        k2 = np.asarray(f(x + 0.5 * h * k1), dtype=float)
        k3 = np.asarray(f(x + 0.5 * h * k2), dtype=float)
        k4 = np.asarray(f(x + h * k3), dtype=float)
        return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)

    def _event(self, mi: int, x: Array, eager: bool) -> bool:
        """True if a switch is due: the invariant fails, or (eager) a guard holds."""
        if not self._inside(mi, x):
            return True
        return eager and self._enabled(mi, x) is not None

    def _jump(
        self, mi: int, x: Array, t: float, eager: bool
    ) -> tuple[int, Array, list]:
        """Take switches at x until none is due; returns (mode, x, switches)."""
        done: list[tuple[float, int, int]] = []
        for _ in range(len(self.modes) + 1):
            if not self._event(mi, x, eager):
                return mi, x, done
            e = self._enabled(mi, x)
            if e is None:
                raise _Stuck(
                    f"mode {self.modes[mi].name!r}: invariant violated at t = {t:.6g} "
                    f"(x = {np.array2string(x, precision=6)}) and no switch is allowed"
                )
            new = self.mode_index(e.target)
            if e.reset is not None:
                x = np.asarray(e.reset(x), dtype=float)
            done.append((t, mi, new))
            mi = new
        raise _Stuck(f"more than {len(self.modes)} switches at t = {t:.6g} (Zeno)")

    def run(
        self,
        x0: Sequence[float],
        mode0: str | int,
        t_end: float,
        dt: float,
        policy: str = "eager",
    ) -> HybridRun:
        """Simulate one run from (x0, mode0) on [0, t_end] with samples every dt.

        ``policy`` "eager" switches as soon as a guard holds; "forced" only when
        the invariant is violated (the latest allowed moment). A switch inside
        a step is located by bisection and the rest of the step runs in the new
        mode. A state violating every allowed move ends the run (``failure``).
        """
        if policy not in ("eager", "forced"):
            raise SpecError(f"policy: expected 'eager' or 'forced', got {policy!r}")
        if not (dt > 0 and math.isfinite(dt)):
            raise SpecError(f"dt: must be finite and > 0, got {dt}")
        if not (t_end > 0 and math.isfinite(t_end)):
            raise SpecError(f"t_end: must be finite and > 0, got {t_end}")
        n = len(self.state_names)
        x = np.asarray(x0, dtype=float).reshape(-1)
        if x.shape != (n,) or not np.all(np.isfinite(x)):
            raise SpecError(
                f"x0: expected {n} finite values "
                f"({', '.join(self.state_names)}), got {x0}"
            )
        eager = policy == "eager"
        mi = self.mode_index(mode0)
        k_end = int(round(t_end / dt))
        ts = np.arange(k_end + 1) * dt
        xs = np.full((k_end + 1, n), np.nan)
        ms = np.full(k_end + 1, -1, dtype=int)
        switches: list[tuple[float, int, int]] = []
        failure = ""
        try:
            mi, x, sw = self._jump(mi, x, 0.0, eager)
            switches += sw
            xs[0], ms[0] = x, mi
            for k in range(k_end):
                t0, left = ts[k], dt
                for _ in range(4 * len(self.modes) + 4):
                    x1 = self._rk4(mi, x, left)
                    if not self._event(mi, x1, eager):
                        x, left = x1, 0.0
                        break
                    lo, hi = 0.0, left
                    for _ in range(_BISECT):
                        mid = 0.5 * (lo + hi)
                        if self._event(mi, self._rk4(mi, x, mid), eager):
                            hi = mid
                        else:
                            lo = mid
                    x = self._rk4(mi, x, hi)
                    t_ev = t0 + (dt - left) + hi
                    mi, x, sw = self._jump(mi, x, t_ev, eager)
                    switches += sw
                    left -= hi
                    if left <= 1e-15 * dt:
                        break
                else:
                    raise _Stuck(f"too many switches within one step at t = {t0:.6g}")
                xs[k + 1], ms[k + 1] = x, mi
        except _Stuck as exc:
            failure = str(exc)
            last = int(np.max(np.nonzero(ms >= 0)[0])) + 1 if np.any(ms >= 0) else 0
            ts, xs, ms = ts[:last], xs[:last], ms[:last]
        return HybridRun(ts, xs, ms, tuple(switches), failure)

    def simulate(
        self,
        x0: Sequence[float],
        mode0: str | int,
        t_end: float,
        dt: float,
        policy: str = "eager",
    ) -> Trace:
        """``run`` as a Trace (mode set; u and v are empty (K, 0): no input)."""
        r = self.run(x0, mode0, t_end, dt, policy)
        return make_trace(
            r.t,
            r.x,
            np.zeros((r.t.shape[0], 0)),
            self.state_names,
            mode=r.mode,
            mode_names=self.mode_names,
            switches=r.switches,
            failure=r.failure,
        )

    def region_stable(
        self, trace: Trace | HybridRun, **kw: object
    ) -> tuple[bool, float]:
        """Def. 2.3.1 against this automaton's epsilon-region (``region_stable``)."""
        return region_stable(trace, (self.epsilon_lo, self.epsilon_hi), **kw)


class _Stuck(Exception):
    """A run cannot continue (invariant violated with no allowed switch, Zeno)."""


def region_stable(
    trace: Trace | HybridRun,
    epsilon: tuple[Sequence[float], Sequence[float]],
    min_tail: float | None = None,
    columns: Sequence[int] | None = None,
) -> tuple[bool, float]:
    """Region stability (Def. 2.3.1) on a finite run: (stable, t_p).

    t_p is the time of the last sample outside the box epsilon = (lo, hi)
    (t[0] if none is outside): after t_p the run stays in the region. A finite
    run can only show this for its horizon, so it counts as region-stable if
    its last sample is inside and the tail after t_p lasts at least
    ``min_tail`` (default a quarter of the run). ``columns`` picks the state
    columns that epsilon bounds (default the first len(lo)). Not stable:
    (False, t_p) with t_p = nan when the run ends outside.
    """
    lo = np.asarray(epsilon[0], dtype=float)
    hi = np.asarray(epsilon[1], dtype=float)
    cols = list(range(lo.shape[0])) if columns is None else list(columns)
    t = np.asarray(trace.t, dtype=float)
    x = np.asarray(trace.x, dtype=float)[:, cols]
    if t.shape[0] < 2:
        return False, math.nan
    inside = np.all((x >= lo) & (x <= hi), axis=1)
    if not inside[-1]:
        return False, math.nan
    out = np.nonzero(~inside)[0]
    t_p = float(t[0]) if out.size == 0 else float(t[out[-1]])
    tail = float(t[-1]) - t_p
    need = 0.25 * (float(t[-1]) - float(t[0])) if min_tail is None else float(min_tail)
    return bool(tail >= need and not getattr(trace, "failure", "")), t_p


def temperature_controller(
    k: float = 0.37,
    loss: float = 0.63,
    heat: float = 0.05,
    cool: float = 0.05,
    t_heater: float = 100.0,
    t_rest: float = 20.0,
) -> HybridAutomaton:
    """Example 2.3.1: the temperature controller with an internal heater engine.

    States [x_p, x_e] (plant and heater temperature, deg C), modes "on"/"off".
    From the text: the invariant of "on" is x_p <= 25 and x_e <= 80; the switch
    to "off" is allowed when x_p >= 24 or x_e >= 75; the switch to "on" when
    x_p <= 21 and x_e <= 55, and "on" must be reached before x_p < 20 or x_e < 50
    (the invariant of "off"); the epsilon-region is x_p in [20, 25], x_e in
    [50, 80].

    The flows are only in Fig. 2.6, so they are authored (a reconstruction):
    the plant is heated by the engine and loses heat to a 0 deg C ambient,
    x_p' = k (x_e - x_p) - loss x_p, in both modes; the engine relaxes towards
    ``t_heater`` when on, x_e' = heat (t_heater - x_e), and towards ``t_rest``
    when off, x_e' = -cool (x_e - t_rest). The defaults (time unit s; the plant
    follows 0.37 x_e with a 1 s lag, the engine with 20 s) make "off" reach the
    "on" guard before its invariant fails, from cold (0, 0) and hot (40, 120)
    starts alike, and keep the eager cycle (switch as soon as a guard holds)
    inside the epsilon-region. The "forced" policy (switch only at the
    invariant) overshoots x_p = 25 after switching off: not region-stable.
    """

    def on(x: Array) -> Array:
        return np.array([k * (x[1] - x[0]) - loss * x[0], heat * (t_heater - x[1])])

    def off(x: Array) -> Array:
        return np.array([k * (x[1] - x[0]) - loss * x[0], -cool * (x[1] - t_rest)])

    return HybridAutomaton(
        modes=(
            Mode(
                "on",
                on,
                lambda x: x[0] <= 25.0 and x[1] <= 80.0,
                flow_text=f"x_p' = {k:g}(x_e - x_p) - {loss:g} x_p, "
                f"x_e' = {heat:g}({t_heater:g} - x_e)",
                invariant_text="x_p <= 25 and x_e <= 80",
            ),
            Mode(
                "off",
                off,
                lambda x: x[0] >= 20.0 and x[1] >= 50.0,
                flow_text=f"x_p' = {k:g}(x_e - x_p) - {loss:g} x_p, "
                f"x_e' = -{cool:g}(x_e - {t_rest:g})",
                invariant_text="x_p >= 20 and x_e >= 50",
            ),
        ),
        edges=(
            Edge(
                "on",
                "off",
                lambda x: x[0] >= 24.0 or x[1] >= 75.0,
                "x_p >= 24 or x_e >= 75",
            ),
            Edge(
                "off",
                "on",
                lambda x: x[0] <= 21.0 and x[1] <= 55.0,
                "x_p <= 21 and x_e <= 55",
            ),
        ),
        state_names=("x_p", "x_e"),
        epsilon_lo=(20.0, 50.0),
        epsilon_hi=(25.0, 80.0),
        title="Example 2.3.1 temperature controller",
        note="invariants, guards and epsilon-region from the text; the flows are "
        "authored (Fig. 2.6 is not in the text): a reconstruction",
    )
