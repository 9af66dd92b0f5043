"""Pendulum model (7.1)-(7.2), Table C.1: its linearisation and bounds."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tsstudio.model.sector import sector_model
from tsstudio.plants.pendulum import linearised
from tsstudio.presets import PENDULUM_UOD


def test_premise_bounds_on_uod_7_3(pendulum):
    # O10: theta1 in [0.0419719, 0.0421124], theta2_min 0.968044, theta3_min
    # 0.904752, |theta4| <= 2.676257; r = 16. Tolerance 1e-6.
    model = sector_model(pendulum, PENDULUM_UOD)
    b = {s.name: (s.lo, s.hi) for s in model.bounds}
    assert b["theta1"] == pytest.approx((0.0419719, 0.0421124), abs=1e-6)
    assert b["theta2"] == pytest.approx((0.968044, 1.0), abs=1e-6)
    assert b["theta3"] == pytest.approx((0.904752, 1.0), abs=1e-6)
    assert b["theta4"] == pytest.approx((-2.676257, 2.676257), abs=1e-6)
    assert model.r == 16


def test_linearisation_12_1():
    # O11: a31 = 0.18095, a33 = -142.0029, a41 = 38.9258, a43 = -553.2579,
    # b3 = 4.20281, b4 = 16.3746; eig {0, 6.1847, -6.1797, -142.0078}; 1e-4.
    A, b = linearised()
    assert A[2, 0] == pytest.approx(0.18095, abs=1e-4)
    assert A[2, 2] == pytest.approx(-142.0029, abs=1e-4)
    assert A[3, 0] == pytest.approx(38.9258, abs=1e-4)
    assert A[3, 2] == pytest.approx(-553.2579, abs=1e-4)
    assert b[2, 0] == pytest.approx(4.20281, abs=1e-4)
    assert b[3, 0] == pytest.approx(16.3746, abs=1e-4)
    eig = np.sort(np.linalg.eigvals(A).real)
    assert eig == pytest.approx(np.sort([0.0, 6.1847, -6.1797, -142.0078]), abs=1e-4)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-1.5, 1.5),
    st.floats(-2, 2),
    st.floats(-3, 3),
    st.floats(-10, 10),
    st.floats(-40, 40),
)
def test_explicit_field_equals_quasi_lpv_form(phi, x, xd, phid, u):
    from tsstudio.plants.pendulum import make_plant

    plant = make_plant()
    X = np.array([[phi, x, xd, phid]])
    U = np.array([[u]])
    th = plant.theta(plant.premises_of(X))
    lpv = plant.A_of(th)[0] @ X[0] + plant.B_of(th)[0] @ U[0]
    assert plant.vector_field(X, U)[0] == pytest.approx(lpv, rel=1e-10, abs=1e-10)


def test_equilibria_are_cart_positions(pendulum):
    # Sec. 6.4 / 7.1: every x* = [0, p, 0, 0] with u* = 0 is an equilibrium.
    X = np.zeros((5, 4))
    X[:, 1] = np.linspace(-1, 1, 5)
    f = pendulum.vector_field(X, np.zeros((5, 1)))
    assert np.abs(f).max() == 0.0
    assert pendulum.equilibrium_basis[:, 0].tolist() == [0, 1, 0, 0]
