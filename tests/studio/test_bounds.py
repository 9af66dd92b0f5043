"""Proven bounds of the nonlinearities (2.10): interval enclosures, branch and bound."""

from __future__ import annotations

import math

import flint
import numpy as np
import pytest
from flint import arb
from hypothesis import given, settings
from hypothesis import strategies as st

from tsstudio.model.bounds import (
    ENTIRE,
    INTERVAL_OPS,
    Interval,
    enclose,
    proven_bounds,
)
from tsstudio.model.sector import sector_bounds, sector_model
from tsstudio.plants import get_plant, plant_names
from tsstudio.plants.base import Nonlinearity
from tsstudio.presets import PENDULUM_UOD

NONLINEARITIES = [
    (name, nl) for name in plant_names() for nl in get_plant(name).nonlinearities
]
IDS = [f"{name}:{nl.name}" for name, nl in NONLINEARITIES]
SLACK = 1e-14
"""Relative slack for comparing float samples of ``fn`` (which round) with a
proven enclosure; a missed extreme is orders of magnitude larger."""


class _ArbOps:
    """Reference: the form evaluated at a point in 200-bit arb (independent of
    ``Interval``), to check outward rounding against the true value."""

    sin, cos, tan = (staticmethod(f) for f in (arb.sin, arb.cos, arb.tan))
    exp, log, sqrt = (staticmethod(f) for f in (arb.exp, arb.log, arb.sqrt))
    tanh, atan = staticmethod(arb.tanh), staticmethod(arb.atan)

    @staticmethod
    def sinc(x: arb) -> arb:
        if abs(x) < 1e-10:  # alternating Taylor series, remainder <= x^6/5040
            x2 = x * x
            return 1 - x2 / 6 + x2 * x2 / 120 + x2 * x2 * x2 / 5040 * arb(0, 1)
        return x.sin() / x

    @staticmethod
    def abs(x: arb) -> arb:
        return abs(x)

    @staticmethod
    def sqr(x: arb) -> arb:
        return x * x

    @staticmethod
    def pow(x: arb, n: float) -> arb:
        return x ** int(n) if float(n) == int(n) else x ** arb(n)


def _reference(nl: Nonlinearity, z: np.ndarray) -> arb:
    old = flint.ctx.prec
    flint.ctx.prec = 200
    try:
        return arb(nl.form(tuple(arb(float(v)) for v in z), _ArbOps()))
    finally:
        flint.ctx.prec = old


def _boxes(q: int, lim: float = 4.0) -> st.SearchStrategy[np.ndarray]:
    # + 0.0 turns -0.0 into 0.0: sorted() keeps (0.0, -0.0), whose width -0.0
    # numpy's uniform refuses as "high - low < 0"
    edge = st.floats(-lim, lim, allow_nan=False).map(lambda v: v + 0.0)
    pair = st.tuples(edge, edge).map(sorted)
    return st.lists(pair, min_size=q, max_size=q).map(np.array)


def _dense(box: np.ndarray, n: int = 4001) -> np.ndarray:
    q = len(box)
    per = {1: n, 2: 201}.get(q, 21)
    axes = [np.linspace(lo, hi, per) for lo, hi in box]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, q)


def _contains(lo: float, hi: float, vals: np.ndarray) -> bool:
    scale = max(1.0, float(np.max(np.abs(vals))))
    eps = SLACK * scale
    return bool(np.all(vals >= lo - eps) and np.all(vals <= hi + eps))


def test_every_plant_nonlinearity_has_an_interval_form():
    assert NONLINEARITIES
    for _, nl in NONLINEARITIES:
        assert nl.form is not None, nl.name


@pytest.mark.parametrize(("plant", "nl"), NONLINEARITIES, ids=IDS)
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_enclosure_contains_dense_samples(plant, nl, data):
    box = data.draw(_boxes(len(nl.premises)))
    lo, hi = enclose(nl, box)
    vals = nl.fn(_dense(box))
    assert _contains(lo, hi, vals), (box.tolist(), lo, hi, vals.min(), vals.max())
    # and the true values (200-bit arb), with no slack: outward rounding
    rng = np.random.default_rng(0)
    for z in rng.uniform(box[:, 0], box[:, 1], size=(8, len(box))):
        ref = _reference(nl, z)  # radius ~2^-200: misses by an ulp would show
        assert ref.rad() < 1e-40
        assert not ref < arb(lo) and not ref > arb(hi), (z, lo, hi, ref)


@pytest.mark.parametrize(("plant", "nl"), NONLINEARITIES, ids=IDS)
@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_proven_bounds_contain_samples_and_reach_tol(plant, nl, data):
    box = data.draw(_boxes(len(nl.premises)))
    tol = 1e-10
    pb = proven_bounds(nl, box, tol=tol)
    assert pb.lo <= pb.sampled_lo <= pb.sampled_hi <= pb.hi
    assert pb.converged
    scale = max(abs(pb.sampled_lo), abs(pb.sampled_hi)) or 1.0
    scale = max(scale, np.finfo(float).tiny)  # subnormal extremes: absolute
    assert pb.gap <= tol * scale
    vals = nl.fn(_dense(box))
    assert _contains(pb.lo, pb.hi, vals)
    # the sampled extremes are values fn takes at the reported points
    assert nl.fn(np.array([pb.argmax]))[0] == pytest.approx(pb.sampled_hi, rel=1e-15)
    assert nl.fn(np.array([pb.argmin]))[0] == pytest.approx(pb.sampled_lo, rel=1e-15)


def test_pendulum_model_bounds_are_proven_and_agree_with_sampling(pendulum):
    # O10 numbers stay; the proof moves them by a few ulps at most (not 1e-9)
    model = sector_model(pendulum, PENDULUM_UOD)
    for b in model.bounds:
        assert b.proven and b.tight
        s_lo, s_hi = b.sampled
        assert b.lo <= s_lo and s_hi <= b.hi
        assert b.gap <= 1e-14 * max(abs(s_lo), abs(s_hi))
        assert b.enclosure == (b.lo, b.hi)


def _spike(with_form: bool = True) -> Nonlinearity:
    """x^2/4 plus a spike of height 1 and width ~1e-5 between two grid points.

    The grid of ``sector_bounds`` on [-1, 1] (4001 points, spacing 5e-4) sees
    exp(-625) = 0 at the nearest points, and L-BFGS-B from the corners stays
    there: sampling finds max 0.25, the true max is about 1.0225.
    """
    c, s = 0.30025, 1e-5

    def form(z, o):
        return o.sqr(z[0]) / 4 + o.exp(-o.sqr((z[0] - c) / s))

    nl = Nonlinearity.from_form("spike", ("x",), form, "x^2/4 + exp(-((x-c)/s)^2)")
    return nl if with_form else Nonlinearity(nl.name, nl.premises, nl.fn, "numpy only")


SPIKE_PEAK = 0.30025**2 / 4 + 1.0


def test_narrow_spike_missed_by_sampling_is_caught_by_the_proof():
    box = np.array([[-1.0, 1.0]])
    b = sector_bounds(_spike(), box)
    assert b.sampled_hi < 0.3  # sampling alone misses the spike ...
    assert b.proven
    assert b.hi >= SPIKE_PEAK  # ... the proof does not: the vertex value covers it
    assert b.hi <= SPIKE_PEAK * (1 + 1e-9)  # and stays tight (the proof found it)
    assert b.tight
    # the same nonlinearity as numpy code only: not proven, and wrong
    nb = sector_bounds(_spike(with_form=False), box)
    assert not nb.proven and nb.hi < 0.3


def test_spike_found_by_proven_bounds_directly():
    pb = proven_bounds(_spike(), np.array([[-1.0, 1.0]]))
    assert pb.converged
    assert pb.hi >= SPIKE_PEAK >= pb.sampled_hi > 1.0
    assert abs(pb.argmax[0] - 0.30025) < 1e-5


def test_budget_exhausted_still_encloses():
    pb = proven_bounds(_spike(), np.array([[-1.0, 1.0]]), max_boxes=20)
    assert not pb.converged
    assert pb.hi >= SPIKE_PEAK  # still a proof, only loose
    assert pb.lo <= 0.0


def test_dependency_effect_is_refined_by_bisection():
    # x - x + 1: naive interval evaluation gives 1/[-1, 3] (entire) on [-1, 1];
    # bisection shrinks the dependency until the bound is finite and tight
    nl = Nonlinearity.from_form("dep", ("x",), lambda z, o: 1 / (z[0] - z[0] + 1))
    assert enclose(nl, np.array([[-1.0, 1.0]])) == (-math.inf, math.inf)
    pb = proven_bounds(nl, np.array([[-1.0, 1.0]]), tol=1e-2)
    assert pb.converged and 1 - 1e-2 <= pb.lo <= 1.0 <= pb.hi <= 1 + 1e-2


def test_nonlinearity_without_form_is_sampled_not_proven():
    nl = Nonlinearity("c", ("x",), lambda z: np.cos(z[:, 0]), "cos(x)")
    b = sector_bounds(nl, np.array([[-1.0, 1.0]]))
    assert not b.proven and b.enclosure is None
    assert (b.lo, b.hi) == b.sampled
    with pytest.raises(ValueError, match="no interval form"):
        proven_bounds(nl, np.array([[-1.0, 1.0]]))


# -- the singular point of sin(x)/x ------------------------------------------------


@pytest.mark.parametrize(
    ("lo", "hi"),
    [
        (0.0, 0.0),
        (-0.0, 0.0),
        (-1e-300, 1e-300),
        (0.0, 1e-8),
        (-1e-8, 0.0),
        (-0.44, 0.44),
        (5e-324, 0.1),
        (-3.5, 2.0),
        (-10.0, 10.0),
    ],
)
def test_sinc_at_its_removable_singularity(lo, hi):
    v = INTERVAL_OPS.sinc(Interval(lo, hi))
    assert v.finite and v.lo <= v.hi <= 1.0
    if lo <= 0.0 <= hi:
        assert v.hi == 1.0
    x = np.linspace(lo, hi, 20001)
    vals = np.sinc(x / np.pi)
    assert _contains(v.lo, v.hi, vals)


def test_sinc_bounds_of_pendulum_theta2(pendulum):
    theta2 = pendulum.nonlinearities[1]
    pb = proven_bounds(theta2, np.array([[-0.44, 0.44]]))
    assert pb.hi == 1.0  # sinc(0) = 1 exactly, no sampling at 0 needed
    assert pb.lo == pytest.approx(math.sin(0.44) / 0.44, rel=1e-15)
    assert pb.lo <= math.sin(0.44) / 0.44


# -- the ops one by one ------------------------------------------------------------

_OPS_1 = {
    "sin": (INTERVAL_OPS.sin, np.sin, 20.0),
    "cos": (INTERVAL_OPS.cos, np.cos, 20.0),
    "tan": (INTERVAL_OPS.tan, np.tan, 4.0),
    "exp": (INTERVAL_OPS.exp, np.exp, 20.0),
    "tanh": (INTERVAL_OPS.tanh, np.tanh, 5.0),
    "atan": (INTERVAL_OPS.atan, np.arctan, 5.0),
    "abs": (INTERVAL_OPS.abs, np.abs, 5.0),
    "sqr": (INTERVAL_OPS.sqr, np.square, 5.0),
    "cube": (lambda x: INTERVAL_OPS.pow(x, 3), lambda x: x**3, 5.0),
    "pow4": (lambda x: x**4, lambda x: x**4, 5.0),
    "pow-2": (lambda x: INTERVAL_OPS.pow(x, -2), lambda x: x**-2.0, 5.0),
    "recip": (lambda x: 1 / x, lambda x: 1 / x, 5.0),
    "sinc": (INTERVAL_OPS.sinc, lambda x: np.sinc(x / np.pi), 12.0),
}


@pytest.mark.parametrize("op", sorted(_OPS_1))
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_unary_op_encloses_its_range(op, data):
    f_iv, f_np, lim = _OPS_1[op]
    (lo, hi), = data.draw(_boxes(1, lim)).tolist()
    v = f_iv(Interval(lo, hi))
    x = np.linspace(lo, hi, 20001)
    with np.errstate(all="ignore"):
        vals = f_np(x)
    vals = vals[np.isfinite(vals)]
    if vals.size:
        assert _contains(v.lo, v.hi, vals), (op, lo, hi, v)


@settings(max_examples=200, deadline=None)
@given(*[st.floats(-1e3, 1e3)] * 4)
def test_arithmetic_encloses_exact_results(a, b, c, d):
    x, y = Interval(*sorted((a, b))), Interval(*sorted((c, d)))
    old = flint.ctx.prec
    # enough bits that sums and products of two floats are exact balls (a float
    # spans 2^-1074..2^1024): at 200 bits 1 + 3.5e-113 was a ball around 1 and the
    # comparison with the enclosure's endpoint 1.0 was undecided
    flint.ctx.prec = 2400
    try:
        for u in (x.lo, x.hi, 0.5 * (x.lo + x.hi)):
            for w in (y.lo, y.hi, 0.5 * (y.lo + y.hi)):
                for got, exact in (
                    (x + y, arb(u) + arb(w)),
                    (x - y, arb(u) - arb(w)),
                    (x * y, arb(u) * arb(w)),
                ):
                    assert arb(got.lo) <= exact <= arb(got.hi)
                if not y.contains(0.0):
                    q = x / y
                    assert arb(q.lo) <= arb(u) / arb(w) <= arb(q.hi)
    finally:
        flint.ctx.prec = old
    if y.contains(0.0):
        assert (x / y) is ENTIRE or not (x / y).finite


def test_outward_rounding_is_strict():
    # 0.1 + 0.2 is not a float: the enclosure must straddle the exact sum
    v = Interval(0.1) + Interval(0.2)
    assert v.lo < v.hi
    old = flint.ctx.prec
    flint.ctx.prec = 200
    try:
        assert arb(v.lo) < arb(0.1) + arb(0.2) < arb(v.hi)
    finally:
        flint.ctx.prec = old
    # sin and cos at points: a few ulps of 1 wide (arb works at 53 bits, so
    # near a zero, e.g. sin(pi), the width is absolute, not relative)
    for x in (100.0, 1e-300, math.pi, -2.5):
        for f_iv, f in ((INTERVAL_OPS.sin, math.sin), (INTERVAL_OPS.cos, math.cos)):
            v = f_iv(Interval(x))
            assert v.lo <= f(x) <= v.hi
            assert v.hi - v.lo <= 4 * math.ulp(max(abs(v.lo), abs(v.hi), 1.0))
    # a huge argument is still enclosed (loosely: sound, not tight)
    s = INTERVAL_OPS.sin(Interval(1e22))
    assert s.lo <= -0.8522008497671888 <= s.hi


def test_forms_may_not_branch():
    with pytest.raises(TypeError):
        bool(Interval(0.0, 1.0) < 0.5)
