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


@pytest.mark.parametrize("x0", EDGE_STARTS + BAND_STARTS)
def test_both_loops_are_region_stable_and_the_rfs_stays_inside(runs, x0):
    ta, tr = runs[x0]
    ha = acc.automaton(P)
    ok_a, tp_a = ha.region_stable(ta)
    ok_r, tp_r = ha.region_stable(tr)
    assert ok_a and ok_r
    assert tp_r <= tp_a + 1e-9 or tp_r < 300.0
    # Thm 5.3.1: after t_p the RFS run lies in the automaton's epsilon-region, and
    # after the first cycle within the (smaller) region derived in rfs_region
    assert acc.stats(tr, P, t_from=tp_r + P.dt).inside
    lo, hi = acc.rfs_region(P)
    tail = tr.x[tr.t >= T_TAIL]
    assert np.all(tail >= lo - [2.0, 0.05]) and np.all(tail <= hi + [2.0, 0.05])
    e_lo, e_hi = acc.epsilon_region(P)
    assert hi[0] - lo[0] < 0.2 * (e_hi[0] - e_lo[0])


@pytest.mark.parametrize("x0", EDGE_STARTS + BAND_STARTS)
def test_rfs_acceleration_is_smoother(runs, x0):
    ta, tr = runs[x0]
    sa, sr = acc.stats(ta, P), acc.stats(tr, P)
    # by construction the blend of +a and -a never exceeds a: max |v_r'| <= a
    assert sa.max_acc == pytest.approx(1.0)
    assert sr.max_acc <= sa.max_acc + 1e-12
    assert sr.max_jump <= sa.max_jump + 1e-12
    assert sr.rms_acc < 0.7 * sa.rms_acc
    # after the first cycle strictly smaller, by a factor of about 4
    ta_tail, tr_tail = acc.stats(ta, P, t_from=T_TAIL), acc.stats(tr, P, t_from=T_TAIL)
    assert ta_tail.max_acc == pytest.approx(1.0) and ta_tail.max_jump == pytest.approx(
        1.0
    )
    assert tr_tail.max_acc < 0.26 and tr_tail.max_jump < 0.26


@pytest.mark.parametrize("x0", BAND_STARTS)
def test_rfs_is_smoother_over_the_whole_run_from_inside_the_band(runs, x0):
    ta, tr = runs[x0]
    sa, sr = acc.stats(ta, P), acc.stats(tr, P)
    assert sr.max_acc < 0.6 * sa.max_acc
    assert sr.max_jump < 0.6 * sa.max_jump


def test_from_the_band_edge_the_rfs_first_acts_as_the_automaton(runs):
    """Outside the band the memberships are crisp: the first cycle's max is a."""
    _, tr = runs[(3750.0, 0.0)]
    s = acc.stats(tr, P)
    assert s.max_acc == pytest.approx(1.0) and s.max_jump == pytest.approx(1.0)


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
