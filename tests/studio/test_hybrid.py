"""Hybrid automata and region stability (Sec. 2.3, Def. 2.3.1, Example 2.3.1)."""

from __future__ import annotations

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.model.hybrid import (
    Edge,
    HybridAutomaton,
    Mode,
    region_stable,
    temperature_controller,
)
from tsstudio.sim.trace import Trace

STARTS = [
    ([22.0, 60.0], "on"),
    ([0.0, 0.0], "on"),
    ([10.0, 20.0], "off"),
    ([30.0, 95.0], "on"),
    ([40.0, 120.0], "off"),
    ([24.5, 79.0], "off"),
]


def bouncing_counter() -> HybridAutomaton:
    """x' = +1 in 'up' until x >= 1 (forced past 2), x' = -1 in 'down' until x <= 0."""
    return HybridAutomaton(
        modes=(
            Mode("up", lambda x: np.array([1.0]), lambda x: x[0] <= 2.0),
            Mode("down", lambda x: np.array([-1.0]), lambda x: x[0] >= -1.0),
        ),
        edges=(
            Edge("up", "down", lambda x: x[0] >= 1.0),
            Edge("down", "up", lambda x: x[0] <= 0.0),
        ),
        state_names=("x",),
        epsilon_lo=(0.0,),
        epsilon_hi=(1.0,),
    )


@pytest.mark.parametrize(("x0", "mode0"), STARTS)
def test_example_2_3_1_is_region_stable(x0, mode0):
    a = temperature_controller()
    tr = a.simulate(x0, mode0, t_end=400.0, dt=0.05)
    assert isinstance(tr, Trace) and tr.failure == ""
    ok, t_p = a.region_stable(tr)
    assert ok and t_p < 25.0
    tail = tr.x[tr.t > t_p]
    assert np.all((tail[:, 0] >= 20.0) & (tail[:, 0] <= 25.0))
    assert np.all((tail[:, 1] >= 50.0) & (tail[:, 1] <= 80.0))


def test_example_2_3_1_switches_at_the_guards():
    a = temperature_controller()
    r = a.run([22.0, 60.0], "on", 200.0, 0.05)
    assert len(r.switches) > 10
    on_off = [s for s in r.switches if s[1:] == (0, 1)]
    off_on = [s for s in r.switches if s[1:] == (1, 0)]
    assert on_off and off_on
    # eager: on -> off exactly when x_p reaches 24 or x_e 75 (located in the step)
    for t_sw, _, _ in on_off:
        i = int(np.searchsorted(r.t, t_sw))
        x_before = r.x[i - 1]
        assert x_before[0] < 24.0 and x_before[1] < 75.0
    # every sample respects the active mode's invariant up to one step's drift
    on = r.mode == 0
    assert np.all(r.x[on, 0] <= 25.0) and np.all(r.x[on, 1] <= 80.0)
    off = r.mode == 1
    assert np.all(r.x[off, 0] >= 20.0) and np.all(r.x[off, 1] >= 50.0)


def test_forced_policy_overshoots_and_is_not_region_stable():
    a = temperature_controller()
    tr = a.simulate([22.0, 60.0], "on", 400.0, 0.05, policy="forced")
    ok, _ = a.region_stable(tr)
    assert not ok
    assert tr.x[:, 0].max() > 25.0


def test_event_location_hits_the_boundary():
    a = bouncing_counter()
    r = a.run([0.5], "up", 4.0, 0.3)
    # up to 1 at t = 0.5, down to 0 at t = 1.5, up to 1 at t = 2.5, ...
    times = [s[0] for s in r.switches]
    np.testing.assert_allclose(times, [0.5, 1.5, 2.5, 3.5], atol=1e-12)
    assert region_stable(r, ((0.0,), (1.0,)))[0]


def test_forced_jump_with_no_allowed_switch_stops_the_run():
    a = HybridAutomaton(
        modes=(Mode("a", lambda x: np.array([1.0]), lambda x: x[0] <= 1.0),),
        edges=(),
        state_names=("x",),
        epsilon_lo=(0.0,),
        epsilon_hi=(1.0,),
    )
    r = a.run([0.0], "a", 3.0, 0.1)
    assert "invariant violated at t = 1" in r.failure and "no switch" in r.failure
    assert r.t[-1] < 1.01


def test_region_stable_reports_t_p():
    t = np.linspace(0.0, 10.0, 101)
    x = np.where(t < 3.0, 5.0, 0.5)[:, None]
    tr = Trace(t, x, np.zeros((101, 0)), np.zeros((101, 0)), ("x",))
    ok, t_p = region_stable(tr, ((0.0,), (1.0,)))
    assert ok and t_p == pytest.approx(2.9)
    # a run that enters only at the end is not shown stable
    assert not region_stable(tr, ((0.0,), (1.0,)), min_tail=8.0)[0]
    ok, t_p = region_stable(tr, ((0.0,), (0.4,)))
    assert not ok and np.isnan(t_p)


def test_bad_automata_are_refused():
    with pytest.raises(SpecError, match="edge 1 \\(a -> b\\): unknown mode 'b'"):
        HybridAutomaton(
            (Mode("a", lambda x: x),),
            (Edge("a", "b", lambda x: True),),
            ("x",),
            (0.0,),
            (1.0,),
        )
    a = bouncing_counter()
    with pytest.raises(SpecError, match="unknown mode 'side'"):
        a.run([0.0], "side", 1.0, 0.1)
    with pytest.raises(SpecError, match="x0: expected 1 finite values"):
        a.run([0.0, 1.0], "up", 1.0, 0.1)
    with pytest.raises(SpecError, match="dt: must be finite and > 0"):
        a.run([0.0], "up", 1.0, 0.0)


def test_the_mode_flow_step_is_classical_rk4():
    """hybrid.py keeps its own RK4 step (the event bisection needs single steps
    of any length h of a bare flow; see the module docstring): on a linear flow
    it meets the exact solution expm(A t) x0 to RK4's order (error ~ h^4)."""
    import scipy.linalg

    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    a = HybridAutomaton(
        modes=(Mode("m", lambda x: A @ x, None),),
        edges=(),
        state_names=("p", "q"),
        epsilon_lo=(-10.0, -10.0),
        epsilon_hi=(10.0, 10.0),
    )
    x0 = np.array([1.0, 0.0])
    exact = scipy.linalg.expm(A * 2.0) @ x0
    errs = []
    for dt in (0.02, 0.01):
        r = a.run(x0, "m", 2.0, dt)
        errs.append(float(np.max(np.abs(r.x[-1] - exact))))
    assert errs[0] < 1e-6
    assert 12.0 < errs[0] / errs[1] < 20.0  # halving h: error / 16
