"""Switching laws (Thm 4.2.1, Prop. 4.2.1, Thm 4.3.1), smoothing (5.1)-(5.4),
the switched RFS (5.5)-(5.10) and the switched simulation."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import ex223_actuator_spec
from tsstudio.errors import SpecError
from tsstudio.model.rfs import Partition, RuleBase
from tsstudio.setpoint.switching import (
    MultipleLyapunovSwitching,
    NestedSwitching,
    RFSSwitching,
    Smoothing,
    bridge_between,
    bridged_smoothing,
    check_switches,
    common_lyapunov,
    innermost,
    lyapunov_values,
    switch_jumps,
)
from tsstudio.sim.integrate import simulate_batch, stable_step
from tsstudio.sim.switched import simulate_switched
from tsstudio.sim.trace import Trace
from tsstudio.synthesis.pipeline import synthesize

_spec = ex223_actuator_spec


@pytest.fixture(scope="module")
def nested():
    """Two co-designs of (3.22): inner alpha 3 on |x1| <= 0.81, outer alpha 0 on
    |x1| <= 1.27, both at their LMI level eta_0 = 1."""
    outer = synthesize(_spec(0.0, 1.27), verify=False)
    inner = synthesize(_spec(3.0, 0.81), verify=False)
    P = np.stack([inner.P, outer.P])
    eta = np.array([inner.level.eta0, outer.level.eta0])
    loops = [inner.loop, outer.loop]
    dt = min(stable_step(d.loop, d.model.A, d.model.B) for d in (inner, outer))
    return {
        "inner": inner,
        "outer": outer,
        "P": P,
        "eta": eta,
        "loops": loops,
        "dt": dt,
    }


def _boundary_starts(P_out: np.ndarray, count: int, scale: float = 0.99) -> np.ndarray:
    rng = np.random.default_rng(1)
    d = rng.normal(size=(count, 3))
    d[:, 2] = 0.0  # actuator at rest
    return scale * d / np.sqrt(np.einsum("ni,ij,nj->n", d, P_out, d))[:, None]


def test_innermost_and_common_lyapunov():
    P = np.stack([np.eye(2) * 4.0, np.eye(2)])  # radii 0.5 and 1
    eta = np.array([1.0, 1.0])
    x = np.array([[0.1, 0.1], [0.7, 0.0], [2.0, 0.0], [0.5, 0.0]])
    np.testing.assert_array_equal(innermost(P, eta, x), [0, 1, -1, 0])
    np.testing.assert_array_equal(
        innermost(P, eta, x + 1.0, centre=np.array([1.0, 1.0])), [0, 1, -1, 0]
    )
    assert common_lyapunov(P, eta)  # 4 I and I: one Lyapunov function
    assert not common_lyapunov(np.stack([np.diag([1.0, 2.0]), np.eye(2)]))
    with pytest.raises(ValueError, match="eta"):
        innermost(P, np.array([1.0]), x)


def test_designs_are_nested(nested):
    P, eta = nested["P"], nested["eta"]
    margin = np.linalg.eigvalsh(P[0] / eta[0] - P[1] / eta[1]).min()
    assert margin == pytest.approx(2.69e-3, rel=0.05)  # Lemma 4.2.1: nested
    Li = np.linalg.inv(np.linalg.cholesky(P[1] / eta[1]))
    # relative: X_0(P_1) fits into the outer DA shrunk to 1/1.137 of its level
    assert np.linalg.eigvalsh(Li @ (P[0] / eta[0]) @ Li.T).min() == pytest.approx(
        1.137, abs=0.01
    )
    assert not common_lyapunov(P)


def test_nested_run_switches_only_inwards(nested):
    P, eta, loops, dt = nested["P"], nested["eta"], nested["loops"], nested["dt"]
    for x0 in _boundary_starts(P[1], 3):
        tr = simulate_switched(
            loops, NestedSwitching(P, eta), x0, 6.0, dt, ("x1", "x2", "u")
        )
        assert tr.failure == ""
        assert tr.mode[0] == 1 and tr.mode[-1] == 0
        assert len(tr.switches) == 1 and tr.switches[0][1:] == (1, 0)
        assert tr.blend.shape == (len(tr.t), 2)
        # independent of the law: the recorded mode is the innermost DA that
        # holds the recorded x ((4.7) recomputed), and the recorded command is
        # that level's own controller, F_mode x (no other level mixed in)
        np.testing.assert_array_equal(innermost(P, eta, tr.x), tr.mode)
        for q in (0, 1):
            k = np.flatnonzero(tr.mode == q)
            np.testing.assert_allclose(
                tr.v[k], loops[q].command(tr.x[k], None), rtol=1e-12, atol=1e-12
            )
        V = lyapunov_values(P, tr.x)
        Va = V[np.arange(len(tr.t)), tr.mode]
        for q in (0, 1):  # V of the active level never increases
            assert np.max(np.diff(Va[tr.mode == q])) <= 1e-9
        assert check_switches(tr, P, eta, every_sample=True) == []
        assert np.max(np.abs(tr.u)) <= 7.0 + 1e-9
        assert np.max(np.abs(tr.x[-1])) < 5e-3


def test_single_loop_equals_project_integrator(nested):
    loop, dt = nested["outer"].loop, nested["dt"]
    x0 = _boundary_starts(nested["P"][1], 1)[0]
    P1 = nested["P"][1:]
    tr = simulate_switched(
        [loop], NestedSwitching(P1, nested["eta"][1:]), x0, 2.0, dt, ("x1", "x2", "u")
    )
    ref = simulate_batch(loop, x0[None], 2.0, dt)[0]
    np.testing.assert_allclose(tr.x[-1], ref, atol=1e-12)
    assert tr.switches == ()


def test_exact_actuator_method_agrees(nested):
    P, eta, loops, dt = nested["P"], nested["eta"], nested["loops"], nested["dt"]
    x0 = _boundary_starts(P[1], 1)[0]
    a = simulate_switched(
        loops, NestedSwitching(P, eta), x0, 4.0, dt, ("x1", "x2", "u")
    )
    b = simulate_switched(
        loops,
        NestedSwitching(P, eta),
        x0,
        4.0,
        dt,
        ("x1", "x2", "u"),
        method="exact-actuator",
    )
    assert [s[1:] for s in a.switches] == [s[1:] for s in b.switches]
    assert abs(a.switches[0][0] - b.switches[0][0]) <= 2 * dt
    np.testing.assert_allclose(a.x[-1], b.x[-1], atol=1e-4)


def test_check_switches_finds_violations_in_a_bad_trace():
    P = np.stack([np.diag([1.0, 25.0]), np.diag([25.0, 1.0])])  # not nested
    eta = np.array([1.0, 1.0])
    x = np.array(
        [
            [0.5, 0.05],  # level 0 active, V_0 = 0.3125
            [0.4, 0.0],
            [0.6, 0.6],  # switch to 1 outside its DA (V_1 = 9.36)
            [0.05, 0.5],
            [0.6, 0.02],  # back to 0 with V_0 = 0.37 > 0.3125: (4.9) fails
        ]
    )
    t = np.arange(5.0)
    bad = Trace(
        t=t,
        x=x,
        u=np.zeros((5, 1)),
        v=np.zeros((5, 1)),
        state_names=("a", "b"),
        mode=np.array([0, 0, 1, 1, 0]),
        switches=((2.0, 0, 1), (4.0, 1, 0)),
    )
    found = check_switches(bad, P, eta)
    assert len(found) == 2
    assert "outside its DA" in found[0] and "t = 2" in found[0]
    assert "(4.9)" in found[1] and "t = 4" in found[1]
    # the same switches with a good state sequence pass
    good_x = x.copy()
    good_x[2] = [0.05, 0.5]
    good_x[4] = [0.3, 0.01]
    good = Trace(
        t=t,
        x=good_x,
        u=bad.u,
        v=bad.v,
        state_names=("a", "b"),
        mode=bad.mode,
        switches=bad.switches,
    )
    assert check_switches(good, P, eta) == []
    assert check_switches(good, P, eta, every_sample=True) == []
    # every_sample: level 1, active at t = 3, left its DA there
    left = Trace(
        t=t,
        x=np.where(t[:, None] == 3.0, [[0.3, 0.3]], good_x),
        u=bad.u,
        v=bad.v,
        state_names=("a", "b"),
        mode=bad.mode,
        switches=bad.switches,
    )
    assert check_switches(left, P, eta) == []
    out = check_switches(left, P, eta, every_sample=True)
    assert len(out) == 1 and "t = 3" in out[0] and "1 samples" in out[0]


def test_multiple_lyapunov_law_refuses_a_reactivation_above_its_last_value():
    P = np.stack([np.diag([1.0, 25.0]), np.diag([25.0, 1.0])])
    law = MultipleLyapunovSwitching(P, np.array([1.0, 1.0]))
    assert law.select(0.0, np.array([0.5, 0.05]), -1) == 0
    assert law.activations[0] == pytest.approx(0.3125)
    assert law.select(1.0, np.array([0.05, 0.5]), 0) == 1  # only DA 1 holds x
    # x in DA 0 again, but V_0 = 0.3604 > 0.3125: not allowed; 1 is kept
    assert law.candidates(2.0, np.array([0.6, 0.002]), 1) == []
    assert law.select(2.0, np.array([0.6, 0.002]), 1) == 1
    assert law.select(3.0, np.array([0.3, 0.01]), 1) == 0  # V_0 = 0.0925 < 0.3125
    # priority: both DAs hold x; the caller's order decides
    law2 = MultipleLyapunovSwitching(P, np.array([1.0, 1.0]), priority=(1, 0))
    assert law2.select(0.0, np.array([0.1, 0.1]), -1) == 1
    with pytest.raises(ValueError, match="priority"):
        MultipleLyapunovSwitching(P, np.array([1.0, 1.0]), priority=(0, 0))


def test_multiple_lyapunov_run_meets_4_9(nested):
    P, eta, loops, dt = nested["P"], nested["eta"], nested["loops"], nested["dt"]
    for x0 in _boundary_starts(P[1], 2):
        law = MultipleLyapunovSwitching(P, eta)
        tr = simulate_switched(loops, law, x0, 5.0, dt, ("x1", "x2", "u"), every=5)
        assert [s[1:] for s in tr.switches] == [(1, 0)]
        assert check_switches(tr, P, eta, every_sample=True) == []


def test_smoothing_lowers_the_jump_at_a_switch(nested):
    """(5.4) ramp and (5.1) through a bridge (Thm 5.2.1) vs hard switching.

    Measured: hard 1.153, ramp 0.2 s 0.136, bridge 2 x 0.1 s 0.149 (the
    largest |v(k) - v(k-1)| from the switch to 0.2 s after it, dt = 10 ms).
    """
    P, eta, loops, dt = nested["P"], nested["eta"], nested["loops"], nested["dt"]
    x0 = _boundary_starts(P[1], 1)[0]
    names = ("x1", "x2", "u")
    hard = simulate_switched(loops, NestedSwitching(P, eta), x0, 6.0, dt, names)
    ramp = simulate_switched(
        loops, NestedSwitching(P, eta), x0, 6.0, dt, names, smoothing=Smoothing(0.2)
    )
    br = bridge_between(nested["outer"], nested["inner"], level=0.5)
    assert br.ok
    # the bridge is proven (boxes included) on X(P_w, 0.5 eta_0w) only: the
    # switch must start inside both sets, phase 2 inside the inner one
    sm = Smoothing(0.1, {(1, 0): br.gains}, {(1, 0): (0.5, 0.5)})
    bridged = simulate_switched(
        loops, NestedSwitching(P, eta), x0, 8.0, dt, names, smoothing=sm
    )
    j_hard = switch_jumps(hard)[0]
    j_ramp = switch_jumps(ramp, window=0.2)[0]
    j_bridge = switch_jumps(bridged, window=0.2)[0]
    assert j_hard == pytest.approx(1.153, abs=0.01)
    assert j_ramp == pytest.approx(0.136, abs=0.01)
    assert j_bridge == pytest.approx(0.108, abs=0.01)
    assert j_ramp < 0.15 * j_hard and j_bridge < 0.15 * j_hard
    for tr, own in ((ramp, Smoothing(0.2)), (bridged, sm)):
        assert len(tr.switches) == 1
        assert check_switches(tr, P, eta, every_sample=True, smoothing=own) == []
        assert np.max(np.abs(tr.x[-1])) < 5e-3
    # the gate: the switch waits for V_1 <= 0.5 (hard switching: at V_1 = 1)
    t_b = bridged.switches[0][0]
    V = lyapunov_values(P, bridged.x)
    kb = int(np.argmin(np.abs(bridged.t - t_b)))
    assert V[kb, 0] <= 0.5 < V[kb - 1, 0] and V[kb, 1] <= 0.5
    assert t_b > hard.switches[0][0] + 1.0
    # the same bridge with a law that switches at the full DA (the old gap):
    # check_switches reports the switch and phase 2 outside the proven set
    gap = simulate_switched(
        loops,
        NestedSwitching(P, eta),
        x0,
        3.0,
        dt,
        names,
        smoothing=Smoothing(0.1, {(1, 0): br.gains}),
    )
    found = check_switches(gap, P, eta, smoothing=sm)
    assert len(found) == 2
    assert "the switch outside the bridge's proven set of level 1" in found[0]
    assert "phase 2 outside" in found[1]
    assert check_switches(gap, P, eta) == []  # Thm 4.3.1 alone does not see it
    # the ramp's weights: 1 -> 0 on the outer level over 0.2 s, rows sum to 1
    t_s = ramp.switches[0][0]
    k = np.flatnonzero((ramp.t > t_s) & (ramp.t < t_s + 0.2 - 1e-9))
    assert np.all(np.diff(ramp.blend[k, 0]) > 0)
    np.testing.assert_allclose(ramp.blend.sum(axis=1), 1.0)
    # with the bridge the loops carry 1 - mu_bridge: zero at the phase change
    kb = np.argmin(np.abs(bridged.t - (t_b + 0.1)))
    assert bridged.blend[kb].sum() == pytest.approx(0.0, abs=1e-9)


def _two_mode_rule_base() -> RuleBase:
    """One input s = V_inner(x) / eta_inner with terms "in" (1 for s <= 0.3, 0 for
    s >= 0.9, linear between) and "out"; rules (5.7): fast & in -> fast,
    fast & out -> slow, slow & in -> fast, slow & out -> slow."""
    part = Partition("s", ("in", "out"), (0.3, 0.9))
    rows = [
        ["fast", "in", "fast"],
        ["fast", "out", "slow"],
        ["slow", "in", "fast"],
        ["slow", "out", "slow"],
    ]
    return RuleBase.from_rows(("fast", "slow"), (part,), rows)


def test_rfs_switching_blends_the_controllers(nested):
    P, eta, loops, dt = nested["P"], nested["eta"], nested["loops"], nested["dt"]
    x0 = _boundary_starts(P[1], 1)[0]

    def signals(t: float, x: np.ndarray) -> np.ndarray:
        return np.array([lyapunov_values(P[:1], x)[0, 0] / eta[0]])

    law = RFSSwitching(_two_mode_rule_base(), signals, initial=1)
    tr = simulate_switched(loops, law, x0, 6.0, dt, ("x1", "x2", "u"), every=2)
    assert tr.mode_names == ("fast", "slow")
    np.testing.assert_allclose(tr.blend.sum(axis=1), 1.0)
    assert tr.blend[0, 1] == 1.0 and tr.blend[-1, 0] == pytest.approx(1.0)
    mixed = (tr.blend[:, 0] > 0.01) & (tr.blend[:, 0] < 0.99)
    assert mixed.sum() > 10  # a gradual hand-over, not a jump
    hard = simulate_switched(
        loops, NestedSwitching(P, eta), x0, 6.0, dt, ("x1", "x2", "u")
    )
    dv_rfs = np.max(np.abs(np.diff(tr.v[:, 0])))
    dv_hard = np.max(np.abs(np.diff(hard.v[:, 0])))
    assert dv_rfs < dv_hard
    assert np.max(np.abs(tr.x[-1])) < 5e-3
    assert [s[1:] for s in tr.switches] == [(1, 0)]  # the hard signal argmax w
    with pytest.raises(ValueError, match="smoothing"):
        simulate_switched(
            loops, law, x0, 1.0, dt, ("x1", "x2", "u"), smoothing=Smoothing(0.1)
        )


def test_bad_switching_input_is_refused_with_the_field_and_range(nested):
    """Review item 9: indefinite P, NaN gains, bad proven levels, a trace without
    a command; every refusal a SpecError naming the field."""
    x = np.zeros((1, 2))
    with pytest.raises(SpecError, match=r"P\[0\]: must be positive definite"):
        innermost(-np.eye(2)[None], np.ones(1), x)  # -I would mark every x inside
    with pytest.raises(SpecError, match=r"P\[1\]: must be positive definite"):
        NestedSwitching(np.stack([np.eye(2), np.diag([1.0, 0.0])]), np.ones(2))
    with pytest.raises(SpecError, match=r"P\[0\]: must be symmetric"):
        MultipleLyapunovSwitching(np.array([[[1.0, 0.5], [0.0, 1.0]]]), np.ones(1))
    with pytest.raises(SpecError, match="P: every entry must be finite"):
        innermost(np.full((1, 2, 2), np.nan), np.ones(1), x)
    with pytest.raises(SpecError, match="eta: every level value must be finite"):
        innermost(np.eye(2)[None], np.array([np.inf]), x)
    F = np.zeros((2, 1, 3))
    with pytest.raises(SpecError, match=r"smoothing.bridges\[\(1, 0\)\]: every gain"):
        Smoothing(0.1, {(1, 0): np.full((2, 1, 3), np.nan)})
    with pytest.raises(SpecError, match="smoothing.delta_t = nan"):
        Smoothing(float("nan"))
    with pytest.raises(SpecError, match=r"smoothing.proven key \(0, 1\): no bridge"):
        Smoothing(0.1, {(1, 0): F}, {(0, 1): (0.5, 0.5)})
    with pytest.raises(SpecError, match=r"smoothing.proven\[\(1, 0\)\]"):
        Smoothing(0.1, {(1, 0): F}, {(1, 0): (0.5, -1.0)})
    with pytest.raises(SpecError, match="proven key"):
        NestedSwitching(nested["P"], nested["eta"], proven={(0, 5): (0.5, 0.5)})
    hybrid = Trace(
        t=np.arange(3.0),
        x=np.zeros((3, 2)),
        u=np.zeros((3, 0)),
        v=np.zeros((3, 0)),
        state_names=("a", "b"),
        mode=np.array([0, 1, 1]),
        switches=((1.0, 0, 1),),
    )
    with pytest.raises(SpecError, match="trace.v has no channels"):
        switch_jumps(hybrid)


def test_bad_input_is_named(nested):
    loops, dt = nested["loops"], nested["dt"]
    P, eta = nested["P"], nested["eta"]
    # SpecError (a ValueError) from switching.py, sim/switched.py, lmi/bridge.py
    with pytest.raises(SpecError, match="delta_t = 0.0: must be finite and > 0 s"):
        Smoothing(0.0)
    with pytest.raises(SpecError, match="x0: expected 3 values, got 2"):
        simulate_switched(loops, NestedSwitching(P, eta), np.zeros(2), 1.0, dt, ())
    with pytest.raises(SpecError, match="every = 0: must be >= 1 step"):
        simulate_switched(
            loops, NestedSwitching(P, eta), np.zeros(3), 1.0, dt, (), every=0
        )
    with pytest.raises(SpecError, match="priority: must be a permutation of 0..1"):
        MultipleLyapunovSwitching(P, eta, priority=(1, 1))
    with pytest.raises(SpecError, match=r"pairs: \(0, 0\) is not a switch"):
        bridged_smoothing([nested["inner"], nested["outer"]], 0.1, pairs=[(0, 0)])
    with pytest.raises(SpecError, match="Q_minus: Q must be positive definite"):
        from tsstudio.lmi.bridge import design_bridge

        d = nested["inner"].synthesis.data
        design_bridge(d, -np.eye(3), d, np.eye(3))


def test_multiple_lyapunov_run_on_non_nested_das(nested):
    """Thm 4.3.1 on two DAs that are not nested: (3.22) at alpha 0.5 with
    |x2| <= 0.8 (3.5a) and the outer alpha-0 design."""
    other = synthesize(_spec(0.5, 1.6).replace(x_max={"x2": 0.8}), verify=False)
    outer = nested["outer"]
    P = np.stack([other.P, outer.P])
    eta = np.array([other.level.eta0, outer.level.eta0])
    Li = np.linalg.inv(np.linalg.cholesky(P[1]))
    ev = np.linalg.eigvalsh(Li @ P[0] @ Li.T)
    assert ev[0] < 0.7 and ev[-1] > 10  # neither DA holds the other
    loops = [other.loop, outer.loop]
    dt = min(stable_step(d.loop, d.model.A, d.model.B) for d in (other, outer))
    rng = np.random.default_rng(4)
    x = rng.uniform(-2.0, 2.0, size=(20000, 3))
    x[:, 2] = 0.0
    V = lyapunov_values(P, x)
    only_0 = x[(V[:, 0] < 0.95) & (V[:, 1] > 1.05)][:2]
    only_1 = x[(V[:, 1] < 0.95) & (V[:, 0] > 1.05)][:2]
    assert len(only_0) == 2 and len(only_1) == 2
    names = ("x1", "x2", "u")
    for starts, priority, expect in (
        (only_0, (1, 0), (0, 1)),
        (only_1, (0, 1), (1, 0)),
    ):
        for x0 in starts:
            law = MultipleLyapunovSwitching(P, eta, priority=priority)
            tr = simulate_switched(loops, law, x0, 6.0, dt, names)
            assert tr.mode[0] == expect[0]
            assert [s[1:] for s in tr.switches] == [expect]
            assert check_switches(tr, P, eta, every_sample=True) == []
            Va = lyapunov_values(P, tr.x)[np.arange(len(tr.t)), tr.mode]
            for q in (0, 1):  # V of the active level never increases
                assert np.max(np.diff(Va[tr.mode == q])) <= 1e-9
            assert Va[-1] < 0.2 * eta[tr.mode[-1]]


def test_set_point_hook_matches_the_governed_run(nested):
    """x_t(t, x, mode) gives the set point; one loop with a constant x_t is the
    project's governed run (simulate_governed) with x_d = x_t."""
    from tsstudio.sim.governed import simulate_governed

    outer, dt = nested["outer"], nested["dt"]
    x_t = np.array([0.2, 0.0, 0.0])  # an equilibrium of Ex. 2.2.3 (u* = 0)
    x0 = np.array([0.6, 0.3, 0.0])
    P1, eta1 = nested["P"][1:], nested["eta"][1:]
    law = NestedSwitching(P1, eta1, centre=x_t)
    tr = simulate_switched(
        [outer.loop],
        law,
        x0,
        3.0,
        dt,
        ("x1", "x2", "u"),
        x_t=lambda t, x, m: (x_t, None),
    )
    ref = simulate_governed(
        outer.loop, x0, 3.0, dt, ("x1", "x2", "u"), x_d=x_t, u_d=np.zeros(1)
    )
    np.testing.assert_allclose(tr.x[-1], ref.x[-1], atol=1e-12)
    np.testing.assert_allclose(tr.x_t[-1], x_t)
    # two levels about the set point: the law's centre and check_switches' centre
    P, eta = nested["P"], nested["eta"]
    x0 = x_t + _boundary_starts(P[1], 1, scale=0.7)[0]
    tr2 = simulate_switched(
        nested["loops"],
        NestedSwitching(P, eta, centre=lambda t: x_t),
        x0,
        3.0,
        dt,
        ("x1", "x2", "u"),
        x_t=lambda t, x, m: (x_t, None),
    )
    assert [s[1:] for s in tr2.switches] == [(1, 0)]
    assert check_switches(tr2, P, eta, centre=tr2.x_t, every_sample=True) == []
    assert np.max(np.abs(tr2.x[-1] - x_t)) < 0.03  # 3 s at alpha 3


def test_three_nested_levels(nested):
    """zeta = 3 (Table 4.1's alphas 0, 1.5, 3): the levels shrunk where needed so
    that they nest (a sublevel set of a DA is a DA); the run moves 3 -> 2 -> 1
    or 3 -> 1, never outwards."""
    mid = synthesize(_spec(1.5, 1.09), verify=False)
    P = np.stack([nested["inner"].P, mid.P, nested["outer"].P])
    eta = np.ones(3)
    for q in (1, 0):  # eta_q <= eta_{q+1} lambda_min(P_{q+1}^-1/2 P_q P_{q+1}^-1/2)
        Li = np.linalg.inv(np.linalg.cholesky(P[q + 1] / eta[q + 1]))
        lam = np.linalg.eigvalsh(Li @ P[q] @ Li.T).min()
        eta[q] = min(1.0, 0.98 * lam)
    for q in (0, 1):
        assert np.linalg.eigvalsh(P[q] / eta[q] - P[q + 1] / eta[q + 1]).min() > 0
    loops = [nested["inner"].loop, mid.loop, nested["outer"].loop]
    dt = min(nested["dt"], stable_step(mid.loop, mid.model.A, mid.model.B))
    seen = set()
    for x0 in _boundary_starts(P[2] / eta[2], 4):
        tr = simulate_switched(
            loops, NestedSwitching(P, eta), x0, 6.0, dt, ("x1", "x2", "u")
        )
        assert tr.mode[0] == 2 and tr.mode[-1] == 0
        assert all(b < a for _, a, b in tr.switches)
        assert check_switches(tr, P, eta, every_sample=True) == []
        seen.add(tuple(s[1:] for s in tr.switches))
        np.testing.assert_array_equal(
            innermost(P, eta, tr.x)[tr.mode >= 0] <= tr.mode, True
        )
    assert ((2, 1), (1, 0)) in seen


def test_bridged_smoothing_for_the_levels(nested):
    designs = [nested["inner"], nested["outer"]]
    sm, res = bridged_smoothing(designs, 0.1, pairs=[(1, 0)], level=0.5)
    assert set(sm.bridges) == {(1, 0)} and res[(1, 0)].ok
    # the proven sets: level * eta_0 of each design (eta_0 = 1 here)
    assert sm.proven == {(1, 0): (0.5, 0.5)}
    with pytest.raises(ValueError, match="no bridge for the switch 2 -> 1"):
        bridged_smoothing(designs, 0.1, pairs=[(1, 0)], level=1.0)
    sm2, res2 = bridged_smoothing(designs, 0.1, pairs=[(1, 0)], level=1.0, strict=False)
    assert sm2.bridges == {} and res2[(1, 0)].status == "infeasible"
    same, none = bridged_smoothing([designs[1], designs[1]], 0.1)
    assert same.bridges == {} and none == {}  # common P: Cor. 5.2.1
