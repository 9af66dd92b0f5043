"""GINA (Ch. 6): closed forms as properties, every strategy on the pendulum and on
a two-input system, and the experiments I and II of Sec. 7.1."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tsstudio.errors import SpecError
from tsstudio.presets import get_preset
from tsstudio.setpoint import (
    STRATEGIES,
    binding_input,
    governor_for,
    input_level,
    largest_feasible_c,
    reference_equilibrium,
)
from tsstudio.setpoint.scenario import run_scenario, summarize
from tsstudio.synthesis.pipeline import synthesize


def _spd(rng, n):
    M = rng.normal(size=(n, n))
    return M @ M.T + 0.1 * np.eye(n)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 6), st.integers(1, 2))
def test_reference_6_13_is_the_p_weighted_projection(seed, n, l):
    # O16 / (6.13): x_r* minimises (x0 - x*)^T P (x0 - x*) over x* = N z
    rng = np.random.default_rng(seed)
    P, N, x0 = _spd(rng, n), rng.normal(size=(n, min(l, n - 1))), rng.normal(size=n)
    x_r = reference_equilibrium(P, N, x0)
    assert (
        np.abs(N.T @ P @ (x_r - x0)).max()
        <= 1e-9 * (1 + np.abs(x0).max()) * np.abs(P).max()
    )
    V = lambda x: (x0 - x) @ P @ (x0 - x)  # noqa: E731
    for z in rng.normal(size=(20, N.shape[1])):
        assert V(x_r) <= V(N @ z) + 1e-9


def test_reference_for_the_pendulum_is_e2_projection():
    # O16: x_r* = e2 (e2^T P x0) / P22 for n = e2
    P = _spd(np.random.default_rng(1), 5)
    x0 = np.array([0.26, 0.0, 0.0, 1.1, 0.0])
    e2 = np.eye(5)[:, [1]]
    x_r = reference_equilibrium(P, e2, x0)
    assert x_r == pytest.approx(e2[:, 0] * (P[1] @ x0) / P[1, 1], abs=1e-14)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=2, max_size=4), st.integers(0, 1000))
def test_binding_input_thm_6_4_2(u_d, seed):
    # Thm 6.4.2: with u_r* = 0 the smallest level is the same input for all c
    rng = np.random.default_rng(seed)
    u_d = np.array(u_d)
    u_max = np.abs(u_d) * rng.uniform(1.05, 3.0, size=len(u_d)) + 0.01
    i = binding_input(u_d, u_max)
    for c in np.linspace(0, 1, 51):
        per = (u_max - np.abs(c * u_d)) ** 2 / u_max**2
        assert per[i] == pytest.approx(per.min(), abs=1e-12)
    # (A.14): the parabolas a_i (c - s_i)^2 meet at 0 and 2 s_i s_j / (s_i + s_j)
    s = u_max / np.maximum(np.abs(u_d), 1e-12)
    a, b = 0, 1
    c2 = 2 * s[a] * s[b] / (s[a] + s[b])
    eta = lambda k, c: (1 - c / s[k]) ** 2  # noqa: E731
    assert eta(a, c2) == pytest.approx(eta(b, c2), rel=1e-9, abs=1e-12)
    assert c2 >= min(s[a], s[b]) - 1e-12


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 100_000), st.booleans())
def test_largest_feasible_c_is_exact(seed, with_inputs):
    # Alg. 6.3.1 / App. A.2: the closed form agrees with a brute-force scan
    rng = np.random.default_rng(seed)
    n, m = 3, 2
    P = _spd(rng, n)
    e, d = rng.normal(size=n) * 0.5, rng.normal(size=n)
    u_max = rng.uniform(1, 3, size=m)
    u_r = rng.uniform(-0.5, 0.5, size=m) * u_max
    du = rng.uniform(-1, 1, size=m) * u_max
    args = (u_r, du, u_max) if with_inputs else (u_r, du, None)
    c = largest_feasible_c(e, d, P, *args, eta0=1.0)
    grid = np.linspace(0, 1, 20_001)
    V = np.array([(e - g * d) @ P @ (e - g * d) for g in grid])
    eta = (
        input_level(u_r + grid[:, None] * du, u_max)
        if with_inputs
        else np.ones_like(grid)
    )
    feas = grid[eta >= V]
    if c is None:
        assert feas.size == 0 or feas.max() < 1e-4
    else:
        Vc = (e - c * d) @ P @ (e - c * d)
        lc = input_level(u_r + c * du, u_max) if with_inputs else 1.0
        assert Vc <= lc + 1e-9
        assert feas.size and abs(feas.max() - c) <= 1e-4


@pytest.fixture(scope="module")
def exp1():
    p = get_preset("pendulum/exp-1")
    # the design's verification is asserted in test_verify; here the governor
    return p, synthesize(p.spec, verify=False)


@pytest.fixture(scope="module")
def two_input():
    p = get_preset("textbook/gina-2in")
    return p, synthesize(p.spec.replace(mc_runs=200, samples=20_000))


def _check_run(design, scenario, trace, strategy):
    # c never decreases; x stays in the DA of the temporary point at every sample
    # (after the first valid reference: before it, x0 may lie outside every DA)
    assert np.all(np.diff(trace.c) >= -1e-12)
    gov = governor_for(design, scenario.x_d, strategy)
    eq = gov.equilibria
    for x, xt in zip(trace.x, trace.x_t, strict=True):
        u_t = eq.at(eq.coordinate(xt))[1]
        assert (x - xt) @ design.P @ (x - xt) <= gov.level(u_t, xt) * (1 + 1e-6)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_exp1_every_strategy(exp1, strategy):
    # Exp. I: x_t* reaches x_d* (thesis t ~ 1.5 s; accept 0.5-4 s), |u| <= 16 V,
    # |u_dot| <= 1000 V/s, |phi| <= 0.44 rad, the UoD never left.
    p, d = exp1
    sc = p.scenario.replace(governor=strategy)
    tr = run_scenario(d, sc)
    s = summarize(d, sc, tr)
    assert 0.5 <= s["t_reach"] <= 4.0
    assert s["max_abs_u"][0] <= 16.0 * (1 + 1e-6)
    assert s["max_abs_udot"][0] <= 1000.0 * (1 + 1e-3)
    assert s["max_abs_premise"]["phi"] <= 0.44
    assert s["violations"] == [] and s["converged"]
    assert s["final_error"] < 5e-3
    _check_run(d, sc, tr, strategy)


def test_exp1_without_governor_falls(exp1):
    # Exp. I without GINA: the step demands far over 16 V and the pendulum falls
    p, d = exp1
    sc = p.scenario.replace(governor="none")
    s = summarize(d, sc, run_scenario(d, sc))
    assert not s["converged"]
    assert any(v.startswith("UoD left") for v in s["violations"])
    v0 = d.gains[0] @ (sc.x0 - sc.x_d)
    assert abs(v0[0]) > 50  # the thesis: about -55 V demanded at once


def test_exp2_reference_opposite_and_converges():
    # Exp. II: x_r* on the side opposite to x_d*; with GINA (Alg. 6.3.1) the run
    # converges within the limits.
    p = get_preset("pendulum/exp-2")
    d = synthesize(p.spec.replace(samples=50_000), verify=False)
    x_r = reference_equilibrium(d.P, np.eye(5)[:, [1]], p.scenario.x0)
    assert x_r[1] < 0 < p.scenario.x_d[1]
    s = summarize(d, p.scenario, run_scenario(d, p.scenario))
    assert s["converged"] and s["violations"] == []
    assert s["max_abs_u"][0] <= 33.0 * (1 + 1e-6)
    assert s["max_abs_udot"][0] <= 1000.0 * (1 + 1e-3)
    # x0 lies outside every DA at first: the run says so (no certificate) and the
    # certificate is back before x_t* = x_d*
    assert all(t1 is not None and t1 < s["t_reach"] for _, t1 in s["uncertified"])
    # without GINA there is no certificate: x0 lies outside the DA of x_d*, and the
    # swing is larger (the thesis's rig fell; the model recovers, see the issue note)
    e = p.scenario.x0 - p.scenario.x_d
    assert e @ d.P @ e > d.eta
    sn = summarize(
        d,
        p.scenario.replace(governor="none"),
        run_scenario(d, p.scenario.replace(governor="none")),
    )
    assert sn["max_abs_premise"]["phi"] > s["max_abs_premise"]["phi"]


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_two_input_every_strategy(two_input, strategy):
    p, d = two_input
    assert d.verification.ok
    sc = p.scenario.replace(governor=strategy)
    tr = run_scenario(d, sc)
    s = summarize(d, sc, tr)
    assert s["converged"] and s["violations"] == []
    assert s["t_reach"] is not None
    _check_run(d, sc, tr, strategy)


def test_two_input_level_and_binding_input(two_input):
    p, d = two_input
    gov = governor_for(d, p.scenario.x_d, "single-level")
    # u* = K p* for the springs: u_d = [1.5, -2.4]; |u_d| / u_max = [0.75, 0.8]
    assert gov.u_d == pytest.approx([1.5, -2.4], abs=1e-9)
    assert binding_input(gov.u_d, d.spec.u_max) == 1
    assert gov.level(gov.u_d) == pytest.approx(d.eta * 0.2**2)


def test_governor_refuses_what_it_cannot_certify(two_input, exp1):
    p, d = two_input
    with pytest.raises(SpecError, match="not an allowed equilibrium"):
        governor_for(d, np.array([1.0, 0.0, 0.5, 0.0]), "optimal")
    over = synthesize(
        p.spec.replace(saturation="over", mc_runs=0, samples=1000), verify=False
    )
    with pytest.raises(SpecError, match=r"\(6\.9\)"):
        governor_for(over, p.scenario.x_d, "optimal")
    with pytest.raises(SpecError, match="governor"):
        governor_for(exp1[1], exp1[0].scenario.x_d, "magic")


def test_constant_level_fast_path_matches_the_general_closed_form(exp1):
    p, d = exp1
    fast = governor_for(d, p.scenario.x_d, "optimal")
    tr = run_scenario(d, p.scenario.replace(governor="optimal", t_end=2.5))
    general = governor_for(d, p.scenario.x_d, "optimal")
    general._optimal_constant_level = lambda x: None  # force Alg. 6.3.1's roots
    cf = [fast.step(x).c for x in tr.x]
    cg = [general.step(x).c for x in tr.x]
    assert cf == pytest.approx(cg, abs=1e-9)
    assert cf[-1] == 1.0
