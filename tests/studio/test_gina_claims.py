"""GINA (Ch. 6), issue 9: the claims each strategy must keep, each with a test
that fails on the old behaviour.

* Alg. 6.3.1 line 4 at every sample: after c = 1 a disturbance out of X_{x_d*}
  re-engages the governor (it used to latch at x_d*).
* The level (6.9) only for one linear controller at the LMI level eta0 (2.49).
* The state limits (3.5a) on the DA around every shifted set point.
* Cor. 6.4.2 (roles swapped for x_d* = 0) and "no valid reference" reported once.
"""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tsstudio.errors import SpecError
from tsstudio.presets import get_preset
from tsstudio.setpoint import (
    STRATEGIES,
    governor_for,
    input_level,
    largest_feasible_c,
    reference_equilibrium,
    state_level,
)
from tsstudio.setpoint.governor import (
    CERTIFICATE_RESTORED,
    NO_REFERENCE,
    RE_ENGAGED,
)
from tsstudio.setpoint.scenario import Scenario, run_scenario, summarize
from tsstudio.sim.governed import simulate_governed
from tsstudio.sim.integrate import stable_step
from tsstudio.synthesis.pipeline import synthesize


@pytest.fixture(scope="module")
def exp1():
    p = get_preset("pendulum/exp-1")
    return p, synthesize(p.spec, verify=False)


@pytest.fixture(scope="module")
def two_input():
    p = get_preset("textbook/gina-2in")
    return p, synthesize(p.spec.replace(mc_runs=0, samples=2000), verify=False)


def _run_from(design, gov, x0, t_end):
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


# -- 1. line 4 at every sample: re-engage after a disturbance ----------------------
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_kick_out_of_the_desired_da_re_engages(exp1, strategy):
    p, d = exp1
    x_d = p.scenario.x_d
    gov = governor_for(d, x_d, strategy)
    assert gov.step(x_d).c == 1.0  # at x_d*: x_t* = x_d*, GINA inactive
    kick = x_d + np.array([0.0, 0.35, 0.0, 0.0, 0.0])  # the cart pushed 0.35 m
    assert (kick - x_d) @ d.P @ (kick - x_d) > d.eta  # outside X_{x_d*}
    st_ = gov.step(kick)
    assert st_.c < 1.0 and RE_ENGAGED in st_.event and st_.certified
    assert not np.allclose(st_.x_t, x_d)
    # the governor keeps (6.4) and brings x_t* back to x_d*
    tr = _run_from(d, gov, kick, 4.0)
    assert tr.c[0] < 1.0 and tr.c[-1] == 1.0
    assert any("desired set point active" in e for _, e in tr.events)
    e = tr.x[-1] - x_d
    assert e @ d.P @ e <= 0.01 * d.eta
    eq = gov.equilibria
    for x, xt in zip(tr.x, tr.x_t, strict=True):
        u_t = eq.at(eq.coordinate(xt))[1]
        assert (x - xt) @ d.P @ (x - xt) <= gov.level(u_t, xt) * (1 + 1e-6)


# -- 2. the level (6.9) only where it holds ----------------------------------------
def test_level_6_9_refused_for_a_ts_controller(two_input):
    _, d = two_input
    F = d.gains
    ts = dataclasses.replace(d, gains=np.concatenate([F, 1.1 * F]))
    with pytest.raises(SpecError, match=r"distinct gains.*\(6\.9\)"):
        governor_for(ts, np.array([1.5, -1.2, 0.0, 0.0]), "optimal")


def test_level_6_9_uses_the_lmi_level_not_an_enlarged_one(two_input):
    _, d = two_input
    big = dataclasses.replace(d, eta=2.5 * d.level.eta0)  # an enlarged level
    gov = governor_for(big, np.array([1.5, -1.2, 0.0, 0.0]), "optimal")
    assert gov.eta0 == pytest.approx(d.level.eta0)
    assert gov.level(np.zeros(2)) == pytest.approx(d.level.eta0)


def test_level_6_9_refused_when_2_49_fails(two_input):
    _, d = two_input
    lvl = dataclasses.replace(d.level, eta0=4.0 * d.level.eta0)
    with pytest.raises(SpecError, match="does not avoid saturation"):
        governor_for(dataclasses.replace(d, level=lvl), np.zeros(4), "optimal")


def test_constant_level_for_zero_input_equilibria(exp1):
    # Lemma 6.3.2 / Cor. 6.4.1: u* = 0 everywhere, the design's level at every x*
    p, d = exp1
    gov = governor_for(d, p.scenario.x_d, "optimal")
    assert gov.u_max is None and gov.level(np.zeros(1), p.scenario.x_d) == d.eta


# -- 3. state limits (3.5a) at every shifted set point ------------------------------
@settings(max_examples=120, deadline=None)
@given(st.integers(0, 100_000))
def test_largest_feasible_c_with_state_rows_is_exact(seed):
    rng = np.random.default_rng(seed)
    n, m = 3, 2
    M = rng.normal(size=(n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    pid = np.diag(np.linalg.inv(P))
    x_r, d = rng.normal(size=n) * 0.3, rng.normal(size=n)
    x = x_r + rng.normal(size=n) * 0.3
    u_max = rng.uniform(1, 3, size=m)
    u_r = rng.uniform(-0.5, 0.5, size=m) * u_max
    du = rng.uniform(-1, 1, size=m) * u_max
    x_max = rng.uniform(0.5, 2.0, size=n)
    rows = (1 / pid, x_max, x_r, d)
    c = largest_feasible_c(x - x_r, d, P, u_r, du, u_max, 1.0, limits=rows)
    grid = np.linspace(0, 1, 20_001)
    xt = x_r + grid[:, None] * d
    V = np.einsum("ki,ij,kj->k", x - xt, P, x - xt)
    lvl = np.minimum(
        input_level(u_r + grid[:, None] * du, u_max), state_level(xt, x_max, pid)
    )
    feas = grid[lvl >= V]
    if c is None:
        assert feas.size == 0 or feas.max() < 1e-4
    else:
        assert feas.size and abs(feas.max() - c) <= 1e-4


@pytest.fixture(scope="module")
def soft_springs():
    # gina-2in with soft springs: u* = [0.2 p1, 0.4 p2] is small, so (6.9) hardly
    # shrinks the DA and only (3.5a) keeps it inside |p1| <= 3
    p = get_preset("textbook/gina-2in")
    A = p.spec.vertices_A.copy()
    A[0, 2, 0], A[0, 3, 1] = -0.2, -0.4
    spec = p.spec.replace(vertices_A=A, mc_runs=0, samples=2000)
    return synthesize(spec, verify=False)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_state_limits_hold_around_every_shifted_set_point(soft_springs, strategy):
    d = soft_springs
    x_max = d.spec.x_max["p1"]
    sc = Scenario(
        x0=np.zeros(4),
        x_d=np.array([2.2, 0.0, 0.0, 0.0]),
        governor=strategy,
        t_end=25.0,
    )
    gov = governor_for(d, sc.x_d, strategy)
    pid = np.diag(np.linalg.inv(d.P))
    # the unchecked level (6.9) alone would let the DA of x_d* cross |p1| = 3
    assert sc.x_d[0] + np.sqrt(gov.level(gov.u_d) * pid[0]) > x_max
    assert sc.x_d[0] + np.sqrt(gov.level(gov.u_d, sc.x_d) * pid[0]) <= x_max + 1e-9
    tr = run_scenario(d, sc)
    s = summarize(d, sc, tr)
    assert s["converged"] and s["violations"] == [] and s["uncertified"] == []
    eq = gov.equilibria
    crossed = False
    for x, xt in zip(tr.x, tr.x_t, strict=True):
        u_t = eq.at(eq.coordinate(xt))[1]
        lvl = gov.level(u_t, xt)
        assert abs(xt[0]) + np.sqrt(lvl * pid[0]) <= x_max * (1 + 1e-9)
        assert (x - xt) @ d.P @ (x - xt) <= lvl * (1 + 1e-6)
        crossed |= abs(xt[0]) + np.sqrt(gov.level(u_t) * pid[0]) > x_max
    assert crossed  # the same set points with (6.9) alone: the limit is not kept


def test_desired_point_on_a_state_limit_is_refused(soft_springs):
    with pytest.raises(SpecError, match=r"state limit.*\(3\.5a\)"):
        governor_for(soft_springs, np.array([3.0, 0.0, 0.0, 0.0]), "optimal")


# -- 4. Cor. 6.4.2 and the reference's validity -------------------------------------
def _far_equilibrium(d, gov, factor):
    """An equilibrium x0 with V_0(x0) = factor * eta0 and |u*| < u_max."""
    eq = gov.equilibria
    z = np.array([1.0, -1.0])
    x0 = eq.N @ z
    x0 *= np.sqrt(factor * gov.eta0 / (x0 @ d.P @ x0))
    u0 = eq.at(eq.coordinate(x0))[1]
    assert np.all(np.abs(u0) < 0.95 * d.spec.u_max)
    return x0


def test_cor_6_4_2_roles_swapped_for_the_origin(two_input):
    _, d = two_input
    single = governor_for(d, np.zeros(4), "single-level")
    full = governor_for(d, np.zeros(4), "optimal")
    x0 = _far_equilibrium(d, single, 1.5)
    st0 = single.step(x0)
    assert "Cor. 6.4.2" in st0.event and st0.certified
    assert single.x_r == pytest.approx(x0)  # the stabilisable reference (6.13)
    tr = _run_from(d, single, x0, 15.0)
    assert tr.c[-1] == 1.0 and np.abs(tr.x[-1]).max() < 1e-2
    # the binding input of u_r* decides exactly as all inputs do (Cor. 6.4.2)
    full.step(x0)
    cf = [full.step(x).c for x in tr.x[1:]]
    single2 = governor_for(d, np.zeros(4), "single-level")
    single2.step(x0)
    cs = [single2.step(x).c for x in tr.x[1:]]
    assert cs == pytest.approx(cf, abs=1e-9)
    assert max(cs) > 0.0


def test_thm_6_4_2_via_the_origin_when_x_r_zero_is_not_valid(two_input):
    _, d = two_input
    gov = governor_for(d, np.array([-1.0, 0.4, 0.0, 0.0]), "single-level")
    x0 = _far_equilibrium(d, gov, 1.5)
    st0 = gov.step(x0)
    assert "towards the origin" in st0.event and st0.certified
    assert np.allclose(gov.x_g, 0.0)
    tr = _run_from(d, gov, x0, 25.0)
    texts = [e for _, e in tr.events]
    assert any("Thm 6.4.2 from the origin" in e for e in texts)
    assert any("desired set point active" in e for e in texts)
    assert np.abs(tr.x[-1] - gov.x_d).max() < 1e-2


def test_no_valid_reference_is_reported_once_and_uncertified(exp1):
    p, d = exp1
    gov = governor_for(d, p.scenario.x_d, "optimal")
    out = np.array([0.5, 0.1, 0.0, 0.0, 0.0])  # tilted beyond every DA
    x_r = reference_equilibrium(d.P, gov.equilibria.N, out)
    assert (out - x_r) @ d.P @ (out - x_r) > d.eta  # outside every DA (eta const)
    steps = [gov.step(out + 1e-4 * k) for k in range(5)]
    assert [NO_REFERENCE in s.event for s in steps] == [True] + [False] * 4
    assert not any("reference recomputed" in s.event for s in steps)
    assert all(not s.certified and s.c == 0.0 for s in steps)
    assert steps[-1].x_t == pytest.approx(
        reference_equilibrium(d.P, gov.equilibria.N, out + 4e-4)
    )  # the safe thing: the P-nearest equilibrium
    back = gov.step(np.array([0.0, 0.1, 0.0, 0.0, 0.0]))
    assert back.certified and CERTIFICATE_RESTORED in back.event
