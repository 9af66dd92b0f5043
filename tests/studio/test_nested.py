"""Nested DAs: Lemma 4.2.1 as an LMI family, Algorithm 4.2.1 (Table 4.1, O5)."""

import dataclasses

import numpy as np
import pytest

from tsstudio.ellipsoid import boundary_samples, level_values
from tsstudio.errors import SpecError
from tsstudio.lmi import ClarabelBackend, CvxpyBackend
from tsstudio.lmi.setpoint import NESTING_FAMILY
from tsstudio.presets import get_preset
from tsstudio.synthesis import verify as verify_mod
from tsstudio.synthesis.nested import (
    LevelSpec,
    level_spec,
    nested_verdict,
    nesting_margin,
    synthesize_nested,
)
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import solve_da

TABLE_41 = {  # q: (alpha, x1max, eta, det Q) of the thesis's Table 4.1
    1: (3.0, 0.81, 1.38, 181.26),
    2: (1.5, 1.09, 1.23, 543.55),
}


@pytest.fixture(scope="module")
def table41():
    # the preset as it stands (2e5 boundary samples per level), fewer
    # Monte-Carlo runs than its 1000 to keep the test short
    spec = get_preset("textbook/table-4.1").spec.replace(mc_runs=100)
    return synthesize_nested(spec)


def test_table_4_1_levels(table41):
    nd = table41
    assert len(nd.levels) == 3 and nd.spec.zeta == 3
    for q, (alpha, x1max, eta, det) in TABLE_41.items():
        d = nd.levels[q - 1]
        assert d.alpha == alpha
        assert d.uod["x1"] == pytest.approx((-x1max, x1max))
        assert d.eta == pytest.approx(eta, abs=0.02)
        assert d.det_Q == pytest.approx(det, rel=0.10)
        # the enlargement was stopped by the nesting condition (Alg. 4.2.1 line 14)
        assert d.level.stop.startswith("nesting (Lemma 4.2.1) at eta=")
        assert d.families[NESTING_FAMILY] == 1
        # the controller blends on the level's own UoD (co-designed PDC)
        assert d.controller_uod == d.uod
    outer = nd.levels[-1]
    assert NESTING_FAMILY not in outer.families
    assert outer.uod["x1"] == pytest.approx((-1.27, 1.27))
    assert 1.2 <= outer.eta <= 1.3 and outer.level.stop.startswith("V' >= 0")
    # the returned sets are nested with margin: min eig(P_q/eta_q - P_q+1/eta_q+1)
    assert len(nd.nesting_margins) == 2
    for q, mg in enumerate(nd.nesting_margins, start=1):
        a, b = nd.levels[q - 1], nd.levels[q]
        assert mg == pytest.approx(nesting_margin(a.P, a.eta, b.P, b.eta))
        assert 0 < mg < 1e-3
        # one more enlargement step would break the nesting
        assert nesting_margin(a.P, a.eta + a.level.step, b.P, b.eta) <= 0
        # and the samples agree: X(P_q, eta_q) lies inside X(P_q+1, eta_q+1)
        rng = np.random.default_rng(q)
        x = boundary_samples(a.P, a.eta, 20_000, rng)
        assert np.all(level_values(b.P, x) < b.eta)


def test_table_4_1_verdicts(table41):
    nd = table41
    for q, d in enumerate(nd.levels, start=1):
        v = d.verification
        assert v is not None and v.verdict != "refuted", (q, v.reasons)
        assert v.vdot_ok and v.mc_violations == 0
        if q < 3:
            # the verification re-checks Lemma 4.2.1 at eta0 and at eta
            checks = verify_mod.nesting_checks(d, d.synthesis)
            assert [e for e, _ in checks] == [1.0, d.eta]
            assert all(mg > 0 for _, mg in checks)
            assert any(r.startswith("nesting (Lemma 4.2.1)") for r in v.reasons)
            assert v.lmi_ok and v.min_margin > 0
    worst = min(
        ("refuted", "sample-backed", "certified").index(d.verification.verdict)
        for d in nd.levels
    )
    assert nd.verdict == ("refuted", "sample-backed", "certified")[worst]
    assert nd.meets("sample-backed") == (nd.verdict != "refuted")
    # a non-positive margin refutes the nested set whatever the levels say
    assert nested_verdict(nd.levels, (nd.nesting_margins[0], -1e-9)) == "refuted"
    assert nested_verdict(nd.levels, (np.nan, 1.0)) == "refuted"


def test_without_the_nesting_conditions_the_level_leaves_the_outer(table41):
    # the test can fail: dropping Lemma 4.2.1 lets level 2 grow out of level 3
    nd = table41
    outer = nd.levels[-1]
    spec = level_spec(nd.spec, 0, outer, drop_nesting=True).replace(mc_runs=0)
    free = synthesize(spec, verify=False)
    assert free.level.stop.startswith("V' >= 0")
    assert free.eta > 1.5
    assert nesting_margin(free.P, free.eta, outer.P, outer.eta) < 0
    # the verification of the nested level refutes that level value: the DA
    # leaves the enclosing one (a state on its boundary outside X(P_3, eta_3))
    d = nd.levels[1]
    bad = dataclasses.replace(d, eta=free.eta, verification=None)
    v = verify_mod.verify(
        bad, d.synthesis, d.loop, mc_runs=0, samples=200, box_budget=None
    )
    assert v.verdict == "refuted" and not v.lmi_ok
    x = np.asarray(v.counterexample)
    assert x @ bad.P @ x == pytest.approx(bad.eta, rel=1e-9)
    assert x @ outer.P @ x > outer.eta
    assert "nesting" in v.binding


@pytest.mark.parametrize("backend", [ClarabelBackend, CvxpyBackend])
def test_nesting_lmi_binds_on_both_paths(backend):
    # Ex. 2.2.3 P1 (2D): its optimal Q* = [[2.40, -1.80], [-1.80, 2.57]] does not
    # fit in Q_out = 2 I; with the nesting LMI the solve returns Q < Q_out
    spec = get_preset("textbook/ex-2.2.3").spec
    free = solve_da(spec, backend=backend())
    Q_out = 2.0 * np.eye(2)
    assert np.linalg.eigvalsh(Q_out - free.sol.Q)[0] < -0.5
    nested = solve_da(spec.replace(nest_within=np.linalg.inv(Q_out)), backend=backend())
    lam = np.linalg.eigvalsh(Q_out - nested.sol.Q)
    assert lam[0] > 0
    assert lam[0] < 1e-3 * 2.0  # it binds (the DA touches X(Q_out))
    assert nested.det_Q < free.det_Q
    assert nested.families[NESTING_FAMILY] == 1
    # independent re-check by the verification
    d = synthesize(spec.replace(nest_within=np.linalg.inv(Q_out), mc_runs=50))
    checks = verify_mod.nesting_checks(d, d.synthesis)
    assert all(mg > 0 for _, mg in checks)
    assert d.verification.lmi_ok


def test_uod_nesting_is_enforced(table41):
    nd = table41
    outer = nd.levels[-1]
    base = nd.spec

    def with_inner(*levels):
        return dataclasses.replace(base, inner=levels)

    # a reversed order (an inner UoD larger than the enclosing one) is refused
    with pytest.raises(SpecError, match=r"inner\[0\]\.uod\.x1.*\(4\.5a\)"):
        level_spec(with_inner(LevelSpec(alpha=1.5, uod={"x1": 1.4})), 0, outer)
    with pytest.raises(SpecError, match=r"inner\[0\]\.u_max.*\(4\.5b\)"):
        level_spec(with_inner(LevelSpec(alpha=1.5, u_max=np.array([8.0]))), 0, outer)
    with pytest.raises(SpecError, match=r"inner\[0\]\.alpha"):
        level_spec(with_inner(LevelSpec(alpha=-1.0)), 0, outer)
    with pytest.raises(SpecError, match=r"inner\[0\]\.uod\.x9"):
        level_spec(with_inner(LevelSpec(alpha=1.0, uod={"x9": 1.0})), 0, outer)
    # q = 1 given before q = 2: its UoD 0.81 then encloses 1.09
    q1_first = with_inner(
        LevelSpec(alpha=3.0, uod={"x1": 0.81}), LevelSpec(alpha=1.5, uod={"x1": 1.09})
    )
    with pytest.raises(SpecError, match=r"inner\[1\]\.uod\.x1"):
        level_spec(q1_first, 1, nd.levels[0])
    # a search range is capped by the enclosing level's UoD
    s = level_spec(
        with_inner(LevelSpec(alpha=1.5, uod_search={"x1": (0.5, 1.6)})), 0, outer
    )
    assert s.uod_search == {"x1": (0.5, pytest.approx(1.27))}
    assert s.controller_uod is None and s.gains == "co-design"
    assert s.nest_within == pytest.approx(outer.P / outer.eta)
    with pytest.raises(SpecError, match="zeta > 1"):
        synthesize_nested(with_inner())


def test_uod_search_of_the_inner_levels(table41):
    # Alg. 4.2.1 line 8 searches x1max,q for the largest det Q_q at eta0 = 1 (with
    # the nesting LMI). It does not land on the thesis's 1.09 / 0.81: the optimum
    # is flat and lies at ~1.14 / ~0.857 (det 297.9 / 74.2 vs 294.9 / 72.7 at the
    # thesis values), and the enlarged levels then come out at eta ~1.19 / ~1.29,
    # outside Table 4.1's tolerance; the preset keeps the thesis's fixed values.
    nd = table41
    spec = dataclasses.replace(
        nd.spec,
        inner=(
            LevelSpec(alpha=1.5, uod_search={"x1": (0.4, 1.6)}),
            LevelSpec(alpha=3.0, uod_search={"x1": (0.3, 1.6)}),
        ),
    ).replace(mc_runs=0)
    found = synthesize_nested(spec, verify=False)
    assert found.verdict == "unverified"
    q1, q2 = found.levels[0], found.levels[1]
    assert q2.uod["x1"][1] == pytest.approx(1.14, abs=0.02)
    assert q1.uod["x1"][1] == pytest.approx(0.857, abs=0.02)
    for q, d in ((1, q1), (2, q2)):
        det_eta0 = np.linalg.det(np.linalg.inv(d.P))
        fixed = nd.levels[q - 1]
        assert det_eta0 > np.linalg.det(np.linalg.inv(fixed.P))
        assert abs(d.uod["x1"][1] - TABLE_41[q][1]) > 0.03
    assert all(mg > 0 for mg in found.nesting_margins)
