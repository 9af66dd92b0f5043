"""Proven bounds of a nonlinearity on a box, for the SE-NL model (2.10).

(2.10) asks for min and max of each theta_k over the UoD box. Sampling (a grid
plus a local optimiser, ``sector.sector_bounds``) gives values the function
takes, i.e. inner bounds, and may miss an extreme. Here the same theta_k,
written as a ``Nonlinearity.form`` against an ops namespace, is evaluated in
interval arithmetic: ``Interval`` holds [lo, hi] as floats and computes every
endpoint with python-flint's arb (rigorous error bounds for every operation and
elementary function), rounded outward. That gives an enclosure of theta_k over
a box. A branch and bound (bisection of the premise that moves theta_k most,
pruning with the best sampled values) tightens the enclosure until it is within
``tol`` of the sampled extremes: [lo, hi] provably contains theta_k(box), and
is tight.
"""

from __future__ import annotations

import heapq
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from flint import arb

from tsstudio.arrays import Array
from tsstudio.plants.base import Nonlinearity

__all__ = [
    "ENTIRE",
    "INTERVAL_OPS",
    "Interval",
    "IntervalOps",
    "ProvenBounds",
    "enclose",
    "proven_bounds",
]

_SINC_MONOTONE = 3.0
"""sin(x)/x decreases in |x| on [0, pi]; the enclosure by endpoints is used
for |x| < 3 (safely inside), arb's own sinc beyond."""

_MAX = sys.float_info.max


def _down(v: arb) -> float:
    """The greatest float <= every point of the ball v (-inf if v is not finite)."""
    if not v.is_finite():
        return -math.inf
    lo = v.lower()
    f = float(lo)
    if f == math.inf:
        return _MAX
    while f != -math.inf and not arb(f) <= lo:
        f = math.nextafter(f, -math.inf)
    return f


def _up(v: arb) -> float:
    """The least float >= every point of the ball v (+inf if v is not finite)."""
    if not v.is_finite():
        return math.inf
    hi = v.upper()
    f = float(hi)
    if f == -math.inf:
        return -_MAX
    while f != math.inf and not arb(f) >= hi:
        f = math.nextafter(f, math.inf)
    return f


class Interval:
    """A closed interval [lo, hi] of floats, outward rounded by arb.

    Inf-sup form (no ball wrapping): each endpoint of a result is computed by
    python-flint's arb on exact points and rounded outward to a float, so a
    result is at most a few ulps wider than the exact range of the operation.
    Supports ``+ - * /``, unary minus and ``**`` with floats; an operation that
    may be undefined or unbounded (division by an interval containing 0, an
    infinite endpoint) gives the entire line. No comparisons: a form must not
    branch on its arguments.
    """

    __slots__ = ("hi", "lo")

    def __init__(self, lo: float, hi: float | None = None) -> None:
        self.lo = float(lo)
        self.hi = self.lo if hi is None else float(hi)

    def __repr__(self) -> str:
        return f"Interval({self.lo!r}, {self.hi!r})"

    @property
    def finite(self) -> bool:
        return math.isfinite(self.lo) and math.isfinite(self.hi)

    def contains(self, x: float) -> bool:
        """Whether x is in [lo, hi]."""
        return self.lo <= x <= self.hi

    def __add__(self, other: Operand) -> Interval:
        o = _iv(other)
        if not (self.finite and o.finite):
            return ENTIRE
        return Interval(
            _down(arb(self.lo) + arb(o.lo)), _up(arb(self.hi) + arb(o.hi))
        )

    __radd__ = __add__

    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __pos__(self) -> Interval:
        return self

    def __sub__(self, other: Operand) -> Interval:
        return self + (-_iv(other))

    def __rsub__(self, other: Operand) -> Interval:
        return _iv(other) + (-self)

    def __mul__(self, other: Operand) -> Interval:
        o = _iv(other)
        if not (self.finite and o.finite):
            return ENTIRE
        prods = [arb(a) * arb(b) for a in (self.lo, self.hi) for b in (o.lo, o.hi)]
        return Interval(min(map(_down, prods)), max(map(_up, prods)))

    __rmul__ = __mul__

    def __truediv__(self, other: Operand) -> Interval:
        o = _iv(other)
        if not (self.finite and o.finite) or o.lo <= 0.0 <= o.hi:
            return ENTIRE
        quots = [arb(a) / arb(b) for a in (self.lo, self.hi) for b in (o.lo, o.hi)]
        return Interval(min(map(_down, quots)), max(map(_up, quots)))

    def __rtruediv__(self, other: Operand) -> Interval:
        return _iv(other) / self

    def __pow__(self, n: float) -> Interval:
        return IntervalOps.pow(self, n)


Operand = Interval | float | int

ENTIRE = Interval(-math.inf, math.inf)
"""The whole real line: the enclosure of an undefined or unbounded result."""


def _iv(x: Operand) -> Interval:
    return x if isinstance(x, Interval) else Interval(float(x))


def _increasing(x: Operand, f: Callable[[arb], arb]) -> Interval:
    """Enclosure of an increasing f over x: [f(lo), f(hi)], outward rounded."""
    x = _iv(x)
    if not x.finite:
        return ENTIRE
    return Interval(_down(f(arb(x.lo))), _up(f(arb(x.hi))))


def _sin_cos_range(x: Interval, shift: float, f: Callable[[arb], arb]) -> Interval:
    """Enclosure of f = cos(. + shift pi) (cos: shift 0, sin: shift -1/2) over x.

    The endpoint values are f at exact points (arb's sin or cos, accurate also
    near their zeros); +1 (or -1) is added when x may contain a maximum (or a
    minimum), i.e. when x / (2 pi) + shift / 2 (or that minus 1/2) may contain an
    integer, judged on an arb ball that contains the quotient, so a doubtful
    case counts as inside: sound, at most loose (e.g. for huge |x|).
    """
    if not x.finite or x.hi - x.lo >= 6.0:
        return Interval(-1.0, 1.0)
    t = arb(x.lo).union(arb(x.hi)) / (2 * arb.pi()) + shift / 2
    ends = [f(arb(e)) for e in (x.lo, x.hi)]
    lo, hi = min(map(_down, ends)), max(map(_up, ends))
    if t.contains_integer():
        hi = 1.0
    if (t - 0.5).contains_integer():
        lo = -1.0
    return Interval(max(lo, -1.0), min(hi, 1.0))


class IntervalOps:
    """The interval side of the ops namespace (``tsstudio.plants.base.NumpyOps``).

    Each function maps an ``Interval`` X (or a float) to an ``Interval``
    containing f(x) for every x in X, from the endpoint values (computed
    rigorously by arb) and the monotonicity of f: exp, log, sqrt, tanh, atan
    increase; sin and cos add +-1 where X may contain an extreme; tan is
    entire across a pole; |x|, x^2 and x^n use |X| for even powers; sinc is
    monotone in |x| up to 3 and arb's rigorous ball ``sinc`` beyond. A function
    undefined somewhere on X (log, sqrt of negatives) gives the entire line.
    """

    @staticmethod
    def sin(x: Operand) -> Interval:
        """sin X from its endpoints and the extremes pi/2 + k pi inside X."""
        return _sin_cos_range(_iv(x), -0.5, arb.sin)

    @staticmethod
    def cos(x: Operand) -> Interval:
        """cos X from its endpoints and the extremes k pi inside X."""
        return _sin_cos_range(_iv(x), 0.0, arb.cos)

    @staticmethod
    def tan(x: Operand) -> Interval:
        x = _iv(x)
        if not x.finite or x.hi - x.lo >= 3.0:
            return ENTIRE
        t = arb(x.lo).union(arb(x.hi)) / arb.pi() - 0.5
        if t.contains_integer():  # may contain a pole
            return ENTIRE
        return _increasing(x, arb.tan)

    @staticmethod
    def exp(x: Operand) -> Interval:
        return _increasing(x, arb.exp)

    @staticmethod
    def log(x: Operand) -> Interval:
        x = _iv(x)
        return ENTIRE if not x.lo > 0.0 else _increasing(x, arb.log)

    @staticmethod
    def sqrt(x: Operand) -> Interval:
        x = _iv(x)
        return ENTIRE if not x.lo >= 0.0 else _increasing(x, arb.sqrt)

    @staticmethod
    def tanh(x: Operand) -> Interval:
        return _increasing(x, arb.tanh)

    @staticmethod
    def atan(x: Operand) -> Interval:
        return _increasing(x, arb.atan)

    @staticmethod
    def abs(x: Operand) -> Interval:
        """|X| = [min |x|, max |x|] (0 when X contains 0); exact."""
        x = _iv(x)
        if x.lo >= 0.0:
            return x
        if x.hi <= 0.0:
            return -x
        return Interval(0.0, max(-x.lo, x.hi))

    @staticmethod
    def sqr(x: Operand) -> Interval:
        """X^2 = |X|^2, tight where X * X is not (X * X treats the factors apart)."""
        a = IntervalOps.abs(x)
        return _increasing(a, lambda v: v * v)

    @staticmethod
    def pow(x: Operand, n: float) -> Interval:
        """X^n: integer n by |X| (even) or monotonicity (odd); real n for X > 0."""
        x = _iv(x)
        if float(n) != int(n):
            if not x.lo >= 0.0 or (n < 0 and x.lo == 0.0):
                return ENTIRE
            if n > 0:
                return _increasing(x, lambda v: v ** arb(n))
            return -_increasing(x, lambda v: -(v ** arb(n)))
        k = int(n)
        if k == 0:
            return Interval(1.0)
        if k < 0:
            return 1.0 / IntervalOps.pow(x, -k)
        base = IntervalOps.abs(x) if k % 2 == 0 else x
        return _increasing(base, lambda v: v**k)

    @staticmethod
    def sinc(x: Operand) -> Interval:
        """sin(x)/x with its removable singularity at 0 handled soundly.

        sinc is even and strictly decreasing in |x| on [0, pi] (its derivative
        (x cos x - sin x)/x^2 < 0 there), so for |X| within [0, 3) the range is
        [sinc(max |x|), sinc(min |x|)], with sinc(0) = 1 exactly and the other
        endpoint evaluated at an exact point x != 0 (no singularity). Beyond,
        arb's ball ``sinc`` (rigorous, a Taylor bound near 0) encloses it. No
        sampling is involved.
        """
        x = _iv(x)
        if not x.finite:
            return Interval(-1.0, 1.0)
        a = IntervalOps.abs(x)
        if not a.hi < _SINC_MONOTONE:
            v = arb(x.lo).union(arb(x.hi)).sinc()
            return Interval(_down(v), _up(v))
        top = 1.0 if a.lo == 0.0 else _up(arb(a.lo).sin() / arb(a.lo))
        bottom = 1.0 if a.hi == 0.0 else _down(arb(a.hi).sin() / arb(a.hi))
        return Interval(bottom, min(top, 1.0))


INTERVAL_OPS = IntervalOps()
"""The ops namespace of the interval path."""


def enclose(nl: Nonlinearity, box: Array) -> tuple[float, float]:
    """An enclosure [lo, hi] of theta_k over one box, no splitting, (2.10).

    Parameters
    ----------
    nl : Nonlinearity
        Needs ``nl.form``.
    box : (q, 2) float
        [lo, hi] of each premise in ``nl.premises`` order.

    Returns
    -------
    lo, hi : float
        lo <= theta_k(z) <= hi for every z in the box (proven; infinite when the
        interval evaluation is unbounded, e.g. a division by an interval
        containing 0).

    Raises
    ------
    ValueError
        If ``nl`` has no ``form``.
    """
    if nl.form is None:
        raise ValueError(f"nonlinearity {nl.name} has no interval form")
    box = np.asarray(box, dtype=float)
    return _enclose(nl, box[:, 0], box[:, 1])


def _enclose(nl: Nonlinearity, lo: Array, hi: Array) -> tuple[float, float]:
    assert nl.form is not None
    z = tuple(Interval(a, b) for a, b in zip(lo.tolist(), hi.tolist(), strict=True))
    v = _iv(nl.form(z, INTERVAL_OPS))
    if math.isnan(v.lo) or math.isnan(v.hi):
        return -math.inf, math.inf
    return v.lo, v.hi


@dataclass(frozen=True, slots=True)
class ProvenBounds:
    """Proven and sampled extremes of one nonlinearity on a box, (2.10).

    ``lo <= sampled_lo`` and ``sampled_hi <= hi``; theta_k(z) is in [lo, hi] for
    every z of the box (a proof), and takes the values sampled_lo and sampled_hi
    (at argmin and argmax, up to the rounding of ``fn``).
    """

    name: str
    lo: float
    """Proven lower bound of theta_k on the box."""
    hi: float
    """Proven upper bound of theta_k on the box."""
    sampled_lo: float
    """Least sampled value (of ``fn``)."""
    sampled_hi: float
    """Greatest sampled value."""
    argmin: tuple[float, ...]
    argmax: tuple[float, ...]
    converged: bool
    """Both gaps are within ``tol`` (relative, see ``proven_bounds``)."""
    boxes: int
    """Boxes whose enclosure was evaluated."""

    @property
    def gap(self) -> float:
        """Largest distance between a proven bound and its sampled value."""
        return max(self.sampled_lo - self.lo, self.hi - self.sampled_hi)


def _grid(box: Array, n: int) -> Array:
    axes = [np.linspace(lo, hi, n) for lo, hi in box]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(box))


def _split_axis(nl: Nonlinearity, lo: Array, hi: Array, width0: Array) -> int:
    """The premise to bisect: the one that moves theta_k most on the box.

    Each premise's effect is the width of the enclosure with the other premises
    fixed at the box centre (one enclosure per premise); ties, e.g. an effect
    that is 0 everywhere, go to the widest premise relative to the root box.
    Bisecting by width alone would also split a premise theta_k hardly depends
    on, and the boxes would multiply without tightening anything.
    """
    rel = np.divide(hi - lo, width0, out=np.zeros(len(lo)), where=width0 > 0)
    if len(lo) == 1:
        return 0
    mid = 0.5 * (lo + hi)
    effect = np.zeros(len(lo))
    for k in range(len(lo)):
        if rel[k] == 0:
            continue
        a, b = mid.copy(), mid.copy()
        a[k], b[k] = lo[k], hi[k]
        e_lo, e_hi = _enclose(nl, a, b)
        effect[k] = e_hi - e_lo if e_hi > e_lo else 0.0
    top = effect.max()
    if not np.isfinite(top):
        effect = np.where(np.isfinite(effect), 0.0, 1.0)
        top = 1.0
    cand = effect >= 0.5 * top if top > 0 else rel > 0
    return int(np.argmax(np.where(cand, rel, -1.0)))


def _branch(
    nl: Nonlinearity,
    box: Array,
    sign: float,
    best_v: float,
    best_z: Array,
    scale: float,
    tol: float,
    max_boxes: int,
    batch: int,
) -> tuple[float, float, Array, bool, int]:
    """Branch and bound on sign * theta (maximise): (bound, best, argbest, ok, n).

    Every box of a partition of ``box`` is either pruned (its upper bound is
    within tol of a value theta provably takes) or still in the heap; the
    bound returned is the greatest upper bound over all of them, so it holds
    on the whole box whatever the budget.
    """
    width0 = box[:, 1] - box[:, 0]
    q_split = len(width0) if len(width0) > 1 else 0  # enclosures per split choice

    def upper(lo: Array, hi: Array) -> float:
        a, b = _enclose(nl, lo, hi)
        return b if sign > 0 else -a

    def proven_at(z: Array) -> float:
        """A value sign * theta provably reaches: the enclosure at the point z."""
        a, b = _enclose(nl, z, z)
        return a if sign > 0 else -b

    best_rig = proven_at(best_z)
    atol = tol * scale
    n_eval = 1
    heap: list[tuple[float, int, Array, Array]] = []
    count = 0
    pruned = stuck = -math.inf
    ub = upper(box[:, 0], box[:, 1])
    n_eval += 1
    heap.append((-ub, count, box[:, 0].copy(), box[:, 1].copy()))

    while heap and -heap[0][0] > best_v + atol and n_eval < max_boxes:
        parents = [heapq.heappop(heap) for _ in range(min(batch, len(heap)))]
        children: list[tuple[Array, Array]] = []
        for neg_ub, _, lo, hi in parents:
            if -neg_ub <= best_rig + atol:
                pruned = max(pruned, -neg_ub)
                continue
            k = _split_axis(nl, lo, hi, width0)
            n_eval += q_split
            mid = 0.5 * (lo[k] + hi[k])
            if not lo[k] < mid < hi[k]:  # too narrow to split: its bound stays
                stuck = max(stuck, -neg_ub)
                continue
            hi1, lo2 = hi.copy(), lo.copy()
            hi1[k] = lo2[k] = mid
            children += [(lo, hi1), (lo2, hi)]
        if not children:
            continue
        # the new samples: fn at the centres of the halves, in one numpy call
        centres = np.array([0.5 * (lo + hi) for lo, hi in children])
        vals = sign * np.asarray(nl.fn(centres), dtype=float)
        vals = np.where(np.isfinite(vals), vals, -math.inf)
        i = int(np.argmax(vals))
        if vals[i] > best_v:
            best_v, best_z = float(vals[i]), centres[i]
            best_rig = max(best_rig, proven_at(best_z))
            scale = max(scale, abs(best_v))
            atol = tol * scale
            n_eval += 1
        for lo, hi in children:
            u = upper(lo, hi)
            n_eval += 1
            if u <= best_rig + atol:
                pruned = max(pruned, u)
            else:
                count += 1
                heapq.heappush(heap, (-u, count, lo, hi))

    bound = max([pruned, stuck] + [-h[0] for h in heap])
    bound = max(bound, best_v)  # fn's rounding may overshoot the true value
    return bound, best_v, best_z, bool(bound - best_v <= atol), n_eval


def _scale(lo: float, hi: float) -> float:
    """The magnitude ``tol`` is relative to: max(|lo|, |hi|), at least the smallest
    normal float (subnormal extremes cannot be resolved relatively), 1 at zero."""
    s = max(abs(float(lo)), abs(float(hi)))
    return 1.0 if s == 0 else max(s, float(np.finfo(float).tiny))


def proven_bounds(
    nl: Nonlinearity,
    box: Array,
    tol: float = 1e-10,
    max_boxes: int = 20_000,
    points: Sequence[Sequence[float]] = (),
    batch: int = 16,
) -> ProvenBounds:
    """Bounds of theta_k on a box that are proven by interval arithmetic, (2.10).

    Branch and bound: the enclosure of theta_k (``nl.form`` with ``INTERVAL_OPS``)
    on a box bounds it there; the box with the worst bound is bisected on the
    widest (relative to ``box``) of the premises that move theta_k most on it
    (``_split_axis``), ``fn`` is sampled at the centres of the halves (one numpy
    call per round of ``batch`` boxes), and a box is pruned once its bound is
    within the tolerance of a value theta_k provably takes. It stops when the
    proven bound is within ``tol`` of the best sample or after ``max_boxes``
    enclosures; the bounds
    returned are proven in either case (``converged`` says whether they are
    also tight).

    Parameters
    ----------
    nl : Nonlinearity
        Needs ``nl.form``.
    box : (q, 2) float
        [lo, hi] of each premise in ``nl.premises`` order.
    tol : float
        Relative tolerance: the gaps hi - sampled_hi and sampled_lo - lo are
        allowed ``tol * max(|sampled_lo|, |sampled_hi|)`` (``tol`` when both are
        0).
    max_boxes : int
        Budget of enclosures, shared by the min and the max search.
    points : sequence of (q,) points
        Extra sample points, e.g. the extremes a local optimiser found.
    batch : int
        Boxes split per round (their halves are sampled in one ``fn`` call).

    Returns
    -------
    ProvenBounds

    Raises
    ------
    ValueError
        If ``nl`` has no ``form`` or the box is not (q, 2) with lo <= hi.
    """
    if nl.form is None:
        raise ValueError(f"nonlinearity {nl.name} has no interval form")
    box = np.asarray(box, dtype=float)
    q = len(nl.premises)
    if box.shape != (q, 2) or not np.all(box[:, 0] <= box[:, 1]):
        raise ValueError(f"box must be ({q}, 2) with lo <= hi, got {box.tolist()}")
    samples = _grid(box, {1: 65, 2: 17}.get(q, 5))
    extra = np.asarray(points, dtype=float).reshape(-1, q)
    extra = np.clip(extra, box[:, 0], box[:, 1])
    samples = np.vstack([samples, extra])
    vals = np.asarray(nl.fn(samples), dtype=float)
    finite = np.isfinite(vals)
    if not finite.any():
        raise ValueError(f"nonlinearity {nl.name} is not finite at any sample")
    vals_lo = np.where(finite, vals, math.inf)
    vals_hi = np.where(finite, vals, -math.inf)
    i_lo, i_hi = int(np.argmin(vals_lo)), int(np.argmin(-vals_hi))
    scale = _scale(vals[i_lo], vals[i_hi])
    half = max(max_boxes // 2, 2)
    hi, s_hi, z_hi, ok_hi, n_hi = _branch(
        nl, box, 1.0, float(vals[i_hi]), samples[i_hi], scale, tol, half, batch
    )
    neg_lo, neg_s_lo, z_lo, ok_lo, n_lo = _branch(
        nl, box, -1.0, -float(vals[i_lo]), samples[i_lo], scale, tol, half, batch
    )
    return ProvenBounds(
        name=nl.name,
        lo=-neg_lo,
        hi=hi,
        sampled_lo=-neg_s_lo,
        sampled_hi=s_hi,
        argmin=tuple(map(float, z_lo)),
        argmax=tuple(map(float, z_hi)),
        converged=ok_lo and ok_hi,
        boxes=n_lo + n_hi,
    )
