"""Flat outputs of linear SISO systems (Ex. 2.5.1) and polynomial pieces (2.56).

Oracles O4 (pendulum y_f = x - 0.25667 phi) and O18 (the Ballbot's computed
coefficient 0.30184 beside the thesis-reported 0.35), and the parametrisation
checked against a simulated linear system.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tsstudio.errors import SpecError
from tsstudio.plants import pendulum
from tsstudio.tracking.flatness import (
    boundary_flat,
    flat_system,
    hermite_coefficients,
    poly_derivatives,
    states_inputs,
)
from tsstudio.tracking.waypoints import THESIS_FLAT_COEFFICIENT, ballbot_subsystems


def test_o4_pendulum_flat_output() -> None:
    """(12.2): y_f = x - (4/3) a phi = x - 0.25667 phi on the linearisation (12.1)."""
    A, b = pendulum.linearised()
    fs = flat_system(A, b, lead=1)  # state order [phi, x, x_dot, phi_dot]
    assert fs.psi[1] == 1.0
    assert fs.psi[0] == pytest.approx(-0.25667, abs=1e-4)
    assert fs.psi[0] == pytest.approx(-4.0 / 3.0 * 0.1925, abs=1e-9)
    assert np.max(np.abs(fs.psi[2:])) < 1e-9
    # the defining property: psi^T A^k b = 0 for k < n - 1 and kappa != 0
    for k in range(3):
        assert abs(fs.psi @ np.linalg.matrix_power(A, k) @ b.ravel()) < 1e-9
    assert fs.kappa == pytest.approx(float(fs.psi @ A @ A @ A @ b.ravel()))
    assert abs(fs.kappa) > 1.0


def test_o18_ballbot_coefficient_beside_thesis() -> None:
    """Ex. 2.5.1 on (12.7)-(12.9): 0.30184 for both dampings; the thesis prints 0.35."""
    for d_rot in (0.1, 0.8):
        (A1, b1), (A2, b2) = ballbot_subsystems(d_rot)
        f1 = flat_system(A1, b1, lead=0)  # [x, beta, x_dot, beta_dot]
        f2 = flat_system(A2, b2, lead=0)  # [y, alpha, y_dot, alpha_dot]
        assert f1.psi[1] == pytest.approx(0.30184, abs=1e-4)
        assert f2.psi[1] == pytest.approx(-0.30184, abs=1e-4)
        assert np.max(np.abs(f1.psi[2:])) < 1e-4
        # the thesis-reported constant is kept apart and really differs
        assert abs(f1.psi[1] - THESIS_FLAT_COEFFICIENT) > 0.04
    assert THESIS_FLAT_COEFFICIENT == 0.35


def test_not_flat_is_a_spec_error() -> None:
    A = np.diag([-1.0, -2.0])
    b = np.array([1.0, 0.0])  # the second mode is not reached
    with pytest.raises(SpecError, match="not flat"):
        flat_system(A, b, field="plant")
    with pytest.raises(SpecError, match="plant"):
        flat_system(np.eye(3), np.ones(2), field="plant")


def test_hermite_piece_meets_its_boundary_conditions() -> None:
    rng = np.random.default_rng(1)
    y0, ye = rng.normal(size=5), rng.normal(size=5)
    T = 3.7
    p = hermite_coefficients(y0, ye, T)
    assert p.shape == (10,)  # degree 9 = 2n + 1 for n = 4
    Y = poly_derivatives(p, T, 4, np.array([0.0, 1.0]))
    np.testing.assert_allclose(Y[:, 0], y0, atol=1e-9)
    np.testing.assert_allclose(Y[:, 1], ye, atol=1e-9)


def _piece(fs, x0, xe, T, s):  # noqa: ANN001, ANN202
    y0 = boundary_flat(fs, x0, 0.0)
    ye = boundary_flat(fs, xe, 0.0)
    p = hermite_coefficients(y0, ye, T)
    return poly_derivatives(p, T, fs.n + 1, s)


def test_parametrisation_solves_the_ode_exactly() -> None:
    """x' = A x + b u holds identically along x(t), u(t) from y_f (2.55)."""
    A, b = pendulum.linearised()
    fs = flat_system(A, b, lead=1)
    x0, xe = np.zeros(4), np.array([0.0, 1.0, 0.0, 0.0])
    Y = _piece(fs, x0, xe, 8.0, 200)
    x, u = states_inputs(fs, Y[:5])
    xdot = fs.Psi_inv @ Y[1:5]
    np.testing.assert_allclose(xdot, A @ x + b @ u[None, :], atol=1e-9)
    np.testing.assert_allclose(x[:, 0], x0, atol=1e-12)
    np.testing.assert_allclose(x[:, -1], xe, atol=1e-12)


@pytest.mark.parametrize("which", ["stable", "pendulum"])
def test_parametrisation_matches_a_simulation(which: str) -> None:
    """Driving the plant with u(t) from flatness reproduces x(t) (1e-6)."""
    if which == "stable":
        A = np.array([[0, 1, 0], [0, 0, 1], [-6.0, -11.0, -6.0]])
        A = A + 0.3 * np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]])
        b = np.array([0.2, 0.0, 1.0])
        x0, xe, T = np.array([0.5, -0.2, 0.1]), np.array([-0.3, 0.4, 0.2]), 2.0
        fs = flat_system(A, b)  # kappa = 1; the ends are not at rest (u = 0 there)
    else:
        A, b = pendulum.linearised()
        b = b.ravel()
        x0, xe, T = np.zeros(4), np.array([0.0, 0.3, 0.0, 0.0]), 1.5
        fs = flat_system(A, b, lead=1)
    y0 = boundary_flat(fs, x0, 0.0)
    ye = boundary_flat(fs, xe, 0.0)
    p = hermite_coefficients(y0, ye, T)
    n = fs.n

    def u_of(t: float) -> float:
        Y = poly_derivatives(p, T, n, np.array([t / T]))
        return float(states_inputs(fs, Y)[1][0])

    sol = solve_ivp(
        lambda t, x: A @ x + b * u_of(t),
        (0.0, T),
        x0,
        method="Radau",
        rtol=1e-11,
        atol=1e-13,
        dense_output=True,
    )
    s = np.linspace(0.0, 1.0, 41)
    x_flat, _ = states_inputs(fs, poly_derivatives(p, T, n, s))
    np.testing.assert_allclose(sol.sol(s * T), x_flat, atol=1e-6)


def test_pendulum_rest_to_rest_piece_sec_12_1() -> None:
    """0 -> 1 m in 8 s: s^5 (70 s^4 - 315 s^3 + 540 s^2 - 420 s + 126), 10.53 V peak.

    The minimal-degree rest-to-rest piece of methods-tracking §2.1 ("[R] caveat");
    its peak input is a regression value (the thesis's rho = 0.7 is not reproduced).
    """
    A, b = pendulum.linearised()
    fs = flat_system(A, b, lead=1)
    y0 = boundary_flat(fs, np.zeros(4), 0.0)
    ye = boundary_flat(fs, np.array([0.0, 1.0, 0.0, 0.0]), 0.0)
    p = hermite_coefficients(y0, ye, 8.0)
    np.testing.assert_allclose(p, [0, 0, 0, 0, 0, 126, -420, 540, -315, 70], atol=1e-8)
    _, u = states_inputs(fs, poly_derivatives(p, 8.0, 4, 20001))
    assert np.max(np.abs(u)) == pytest.approx(10.53, abs=5e-3)


def test_ts_flatness_examples_e01_e02() -> None:
    """App. E: Ex. E.0.1 (constant Psi = I, Thm E.0.1) and Ex. E.0.2 (Psi_i vertex
    dependent, [[1, 0], [theta_i, 1]], Thm E.0.2); y_f = x1 in both."""
    from tsstudio.tracking.flatness import ts_flatness

    b = np.array([[0.0, 1.0], [0.0, 1.0]])
    # Ex. E.0.1: Q_s = [[0, 1], [1, theta]] for theta in {1, 2}
    A1 = np.array([[[0.0, 1.0], [-1.0, 1.0]], [[0.0, 1.0], [-3.0, 2.0]]])
    e1 = ts_flatness(A1, b)
    np.testing.assert_allclose(e1.psi, [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(e1.Psi, np.stack([np.eye(2)] * 2), atol=1e-12)
    assert e1.constant and e1.theorem == "E.0.1"
    # Ex. E.0.2: A = [[theta, 1], [0, 1]], theta in {f_min, f_max} = {1, 3}
    A2 = np.array([[[1.0, 1.0], [0.0, 1.0]], [[3.0, 1.0], [0.0, 1.0]]])
    e2 = ts_flatness(A2, b)
    np.testing.assert_allclose(e2.psi, [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(e2.Psi[0], [[1.0, 0.0], [1.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(e2.Psi[1], [[1.0, 0.0], [3.0, 1.0]], atol=1e-12)
    assert not e2.constant and e2.theorem == "E.0.2"


def test_ts_flatness_rejects_differing_flat_outputs() -> None:
    from tsstudio.tracking.flatness import ts_flatness

    A = np.array([[[0.0, 1.0], [0.0, 0.0]], [[0.0, 1.0], [0.0, 0.0]]])
    b = np.array([[0.0, 1.0], [1.0, 1.0]])  # vertex 1 has y_f = x1 - x2
    with pytest.raises(SpecError, match=r"model\.vertex\[1\].*no common flat"):
        ts_flatness(A, b)
    with pytest.raises(SpecError, match=r"model\.vertex\[0\].*not flat"):
        ts_flatness(np.zeros((1, 2, 2)), np.array([[0.0, 1.0]]))
