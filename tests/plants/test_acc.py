"""Car-distance control (Sec. 7.3): the automaton, its switched RFS, the comparison."""

from __future__ import annotations

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.model.rfs import RuleBase
from tsstudio.plants import acc
from tsstudio.sim.trace import Trace

P = acc.AccParams()
T_END = 2000.0
T_TAIL = 800.0
"""After one automaton cycle (about 800 s with the default rates)."""

# the same initial states [x m, v_r m/s] for both loops: the band edges with the
# automaton's own cycle states, outside the epsilon-region, and inside the band
EDGE_STARTS = [(3750.0, 0.0), (801.0, P.v_max), (5000.0, 0.0), (300.0, P.v_max)]
BAND_STARTS = [(2000.0, P.v_lead), (3000.0, 60 * acc.KMH), (1500.0, 30 * acc.KMH)]


@pytest.fixture(scope="module")
def runs() -> dict[tuple[float, float], tuple[Trace, Trace]]:
    return {
        x0: (acc.simulate_automaton(x0, T_END), acc.simulate_rfs(x0, T_END))
        for x0 in EDGE_STARTS + BAND_STARTS
    }


def test_epsilon_region_is_derived_from_the_flows():
    lo, hi = acc.epsilon_region(P)
    np.testing.assert_allclose(lo, [801.0 - (70 / 3.6 - 50 / 3.6) ** 2 / 2, 0.0])
    np.testing.assert_allclose(hi, [3750.0 + (50 / 3.6) ** 2 / 2, 70 / 3.6])
    np.testing.assert_allclose(lo[0], 785.5679, atol=1e-4)
    np.testing.assert_allclose(hi[0], 3846.4506, atol=1e-4)


def test_automaton_cycles_through_all_modes_and_fills_epsilon(runs):
    ta, _ = runs[(3750.0, 0.0)]
    assert ta.failure == "" and ta.mode_names == acc.MODES
    # starts in f3 (x >= 3750), then f1 -> f2 -> f4 -> f3 ...: the cycle's order
    assert ta.mode[0] == 2
    order = [ta.mode_names[s[2]] for s in ta.switches]
    assert order[:5] == ["f1", "f2", "f4", "f3", "f1"]
    lo, hi = acc.epsilon_region(P)
    st = acc.stats(ta, P, t_from=T_TAIL)
    assert st.inside
    # the cycle reaches the region's corners (derived bounds are tight)
    assert st.x_range[0] == pytest.approx(lo[0], abs=0.5)
    assert st.x_range[1] == pytest.approx(hi[0], abs=0.5)
    assert st.v_range == pytest.approx((0.0, P.v_max), abs=1e-9)
    # a switch happens at its boundary: f1 -> f2 at x = 801
    f1_f2 = [s for s in ta.switches if s[1:] == (0, 1)]
    assert f1_f2
    i = int(np.searchsorted(ta.t, f1_f2[0][0]))
    assert ta.x[i - 1, 0] > 801.0 >= ta.x[i, 0] - 1.0


# t_p (Def. 2.3.1, the last sample outside the epsilon-region) of both loops:
# 0 from the starts inside the region; from the two starts outside it the RFS
# acts exactly as the automaton (crisp memberships beyond the band edges)
T_P = {(5000.0, 0.0): 241.6, (300.0, P.v_max): 48.5}


@pytest.mark.parametrize("x0", EDGE_STARTS + BAND_STARTS)
def test_both_loops_are_region_stable_and_the_rfs_stays_inside(runs, x0):
    ta, tr = runs[x0]
    ha = acc.automaton(P)
    ok_a, tp_a = ha.region_stable(ta)
    ok_r, tp_r = ha.region_stable(tr)
    assert ok_a and ok_r
    assert tp_a == pytest.approx(T_P.get(x0, 0.0), abs=1e-6)
    assert tp_r == pytest.approx(tp_a, abs=1e-9)  # the same entry time
    # Thm 5.3.1 over the whole run: every sample after t_p lies in the
    # automaton's epsilon-region; before t_p (only from the starts outside it)
    # every sample lies outside and the RFS run is the automaton's run
    lo, hi = acc.epsilon_region(P)
    inside = np.all((tr.x >= lo - 1e-9) & (tr.x <= hi + 1e-9), axis=1)
    assert np.all(inside[tr.t > tp_r + 1e-9])
    before = tr.t <= tp_r + 1e-9
    if x0 in T_P:
        assert not np.any(inside[before])
        np.testing.assert_allclose(tr.x[before], ta.x[before], atol=1e-9)
    else:
        assert np.all(inside)  # t_p = 0: the whole run, the first sample included
    # after the first cycle within the (smaller) region derived in rfs_region
    r_lo, r_hi = acc.rfs_region(P)
    tail = tr.x[tr.t >= T_TAIL]
    assert np.all(tail >= r_lo - [2.0, 0.05]) and np.all(tail <= r_hi + [2.0, 0.05])
    assert r_hi[0] - r_lo[0] < 0.2 * (hi[0] - lo[0])


T_SMOOTH = 250.0
"""From every start here the RFS's |v_r'| stays below 0.25 m/s^2 after 232 s
at the latest, its jumps below 0.26 after 518 s (measured; bench/bench_acc.py
prints both times per start)."""


@pytest.mark.parametrize("x0", EDGE_STARTS + BAND_STARTS)
def test_rfs_acceleration_is_smoother(runs, x0):
    """What is smaller, and where: (i) over [T_SMOOTH, T_END] from every start,
    max |v_r'| (< 0.25) and the largest jump of v_r' (< 0.32; < 0.26 over
    [T_TAIL, T_END]) against the automaton's 1 and 1 in the same windows;
    (ii) over the whole run from every start, the RMS of v_r' (< 0.7 times);
    (iii) over the whole run from the band starts, max |v_r'| and the jump
    (next test). Over the whole run from the edge starts max |v_r'| is NOT
    smaller: both are a = 1 m/s^2 (the RFS acts crisply beyond the band)."""
    ta, tr = runs[x0]
    sa, sr = acc.stats(ta, P), acc.stats(tr, P)
    assert sr.rms_acc < 0.7 * sa.rms_acc
    wa = acc.stats(ta, P, t_from=T_SMOOTH)
    wr = acc.stats(tr, P, t_from=T_SMOOTH)
    assert wa.max_acc == pytest.approx(1.0) and wa.max_jump == pytest.approx(1.0)
    assert wr.max_acc < 0.25 and wr.max_jump < 0.32
    # after the first automaton cycle the jumps are smaller still
    assert acc.stats(tr, P, t_from=T_TAIL).max_jump < 0.26
    assert acc.stats(ta, P, t_from=T_TAIL).max_jump == pytest.approx(1.0)
    if x0 in EDGE_STARTS:
        assert sr.max_acc == pytest.approx(sa.max_acc) == pytest.approx(1.0)


@pytest.mark.parametrize("x0", BAND_STARTS)
def test_rfs_is_smoother_over_the_whole_run_from_inside_the_band(runs, x0):
    ta, tr = runs[x0]
    sa, sr = acc.stats(ta, P), acc.stats(tr, P)
    assert sa.max_acc == pytest.approx(1.0)
    assert sr.max_acc < 0.6 * sa.max_acc
    assert sr.max_jump < 0.6 * sa.max_jump


def test_rfs_trace_fields(runs):
    _, tr = runs[(2000.0, P.v_lead)]
    assert tr.blend.shape == (tr.t.shape[0], 4)
    np.testing.assert_allclose(tr.blend.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(tr.blend >= 0)
    np.testing.assert_array_equal(tr.mode, np.argmax(tr.blend, axis=1))
    assert tr.state_names == ("x", "v_r")
    assert np.all((tr.x[:, 1] >= 0.0) & (tr.x[:, 1] <= P.v_max))


def test_rule_base_reconstruction_and_conditions():
    rb = acc.rule_base(P)
    assert len(rb.rules) == 24 and rb.modes == acc.MODES
    # the text's first rule: if x-bar is f1 and u-bar is [Z, S] then f2
    assert rb.conclusion("f1", ("Z", "S")) == "f2"
    # the readable rows as printed
    assert [rb.conclusion("f2", c) for c in rb.combinations()] == list(acc.TABLE["f2"])
    assert [rb.conclusion("f4", c) for c in rb.combinations()] == [
        "f4", "f3", "f4", "f3", "f4", "f3",
    ]  # fmt: skip
    # Defs. 5.3.1 / 5.3.2 hold for the thesis's memberships
    assert acc.check_rule_base(rb, P) == []
    # a ramped speed membership breaks Def. 5.3.2
    bad_v = type(rb.inputs[0])("v_r", ("Z", "S", "L"), (0.0, 1.0, 18.0, P.v_max))
    bad = RuleBase(rb.modes, (bad_v, rb.inputs[1]), rb.rules)
    msgs = acc.check_rule_base(bad, P)
    assert sorted(m[:18] for m in msgs) == [
        "Def. 5.3.1 rule 1:",
        "Def. 5.3.1 rule 1:",
        "Def. 5.3.2: term '",
        "Def. 5.3.2: term '",
    ]


def test_bad_inputs_are_refused():
    with pytest.raises(SpecError, match="v_r = 25.0 m/s outside the car's range"):
        acc.simulate_rfs((2000.0, 25.0))
    with pytest.raises(SpecError, match="AccParams.a_dec: must be finite and > 0"):
        acc.AccParams(a_dec=0.0)
    with pytest.raises(SpecError, match="AccParams.x_dec/x_acc"):
        acc.AccParams(x_dec=4000.0)
    # review item 9: a negative distance is refused (start and threshold)
    with pytest.raises(SpecError, match="x0: x = -5.0 m, the distance .* >= 0 m"):
        acc.simulate_automaton((-5.0, 10.0))
    with pytest.raises(SpecError, match="x0: x = -5.0 m"):
        acc.simulate_rfs((-5.0, 10.0))
    with pytest.raises(SpecError, match="AccParams.x_dec: a distance, must be finite"):
        acc.AccParams(x_dec=-10.0)


def test_def_5_3_1_rule_3_fails_where_the_small_jumps_are(runs):
    """Rule 3 (an interpolation towards a mode is done before one from it) is a
    property of a run, checked by ``interpolation_order`` on the net flows of
    the rule base. The ACC reconstruction breaks it: at samples where a mode
    gets net weight and gives net weight in the same step (f1, f2, f3; the
    largest jumps are at v_r = v_max, the crisp edge of the speed term L).
    Every jump of v_r' above 1e-3 m/s^2 in this run is followed by such a
    sample (measured: up to 0.31 there, below 1e-3 elsewhere)."""
    from tsstudio.model.rfs import interpolation_order

    _, tr = runs[(2000.0, P.v_lead)]
    rb = acc.rule_base(P)
    U = tr.x[:, ::-1]  # the RFS inputs [v_r, x]
    np.testing.assert_allclose(rb.flows(tr.blend[:-1], U[1:]).sum(axis=1), tr.blend[1:])
    msgs = interpolation_order(rb, tr.blend, U, tr.t)
    assert [m.split("'")[1] for m in msgs] == ["f1", "f2", "f3"]
    assert "at 280 samples, the first at t = 154.7" in msgs[1]
    F = rb.flows(tr.blend[:-1], U[1:])
    N = F - np.transpose(F, (0, 2, 1))
    bad = ((N > 1e-9).any(axis=1) & (N > 1e-9).any(axis=2)).any(axis=1)
    jump = np.abs(np.diff(tr.u[:, 0]))  # jump[k] = |v_r'(k+1) - v_r'(k)|
    # bad[k]: step k + 1 (w(k) -> w(k+1)) fails; the jump into sample k + 1
    # is followed by that failure at the next step
    followed = np.zeros_like(bad)
    followed[:-1] = bad[1:]
    assert jump[followed].max() > 0.3
    assert jump[~followed].max() < 1e-3  # the smooth band motion: ~3e-4 per sample
