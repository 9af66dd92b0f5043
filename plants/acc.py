"""Car-distance control (ACC): a hybrid automaton and its switched RFS (Sec. 7.3).

The leading car drives at v_l = 50 km/h; the rear car senses the distance x
and sets its speed v_r in [0, 70] km/h. The automaton of Fig. 7.12(b) has four
linear modes: f1 at maximum speed, f2 decelerating, f3 accelerating, f4 at
minimum speed (0). Deceleration becomes active when x <= 801 m and
acceleration when x >= 3750 m (the values and units as printed).

Reconstructions (docs/decisions.md §10; the flows are only in Fig. 7.12(b)
and refs [100, 101]):

* the flows are x' = v_l - v_r in every mode and v_r' = 0 (f1), -a_dec (f2),
  +a_acc (f3), 0 (f4), with a_dec = a_acc = 1 m/s^2 assumed (``AccParams``);
* the guards and invariants: f1 -> f2 at x <= 801; f2 -> f4 at v_r <= 0,
  f2 -> f3 at x >= 3750; f3 -> f1 at v_r >= v_max, f3 -> f2 at x <= 801;
  f4 -> f3 at x >= 3750 (each mode's invariant is the complement of its exits);
* the rule base of Table 7.2 (garbled) is rebuilt (``TABLE``, below).

State order and units: ``Trace.x`` columns [x (distance, m), v_r (rear car's
speed, m/s)]; ``Trace.u`` = ``Trace.v`` holds v_r' (m/s^2), the acceleration
actually applied (0 while a speed limit holds it), per sample.

The switched-RFS loop (Sec. 5.3, Thm 5.3.1): the RFS inputs are u1 = v_r with
rectangular memberships {Z, S, L} (strict conditions "v_r = 0", "v_r = v_max",
Def. 5.3.2) and u2 = x with trapezoids {S, L} and cores [801, 3750] m
(Def. 5.3.1); the subsystems are singletons (Def. 5.3.3), so the RFS state is
the weight vector w of the four modes, updated once per sample dt by (5.8).
The blended flow is x' = v_l - v_r, v_r' = sum_p w_p f_p,2, and the speed stays
in [0, v_max] (the car's limits, which the automaton keeps by its invariants;
here a saturation of the integrator).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.model.hybrid import Edge, HybridAutomaton, Mode, make_trace
from tsstudio.model.rfs import Condition, Partition, RuleBase, check_conditions
from tsstudio.sim.trace import Trace

__all__ = [
    "KMH",
    "MODES",
    "TABLE",
    "AccParams",
    "AccStats",
    "automaton",
    "check_rule_base",
    "epsilon_region",
    "initial_mode",
    "rfs_conditions",
    "rfs_region",
    "rule_base",
    "simulate_automaton",
    "simulate_rfs",
    "stats",
]

KMH = 1.0 / 3.6
"""1 km/h in m/s."""

MODES = ("f1", "f2", "f3", "f4")
"""f1 maximum speed, f2 decelerating, f3 accelerating, f4 minimum speed."""

MODE_TEXT = {
    "f1": "maximum speed",
    "f2": "decelerating",
    "f3": "accelerating",
    "f4": "minimum speed",
}

TABLE: dict[str, tuple[str, ...]] = {
    #        [Z,S]  [Z,L]  [S,S]  [S,L]  [L,S]  [L,L]
    "f1": ("f2", "f3", "f2", "f1", "f2", "f1"),
    "f2": ("f4", "f3", "f2", "f3", "f2", "f3"),
    "f3": ("f2", "f3", "f2", "f3", "f2", "f1"),
    "f4": ("f4", "f3", "f4", "f3", "f4", "f3"),
}
"""Table 7.2 rebuilt (a reconstruction): the active mode's conclusions per input
combination [v_r term, x term], columns [Z,S], [Z,L], [S,S], [S,L], [L,S], [L,L].

Readable in the print and kept: the rows f2 and f4 entirely; row f1's [Z,S] -> f2
(the text's first rule), [L,S] -> f2 and [L,L] -> f1; row f3's [Z,S], [Z,L],
[S,S] and [L,S]. Rebuilt from the logic "small distance: decelerate (f2, f4 at
v_r = 0); large distance: accelerate (f3, f1 at v_r = v_max)": row f3's
[S,L] -> f3 and [L,L] -> f1 (printed f1 and f3, probably swapped), row f1's
[Z,L] -> f3 and [S,S] -> f2, and row f1's [S,L] -> f1: at a large distance the
maximum-speed mode holds (the printed f3 row carries "[S,L] -> f1", which fits
row f1; with f3 instead the weights chatter between f1 and f3 at v_r = v_max).
"""


@dataclass(frozen=True)
class AccParams:
    """Scenario numbers (Sec. 7.3) and the authored rates (assumptions, SI units).

    v_lead, v_max: 50 and 70 km/h (thesis). x_dec, x_acc: 801 m and 3750 m
    (thesis, units as printed). a_dec, a_acc: 1 m/s^2 (assumed; the thesis gives
    no rates). dt: the sample time of the RFS update (5.8) and of the output
    (assumed 0.1 s).
    """

    v_lead: float = 50.0 * KMH
    v_max: float = 70.0 * KMH
    x_dec: float = 801.0
    x_acc: float = 3750.0
    a_dec: float = 1.0
    a_acc: float = 1.0
    dt: float = 0.1

    def __post_init__(self) -> None:
        for name in ("v_lead", "v_max", "a_dec", "a_acc", "dt"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise SpecError(f"AccParams.{name}: must be finite and > 0, got {v}")
        if not self.v_lead < self.v_max:
            raise SpecError(
                f"AccParams.v_lead: must be < v_max = {self.v_max}, got {self.v_lead}"
            )
        if not (math.isfinite(self.x_dec) and self.x_dec > 0):
            raise SpecError(
                f"AccParams.x_dec: a distance, must be finite and > 0 m, got "
                f"{self.x_dec}"
            )
        if not (math.isfinite(self.x_dec) and self.x_dec < self.x_acc < math.inf):
            raise SpecError(
                f"AccParams.x_dec/x_acc: need x_dec < x_acc finite, got "
                f"{self.x_dec}, {self.x_acc}"
            )

    def accelerations(self) -> Array:
        """(4,) v_r' of the modes f1..f4."""
        return np.array([0.0, -self.a_dec, self.a_acc, 0.0])


def epsilon_region(p: AccParams | None = None) -> tuple[Array, Array]:
    """The automaton's epsilon-region (Def. 2.3.1) as a box over [x, v_r].

    Derived from the flows: after x <= x_dec the car decelerates from v_max and
    the distance keeps shrinking until v_r = v_l, by (v_max - v_l)^2 / (2 a_dec);
    after x >= x_acc it accelerates from 0 and the distance keeps growing until
    v_r = v_l, by v_l^2 / (2 a_acc). So x in [x_dec - (v_max - v_l)^2/(2 a_dec),
    x_acc + v_l^2/(2 a_acc)] and v_r in [0, v_max] (with the defaults
    [785.57, 3846.45] m x [0, 19.44] m/s).
    """
    p = p or AccParams()
    lo = np.array([p.x_dec - (p.v_max - p.v_lead) ** 2 / (2 * p.a_dec), 0.0])
    hi = np.array([p.x_acc + p.v_lead**2 / (2 * p.a_acc), p.v_max])
    return lo, hi


def rfs_region(p: AccParams | None = None) -> tuple[Array, Array]:
    """The box around the switched RFS's region (Thm 5.3.1: inside epsilon).

    Inside the band x_dec < x < x_acc and away from the speed limits the blended
    loop is x' = v_l - v_r, v_r' = a_acc mu_L(x) - a_dec mu_S(x) = k (x - x*) with
    k = (a_acc + a_dec) / (x_acc - x_dec) and x* where mu_L = a_dec / (a_acc +
    a_dec): an undamped oscillator with the invariant (v_r - v_l)^2 + k (x - x*)^2.
    A larger orbit reaches v_max, where the strict term L (Def. 5.3.2) holds the
    speed until x = x*, and leaves on the orbit tangent to v_max, energy
    (v_max - v_l)^2 (as long as that orbit fits the band and 2 v_l >= v_max).
    So every run ends within x* +- (v_max - v_l)/sqrt(k), v_r in
    [2 v_l - v_max, v_max] (defaults: [2062.2, 2488.8] m x [8.33, 19.44] m/s),
    inside the automaton's epsilon-region. Derived here, not in the thesis; the
    tests check it on runs.
    """
    p = p or AccParams()
    k = (p.a_acc + p.a_dec) / (p.x_acc - p.x_dec)
    xs = p.x_dec + (p.x_acc - p.x_dec) * p.a_dec / (p.a_acc + p.a_dec)
    r = (p.v_max - p.v_lead) / math.sqrt(k)
    lo = np.array([xs - r, max(0.0, 2 * p.v_lead - p.v_max)])
    hi = np.array([xs + r, p.v_max])
    return lo, hi


def automaton(p: AccParams | None = None) -> HybridAutomaton:
    """The automaton of Fig. 7.12(b), flows authored (a reconstruction)."""
    p = p or AccParams()
    vl, vmax = p.v_lead, p.v_max

    def flow(acc: float):
        def f(x: Array) -> Array:
            return np.array([vl - x[1], acc])

        return f

    def clamp_top(x: Array) -> Array:
        return np.array([x[0], vmax])

    def clamp_zero(x: Array) -> Array:
        return np.array([x[0], 0.0])

    a = p.accelerations()
    lo, hi = epsilon_region(p)
    modes = (
        Mode(
            "f1",
            flow(a[0]),
            lambda x: x[0] > p.x_dec,
            "x' = v_l - v_r, v_r' = 0 (v_r = v_max)",
            f"x > {p.x_dec:g}",
        ),
        Mode(
            "f2",
            flow(a[1]),
            lambda x: x[1] > 0.0 and x[0] < p.x_acc,
            f"x' = v_l - v_r, v_r' = -{p.a_dec:g}",
            f"v_r > 0 and x < {p.x_acc:g}",
        ),
        Mode(
            "f3",
            flow(a[2]),
            lambda x: x[1] < vmax and x[0] > p.x_dec,
            f"x' = v_l - v_r, v_r' = +{p.a_acc:g}",
            f"v_r < v_max and x > {p.x_dec:g}",
        ),
        Mode(
            "f4",
            flow(a[3]),
            lambda x: x[0] < p.x_acc,
            "x' = v_l - v_r, v_r' = 0 (v_r = 0)",
            f"x < {p.x_acc:g}",
        ),
    )
    edges = (
        Edge("f1", "f2", lambda x: x[0] <= p.x_dec, f"x <= {p.x_dec:g}"),
        Edge("f2", "f4", lambda x: x[1] <= 0.0, "v_r <= 0", reset=clamp_zero),
        Edge("f2", "f3", lambda x: x[0] >= p.x_acc, f"x >= {p.x_acc:g}"),
        Edge("f3", "f1", lambda x: x[1] >= vmax, "v_r >= v_max", reset=clamp_top),
        Edge("f3", "f2", lambda x: x[0] <= p.x_dec, f"x <= {p.x_dec:g}"),
        Edge("f4", "f3", lambda x: x[0] >= p.x_acc, f"x >= {p.x_acc:g}"),
    )
    return HybridAutomaton(
        modes,
        edges,
        ("x", "v_r"),
        tuple(lo),
        tuple(hi),
        title="ACC hybrid automaton (Fig. 7.12(b))",
        note="flows and rates authored (a reconstruction, docs/decisions.md §10)",
    )


def rule_base(p: AccParams | None = None) -> RuleBase:
    """The switched-RFS rule base of Table 7.2 rebuilt (``TABLE``, a reconstruction)."""
    p = p or AccParams()
    v = Partition.rectangular("v_r", ("Z", "S", "L"), (0.0, p.v_max))
    x = Partition.trapezoids("x", ("S", "L"), (p.x_dec, p.x_acc))
    return RuleBase.from_table(
        MODES,
        (v, x),
        TABLE,
        title="ACC switched RFS (Table 7.2, rebuilt)",
        note="a reconstruction: Table 7.2 is garbled; rows f2, f4 and the readable "
        "cells kept, the rest rebuilt from its logic (plants/acc.py TABLE)",
    )


def rfs_conditions(p: AccParams | None = None) -> dict[str, list[Condition]]:
    """The automaton's conditions per RFS input, for ``check_conditions``.

    v_r: "v_r = 0" (f4) and "v_r = v_max" (f1) are strict (Def. 5.3.2). x: f2
    may be active only where its invariant x < x_acc holds and must be complete
    where f3's invariant fails (x <= x_dec); f3 alike with the roles swapped
    (Def. 5.3.1 rules 1 and 2).
    """
    p = p or AccParams()
    inf = math.inf
    return {
        "v_r": [
            Condition("Z", allowed=(-inf, 0.0), strict=True, label="f4: v_r = 0"),
            Condition(
                "L", allowed=(p.v_max, inf), strict=True, label="f1: v_r = v_max"
            ),
        ],
        "x": [
            Condition("S", (-inf, p.x_acc), (-inf, p.x_dec), label="f2"),
            Condition("L", (p.x_dec, inf), (p.x_acc, inf), label="f3"),
        ],
    }


def check_rule_base(rb: RuleBase, p: AccParams | None = None) -> list[str]:
    """Defs. 5.3.1/5.3.2 for the inputs of an ACC rule base; [] = all hold."""
    conds = rfs_conditions(p)
    out: list[str] = []
    for part in rb.inputs:
        out += check_conditions(part, conds.get(part.name, []))
    return out


def initial_mode(x: float, v_r: float, p: AccParams | None = None) -> str:
    """A mode consistent with (x, v_r): the conclusion a fresh run starts in.

    x <= x_dec: f2 (f4 at v_r = 0); x >= x_acc: f3 (f1 at v_r = v_max); in
    between: f1 / f4 at the speed limits, else f3 below v_l and f2 above.
    """
    p = p or AccParams()
    if x <= p.x_dec:
        return "f4" if v_r <= 0 else "f2"
    if x >= p.x_acc:
        return "f1" if v_r >= p.v_max else "f3"
    if v_r >= p.v_max:
        return "f1"
    if v_r <= 0:
        return "f4"
    return "f3" if v_r < p.v_lead else "f2"


def _check_start(x0: Sequence[float], p: AccParams) -> tuple[float, float]:
    vals = [float(v) for v in x0]
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals):
        raise SpecError(f"x0: expected [x (m), v_r (m/s)] finite, got {x0}")
    if not vals[0] >= 0.0:
        raise SpecError(
            f"x0: x = {vals[0]} m, the distance to the leading car must be >= 0 m"
        )
    if not 0.0 <= vals[1] <= p.v_max:
        raise SpecError(
            f"x0: v_r = {vals[1]} m/s outside the car's range [0, {p.v_max:.4g}] m/s"
        )
    return vals[0], vals[1]


def simulate_automaton(
    x0: Sequence[float] = (3750.0, 0.0),
    t_end: float = 1200.0,
    p: AccParams | None = None,
    mode0: str | None = None,
) -> Trace:
    """The automaton's run from x0 = [x, v_r]: Trace with mode, blend, u = v_r'.

    Switches are located inside the sample step (``HybridAutomaton.run``); u
    is the active mode's acceleration at each sample.
    """
    p = p or AccParams()
    x, v = _check_start(x0, p)
    ha = automaton(p)
    mode0 = mode0 or initial_mode(x, v, p)
    r = ha.run([x, v], mode0, t_end, p.dt)
    acc = p.accelerations()[r.mode][:, None]
    blend = np.eye(len(MODES))[r.mode]
    return make_trace(
        r.t,
        r.x,
        acc,
        ha.state_names,
        mode=r.mode,
        blend=blend,
        mode_names=MODES,
        switches=r.switches,
        failure=r.failure,
    )


def simulate_rfs(
    x0: Sequence[float] = (3750.0, 0.0),
    t_end: float = 1200.0,
    p: AccParams | None = None,
    mode0: str | None = None,
    rules: RuleBase | None = None,
) -> Trace:
    """The RFS-switched loop (Thm 5.3.1) from x0 = [x, v_r]: Trace, mode, blend, u.

    Per sample k: w(k+1) = RuleBase.step(w(k), [v_r(k), x(k)]) (5.8); on
    [t_k, t_k+1] the acceleration a = sum_p w_p(k+1) a_p is held and integrated
    exactly, the speed saturated at 0 and v_max. ``blend`` row k is the weight
    vector applied from t_k; ``mode`` the largest weight (the hard signal the
    blend smooths); ``u`` the acceleration applied at t_k (0 where a limit
    holds it).
    """
    p = p or AccParams()
    x, v = _check_start(x0, p)
    rb = rules or rule_base(p)
    acc = p.accelerations()
    dt = p.dt
    k_end = int(round(t_end / dt))
    ts = np.arange(k_end + 1) * dt
    xs = np.empty((k_end + 1, 2))
    us = np.empty((k_end + 1, 1))
    blend = np.empty((k_end + 1, len(MODES)))
    w = rb.one_hot(mode0 or initial_mode(x, v, p))[0]
    for k in range(k_end + 1):
        w = rb.step(w, np.array([v, x]))[0]
        a = float(w @ acc)
        held = (v >= p.v_max and a > 0) or (v <= 0 and a < 0)
        a_now = 0.0 if held else a
        xs[k] = (x, v)
        us[k, 0] = a_now
        blend[k] = w
        if k == k_end:
            break
        x, v = _advance(x, v, a, dt, p)
    mode = np.argmax(blend, axis=1)
    sw = tuple(
        (float(ts[k]), int(mode[k - 1]), int(mode[k]))
        for k in range(1, k_end + 1)
        if mode[k] != mode[k - 1]
    )
    return make_trace(
        ts, xs, us, ("x", "v_r"), mode=mode, blend=blend, mode_names=MODES, switches=sw
    )


def _advance(
    x: float, v: float, a: float, dt: float, p: AccParams
) -> tuple[float, float]:
    """Exact step of x' = v_l - v, v' = a held, v saturated in [0, v_max]."""
    vl = p.v_lead
    if a > 0 and v < p.v_max:
        tau = min(dt, (p.v_max - v) / a)
    elif a < 0 and v > 0:
        tau = min(dt, v / -a)
    else:
        return x + (vl - v) * dt, v
    v1 = v + a * tau
    x1 = x + (vl - v) * tau - 0.5 * a * tau * tau
    if tau < dt:
        v1 = p.v_max if a > 0 else 0.0
        x1 += (vl - v1) * (dt - tau)
    return x1, v1


@dataclass(frozen=True)
class AccStats:
    """Comfort and region numbers of one ACC run (after ``t_from``)."""

    max_acc: float
    """max |v_r'| (m/s^2)."""
    max_jump: float
    """The largest jump of v_r' between two samples (m/s^2; divided by dt it is
    the jerk)."""
    rms_acc: float
    """Root mean square of v_r' (m/s^2)."""
    mean_jump: float
    """Mean |jump of v_r'| per sample (m/s^2)."""
    x_range: tuple[float, float]
    v_range: tuple[float, float]
    inside: bool
    """Every sample after t_from lies in the automaton's epsilon-region."""


def stats(trace: Trace, p: AccParams | None = None, t_from: float = 0.0) -> AccStats:
    """``AccStats`` of an ACC trace from ``t_from`` on."""
    p = p or AccParams()
    sel = trace.t >= t_from
    a = trace.u[sel, 0]
    xs = trace.x[sel]
    jumps = np.abs(np.diff(a))
    lo, hi = epsilon_region(p)
    tol = 1e-9
    inside = bool(np.all((xs >= lo - tol) & (xs <= hi + tol)))
    return AccStats(
        max_acc=float(np.max(np.abs(a))),
        max_jump=float(jumps.max()) if jumps.size else 0.0,
        rms_acc=float(np.sqrt(np.mean(a * a))),
        mean_jump=float(jumps.mean()) if jumps.size else 0.0,
        x_range=(float(xs[:, 0].min()), float(xs[:, 0].max())),
        v_range=(float(xs[:, 1].min()), float(xs[:, 1].max())),
        inside=inside,
    )
