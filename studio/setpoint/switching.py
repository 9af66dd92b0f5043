"""Switching between DA controllers (Ch. 4-5): nested, multiple-Lyapunov, smooth, RFS.

* (4.7) reconstructed (docs/decisions.md §6.2): the active controller is the
  innermost DA that contains x, l = min{q : (x - c)^T P_q (x - c) <= eta_q}
  (``innermost``); with nested invariant DAs the switching only goes
  zeta -> 1 (Thm 4.2.1, ``NestedSwitching``); with a common P any switching is
  stable (Prop. 4.2.1, ``one_lyapunov_function``).
* Non-nested DAs, Thm 4.3.1 (4.9): a controller may become active only with x in
  its DA, and when reactivated only if V_l is below its value at the last
  activation (``MultipleLyapunovSwitching``); ``check_switches`` checks a run.
* Smoothing (5.1)-(5.4): time ramps over delta_t through a bridge controller
  (Thm 5.2.1, ``tsstudio.lmi.bridge``), or directly for a common P
  (Cor. 5.2.1); ``Smoothing`` holds them, ``tsstudio.sim.switched`` applies them.
* The switched RFS (5.5)-(5.10): a fuzzy automaton over the zeta subsystems
  whose weights blend the controllers (``RFSSwitching``).

Ordering: index 0 = q = 1 (innermost, fastest) ... zeta - 1 = outermost. The
laws keep a memory (the active level, V at the last activation, the RFS
weights): they are small mutable objects with ``reset()``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.lmi.bridge import BridgeResult, design_bridge, proportional
from tsstudio.sim.trace import Trace

__all__ = [
    "MultipleLyapunovSwitching",
    "NestedSwitching",
    "RFSSwitching",
    "Smoothing",
    "SwitchingLaw",
    "bridge_between",
    "bridged_smoothing",
    "check_switches",
    "common_lyapunov",
    "innermost",
    "lyapunov_values",
    "one_lyapunov_function",
    "switch_jumps",
]

Centre = Array | Callable[[float], Array] | None
"""A DA centre: None (the origin), a point, or a function of time (a set point)."""


def _stack(P: Array, eta: Array) -> tuple[Array, Array]:
    P = np.asarray(P, dtype=float)
    eta = np.atleast_1d(np.asarray(eta, dtype=float))
    if P.ndim != 3 or P.shape[1] != P.shape[2]:
        raise SpecError(f"P: expected (zeta, n, n), got shape {P.shape}")
    if eta.shape != (P.shape[0],):
        raise SpecError(f"eta: expected ({P.shape[0]},) level values, got {eta.shape}")
    if np.any(~(eta > 0)) or not np.all(np.isfinite(eta)):
        raise SpecError(
            f"eta: every level value must be finite and > 0, got {eta.tolist()}"
        )
    _check_definite(P)
    return P, eta


def _check_definite(P: Array) -> None:
    """Every P_q symmetric positive definite (a DA is an ellipsoid)."""
    if not np.all(np.isfinite(P)):
        raise SpecError("P: every entry must be finite")
    for q, Pq in enumerate(P):
        if not np.allclose(
            Pq, Pq.T, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(Pq).max())
        ):
            raise SpecError(f"P[{q}]: must be symmetric")
        lam = float(np.linalg.eigvalsh(0.5 * (Pq + Pq.T))[0])
        if not lam > 0:
            raise SpecError(
                f"P[{q}]: must be positive definite (smallest eigenvalue {lam:.3g}, "
                "the range is > 0)"
            )


def lyapunov_values(P: Array, x: Array, centre: Array | None = None) -> Array:
    """V_q(x) = (x - c)^T P_q (x - c) for every level: (N, n) -> (N, zeta).

    ``centre`` is None, (n,) or (N, n) (one centre per sample).
    """
    P = np.asarray(P, dtype=float)
    x = np.atleast_2d(np.asarray(x, dtype=float))
    if x.shape[1] != P.shape[1]:
        raise SpecError(f"x: expected {P.shape[1]} columns, got {x.shape[1]}")
    e = x if centre is None else x - np.asarray(centre, dtype=float)
    return np.einsum("ni,qij,nj->nq", e, P, e)


def innermost(P: Array, eta: Array, x: Array, centre: Array | None = None) -> Array:
    """(4.7) reconstructed: index of the innermost DA containing x, -1 if none.

    Parameters
    ----------
    P : (zeta, n, n)
    eta : (zeta,)
    x : (N, n) or (n,)
    centre : (n,) or (N, n), optional

    Returns
    -------
    (N,) int : l = min{q : V_q(x) <= eta_q} (0-based), -1 outside every DA.
    """
    P, eta = _stack(P, eta)
    inside = lyapunov_values(P, x, centre) <= eta
    first = np.argmax(inside, axis=1)
    return np.where(inside.any(axis=1), first, -1).astype(int)


def one_lyapunov_function(
    P: Array, eta: Array | None = None, rtol: float = 1e-9
) -> bool:
    """Prop. 4.2.1 / Cor. 5.2.1: all P_q define one Lyapunov function (P_q = c_q P_1).

    Then V = x^T P_1 x decreases under every controller inside its DA and the
    DAs are nested sublevel sets: arbitrary switching among the controllers
    whose DA holds x is stable, and a ramp (5.4) needs no bridge. The test is
    ``tsstudio.lmi.bridge.proportional`` (scaled copies count: Q and 2 Q give
    one function), the same one ``needs_bridge`` uses, so the two agree.
    ``eta`` is accepted for symmetry and checked.

    Not to be confused with ``tsstudio.synthesis.switched.common_lyapunov``
    (the LMI problem that *finds* one Q for several controllers).
    """
    P = np.asarray(P, dtype=float)
    if eta is not None:
        _stack(P, eta)
    return all(proportional(P[0], Pq, rtol) for Pq in P[1:])


common_lyapunov = one_lyapunov_function
"""Old name of ``one_lyapunov_function`` (kept for existing imports)."""


def _centre_at(centre: Centre, t: float) -> Array | None:
    if centre is None:
        return None
    if callable(centre):
        return np.asarray(centre(t), dtype=float)
    return np.asarray(centre, dtype=float)


Proven = Mapping[tuple[int, int], tuple[float, float]]
"""Per bridged switch (l-, l+): the levels (c_-, c_+) of V_{l-}, V_{l+} on which
its bridge is proven (``Smoothing.proven``)."""


def _checked_proven(
    proven: Proven | None, zeta: int
) -> dict[tuple[int, int], tuple[float, float]]:
    out: dict[tuple[int, int], tuple[float, float]] = {}
    for key, levels in (proven or {}).items():
        a, b = (int(k) for k in key)
        if not (0 <= a < zeta and 0 <= b < zeta and a != b):
            raise SpecError(
                f"proven key {key}: must be (l-, l+) in 0..{zeta - 1}, l- != l+"
            )
        c = tuple(float(v) for v in levels)
        if len(c) != 2 or not all(np.isfinite(v) and v > 0 for v in c):
            raise SpecError(
                f"proven[{key}] = {levels}: two finite levels > 0 (V_l-, V_l+) needed"
            )
        out[(a, b)] = (c[0], c[1])
    return out


class _BridgeGate:
    """A switch l- -> l+ smoothed by a bridge proven on X(P_w, c_w) (Thm 5.2.1
    with the box LMIs at Q_w = c_w P_w^-1) may start only with x in both sets:
    phase 1 blends F_{l-} and the bridge, both valid (saturation included) and
    decreasing V_{l-} only inside X(P_{l-}, c_-); phase 2 needs x in
    X(P_{l+}, c_+). A switch outside is postponed (the active level is kept).
    ``check_switches(..., smoothing=...)`` re-checks both phases in a run."""

    P: Array
    proven: dict[tuple[int, int], tuple[float, float]]

    def use_bridges(self, proven: Proven | None) -> None:
        """Gate the bridged switches by their proven sets (the simulator calls
        this with ``Smoothing.proven``)."""
        self.proven = {**self.proven, **_checked_proven(proven, self.P.shape[0])}

    def _gate(self, V: Array, a: int, b: int) -> bool:
        c = self.proven.get((a, b)) if a >= 0 else None
        return c is None or bool(V[a] <= c[0] and V[b] <= c[1])


@runtime_checkable
class SwitchingLaw(Protocol):
    """A hard switching signal l(t) (Ch. 4): ``select`` returns the next level.

    ``active`` is the level in use (-1 before the first call); x is the loop
    state (n_hat,). A law that blends (RFS) also has ``weights`` (zeta,).
    """

    def reset(self) -> None: ...

    def select(self, t: float, x: Array, active: int) -> int: ...


class NestedSwitching(_BridgeGate):
    """Thm 4.2.1: the innermost DA containing x, for nested invariant DAs.

    With X_0(P_1, eta_1) ⊂ ... ⊂ X_0(P_zeta, eta_zeta) each invariant under its
    own controller, the signal only moves inwards (zeta -> 1). ``monotone``
    (default) enforces that against round-off at a boundary: while x is still
    in the active DA the level never goes back out. Outside every DA the
    active level is kept (no guarantee there; ``check_switches`` reports it).
    ``proven`` (``Smoothing.proven``, also set by ``simulate_switched``):
    a bridged switch waits until x is inside its bridge's proven sets.
    """

    def __init__(
        self,
        P: Array,
        eta: Array,
        centre: Centre = None,
        monotone: bool = True,
        proven: Proven | None = None,
    ) -> None:
        self.P, self.eta = _stack(P, eta)
        self.centre = centre
        self.monotone = monotone
        self.proven = _checked_proven(proven, self.P.shape[0])

    @property
    def zeta(self) -> int:
        return self.P.shape[0]

    def reset(self) -> None:
        """No memory beyond the active level (passed in)."""

    def select(self, t: float, x: Array, active: int) -> int:
        c = _centre_at(self.centre, t)
        V = lyapunov_values(self.P, x, c)[0]
        inside = self.eta >= V
        if not inside.any():
            return active if active >= 0 else self.zeta - 1
        q = int(np.argmax(inside))
        if self.monotone and 0 <= active < q and inside[active]:
            return active
        if q != active and not self._gate(V, active, q):
            return active
        return q


class MultipleLyapunovSwitching(_BridgeGate):
    """Thm 4.3.1: switching among non-nested DAs with multiple Lyapunov functions.

    Candidates: {l : x in X_0(P_l, eta_l) and (l never active, or
    V_l(x) < V_l at its last activation)} (condition (4.9)); the active level
    stays a candidate while x is in its DA. Among the candidates the first in
    ``priority`` is chosen (default 0, 1, ..., zeta - 1: the innermost /
    fastest first). No candidate: the active level is kept.

    ``activations`` records V_l at each level's last activation. ``proven``
    (``Smoothing.proven``): a bridged switch is a candidate only with x inside
    its bridge's proven sets.
    """

    def __init__(
        self,
        P: Array,
        eta: Array,
        centre: Centre = None,
        priority: Sequence[int] | None = None,
        proven: Proven | None = None,
    ) -> None:
        self.P, self.eta = _stack(P, eta)
        self.centre = centre
        self.proven = _checked_proven(proven, self.P.shape[0])
        z = self.P.shape[0]
        order = tuple(range(z)) if priority is None else tuple(int(q) for q in priority)
        if sorted(order) != list(range(z)):
            raise SpecError(
                f"priority: must be a permutation of 0..{z - 1}, got {list(order)}"
            )
        self.priority = order
        self.activations = np.full(z, np.nan)

    @property
    def zeta(self) -> int:
        return self.P.shape[0]

    def reset(self) -> None:
        self.activations = np.full(self.zeta, np.nan)

    def candidates(self, t: float, x: Array, active: int) -> list[int]:
        """The levels allowed now, in priority order."""
        c = _centre_at(self.centre, t)
        V = lyapunov_values(self.P, x, c)[0]
        inside = self.eta >= V
        fresh = np.isnan(self.activations) | (self.activations > V)
        ok = inside & fresh
        for q in np.flatnonzero(ok):
            if q != active and not self._gate(V, active, int(q)):
                ok[q] = False
        if 0 <= active < self.zeta and inside[active]:
            ok[active] = True
        return [q for q in self.priority if ok[q]]

    def select(self, t: float, x: Array, active: int) -> int:
        cand = self.candidates(t, x, active)
        if not cand:
            if active >= 0:
                return active
            # before the first activation and outside every DA: the outermost
            cand = [self.zeta - 1]
        q = cand[0]
        if q != active:
            c = _centre_at(self.centre, t)
            self.activations[q] = lyapunov_values(self.P, x, c)[0, q]
        return q


class RFSSwitching:
    """The switched RFS (5.5)-(5.10): a fuzzy automaton blends the subsystems.

    The weights w(k) over the zeta subsystems (one RFS state whose linguistic
    values are the subsystems, Def. 5.3.3) are updated at every call by the
    rule base, w(k+1) = rule_base.step(w(k), u(k)) (5.8)/(5.10), with the RFS
    inputs u(k) = signals(t, x) (clock, triggers, errors; (5.5) z_w). The
    controllers are blended by w (``weights``); ``select`` returns the hard
    signal argmax w for the record.

    Parameters
    ----------
    rule_base : tsstudio.model.rfs.RuleBase (or anything with ``modes``,
        ``step(w, u) -> (N, zeta)``)
    signals : callable (t, x (n_hat,)) -> (m,) the RFS inputs
    initial : int, the initial subsystem (w(0) one-hot)
    """

    def __init__(
        self,
        rule_base: object,
        signals: Callable[[float, Array], Array],
        initial: int = 0,
    ) -> None:
        self.rule_base = rule_base
        self.signals = signals
        self.zeta = len(rule_base.modes)  # type: ignore[attr-defined]
        if not 0 <= initial < self.zeta:
            raise SpecError(
                f"initial: must be a subsystem index in 0..{self.zeta - 1}, "
                f"got {initial}"
            )
        self.initial = int(initial)
        self.weights: Array = np.eye(self.zeta)[self.initial]
        self._started = False

    @property
    def mode_names(self) -> tuple[str, ...]:
        return tuple(self.rule_base.modes)  # type: ignore[attr-defined]

    def reset(self) -> None:
        self.weights = np.eye(self.zeta)[self.initial]
        self._started = False

    def select(self, t: float, x: Array, active: int) -> int:
        if self._started:
            u = np.atleast_1d(np.asarray(self.signals(t, x), dtype=float))
            w = np.asarray(self.rule_base.step(self.weights, u), dtype=float)  # type: ignore[attr-defined]
            self.weights = np.reshape(w, (-1, self.zeta))[0]
        self._started = True
        return int(np.argmax(self.weights))


@dataclass(frozen=True)
class Smoothing:
    """Smooth switching (5.1)-(5.4): time ramps of length ``delta_t`` per phase.

    A switch l- -> l+ with a bridge F^{l+-} in ``bridges[(l-, l+)]`` ((r, m,
    n_hat) gains, Thm 5.2.1) runs phase 1 (mu: 0 -> 1 from F_{l-} to the
    bridge) and phase 2 (from the bridge to F_{l+}), each ``delta_t`` long
    (5.1); a pair without a bridge (common P, Cor. 5.2.1) is one ramp from
    F_{l-} to F_{l+} (5.4). A new switch waits until the ramp has ended
    (Rmk 5.2.1). The bridge is blended with the premise of the l+ controller.

    ``proven[(l-, l+)] = (c_-, c_+)``: the bridge is proven (box LMIs with
    Q_w = c_w P_w^-1) only on X(P_{l-}, c_-) and X(P_{l+}, c_+), in the
    designs' P. ``simulate_switched`` hands these to the law (``use_bridges``)
    so that the switch starts only inside both; ``check_switches`` with
    ``smoothing`` reports a switch or a phase 2 that starts outside. A bridged
    pair without an entry counts as proven on the whole DAs.
    """

    delta_t: float
    bridges: dict[tuple[int, int], Array] = field(default_factory=dict)
    proven: dict[tuple[int, int], tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.delta_t) and self.delta_t > 0):
            raise SpecError(
                f"smoothing.delta_t = {self.delta_t}: must be finite and > 0 s"
            )
        for key, F in self.bridges.items():
            if len(key) != 2 or key[0] == key[1]:
                raise SpecError(
                    f"smoothing.bridges key {key}: must be (l-, l+), l- != l+"
                )
            if np.ndim(F) != 3:
                raise SpecError(
                    f"smoothing.bridges[{key}]: gains must be (r, m, n_hat), "
                    f"got shape {np.shape(F)}"
                )
            if not np.all(np.isfinite(np.asarray(F, dtype=float))):
                raise SpecError(
                    f"smoothing.bridges[{key}]: every gain must be finite (no NaN/inf)"
                )
        for key, levels in self.proven.items():
            if key not in self.bridges:
                raise SpecError(
                    f"smoothing.proven key {key}: no bridge for that switch in bridges"
                )
            c = tuple(levels)
            if len(c) != 2 or not all(np.isfinite(v) and v > 0 for v in c):
                raise SpecError(
                    f"smoothing.proven[{key}] = {levels}: two finite levels > 0 "
                    "(of V_l-, V_l+) needed"
                )


def bridge_between(
    minus: object,
    plus: object,
    level: float = 1.0,
    alpha: float = 0.0,
    backend: object | None = None,
    boxes: bool = True,
) -> BridgeResult:
    """The bridge of Thm 5.2.1 between two Designs (``tsstudio.synthesis``).

    Q_w = level * eta_{0,w} P_w^{-1} with the LMI level eta_0 of each design
    (Design.level.eta0), ``level`` <= 1 shrinking both (the box LMIs of a
    max-det Q are tight, so a common bridge often needs a lower level; the
    Lyapunov part (5.3) does not depend on it).
    """
    Qs = []
    for d in (minus, plus):
        syn = getattr(d, "synthesis", None)
        if syn is None:
            raise SpecError("bridge_between: a Design with its synthesis is needed")
        eta0 = float(d.level.eta0)  # type: ignore[attr-defined]
        Qs.append(level * eta0 * np.linalg.inv(d.P))  # type: ignore[attr-defined]
    return design_bridge(
        minus.synthesis.data,  # type: ignore[attr-defined]
        Qs[0],
        plus.synthesis.data,  # type: ignore[attr-defined]
        Qs[1],
        alpha=alpha,
        backend=backend,  # type: ignore[arg-type]
        boxes=boxes,
    )


def switch_jumps(trace: Trace, window: float = 0.0, signal: str = "v") -> Array:
    """The largest sample-to-sample jump of the command at each switch, (S,).

    For a switch at t_s: max |s(k) - s(k-1)| (all channels) over the samples
    with t_s <= t_k <= t_s + window (a smoothing ramp spreads the jump over
    2 delta_t with a bridge, delta_t without). ``signal`` is "v" (the
    controller's command) or "u" (the plant input, the actuator state).
    """
    if signal not in ("v", "u"):
        raise SpecError(f"signal = {signal!r}: use 'v' or 'u'")
    s = np.asarray(trace.v if signal == "v" else trace.u, dtype=float)
    if s.ndim != 2 or s.shape[1] == 0:
        raise SpecError(
            f"switch_jumps: trace.{signal} has no channels (shape {s.shape}); a "
            "hybrid-automaton trace has no controller command, use signal='u'"
            if signal == "v"
            else f"switch_jumps: trace.u has no channels (shape {s.shape})"
        )
    t = np.asarray(trace.t, dtype=float)
    d = np.max(np.abs(np.diff(s, axis=0)), axis=1)  # d[k-1] = |s_k - s_{k-1}|
    out = []
    for ts, _, _ in trace.switches:
        k = np.flatnonzero((t[1:] >= ts - 1e-12) & (t[1:] <= ts + window + 1e-12))
        out.append(float(np.max(d[k])) if k.size else 0.0)
    return np.array(out)


def bridged_smoothing(
    designs: Sequence[object],
    delta_t: float,
    pairs: Sequence[tuple[int, int]] | None = None,
    level: float = 0.5,
    alpha: float = 0.0,
    strict: bool = True,
) -> tuple[Smoothing, dict[tuple[int, int], BridgeResult]]:
    """Smoothing (5.1) with a bridge (Thm 5.2.1) for every pair that needs one.

    ``designs`` are the levels (index 0 = innermost); ``pairs`` the switches
    (l-, l+) to smooth (default: every ordered pair). A pair whose Lyapunov
    matrices agree (common P, Cor. 5.2.1) gets no bridge ((5.4) ramp). A bridge
    that cannot be found raises ValueError naming the pair (``strict``), or
    is left out (then that switch is a plain (5.4) ramp without the guarantee)
    and its result still returned. Each bridge found is proven on
    X(P_w, level eta_{0,w}) only: ``Smoothing.proven`` records those levels,
    the laws then switch only inside them (``simulate_switched`` passes them on).
    """
    z = len(designs)
    todo = (
        [(a, b) for a in range(z) for b in range(z) if a != b]
        if pairs is None
        else [(int(a), int(b)) for a, b in pairs]
    )
    bridges: dict[tuple[int, int], Array] = {}
    proven: dict[tuple[int, int], tuple[float, float]] = {}
    results: dict[tuple[int, int], BridgeResult] = {}
    for a, b in todo:
        if not (0 <= a < z and 0 <= b < z and a != b):
            raise SpecError(f"pairs: ({a}, {b}) is not a switch between 0..{z - 1}")
        Pa = np.asarray(designs[a].P, dtype=float)  # type: ignore[attr-defined]
        Pb = np.asarray(designs[b].P, dtype=float)  # type: ignore[attr-defined]
        if one_lyapunov_function(np.stack([Pa, Pb])):
            continue
        res = bridge_between(designs[a], designs[b], level=level, alpha=alpha)
        results[(a, b)] = res
        if res.ok:
            bridges[(a, b)] = res.gains
            proven[(a, b)] = (
                level * float(designs[a].level.eta0),  # type: ignore[attr-defined]
                level * float(designs[b].level.eta0),  # type: ignore[attr-defined]
            )
        elif strict:
            raise SpecError(
                f"smoothing: no bridge for the switch {a + 1} -> {b + 1} at level "
                f"{level:g} ({res.status}, margin {res.margin:.3g}); lower the "
                "level, or pass strict=False for a plain ramp (5.4)"
            )
    return Smoothing(float(delta_t), bridges, proven), results


def _check_bridged(
    trace: Trace, V: Array, sm: Smoothing, names: Sequence[str], rtol: float
) -> list[str]:
    t = np.asarray(trace.t, dtype=float)
    d = float(sm.delta_t)
    tol = 1e-9 * max(d, 1.0)
    out: list[str] = []
    for ts, a, b in trace.switches:
        c = sm.proven.get((int(a), int(b)))
        if c is None:
            continue
        k = _sample_of(trace, ts)
        phases = (
            ("the switch", a, c[0], np.array([k])),
            ("the switch", b, c[1], np.array([k])),
            ("phase 1", a, c[0], np.flatnonzero((t >= ts - tol) & (t <= ts + d + tol))),
            (
                "phase 2",
                b,
                c[1],
                np.flatnonzero((t >= ts + d - tol) & (t <= ts + 2 * d + tol)),
            ),
        )
        for what, q, level, ks in phases:
            if not ks.size:
                continue
            worst = int(ks[np.argmax(V[ks, q])])
            if V[worst, q] > level * (1 + rtol):
                out.append(
                    f"t = {float(ts):.6g} s: bridged switch {names[a]} -> {names[b]}: "
                    f"{what} outside the bridge's proven set of {names[q]} (V = "
                    f"{float(V[worst, q]):.6g} > {level:.6g} at t = "
                    f"{float(t[worst]):.6g} s; Thm 5.2.1 with the boxes not in force)"
                )
    return out


def _sample_of(trace: Trace, t: float) -> int:
    return int(np.argmin(np.abs(np.asarray(trace.t) - t)))


def check_switches(
    trace: Trace,
    P: Array,
    eta: Array,
    centre: Array | None = None,
    every_sample: bool = False,
    rtol: float = 1e-9,
    smoothing: Smoothing | None = None,
) -> list[str]:
    """Every violation of Thm 4.3.1 in a switched run; [] when all hold.

    At every activation of a level l (the first sample and each switch in
    ``trace.switches``): (i) x lies in X_0(P_l, eta_l); (ii) (4.9) V_l at this
    activation is strictly below V_l at its previous activation. With
    ``every_sample`` also: x lies in the active DA at every recorded sample.

    Parameters
    ----------
    trace : a switched run (``mode`` set; switches at recorded samples)
    P : (zeta, n_hat, n_hat); eta : (zeta,)
    centre : None, (n_hat,) or (K, n_hat) per sample (e.g. ``trace.x_t``)
    rtol : relative tolerance of the DA membership test
    smoothing : the run's ``Smoothing``; then every bridged switch (a pair in
        ``smoothing.proven``) is also checked against its bridge's proven sets
        (Thm 5.2.1 with the boxes): every sample of phase 1 (from the switch to
        t_s + delta_t) in X(P_{l-}, c_-), the switch itself also in
        X(P_{l+}, c_+), every sample of phase 2 (to t_s + 2 delta_t) in
        X(P_{l+}, c_+).
    """
    P, eta = _stack(P, eta)
    if trace.mode is None:
        raise SpecError("check_switches: the trace has no mode (not a switched run)")
    X = np.asarray(trace.x, dtype=float)
    C = None if centre is None else np.asarray(centre, dtype=float)
    V = lyapunov_values(P, X, C)
    names = trace.mode_names or tuple(f"level {q + 1}" for q in range(P.shape[0]))
    out: list[str] = []
    events = [(float(trace.t[0]), -1, int(trace.mode[0]))]
    events += [(float(t), int(a), int(b)) for t, a, b in trace.switches]
    last = np.full(P.shape[0], np.nan)
    for t, _, b in events:
        k = _sample_of(trace, t)
        v = float(V[k, b])
        if v > eta[b] * (1 + rtol):
            out.append(
                f"t = {t:.6g} s: {names[b]} activated outside its DA "
                f"(V = {v:.6g} > eta = {eta[b]:.6g})"
            )
        if np.isfinite(last[b]) and not v < last[b]:
            out.append(
                f"t = {t:.6g} s: {names[b]} reactivated with V = {v:.6g}, not below "
                f"its value {last[b]:.6g} at the last activation (4.9)"
            )
        last[b] = v
    if smoothing is not None:
        out += _check_bridged(trace, V, smoothing, names, rtol)
    if every_sample:
        mode = np.asarray(trace.mode, dtype=int)
        Va = V[np.arange(len(mode)), mode]
        bad = np.flatnonzero(Va > eta[mode] * (1 + rtol))
        if bad.size:
            k = int(bad[0])
            out.append(
                f"{bad.size} samples outside the active DA, the first at "
                f"t = {float(trace.t[k]):.6g} s ({names[mode[k]]}: "
                f"V = {float(Va[k]):.6g} > eta = {float(eta[mode[k]]):.6g})"
            )
    return out
