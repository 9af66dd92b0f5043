"""Alg. 6.4.1 in closed form (issue 10): the same governed set points as the
direct transcription of the algorithm, to 1e-12.

``ReferenceFuzzy`` below is the straightforward transcription of Alg. 6.4.1
(Sec. 6.4.3, Table 6.1, (6.16)-(6.18)) that FuzzyGovernor was before it was
made fast: every nu_t of (6.18) evaluated through point(c) (6.14), V (6.4)
and level (6.9), (3.5a). The expected numbers are computed by it in the test,
never hard-coded. bench/bench_gina.py imports it to time the old way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import pytest

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.presets import get_preset
from tsstudio.setpoint import governor_for
from tsstudio.setpoint.fuzzy import FuzzyGovernor
from tsstudio.setpoint.governor import SegmentGovernor
from tsstudio.sim.governed import simulate_governed
from tsstudio.sim.integrate import stable_step
from tsstudio.synthesis.pipeline import synthesize

TOL = 1e-12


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

    def _nu(self, x: Array, c: float) -> float:
        x_t, u_t = self.point(c)
        lvl = self.level(u_t, x_t)
        return self.V(x, x_t) / lvl if lvl > 0 else np.inf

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
            x_c, u_c = self.point(cand)
            if self.V(x, x_c) <= self.level(u_c, x_c):
                if cand > self.c:
                    self.c = cand
                self._shrink = min(1.0, self._shrink / self.iota)
            else:
                self._shrink *= self.iota
            self._cand = max(cand, self.c)


def reference_like(gov: SegmentGovernor, **params: object) -> ReferenceFuzzy:
    """A ReferenceFuzzy with the same P, level, equilibria, x_d and limits as gov."""
    return ReferenceFuzzy(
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


def _replay_agrees(design, x_d, states, **params):
    """Replay the states through a fresh fast and a fresh reference governor;
    every step's set point, c, event and certificate agree. Returns
    (number of active samples, number of candidate rejections seen)."""
    fast = governor_for(design, x_d, "fuzzy", **params)
    assert isinstance(fast, FuzzyGovernor)
    ref = reference_like(fast, **params)
    active = 0
    for x in states:
        a, b = fast.step(x), ref.step(x)
        assert a.x_t == pytest.approx(b.x_t, abs=TOL, rel=0)
        assert a.u_t == pytest.approx(b.u_t, abs=TOL, rel=0)
        assert abs(a.c - b.c) <= TOL
        assert (a.event, a.certified) == (b.event, b.certified)
        assert abs(fast._cand - ref._cand) <= TOL
        assert abs(fast._shrink - ref._shrink) <= TOL
        active += b.c < 1.0
    return active


@pytest.fixture(scope="module")
def exp1():
    p = get_preset("pendulum/exp-1")
    return p, synthesize(p.spec, verify=False)


@pytest.fixture(scope="module")
def exp1_reference_run(exp1):
    """The exp-1 GINA run governed by the reference Alg. 6.4.1."""
    p, d = exp1
    ref = reference_like(governor_for(d, p.scenario.x_d, "fuzzy"))
    tr = _governed_run(d, ref, p.scenario.x0, p.scenario.t_end)
    return ref, tr


def test_exp1_trace_same_set_points(exp1, exp1_reference_run):
    # every state the reference governor saw on the exp-1 run, replayed
    p, d = exp1
    ref, tr = exp1_reference_run
    assert tr.c[0] < 1.0 and tr.c[-1] == 1.0  # the run does use the governor
    active = _replay_agrees(d, p.scenario.x_d, ref.seen)
    assert active > 500  # about 1.5 s of 1 ms samples with c < 1


def test_exp1_closed_loop_same_trace(exp1, exp1_reference_run):
    # the fast governor in the loop: the whole governed trace is the same
    p, d = exp1
    _, tr_ref = exp1_reference_run
    fast = governor_for(d, p.scenario.x_d, "fuzzy")
    tr = _governed_run(d, fast, p.scenario.x0, p.scenario.t_end)
    assert tr.t.shape == tr_ref.t.shape
    assert np.max(np.abs(tr.c - tr_ref.c)) <= TOL
    assert np.max(np.abs(tr.x_t - tr_ref.x_t)) <= TOL
    assert np.max(np.abs(tr.x - tr_ref.x)) <= 1e-10
    assert [e for _, e in tr.events] == [e for _, e in tr_ref.events]


def test_input_levels_and_state_limits_same_set_points():
    # two inputs with u* != 0 (6.9) and state limits (3.5a): the level rows of
    # the closed form; the run from the preset's start, then a kick
    p = get_preset("textbook/gina-2in")
    d = synthesize(p.spec.replace(mc_runs=0, samples=2000), verify=False)
    ref = reference_like(governor_for(d, p.scenario.x_d, "fuzzy"))
    _governed_run(d, ref, p.scenario.x0, 8.0)
    assert len(ref.seen) > 1000
    active = _replay_agrees(d, p.scenario.x_d, ref.seen)
    assert active > 100
    # other rule-base parameters, states scattered around the segment
    rng = np.random.default_rng(7)
    x0, xd = p.scenario.x0, p.scenario.x_d
    cs = np.sort(rng.uniform(0.0, 1.0, 300))
    states = x0 + cs[:, None] * (xd - x0) + rng.normal(0.0, 0.2, (300, len(x0)))
    _replay_agrees(
        d, xd, states, iterations=4, iota=0.9, probe=1e-2, s_cores=(0.5, 1.5)
    )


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
