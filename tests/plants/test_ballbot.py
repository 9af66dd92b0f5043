"""The Ballbot's models (App. C.2) and the thesis numbers they reproduce (O1-O3,
O17)."""

from __future__ import annotations

import numpy as np
import pytest

from tsstudio.plants import ballbot as bb


def test_o1_stationary_speed_at_8_volts():
    """O1: 8 V worst-case motor voltage allows 0.7732 m/s (thesis 0.77 m/s)."""
    v, heading = bb.max_stationary_speed(8.0)
    assert v == pytest.approx(0.7732, abs=5e-4)
    assert abs(v - 0.77) <= 0.005
    # bound as along y (motor 1 alone): 10.346 V per m/s, every 60 deg from 90 deg
    assert np.cos(3 * heading) == pytest.approx(0.0, abs=1e-6)
    assert np.max(np.abs(bb.stationary_input([0.0, 1.0]))) == pytest.approx(
        10.346, abs=2e-3
    )
    # along x the same 8 V allow more (0.893 m/s)
    assert 8.0 / np.max(np.abs(bb.stationary_input([1.0, 0.0]))) == pytest.approx(
        0.893, abs=2e-3
    )


def test_o2_damping_ratio_and_pcu_matrix():
    """O2: pA/vA damping = (k2 + 0.8)/(k2 + 0.1) = 1.66301, k2 from Table C.3."""
    p = bb.DEFAULT
    assert p.k2 == pytest.approx(0.95579, abs=1e-5)
    assert p.k1 == pytest.approx(1.16384, abs=1e-5)
    assert p.k_E == pytest.approx(0.019099, abs=1e-6)
    r = bb.damping_ratio()
    assert r == pytest.approx(1.66301, abs=2e-4)
    for (i, j), (k, l) in {
        (4, 4): (2, 2),
        (4, 7): (2, 5),
        (6, 5): (4, 3),
        (6, 6): (4, 4),
    }.items():
        assert bb.PCU_A[i, j] / bb.VCU_A[k, l] == pytest.approx(r, abs=5e-6)
    A, _ = bb.planar_matrices(p.d_rot_pcu)
    assert np.max(np.abs(A - bb.PCU_A)) < 1e-4  # (C.4) from (C.6) and O2
    A, _ = bb.planar_matrices(p.d_rot_vcu)
    sub = np.ix_(range(2, 8), range(2, 8))
    assert np.array_equal(A[sub], bb.VCU_A)


def test_o3_transformation_unit_reduces_the_limit_to_9_75_volts():
    """O3 (Rmk 7.2.1): 11.3 V over the worst gain of A~(gamma): 9.786 (9.75 +- 0.05)."""
    g = bb.transformation_gain(720)
    assert g == pytest.approx(2 / np.sqrt(3), abs=1e-6)
    assert 11.3 / g == pytest.approx(9.75, abs=0.05)
    # the transformation (7.23) makes the yawed robot move as the unyawed one
    _, B = bb.pcu_model()
    for gamma in (0.3, 1.7, -2.9):
        R = bb.rotation(gamma, bb.PCU_PAIRS, 8)
        At = bb.transformation(gamma)
        assert np.max(np.abs(R @ B @ At - B)) < 1e-12
        assert np.allclose(At.sum(axis=0), 1.0)  # the common mode (yaw) is kept


def test_o17_stationary_motion_has_zero_tilt():
    """O17: b4/b3 = -3.31306 against the damping-column ratio 3.31299 (both models)."""
    b, a = bb.tilt_ratio()
    assert b == pytest.approx(-3.31306, abs=1e-4)
    assert a == pytest.approx(-3.31299, abs=1e-4)
    assert bb.PCU_A[7, 4] / bb.PCU_A[4, 4] == pytest.approx(a, abs=1e-4)
    N, U = bb.vcu_equilibria()
    A, B = bb.vcu_model()
    assert np.max(np.abs(A @ N + B @ U)) < 1e-10  # exact equilibria
    assert np.max(np.abs(N[:2])) < 1e-4  # tilt per m/s: zero to print precision
    assert np.allclose(U.sum(axis=0), 0.0, atol=1e-12)


def test_models_are_rotation_symmetric_and_the_common_mode_only_yaws():
    A, B = bb.pcu_model()
    for gamma in (0.1, 2.0):
        R = bb.rotation(gamma, bb.PCU_PAIRS, 8)
        assert np.max(np.abs(R @ A - A @ R)) == 0.0
    R120 = bb.rotation(2 * np.pi / 3, bb.PCU_PAIRS, 8)
    assert np.max(np.abs(R120 @ B[:, 0] - B[:, 1])) < 1e-12
    assert np.max(np.abs(B @ np.ones(3))) < 1e-12  # sum u = 0 pitfall removed
    # within print precision of (C.7) and of the rebuilt (C.5) = [0; rows 3..6 of vB]
    assert np.max(np.abs(bb.vcu_model()[1] - bb.VCU_B)) < 1e-4
    assert np.max(np.abs(B[4:] - bb.VCU_B[2:])) < 1e-4 and not np.any(B[:4])
    # T2 (12.8) and its inverse with u~3 = 0
    u = np.array([1.3, -0.4, -0.9])
    ut = bb.T2 @ u
    assert ut[2] == pytest.approx(0.0)
    assert np.allclose([ut[1] / 3, ut[0] / 2 - ut[1] / 6, -ut[0] / 2 - ut[1] / 6], u)


def test_vector_field_yaw_sign_and_rotated_push():
    x = np.zeros((2, 11))
    x[1, 4] = np.pi / 2
    u = np.array([[-1.0, -1.0, -1.0], [0.0, 1.0, -1.0]])
    f = bb.vector_field(x, u, 0.1)
    # a negative common voltage yaws positively (the YACU gain -1 V/rad, (7.20))
    assert f[0, 10] > 0 and np.max(np.abs(f[0, bb.PCU_INDEX])) < 1e-12
    # u2 - u3 pushes along -x at gamma = 0; turned by 90 deg it pushes along -y
    f0 = bb.vector_field(np.zeros((1, 11)), u[1:], 0.1)[0]
    assert f0[5] < 0 and abs(f0[6]) < 1e-12
    assert f[1, 6] == pytest.approx(f0[5]) and abs(f[1, 5]) < 1e-12
    A3, _ = bb.yaw_matrices(0.1)
    lam = np.linalg.eigvals(A3).real
    assert np.max(lam) == pytest.approx(0.0, abs=1e-9) and np.sum(lam < 0) == 2


def test_wheels_at_120_degrees():
    w = bb.wheel_angles(0.0)
    assert w[0] == 0.0 and np.allclose(np.diff(w), 2 * np.pi / 3)
    assert np.allclose(bb.wheel_angles(0.5) - w, 0.5)
