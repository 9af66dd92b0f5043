"""LISA-GINA (Ch. 11, Framework 11.2.1) and the Sec. 12.1 / 12.3 scenarios."""

from __future__ import annotations

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.tracking.lisa_gina import (
    THESIS_ALPHA_L,
    Actuator,
    fixed_gain_da,
    pendulum_scenario,
    settling_time,
    simulate_tracking,
    vtol_scenario,
)

# -- generic parts on a small double integrator ----------------------------------
A2 = np.array([[0.0, 1.0], [0.0, 0.0]])
B2 = np.array([[0.0], [1.0]])
F2 = np.array([[2.0, 3.0]])  # u_e = F e, e = x_T - x: e' = (A - B F) e


def _ramp(K: int = 201, T: float = 4.0) -> tuple[np.ndarray, ...]:
    """Rest to rest: x_T = [p, p'], p = s^3 (10 - 15 s + 6 s^2), s = t/T, u_T = p''."""
    t = np.linspace(0.0, T, K)
    s = t / T
    p = s**3 * (10 - 15 * s + 6 * s**2)
    pd = 30 * s**2 * (1 - s) ** 2 / T
    pdd = 60 * s * (1 - s) * (1 - 2 * s) / T**2
    return t, np.stack([p, pd], axis=1), pdd[:, None]


def _field(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    return A2 @ x + B2 @ u


@pytest.fixture(scope="module")
def di_da():
    from tsstudio.tracking.error import ErrorModel

    model = ErrorModel(
        A=A2[None],
        B_plant=B2[None],
        state_names=("e1", "e2"),
        input_names=("u_e",),
        kind="lti",
        covers="the double integrator",
        source="test",
    )
    return fixed_gain_da(model, F2, [1.0], 0.5, "avoid")


def test_fixed_gain_da_is_tangent_and_decays(di_da) -> None:
    """(2.41): |F e| = u_max at the tangency; (A - BF)^T P + P (A - BF) <= -alpha P."""
    P = di_da.P
    reach = np.sqrt(di_da.eta0 * F2 @ np.linalg.inv(P) @ F2.T)
    assert reach[0, 0] == pytest.approx(1.0, rel=1e-4)
    Ac = A2 - B2 @ F2
    L = Ac.T @ P + P @ Ac + 0.5 * P
    assert np.max(np.linalg.eigvalsh(L)) <= 1e-6 * np.max(np.abs(P))


def test_generic_loop_invariants(di_da) -> None:
    """u within u_max and u_e within the (10.4) band at every sample; e_t* on span(N),
    c non-decreasing, x_set = x_T - e_t*, V <= eta0(t) while certified."""
    t, xT, uT = _ramp()
    u_max = np.array([1.0])
    ud = np.gradient(uT[:, 0], t)[:, None]
    from tsstudio.tracking.lisa_gina import lisa_level

    eta, alpha_t, aL = lisa_level(t, di_da.eta0, uT, ud, u_max)
    assert aL == pytest.approx(np.max(alpha_t))
    tr = simulate_tracking(
        t,
        xT,
        uT,
        _field,
        F2,
        u_max,
        [3.0, 0.0],
        16.0,
        1e-3,
        P=di_da.P,
        eta=eta,
        N=np.array([[1.0], [0.0]]),
        alpha_L=aL,
    )
    assert tr.failure == ""
    assert np.all(np.abs(tr.u) <= u_max + 1e-12)
    assert np.all(tr.u_e >= tr.lo - 1e-12) and np.all(tr.u_e <= tr.hi + 1e-12)
    np.testing.assert_allclose(tr.hi[:, 0], 1.0 - np.abs(tr.u_T[:, 0]), atol=1e-3)
    assert np.all(np.abs(tr.e_t[:, 1]) == 0.0)  # only the position error moves
    assert np.all(np.diff(tr.c) >= -1e-12)
    np.testing.assert_allclose(tr.x_set, tr.x_T - tr.e_t)
    assert tr.inside.all()
    assert tr.c[0] < 1.0 and tr.c[-1] == 1.0
    assert np.max(np.abs(tr.e[-1])) < 1e-3
    # GINA starts at the reference e_r* = e0 (on span(N), V = 0) and moves towards 0
    assert tr.e_t[0, 0] == pytest.approx(3.0 * (1 - tr.c[0]))
    d = tr.to_json()
    assert d["allocation"] == "lisa" and len(d["t"]) == len(tr.t)


def test_static_allocation_and_no_governor(di_da) -> None:
    t, xT, uT = _ramp()
    tr = simulate_tracking(
        t,
        xT,
        uT,
        _field,
        F2,
        [1.0],
        [0.5, 0.0],
        8.0,
        1e-3,
        allocation="static",
        rho=0.8,
        governor=False,
        P=di_da.P,
    )
    assert np.all(np.abs(tr.u_e) <= 0.2 + 1e-12)
    assert np.all(tr.c == 1.0) and np.all(tr.e_t == 0.0)
    assert np.max(np.abs(tr.e[-1])) < 1e-3


def test_actuator_rate_share_kept() -> None:
    """With the actuator (3.10) the rate tau (v - u) stays within u_dot_max."""
    t = np.linspace(0.0, 2.0, 101)
    xT = np.zeros((101, 3))  # [p, p', u]
    uT = np.zeros((101, 1))
    tau = 10.0

    def field(x: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.array([x[1], x[2], tau * (v[0] - x[2])])

    F = np.array([[5.0, 3.0, 0.0]])
    tr = simulate_tracking(
        t,
        xT,
        uT,
        field,
        F,
        [2.0],
        [1.0, 0.0, 0.0],
        6.0,
        1e-3,
        governor=False,
        actuator=Actuator(np.array([tau]), np.array([4.0])),
    )
    assert tr.peaks["udot"][0] <= 4.0 + 1e-9
    assert tr.peaks["rate_demand"][0] > 4.0  # the rate limit was active
    assert np.max(np.abs(tr.e[-1])) < 1e-2


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        ({"allocation": "fixed"}, "allocation"),
        ({"allocation": "static", "rho": 1.2}, "rho"),
        ({"dt": -1.0}, "dt"),
        ({"e0": [1.0]}, "e0"),
        ({"P": None}, "governor"),
    ],
)
def test_bad_input_names_the_field(di_da, kw: dict, word: str) -> None:
    t, xT, uT = _ramp()
    args = {
        "e0": [1.0, 0.0],
        "dt": 1e-3,
        "P": di_da.P,
        "eta": 1.0,
        "N": np.array([[1.0], [0.0]]),
    }
    args.update(kw)
    with pytest.raises(SpecError, match=word):
        simulate_tracking(t, xT, uT, _field, F2, [1.0], t_end=1.0, **args)


def test_settling_time() -> None:
    t = np.arange(5.0)
    assert settling_time(t, np.array([3.0, 2.0, 0.5, 0.1, 0.0]), 1.0) == 2.0
    assert np.isnan(settling_time(t, np.array([3.0, 2.0, 0.5, 0.1, 2.0]), 1.0))


# -- Sec. 12.1: the pendulum ------------------------------------------------------
@pytest.fixture(scope="module")
def pendulum():
    sc = pendulum_scenario()
    return sc, sc.run("lisa"), sc.run("static")


def test_pendulum_alpha_L_computed_beside_thesis(pendulum) -> None:
    sc, _, _ = pendulum
    # computed on the lead's pendulum/trajectory (|u_T| <= 8.4 V), not substituted
    # regression value of this trajectory (the thesis's 1 is display only, O21)
    assert sc.alpha_L == pytest.approx(1.00736, abs=2e-3)
    assert sc.alpha_L_thesis == THESIS_ALPHA_L["pendulum"] == 1.0
    assert sc.da.alpha > sc.alpha_L  # strictly above alpha_L (Thm 11.2.1)
    assert sc.lisa_condition and sc.da.kind == "lti" and sc.verdict == "certified"
    assert float(np.max(np.abs(sc.u_T))) <= 0.7 * 12.0 + 1e-9


def test_pendulum_lisa_gina_faster_than_static(pendulum) -> None:
    """Sec. 12.1: LISA-GINA removes the 1.2 m error in about half the time of
    the static 3.6 V allocation, within 12 V without ever clipping the demand."""
    _, lg, st = pendulum
    assert lg.failure == "" and st.failure == ""
    assert np.all(np.abs(st.u_e) <= 3.6 + 1e-9)
    for tr in (lg, st):
        # the DA avoids saturation: the demand never exceeded the error share at
        # any RK4 step, so u_T + u_e stayed within 12 V without the clip
        assert tr.peaks["u_e_clip"][0] == 0.0
        assert np.max(np.abs(tr.u_T + tr.u_e_demand)) <= 12.0
        after = tr.t >= tr.c_one_time()  # GINA off: the DA itself keeps e inside
        assert np.all(tr.V[after] <= tr.eta[after] * (1 + 1e-9))
        assert tr.certified is not None and tr.certified.all()  # GINA's (6.4)
    tol = 0.01 * 1.2
    t_lg = settling_time(lg.t, lg.e[:, 1], tol)
    t_st = settling_time(st.t, st.e[:, 1], tol)
    assert t_lg / t_st < 0.6  # measured 11.0 s / 23.6 s = 0.47
    assert lg.c_one_time() / st.c_one_time() < 0.6  # 9.1 s / 22.5 s
    assert lg.peaks["u_e"][0] > 3.6 + 1.0  # LISA gives the error more than 3.6 V


def test_pendulum_static_without_governor_diverges(pendulum) -> None:
    """Sec. 12.1: the static allocation alone is unstable from 1.2 m (> 30 V)."""
    sc, _, _ = pendulum
    tr = sc.run("static", governor=False, t_end=6.0)
    # the rod falls (|phi| > pi/2, the scenario's bound) within the first second
    assert tr.failure.startswith("failed at") and "|phi|" in tr.failure
    assert tr.t[-1] < 1.0
    assert tr.peaks["u_e_demand"][0] > 30.0


# -- Sec. 12.3: the VTOL ----------------------------------------------------------
@pytest.fixture(scope="module")
def vtol():
    sc = vtol_scenario()
    return sc, sc.run("lisa"), sc.run("lisa", governor=False)


def test_vtol_gina_reaches_c1_within_limits(vtol) -> None:
    """GINA on the invariant level (alpha < alpha_L here): c reaches 1 (thesis
    9.6 s; measured 4.44 s: outside the issue's 6.6-12.6 s, see decisions
    §11.g), after which the DA itself keeps e inside; the actuator state, whose
    limit no saturation enforces, stays within u_max."""
    sc, tr, _ = vtol
    assert tr.failure == ""
    t1 = tr.c_one_time()
    assert 0.0 < t1 < 10.0
    after = tr.t >= t1
    assert np.all(tr.V[after] <= tr.eta[after] * (1 + 1e-9))
    assert tr.certified.all()  # GINA's certificate (6.4) at every sample
    assert np.all(tr.peaks["u_state"] <= sc.u_max)
    assert np.max(np.abs(tr.e[-1, [0, 2]])) < 0.05
    assert sc.alpha_L_thesis == 0.33
    # regression value (the digest's independent closed form: 0.72-0.73)
    assert sc.alpha_L == pytest.approx(0.7334, abs=2e-3)
    # alpha < alpha_L: GINA uses the largest level V' <= -alpha V keeps invariant
    assert sc.da.alpha < sc.alpha_L and not sc.lisa_condition
    # certified on the LO model at its samples, but between them the true
    # linearisation breaks the decay claim (t near 6.7 s): refuted on the plant
    assert sc.da.verdict == "certified" and sc.da.kind == "lo-time"
    assert sc.da.between_margin is not None and sc.da.between_margin < -0.05
    assert sc.da.plant_verdict == "refuted" and sc.verdict == "refuted"
    g = sc.eta_gina
    assert np.all(g <= sc.eta_t) and np.min(g / sc.eta_t) < 0.6
    np.testing.assert_allclose(np.interp(tr.t, sc.t, g), tr.eta, rtol=1e-9)


def test_vtol_over_saturation_table_12_3(vtol) -> None:
    """Table 12.3 (unsaturated demands of the error compensation): amplitude
    [30, 93] and rate [152, 250] within 20 % (measured [29.1, 93.3] and
    [151.9, 250.0]). The rate pair is structural: tau (25 - g, 25) at t = 0 when
    both amplitude shares saturate with the actuator error 0 (decisions §11.g)."""
    sc, tr, _ = vtol
    np.testing.assert_allclose(tr.peaks["u_e_demand"], [30.0, 93.0], rtol=0.2)
    np.testing.assert_allclose(tr.peaks["rate_demand"], [152.0, 250.0], rtol=0.2)
    assert np.all(tr.peaks["u_e_demand"] > sc.u_max)  # strong over-saturation
    assert np.all(np.abs(tr.peaks["udot"] - 45.0) < 1e-6)  # the rate saturates


def test_vtol_without_governor(vtol) -> None:
    """Without GINA the start lies outside the DA (no certificate) and the demands
    are far larger; the run does not diverge here (the thesis's "unstable" is
    not reproduced, see decisions §11.g)."""
    sc, tr, ng = vtol
    assert not ng.inside[0]
    assert ng.V[0] > 10 * ng.eta[0]
    assert np.all(ng.peaks["u_e_demand"] > 2 * tr.peaks["u_e_demand"])
    assert ng.failure == ""
    # the run's DA check fails (outside until the last outside sample), with
    # GINA it holds: the error on the boundary of E(P, eta(t)) at most
    until, worst = ng.outside_da()
    last = ng.t[np.flatnonzero(~ng.inside)[-1]]
    assert until == last and 1.0 < until < 10.0 and worst > 45.0
    assert worst == pytest.approx(np.max(ng.V / ng.eta))
    until, worst = tr.outside_da()
    assert np.isnan(until) and worst == pytest.approx(1.0, abs=1e-6)


def test_vtol_small_error_within_transition(vtol) -> None:
    sc, _, _ = vtol
    tr = sc.run("lisa", e0=np.array([-5.0, 0, -0.5, 0, 0, 0, 0, 0]), t_end=10.0)
    assert tr.failure == ""
    assert tr.c[0] == 1.0  # inside the DA of the trajectory from the start
    d = np.hypot(tr.e[:, 0], tr.e[:, 2])
    # 95 % of the position error removed within t_e = 10 s (measured 9.56 s;
    # 1 % only at 12.3 s: the report says so)
    assert settling_time(tr.t, d, 0.05 * d[0]) < 10.0
    assert tr.peaks["u_e"][1] == pytest.approx(25.0, abs=1e-6)  # v2 saturates


@pytest.fixture(scope="module")
def vtol_codesign():
    sc = vtol_scenario(gains="co-design", t_end=20.0)
    return sc, sc.run("lisa"), sc.run("lisa", governor=False)


def test_vtol_codesigned_gains_meet_the_lisa_condition(vtol_codesign) -> None:
    """Gains per LO sample designed with the DA at alpha = 2 alpha_L (which the
    printed (12.21) cannot reach): certified on the LO model, the LISA condition
    alpha > alpha_L holds, refuted on the plant between the samples; without
    GINA the aircraft rolls over (|theta| > pi/2), with GINA the error stays in
    the breathing DA and the attitude stays below 1 rad. GINA is slow here: the
    DA at that decay is small (V(e0) / eta0 about 5e4), so c does not reach 1
    within 20 s (not the thesis's 9.6 s)."""
    sc, tr, ng = vtol_codesign
    assert sc.gain_times is not None and sc.F.shape == (11, 2, 8)
    assert sc.da.verdict == "certified" and sc.lisa_condition
    assert sc.da.alpha == pytest.approx(2.0 * sc.alpha_L) and sc.da.alpha > sc.alpha_L
    # at 11 samples the co-designed gains break the decay between them
    assert sc.da.between_margin < 0 and sc.verdict == "refuted"
    assert float(sc.e0 @ sc.da.P @ sc.e0) > 100 * sc.eta_t[0]  # far outside
    assert tr.failure == "" and tr.inside.all()
    assert np.all(np.diff(tr.c) >= -1e-12) and tr.c[-1] > tr.c[0]
    assert np.max(np.abs(tr.x[:, 4])) < 1.0
    assert np.all(tr.peaks["u"] <= sc.u_max + 1e-9)
    # rolled over without the governor: the run stops at |theta| > pi/2
    assert ng.failure.startswith("failed at") and "|theta|" in ng.failure
    with pytest.raises(SpecError, match="gains"):
        vtol_scenario(gains="nope")
