"""LISA (thesis Ch. 10, App. A.4) and the alpha-controller (Remark 11.2.1, (12.6)).

Oracles of methods-tracking.md §4: O12 (alpha-controller on the pendulum (12.1)),
O13 (closed-form alpha_u(t) for a sine, the rate scaling (10.18)), O14 (Ex. 10.2.1
allocations), O15 (static allocations), O16 (the reference (6.13) for n = e2).
The numerical route (Lemma 10.2.2, (10.8)-(10.10) with erratum L-7) is checked
against the closed form on a linear design limited by tangency, where the
closed form is exact.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tsstudio.errors import SpecError
from tsstudio.plants.pendulum import linearised
from tsstudio.setpoint.governor import reference_equilibrium
from tsstudio.tracking.lisa import (
    AlphaDecayError,
    alpha_controller,
    alpha_error_input,
    alpha_lisa,
    error_limits,
    eta_closed_form,
    eta_numerical,
    example_10_2_1,
    linear_level,
    static_allocation,
)

# -- O15 / O14: static allocations -----------------------------------------------------


def test_o15_static_allocations() -> None:
    assert static_allocation(12.0, 0.7) == pytest.approx(3.6, abs=1e-12)  # pendulum
    assert static_allocation(12.0, 1.0 / 3.0) == pytest.approx(8.0, abs=1e-12)
    # YACU: the yaw unit's 0.7 V is the planar units' feedforward share
    lo, hi = error_limits(12.0, np.array([[0.7]]))
    assert hi[0, 0] == pytest.approx(11.3, abs=1e-12)
    assert lo[0, 0] == pytest.approx(-11.3, abs=1e-12)
    assert static_allocation(12.0, 0.7 / 12.0) == pytest.approx(11.3, abs=1e-12)
    np.testing.assert_allclose(
        static_allocation(np.array([12.0, 8.0]), 0.5), [6.0, 4.0], atol=1e-15
    )


def test_o14_allocations() -> None:
    assert static_allocation(7.0, 0.75) == pytest.approx(1.75, abs=1e-12)
    eta, _, _, _ = eta_closed_form(np.array([[0.75 * 7.0]]), np.zeros((1, 1)), 7.0)
    assert eta[0] == pytest.approx(0.0625, abs=1e-12)


def test_limits_symmetric_and_asymmetric() -> None:
    uT = np.array([[3.0, -1.0], [-2.0, 0.5]])
    lo, hi = error_limits(np.array([7.0, 4.0]), uT)  # (10.4)
    np.testing.assert_allclose(hi, [[4.0, 3.0], [5.0, 3.5]])
    np.testing.assert_allclose(lo, -hi)
    lo, hi = error_limits(np.array([7.0, 4.0]), uT, False, over_saturating=True)
    np.testing.assert_allclose(hi, [[4.0, 5.0], [9.0, 3.5]])  # u_max - u_T (10.1)
    np.testing.assert_allclose(lo, [[-10.0, -3.0], [-5.0, -4.5]])  # -u_max - u_T
    # u = u_T + u_e stays in [-u_max, u_max] exactly on the band (G-1)
    np.testing.assert_allclose(uT + hi, [[7.0, 4.0], [7.0, 4.0]])
    np.testing.assert_allclose(uT + lo, [[-7.0, -4.0], [-7.0, -4.0]])
    lo1, hi1 = error_limits(np.array([7.0, 4.0]), uT[0])  # one sample (m,)
    np.testing.assert_allclose(hi1, [[4.0, 3.0]])


def test_relaxation_refusals() -> None:
    with pytest.raises(SpecError, match="over-saturating"):
        error_limits(7.0, np.array([1.0]), symmetric=False)
    with pytest.raises(SpecError, match="state"):
        error_limits(7.0, np.array([1.0]), False, over_saturating=True, kind="state")
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(SpecError, match="over-saturating"):
        alpha_lisa(t, u_T=0.1 * t, u_dot_T=0.1 + 0 * t, u_max=1.0, relax=True)
    r = alpha_lisa(
        t,
        u_T=0.1 * t,
        u_dot_T=0.1 + 0 * t,
        u_max=1.0,
        x_T=np.c_[0.2 * t, t],
        x_dot_T=np.c_[0.2 + 0 * t, 1 + 0 * t],
        x_max=np.array([1.0, np.inf]),
        relax=True,
        over_saturating=True,
    )
    np.testing.assert_allclose(r.u_e_hi[:, 0], 1.0 - 0.1 * t)
    np.testing.assert_allclose(r.u_e_lo[:, 0], -1.0 - 0.1 * t)
    np.testing.assert_allclose(r.x_e_hi[:, 0], 1.0 - 0.2 * t)  # states stay (10.4)
    np.testing.assert_allclose(r.x_e_lo[:, 0], -(1.0 - 0.2 * t))
    assert np.all(np.isinf(r.x_e_hi[:, 1]))
    assert "Thm 10.3.1" in r.allocation


# -- O13: closed form ------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    amp=st.floats(0.1, 6.0),
    omega=st.floats(0.1, 20.0),
    margin=st.floats(1.01, 5.0),
    eta0=st.floats(0.01, 100.0),
)
def test_o13_sine_alpha_closed_form(
    amp: float, omega: float, margin: float, eta0: float
) -> None:
    u_max = amp * margin
    t = np.linspace(0.0, 10.0, 2001)
    u = amp * np.sin(omega * t)
    ud = amp * omega * np.cos(omega * t)
    eta, eta_dot, alpha, index = eta_closed_form(u, ud, u_max, eta0)
    sg = np.where(u != 0, np.sign(u), np.sign(ud))
    expected = 2.0 * ud * sg / (u_max - np.abs(u))  # O13
    np.testing.assert_allclose(alpha, expected, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(
        eta, eta0 * ((u_max - np.abs(u)) / u_max) ** 2, rtol=1e-12
    )
    np.testing.assert_allclose(-eta_dot / eta, alpha, rtol=1e-12)
    assert np.all(index == 0)


def test_o13_alpha_is_minus_dlog_eta() -> None:
    """alpha(t) = -d ln eta / dt, checked by central differences away from u = 0."""
    t = np.linspace(0.0, 5.0, 10001)
    u = 1.5 + np.sin(1.3 * t) + 0.4 * np.sin(3.1 * t)
    ud = 1.3 * np.cos(1.3 * t) + 1.24 * np.cos(3.1 * t)
    assert np.all(u > 0)
    eta, _, alpha, _ = eta_closed_form(u, ud, 3.0, 1.0)
    dlog = np.gradient(np.log(eta), t)
    np.testing.assert_allclose(alpha[1:-1], -dlog[1:-1], atol=2e-5)


def test_o13_rate_scaling() -> None:
    """(10.18): |u_dot_T| = u_dot_max / 2 gives eta = 0.25 eta0, for either sign."""
    for sign in (1.0, -1.0):
        eta, _, _, _ = eta_closed_form(
            np.array([[sign * 25.0]]), np.zeros((1, 1)), 50.0, eta0=3.0
        )
        assert eta[0] == pytest.approx(0.75, abs=1e-12)
        r = alpha_lisa(
            np.array([0.0]),
            u_dot_T=np.array([[sign * 25.0]]),
            u_ddot_T=np.zeros((1, 1)),
            udot_max=50.0,
            eta0=3.0,
        )
        assert r.eta_t[0] == pytest.approx(0.75, abs=1e-12)


def test_sgn_guard_at_zero() -> None:
    """At u_T = 0 with u_T' != 0 the DA shrinks on both sides: alpha = 2|u'|/u_max."""
    eta, eta_dot, alpha, _ = eta_closed_form(
        np.array([0.0, 0.0, 0.0]), np.array([3.0, -3.0, 0.0]), 6.0
    )
    np.testing.assert_allclose(eta, 1.0)
    np.testing.assert_allclose(alpha, [1.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(eta_dot, [-1.0, -1.0, 0.0], atol=1e-15)


def test_aggregation_over_minimisers() -> None:
    """(A.18): eta0 = min_i eta_i; with a tie, eta0' is the smaller derivative."""
    s = np.array([[2.0, 1.0], [2.0, 1.0], [1.0, 1.0]])
    s_max = np.array([4.0, 2.0])  # both at half use: eta_1 = eta_2 = 0.25
    sd = np.array([[1.0, 0.1], [0.1, 1.0], [5.0, 0.1]])
    eta, eta_dot, alpha, index = eta_closed_form(s, sd, s_max)
    np.testing.assert_allclose(eta[:2], 0.25)
    # alpha_i = 2 s_i'/(s_max,i - s_i): [1.0, 0.2] and [0.1, 2.0]
    np.testing.assert_allclose(alpha[:2], [1.0, 2.0])
    assert list(index[:2]) == [0, 1]
    # third row: eta_1 = (3/4)^2 > eta_2 = 1/4: input 2 binds, input 1 moves faster
    assert index[2] == 1
    assert alpha[2] == pytest.approx(0.2)


def test_alpha_lisa_families() -> None:
    t = np.linspace(0.0, 2 * np.pi, 4001)
    u = np.c_[3.0 * np.sin(t), np.cos(2 * t)]
    ud = np.c_[3.0 * np.cos(t), -2 * np.sin(2 * t)]
    udd = np.c_[-3.0 * np.sin(t), -4 * np.cos(2 * t)]
    x = np.c_[0.5 * np.sin(t), np.zeros_like(t)]
    xd = np.c_[0.5 * np.cos(t), np.zeros_like(t)]
    r = alpha_lisa(
        t,
        u_T=u,
        u_dot_T=ud,
        u_ddot_T=udd,
        u_max=np.array([6.0, 2.0]),
        udot_max=np.array([6.0, 5.0]),
        x_T=x,
        x_dot_T=xd,
        x_max=np.array([1.0, np.inf]),
    )
    au = eta_closed_form(u, ud, np.array([6.0, 2.0]))[2]
    ar = eta_closed_form(ud, udd, np.array([6.0, 5.0]))[2]
    ax = eta_closed_form(x[:, :1], xd[:, :1], 1.0)[2]
    assert r.alpha_u == pytest.approx(au.max(), rel=1e-12)
    assert r.alpha_udot == pytest.approx(ar.max(), rel=1e-12)
    assert r.alpha_x == pytest.approx(ax.max(), rel=1e-12)
    assert r.alpha_L == pytest.approx(max(au.max(), ar.max(), ax.max()), rel=1e-12)
    np.testing.assert_allclose(r.alpha_t, np.max(np.stack([au, ar, ax]), axis=0))
    assert r.alpha_t.max() == pytest.approx(r.alpha_L)
    assert r.binding_family in ("u", "udot", "x")
    k = int(np.argmax(r.alpha_t))
    assert r.t_alpha_max == t[k]
    assert r.binding[k].split("[")[0] in ("u_T", "u_dot_T", "x_T")
    eta_all = np.min(
        np.stack(
            [
                eta_closed_form(u, ud, np.array([6.0, 2.0]))[0],
                eta_closed_form(ud, udd, np.array([6.0, 5.0]))[0],
                eta_closed_form(x[:, :1], xd[:, :1], 1.0)[0],
            ]
        ),
        axis=0,
    )
    np.testing.assert_allclose(r.eta_t, eta_all)
    assert r.eta_min == pytest.approx(eta_all.min())
    # beta is the floor: a constant feedforward needs only beta
    flat = alpha_lisa(t, u_T=np.ones_like(t), u_dot_T=np.zeros_like(t), u_max=2.0)
    assert flat.alpha_L == flat.beta == 1e-3
    assert flat.binding_family == "beta"


def test_alpha_lisa_gradient_fallback() -> None:
    t = np.linspace(0.0, 3.0, 3001)
    u = 2.0 * np.sin(t)
    r = alpha_lisa(t, u_T=u, u_max=4.0)
    exact = alpha_lisa(t, u_T=u, u_dot_T=2.0 * np.cos(t), u_max=4.0)
    assert "np.gradient" in r.derivatives and exact.derivatives == "given"
    assert r.alpha_L == pytest.approx(exact.alpha_L, rel=1e-5)


# -- numerical variant vs closed form --------------------------------------------------


def _linear_design() -> tuple[np.ndarray, np.ndarray]:
    A, b = linearised()
    f, P = alpha_controller(A, b, 4.0)
    return P, f


def test_numerical_matches_closed_form_single_input() -> None:
    P, f = _linear_design()
    level = linear_level(P, f)
    u_max = 12.0
    eta0 = level(np.array([u_max]))
    assert level(np.array([0.5 * u_max])) == pytest.approx(0.25 * eta0, rel=1e-12)
    Xi = 1e-3
    tk = Xi * np.arange(4001)
    u = 5.0 + 4.0 * np.sin(1.7 * tk)  # never crosses 0: |u| is smooth
    ud = 4.0 * 1.7 * np.cos(1.7 * tk)
    num = eta_numerical(level, u, u_max, Xi)
    eta, eta_dot, alpha, _ = eta_closed_form(u, ud, u_max, eta0)
    np.testing.assert_allclose(num.eta_k, eta, rtol=1e-12)
    np.testing.assert_allclose(
        num.eta_dot[1:-1], eta_dot[1:-1], rtol=1e-5, atol=1e-9 * eta0
    )
    np.testing.assert_allclose(num.alpha[1:-1], alpha[1:-1], atol=1e-5)
    assert num.alpha_max == pytest.approx(alpha.max(), rel=1e-5)
    # between the samples (10.10): linear in t, within O(Xi^2) of the closed form
    tq = np.linspace(0.05, 3.95, 777)
    numq = eta_numerical(level, u, u_max, Xi, t=tq)
    uq = 5.0 + 4.0 * np.sin(1.7 * tq)
    udq = 4.0 * 1.7 * np.cos(1.7 * tq)
    _, _, aq, _ = eta_closed_form(uq, udq, u_max, eta0)
    np.testing.assert_allclose(numq.alpha, aq, atol=1e-4)


def test_numerical_matches_closed_form_two_inputs() -> None:
    rng = np.random.default_rng(3)
    M = rng.standard_normal((3, 3))
    P = M @ M.T + 3 * np.eye(3)
    F = rng.standard_normal((2, 3))
    w = np.einsum("ij,ij->i", F, np.linalg.solve(P, F.T).T)
    u_max = np.sqrt(w)  # both inputs tangent at eta0 = 1: the closed form is exact
    level = linear_level(P, F)
    assert level(u_max) == pytest.approx(1.0, rel=1e-12)
    Xi = 2e-3
    tk = Xi * np.arange(1501)
    u = np.c_[
        0.5 * u_max[0] * (1.2 + np.sin(2 * tk)) / 2.2,
        0.6 * u_max[1] * np.cos(tk) ** 2 + 0.1,
    ]
    ud = np.c_[
        0.5 * u_max[0] * 2 * np.cos(2 * tk) / 2.2, -0.6 * u_max[1] * np.sin(2 * tk)
    ]
    eta, eta_dot, alpha, index = eta_closed_form(u, ud, u_max, 1.0)
    for per_input in (False, True):
        num = eta_numerical(level, u, u_max, Xi, per_input=per_input)
        np.testing.assert_allclose(num.eta, eta, rtol=1e-12)
        # away from the switches of the binding input, the differences are smooth
        far = np.ones(tk.size, bool)
        for k in np.flatnonzero(np.diff(index) != 0):
            far[max(k - 3, 0) : k + 5] = False
        far[[0, -1]] = False
        np.testing.assert_allclose(num.alpha[far], alpha[far], atol=2e-4)
    assert set(np.unique(index)) == {0, 1}  # both inputs bind somewhere
    num = eta_numerical(level, u, u_max, Xi, per_input=True)
    assert np.array_equal(num.index[far], index[far])


def test_interpolation_erratum_and_ends() -> None:
    """(10.10) with mu = 1 at k Xi (L-7); ends (10.9) or Assumption 10.2.2."""
    level = linear_level(np.eye(1), np.ones(1))  # eta(zeta) = zeta^2
    u = np.array([0.0, 1.0, 3.0, 2.0])
    Xi = 0.5
    one = eta_numerical(level, u, 4.0, Xi, t=np.array([0.0, 0.5, 0.75, 1.5, 1.25]))
    eta_k = (4.0 - u) ** 2  # [16, 9, 1, 4]
    np.testing.assert_allclose(one.eta_k, eta_k)
    np.testing.assert_allclose(one.eta[:2], eta_k[:2])  # value at k Xi is eta(k)
    assert one.eta[2] == pytest.approx(0.5 * (9 + 1))  # midpoint
    assert one.eta[3] == pytest.approx(4.0)  # the last sample
    assert one.eta[4] == pytest.approx(0.5 * (1 + 4))
    np.testing.assert_allclose(one.eta_dot_k, [-14.0, -15.0, -5.0, 6.0])
    zero = eta_numerical(level, u, 4.0, Xi, ends="zero")
    np.testing.assert_allclose(zero.eta_dot_k, [0.0, -15.0, -5.0, 0.0])
    assert one.t_k[-1] == pytest.approx(1.5)


# -- O12: the alpha-controller ---------------------------------------------------------


def test_o12_alpha_controller_pendulum() -> None:
    A, b = linearised()
    f, P = alpha_controller(A, b, 4.0)
    np.testing.assert_allclose(f, [-121.98, 111.28, 74.43, -19.73], atol=1e-2)
    poles = np.sort_complex(np.linalg.eigvals(A + b @ f[None, :]))
    expected = np.sort_complex(np.array([-142.01, -6.18, -2 + 4.046j, -2 - 4.046j]))
    np.testing.assert_allclose(poles, expected, atol=1e-2)
    assert np.min(np.linalg.eigvalsh(P)) > 0
    # V' = -4 V on random errors, in the project's convention (G-1):
    # e = x_T - x, u = u_T + u_e, e' = A e - b u_e with u_e = -f^T e
    rng = np.random.default_rng(12)
    E = rng.standard_normal((200, 4)) * np.array([0.3, 1.0, 2.0, 5.0])
    ue = alpha_error_input(f, E)
    Edot = E @ A.T - ue[:, None] * b[:, 0]
    V = np.einsum("ki,ij,kj->k", E, P, E)
    Vdot = 2 * np.einsum("ki,ij,kj->k", E, P, Edot)
    np.testing.assert_allclose(Vdot / V, -4.0, atol=1e-6)
    assert np.all(Vdot <= -4.0 * V)
    # the same law as state feedback: u = u_T + f^T (x - x_T)
    np.testing.assert_allclose(ue, (-E) @ f)


def test_alpha_controller_multi_input_and_refusals() -> None:
    rng = np.random.default_rng(5)
    A = rng.standard_normal((4, 4))
    B = rng.standard_normal((4, 2))
    F, P = alpha_controller(A, B, 2.5)
    assert F.shape == (2, 4)
    Ac = A + B @ F
    L = Ac.T @ P + P @ Ac + 2.5 * P
    assert np.max(np.linalg.eigvalsh(L)) <= 0
    # an uncontrollable mode at -1 cannot decay at alpha/2 = 2
    A2 = np.diag([-1.0, 0.5])
    b2 = np.array([0.0, 1.0])
    alpha_controller(A2, b2, 1.5)  # -1 + 0.75 < 0: still fine
    with pytest.raises(AlphaDecayError, match="alpha = 4.0"):
        alpha_controller(A2, b2, 4.0)
    with pytest.raises(SpecError, match="alpha"):
        alpha_controller(A2, b2, 0.0)
    with pytest.raises(SpecError, match="b: must have shape"):
        alpha_controller(A2, np.ones(3), 1.0)
    with pytest.raises(SpecError, match="A: must be finite"):
        alpha_controller(np.array([[np.nan, 0], [0, 1]]), b2, 1.0)


# -- O16: the reference (6.13) for n = e2 ----------------------------------------------


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.sampled_from([4, 5]))
def test_o16_reference_equilibrium_e2(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    x0 = rng.standard_normal(n) * 3
    e2 = np.zeros(n)
    e2[1] = 1.0
    xr = reference_equilibrium(P, e2[:, None], x0)
    expected = e2 * (e2 @ P @ x0) / P[1, 1]
    np.testing.assert_allclose(xr, expected, rtol=1e-12, atol=1e-12 * np.abs(x0).max())


# -- Example 10.2.1 --------------------------------------------------------------------


def _radii(P: np.ndarray, eta: float, d: np.ndarray) -> np.ndarray:
    return np.sqrt(eta / np.einsum("ik,ij,jk->k", d, P, d))


def test_example_10_2_1() -> None:
    ex = example_10_2_1()
    assert ex.u_e_fix == pytest.approx(1.75, abs=1e-12)
    assert ex.eta_min == pytest.approx(0.0625 * ex.eta_max, abs=1e-12)
    assert ex.verdicts == ("certified", "certified")
    area = {
        k: np.pi * e / np.sqrt(np.linalg.det(P))
        for k, (P, e) in zip(("fix", "max", "min"), ex.pairs(), strict=True)
    }
    # E(P_max) clearly larger than E(P_fix): area ratio 14.3 (sqrt of det Q ratio)
    assert area["max"] / area["fix"] > 10.0
    th = np.linspace(0.0, np.pi, 721)
    d = np.stack([np.cos(th), np.sin(th)])
    r_fix = _radii(ex.P_fix, ex.eta_fix, d)
    assert np.all(_radii(ex.P_max, ex.eta_max, d) > 3.0 * r_fix)
    # E(P_min) is smaller than E(P_fix) in some directions and larger in others
    ratio = _radii(ex.P_min, ex.eta_min, d) / r_fix
    assert ratio.min() < 0.9 and ratio.max() > 1.05


# -- bad input -------------------------------------------------------------------------


def test_bad_inputs_name_the_field() -> None:
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(SpecError, match=r"u_T\[2, 0\] = 7 reaches its limit 7"):
        eta_closed_form(np.array([1.0, 2.0, 7.0]), np.zeros(3), 7.0, field="u_T")
    with pytest.raises(SpecError, match="u_T: must be finite"):
        alpha_lisa(
            t, u_T=np.array([0, 1, np.nan, 0, 0.0]), u_dot_T=np.zeros(5), u_max=2.0
        )
    with pytest.raises(SpecError, match="u_dot_T: must have 5 samples"):
        alpha_lisa(t, u_T=np.zeros(5), u_dot_T=np.zeros(4), u_max=2.0)
    with pytest.raises(SpecError, match=r"u_max\[0\] = -1.0: must be > 0"):
        alpha_lisa(t, u_T=np.zeros(5), u_dot_T=np.zeros(5), u_max=-1.0)
    with pytest.raises(SpecError, match="u_max: must have 2 entries"):
        eta_closed_form(np.zeros((3, 2)), np.zeros((3, 2)), np.ones(3), field="u_T")
    with pytest.raises(SpecError, match="non-decreasing"):
        alpha_lisa(
            np.array([0.0, 1.0, 0.5]), u_T=np.zeros(3), u_dot_T=np.zeros(3), u_max=1
        )
    with pytest.raises(SpecError, match="u_dot_T: not given, and t is not strictly"):
        alpha_lisa(np.array([0.0, 1.0, 1.0, 2.0]), u_T=np.zeros(4), u_max=1)
    ok = alpha_lisa(
        np.array([0.0, 1.0, 1.0]), u_T=np.zeros(3), u_dot_T=np.zeros(3), u_max=1
    )
    assert ok.alpha_L == ok.beta
    with pytest.raises(SpecError, match="at least one of"):
        alpha_lisa(t)
    with pytest.raises(SpecError, match="rho = 1.0"):
        static_allocation(12.0, 1.0)
    with pytest.raises(SpecError, match="x_T"):
        alpha_lisa(t, x_T=np.c_[t, 2 * t], x_max=np.array([2.0, 1.5]))  # 2t reaches 1.5
    with pytest.raises(SpecError, match="Xi = 0.0"):
        eta_numerical(lambda z: 1.0, np.zeros(3), 1.0, 0.0)
    with pytest.raises(SpecError, match="must be a finite number > 0"):
        eta_numerical(lambda z: float("nan"), np.zeros(3), 1.0, 0.1)
    with pytest.raises(SpecError, match="ends"):
        eta_numerical(lambda z: 1.0, np.zeros(3), 1.0, 0.1, ends="middle")  # type: ignore[arg-type]
    with pytest.raises(SpecError, match="t: must lie in"):
        eta_numerical(lambda z: 1.0, np.zeros(3), 1.0, 0.1, t=np.array([0.5]))
    with pytest.raises(SpecError, match="kind"):
        error_limits(1.0, np.zeros(2), kind="angle")  # type: ignore[arg-type]


def test_pendulum_trajectory_alpha_L() -> None:
    """LISA on the project's pendulum/trajectory plan (rho = 0.7, u_max = 12 V).

    The thesis reports alpha_L = 1 for Sec. 12.1; the plan of Algorithm 8.2.1
    with the static share 0.7 * 12 = 8.4 V gives 1.007 by the closed form (A.16)
    (measured 2026-12-14; the plan module belongs to the lead).
    """
    from tsstudio.presets import get_preset
    from tsstudio.tracking.plan import plan

    pl = plan(get_preset("pendulum/trajectory").spec)
    assert np.abs(pl.u).max() < 0.7 * 12.0
    r = alpha_lisa(pl.t, u_T=pl.u.T, u_dot_T=pl.u_dot.T, u_max=12.0)
    assert r.alpha_L == pytest.approx(1.0, abs=0.05)
    assert r.eta_min >= (1 - 0.7) ** 2 - 1e-12  # (2.51): u_e,max >= 0.3 u_max
