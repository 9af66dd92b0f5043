"""T-S modelling (2.5)-(2.20): SE-NL bounds and vertices, blending, LO, augmentation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tsstudio.errors import SpecError
from tsstudio.model.actuator import augment
from tsstudio.model.local import local_model
from tsstudio.model.sector import sector_model
from tsstudio.model.tsmodel import blend
from tsstudio.plants.textbook import ex_9_2_1
from tsstudio.presets import PENDULUM_UOD


def test_ex_2_1_2_bounds_and_vertices(textbook_212):
    # O2, Ex. 2.1.2: theta1 in [-5, 8] on |x1| <= 1, |x2| <= 6 (the thesis's -4
    # is inconsistent with the stated box), theta2 in [e^-1, e]. Exact / 1e-2.
    model = sector_model(textbook_212, {"x1": 1.0, "x2": 6.0})
    t1, t2 = model.bounds
    assert (t1.lo, t1.hi) == pytest.approx((-5.0, 8.0), abs=1e-9)
    assert (t2.lo, t2.hi) == pytest.approx((np.exp(-1), np.e), abs=1e-9)
    assert round(t2.hi, 2) == 2.72 and round(t2.lo, 2) == 0.37
    # (2.14) with max-first order: A1 = A3 (theta1 max), A2 = A4; b1 = b2, b3 = b4
    A, B = model.A, model.B
    assert A[0, 0, 0] == pytest.approx(8.0) and A[2, 0, 0] == pytest.approx(8.0)
    assert A[1, 0, 0] == pytest.approx(-5.0) and A[3, 0, 0] == pytest.approx(-5.0)
    assert B[0, 1, 0] == pytest.approx(np.e) and B[1, 1, 0] == pytest.approx(np.e)
    assert B[2, 1, 0] == pytest.approx(np.exp(-1))
    # with x2 in [-5, 6] the thesis's -4 comes out
    alt = sector_model(textbook_212, {"x1": 1.0, "x2": (-5.0, 6.0)})
    assert alt.bounds[0].lo == pytest.approx(-4.0, abs=1e-9)


def test_ex_2_2_3_min_first_order(textbook_223):
    # (2.45): A1 = theta_min = 1, A2 = theta_max = 1 + 1.6^2 = 3.56
    model = sector_model(textbook_223, {"x1": 1.6})
    assert model.A[:, 1, 1] == pytest.approx([1.0, 3.56])
    assert model.common_B


def test_ex_9_2_1_exogenous_premises():
    # O9, Ex. 9.2.1: theta1 in [1, 2], theta2 in [1, 3], r = 4
    model = sector_model(ex_9_2_1(), {"x1T": (0.0, 1.0), "x2T": (1.0, 2.0)})
    (t1, t2) = model.bounds
    assert (t1.lo, t1.hi) == pytest.approx((1.0, 2.0))
    assert (t2.lo, t2.hi) == pytest.approx((1.0, 3.0))
    assert model.r == 4


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-0.44, 0.44),
    st.floats(-3, 3),
    st.floats(-5, 5),
    st.floats(-6.28, 6.28),
    st.floats(-20, 20),
)
def test_pendulum_ts_model_is_exact_in_uod(phi, x, xd, phid, u):
    # Def. 2.1.1: sum_i h_i (A_i x + B_i u) = f(x, u) inside the UoD
    from tsstudio.plants.pendulum import make_plant

    plant = make_plant()
    model = sector_model(plant, PENDULUM_UOD)
    X = np.array([[phi, x, xd, phid]])
    h = model.weights(X)
    assert h.sum() == pytest.approx(1.0) and h.min() >= 0
    ts = blend(h, model.A)[0] @ X[0] + blend(h, model.B)[0] @ [u]
    assert ts == pytest.approx(
        plant.vector_field(X, np.array([[u]]))[0], rel=1e-9, abs=1e-9
    )


def test_weights_are_convex_outside_uod(textbook_212, rng):
    model = sector_model(textbook_212, {"x1": 1.0, "x2": 6.0})
    X = rng.uniform(-30, 30, size=(1000, 2))
    h = model.weights(X)
    assert h.min() >= 0 and np.allclose(h.sum(axis=1), 1.0)


def test_bad_uod_is_refused(textbook_223):
    with pytest.raises(SpecError, match=r"uod\.x1"):
        sector_model(textbook_223, {"x1": -1.0})
    with pytest.raises(SpecError, match=r"uod\.x1 is missing"):
        sector_model(textbook_223, {})


def test_local_model_linearises_at_operating_points(pendulum):
    pts = np.zeros((5, 4))
    pts[:, 0] = np.linspace(-0.4, 0.4, 5)  # not equilibria: affine terms appear
    model = local_model(pendulum, "phi", pts, shape="trapezoid", plateau=0.2)
    assert model.r == 5
    x0 = pts[2]
    f = lambda x: pendulum.vector_field(x[None], np.zeros((1, 1)))[0]  # noqa: E731
    e = 1e-5
    J = np.column_stack([(f(x0 + e * d) - f(x0 - e * d)) / (2 * e) for d in np.eye(4)])
    assert model.A[2] == pytest.approx(J, abs=1e-5)
    # at the cores the model reproduces f exactly (weight 1 on that rule)
    for i in range(5):
        h = model.weights(pts[i : i + 1])
        assert h[0, i] == pytest.approx(1.0)
        fx = model.A[i] @ pts[i] + model.a[i]
        assert fx == pytest.approx(f(pts[i]), abs=1e-8)
    z = np.linspace(-0.5, 0.5, 101)[:, None] * np.array([[1, 0, 0, 0]])
    h = model.weights(z)
    assert np.allclose(h.sum(axis=1), 1.0) and h.min() >= 0


def test_augment_structure_3_12(textbook_223):
    model = augment(sector_model(textbook_223, {"x1": 1.6}), [50.0])
    assert model.n == 3 and model.state_names == ("x1", "x2", "u")
    assert model.A[1, :, 2].tolist() == [0.0, 1.0, 0.0]  # B_i as the last column
    assert np.all(model.A[:, 2, :] == 0)
    assert model.B[0, :, 0].tolist() == [0.0, 0.0, 1.0] and model.common_B
    assert model.actuator.K.tolist() == [[0.0, 0.0, -50.0]]
    with pytest.raises(SpecError, match="tau"):
        augment(sector_model(textbook_223, {"x1": 1.6}), [0.0])
