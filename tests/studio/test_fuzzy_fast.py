"""Alg. 6.4.1 in closed form (issue 10): the same governed set points as the
direct transcription of the algorithm.

``ReferenceFuzzy`` below is the straightforward transcription of Alg. 6.4.1
(Sec. 6.4.3, Table 6.1, (6.16)-(6.18)) that FuzzyGovernor was before it was
made fast: every nu_t of (6.18) evaluated through point(c) (6.14), V (6.4)
and level (6.9), (3.5a). ``ExactReference`` is the same transcription with
V_{x_t*(c)}(x) evaluated in 80-digit decimal arithmetic. The expected numbers
are computed by them in the test, never hard-coded; bench/bench_gina.py
imports them to time the old way and to print the differences.

The recurrence of Alg. 6.4.1 amplifies rounding (the candidate overshoots,
d c(k+1) / d c(k) reaches ~ -30 where mu_S is not saturated): the old code
against itself with (e P) e re-associated to e (P e) drifts apart by 0.1 in c
within the exp-1 run. The set points are therefore compared sample by sample
from the same governor state (lock step) along the exp-1 trace: to 1e-12
against the exact-V transcription, and to 1e-11 against the old float code
(measured by bench/bench_gina.py in lock step on that trace: new vs exact-V
3.8e-13, old vs exact-V 5.9e-13, new vs old 1.6e-12 in c).
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass, field
from decimal import Context, Decimal, localcontext
from typing import ClassVar

import numpy as np
import pytest

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.presets import get_preset
from tsstudio.setpoint import governor_for
from tsstudio.setpoint.fuzzy import FuzzyGovernor
from tsstudio.setpoint.governor import SegmentGovernor
from tsstudio.setpoint.scenario import summarize
from tsstudio.sim.governed import simulate_governed
from tsstudio.sim.integrate import stable_step
from tsstudio.synthesis.pipeline import synthesize

TOL_EXACT = 1e-12
"""Lock step against the exact transcription: |difference| of c, x_t*, u_t*."""
TOL_OLD = 1e-11
"""Lock step against the old float transcription (both ~5e-13 off the exact V)."""
STATE = ("c", "_cand", "_shrink", "x_r", "u_r", "x_g", "u_g", "started", "active")
STATE += ("certified",)
_EXACT = Context(prec=80)
"""Decimal arithmetic of ExactReference: 80 significant digits."""
"""A governor's state between samples (Alg. 6.4.1: c, c(k), the step h, the segment)."""


@dataclass
class ReferenceFuzzy(SegmentGovernor):
    """Alg. 6.4.1 transcribed directly (the FuzzyGovernor of before issue 10)."""

    strategy: ClassVar[str] = "fuzzy-reference"

    s_cores: tuple[float, float] = (0.8, 1.2)
    delta_out: tuple[float, float] = (-0.5, 0.5)
    iota: float = 0.99
    probe: float = 1e-3
    rising_width: float = 0.05
    seen: list[Array] = field(init=False, default_factory=list)
    _shrink: float = field(init=False, default=1.0)
    _cand: float = field(init=False, default=0.0)

    def step(self, x):  # type: ignore[override]
        self.seen.append(np.array(x, dtype=float))
        return super().step(x)

    def _restart(self) -> None:
        self._cand = 0.0
        self._shrink = 1.0

    def _value(self, x: Array, c: float) -> tuple[float, float]:
        """(V_{x_t*(c)}(x), eta_{u_t*(c)}) at the candidate c, (6.4), (6.14)."""
        x_t, u_t = self.point(c)
        return self.V(x, x_t), self.level(u_t, x_t)

    def _nu(self, x: Array, c: float) -> float:
        V, lvl = self._value(x, c)
        return V / lvl if lvl > 0 else np.inf

    def _advance(self, x: Array) -> None:
        s1, s2 = self.s_cores
        lo, hi = self.delta_out
        w = self.rising_width
        for _ in range(self.iterations):
            ck = self._cand
            nu = self._nu(x, ck)
            nu_p = self._nu(x, min(ck + self.probe, 1.0))
            nu_m = self._nu(x, max(ck - self.probe, 0.0))
            ratio = nu_p / nu_m if nu_m > 0 else (np.inf if nu_p > 0 else 1.0)
            mu_s = float(np.clip((s2 - nu) / (s2 - s1), 0.0, 1.0))
            mu_r = float(np.clip((ratio - (1 - w)) / (2 * w), 0.0, 1.0))
            mu_l, mu_f = 1.0 - mu_s, 1.0 - mu_r
            out = (
                mu_s * mu_r * hi
                + mu_l * mu_r * lo
                + mu_s * mu_f * lo
                + mu_l * mu_f * hi
            )
            cand = float(np.clip(ck + self._shrink * out, 0.0, 1.0))
            V, lvl = self._value(x, cand)
            if lvl >= V:
                if cand > self.c:
                    self.c = cand
                self._shrink = min(1.0, self._shrink / self.iota)
            else:
                self._shrink *= self.iota
            self._cand = max(cand, self.c)


@dataclass
class ExactReference(ReferenceFuzzy):
    """ReferenceFuzzy with V_{x_t*(c)}(x) in 80-digit decimal arithmetic.

    x_t*(c) = x_r* + c dx with the float dx = x_g* - x_r* of point(c), so
    V(c) = A - 2 B c + C c^2 with A = e'Pe, B = dx'Pe, C = dx'P dx and
    e = x - x_r*, each float taken exactly (Decimal(float) is exact), every
    operation rounded to 80 significant digits; V rounded once to float.
    """

    strategy: ClassVar[str] = "fuzzy-exact"
    _coef: tuple[Decimal, Decimal, Decimal] = field(init=False, repr=False)

    def _advance(self, x: Array) -> None:
        with localcontext(_EXACT):
            P = [[Decimal(v) for v in row] for row in self.P.tolist()]
            e = [Decimal(a) - Decimal(b) for a, b in zip(x, self.x_r, strict=True)]
            dx = [Decimal(v) for v in (self.x_g - self.x_r).tolist()]

            def form(u: list[Decimal], v: list[Decimal]) -> Decimal:
                return sum(
                    (
                        u[i] * P[i][j] * v[j]
                        for i in range(len(u))
                        for j in range(len(v))
                    ),
                    Decimal(0),
                )

            self._coef = (form(e, e), form(dx, e), form(dx, dx))
            super()._advance(x)

    def _value(self, x: Array, c: float) -> tuple[float, float]:
        A, B, C = self._coef
        x_t, u_t = self.point(c)
        dc = Decimal(c)  # NaN for a NaN candidate (both probes without a DA)
        return float(A - 2 * B * dc + C * dc * dc), self.level(u_t, x_t)


def reference_like(
    gov: SegmentGovernor, exact: bool = False, **params: object
) -> ReferenceFuzzy:
    """A ReferenceFuzzy (ExactReference if ``exact``) with the same P, level,
    equilibria, x_d and limits as gov."""
    cls = ExactReference if exact else ReferenceFuzzy
    return cls(
        P=gov.P,
        eta0=gov.eta0,
        equilibria=gov.equilibria,
        x_d=gov.x_d,
        u_max=gov.u_max,
        x_max=gov.x_max,
        **params,  # type: ignore[arg-type]
    )


def _governed_run(design, gov, x0, t_end):
    """The scenario's run (as run_scenario: 1 ms governor samples) with gov."""
    dt = stable_step(design.loop, design.model.A, design.model.B)
    return simulate_governed(
        design.loop,
        x0,
        t_end,
        dt,
        design.state_names,
        governor=gov,
        x_d=gov.x_d,
        u_d=gov.u_d,
        every=max(1, int(round(1e-3 / dt))),
    )


def lockstep(
    lead: SegmentGovernor, follow: SegmentGovernor, states: list[Array]
) -> dict[str, float]:
    """Step both governors through the states, the follower started at every
    sample from the lead's state (STATE). Events and certificates must agree;
    returns the largest differences of c, x_t*, u_t* and of the inner state."""
    diff = dict.fromkeys(("c", "x_t", "u_t", "cand", "shrink"), 0.0)
    for x in states:
        for name in STATE:
            setattr(follow, name, getattr(lead, name))
        a, b = follow.step(x), lead.step(x)
        assert (a.event, a.certified) == (b.event, b.certified)
        for key, d in (
            ("c", abs(a.c - b.c)),
            ("x_t", float(np.max(np.abs(a.x_t - b.x_t)))),
            ("u_t", float(np.max(np.abs(a.u_t - b.u_t), initial=0.0))),
            ("cand", abs(follow._cand - lead._cand)),  # type: ignore[attr-defined]
            ("shrink", abs(follow._shrink - lead._shrink)),  # type: ignore[attr-defined]
        ):
            diff[key] = max(diff[key], d)
    return diff


def _assert_same(design, x_d, states, **params):
    """Lock step of FuzzyGovernor against both transcriptions; returns the
    number of samples with the governor active (c < 1)."""
    fast = governor_for(design, x_d, "fuzzy", **params)
    assert isinstance(fast, FuzzyGovernor)
    exact = reference_like(fast, exact=True, **params)
    d = lockstep(exact, fast, states)
    assert max(d["c"], d["x_t"], d["u_t"]) <= TOL_EXACT, d
    fast = governor_for(design, x_d, "fuzzy", **params)
    old = reference_like(fast, **params)
    cs = []
    for x in states:  # the old code's own run, c < 1 counted
        for name in STATE:
            setattr(fast, name, getattr(old, name))
        a, b = fast.step(x), old.step(x)
        assert (a.event, a.certified) == (b.event, b.certified)
        assert abs(a.c - b.c) <= TOL_OLD
        assert np.max(np.abs(a.x_t - b.x_t)) <= TOL_OLD
        assert np.max(np.abs(a.u_t - b.u_t), initial=0.0) <= TOL_OLD
        cs.append(b.c)
    return int(np.sum(np.array(cs) < 1.0))


@pytest.fixture(scope="module")
def exp1():
    p = get_preset("pendulum/exp-1")
    return p, synthesize(p.spec, verify=False)


@pytest.fixture(scope="module")
def exp1_old_run(exp1):
    """The exp-1 GINA run (scenario x0 -> x_d, 1 ms samples) governed by the
    old Alg. 6.4.1, until after x_t* = x_d* (t ~ 2.7 s)."""
    p, d = exp1
    old = reference_like(governor_for(d, p.scenario.x_d, "fuzzy"))
    tr = _governed_run(d, old, p.scenario.x0, 3.5)
    return old, tr


def test_exp1_trace_same_set_points(exp1, exp1_old_run):
    # every governor sample of the old code's exp-1 run, in lock step
    p, d = exp1
    old, tr = exp1_old_run
    assert tr.c[0] < 1.0 and tr.c[-1] == 1.0  # the run does use the governor
    active = _assert_same(d, p.scenario.x_d, old.seen)
    assert active > 2000  # about 2.7 s of 1 ms samples with c < 1


def test_exp1_closed_loop_same_figures(exp1, exp1_old_run):
    # the fast governor in the loop: the run's figures of merit are the old
    # ones (the rounding-driven drift of c moves t_reach by a few samples)
    p, d = exp1
    _, tr_old = exp1_old_run
    sc = p.scenario.replace(governor="fuzzy", t_end=3.5)
    tr = _governed_run(d, governor_for(d, p.scenario.x_d, "fuzzy"), sc.x0, 3.5)
    s, s_old = summarize(d, sc, tr), summarize(d, sc, tr_old)
    assert abs(s["t_reach"] - s_old["t_reach"]) <= 0.1
    assert s["max_abs_u"] == pytest.approx(s_old["max_abs_u"], rel=1e-6)
    assert s["max_abs_udot"] == pytest.approx(s_old["max_abs_udot"], rel=1e-6)
    for name, v in s_old["max_abs_premise"].items():
        assert s["max_abs_premise"][name] == pytest.approx(v, rel=1e-2)
    assert s["violations"] == s_old["violations"] == []
    assert s["uncertified"] == s_old["uncertified"] == []
    assert np.all(np.diff(tr.c) >= -1e-12)


def test_point_and_V_are_the_shared_ones(exp1, exp1_old_run):
    # the overrides give SegmentGovernor's numbers
    p, d = exp1
    old, _ = exp1_old_run
    fast = governor_for(d, p.scenario.x_d, "fuzzy")
    for x in old.seen[::50]:
        fast.step(x)
        for c in (0.0, 0.3, fast.c, 1.0):
            xt, ut = fast.point(c)
            xs, us = SegmentGovernor.point(fast, c)
            assert np.array_equal(xt, xs) and np.array_equal(ut, us)
            v, vs = fast.V(x, xt), SegmentGovernor.V(fast, x, xt)
            assert abs(v - vs) <= 1e-15 * max(1.0, abs(vs))


def test_input_levels_and_state_limits_same_set_points():
    # two inputs with u* != 0 (6.9) and state limits (3.5a): the level rows of
    # the closed form, on the old code's run and on scattered states
    p = get_preset("textbook/gina-2in")
    d = synthesize(p.spec.replace(mc_runs=0, samples=2000), verify=False)
    old = reference_like(governor_for(d, p.scenario.x_d, "fuzzy"))
    _governed_run(d, old, p.scenario.x0, 4.0)
    active = _assert_same(d, p.scenario.x_d, old.seen)
    assert active > 50
    rng = np.random.default_rng(7)
    x0, xd = p.scenario.x0, p.scenario.x_d
    cs = np.sort(rng.uniform(0.0, 1.0, 200))
    states = list(x0 + cs[:, None] * (xd - x0) + rng.normal(0.0, 0.3, (200, len(x0))))
    _assert_same(d, xd, states, iterations=4, iota=0.9, probe=1e-2, s_cores=(0.5, 1.5))
    # a governor with level rows pickles (worker processes) and goes on the same
    gov = governor_for(d, xd, "fuzzy")
    for x in old.seen[:20]:
        gov.step(x)
    twin = pickle.loads(pickle.dumps(gov))
    for x in old.seen[20:60]:
        a, b = gov.step(x), twin.step(x)
        assert a.c == b.c and np.array_equal(a.x_t, b.x_t) and a.event == b.event


def test_bad_parameters_are_named(exp1):
    p, d = exp1
    for name, value in [
        ("s_cores", (1.2, 0.8)),
        ("iota", 0.0),
        ("iota", 1.5),
        ("probe", 0.0),
        ("rising_width", -1.0),
    ]:
        with pytest.raises(SpecError, match=name):
            governor_for(d, p.scenario.x_d, "fuzzy", **{name: value})
