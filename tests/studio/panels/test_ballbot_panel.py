"""The Ballbot in the studio (Sec. 7.2): the scene's poses (pure numpy), the set
points placed by floor clicks (refused when off the floor), and a run that fills
the read-outs and the unit timeline."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from tests.helpers import wait_for
from tsstudio.scene.ballbot import (
    BODY_HEIGHT,
    OFFSET,
    R_BALL,
    ballbot_meshes,
    ballbot_poses,
    body_rotation,
    floor_point,
    rolling_quaternions,
    wheel_contacts,
)


def _rot(wxyz):
    return trimesh.transformations.quaternion_matrix(wxyz)[:3, :3]


# -- poses ---------------------------------------------------------------------------
def test_ball_centre_is_at_r_b_above_the_floor():
    x = np.zeros((4, 11))
    x[:, 0] = [0.0, 0.5, 1.0, -2.0]
    x[:, 1] = [0.0, 0.2, -0.3, 4.0]
    p = ballbot_poses(x)
    for key in ("ball", "body"):
        wxyz, pos = p[key]
        assert wxyz.shape == (4, 4) and pos.shape == (4, 3)
        np.testing.assert_allclose(np.linalg.norm(wxyz, axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(pos[:, 2], R_BALL)
        np.testing.assert_allclose(pos[:, :2], x[:, :2])


def test_ball_rolls_without_slip():
    """A quarter turn's distance in +x turns the top of the ball to +x; a full
    turn's distance brings it back; rolling in +y turns the top to +y."""
    x = np.zeros((9, 11))
    x[:, 0] = np.linspace(0.0, 2 * np.pi * R_BALL, 9)
    wxyz, _ = ballbot_poses(x)["ball"]
    np.testing.assert_allclose(_rot(wxyz[2]) @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(_rot(wxyz[-1]), np.eye(3), atol=1e-12)
    q = rolling_quaternions(np.array([[0.0, 0.0], [0.0, np.pi * R_BALL / 2]]))
    np.testing.assert_allclose(_rot(q[1]) @ [0, 0, 1], [0, 1, 0], atol=1e-12)


def test_rolling_scan_equals_the_step_by_step_product():
    rng = np.random.default_rng(3)
    xy = np.cumsum(rng.normal(scale=0.05, size=(101, 2)), axis=0)
    q = rolling_quaternions(xy)
    R = np.eye(3)
    for k in range(1, len(xy)):
        d = xy[k] - xy[k - 1]
        n = np.hypot(*d)
        axis = np.array([-d[1], d[0], 0.0]) / n
        R = trimesh.transformations.rotation_matrix(n / R_BALL, axis)[:3, :3] @ R
        np.testing.assert_allclose(_rot(q[k]), R, atol=1e-9)


def test_tilt_signs_and_yaw():
    """beta > 0 (about y) leans the top towards +x, alpha > 0 (about x) towards
    -y (right-hand rule); yaw turns wheel 1 from +x to +y at gamma = pi/2, and
    the tilt stays in the world's planes whatever the yaw."""
    up = np.array([0.0, 0.0, 1.0])
    top = _rot(body_rotation(0.0, 0.1, 0.0)[0]) @ up
    assert top[0] == pytest.approx(np.sin(0.1)) and abs(top[1]) < 1e-12
    top = _rot(body_rotation(0.1, 0.0, 0.0)[0]) @ up
    assert top[1] == pytest.approx(-np.sin(0.1)) and abs(top[0]) < 1e-12
    w1 = wheel_contacts()[0]
    assert w1[0] > 0 and abs(w1[1]) < 1e-12  # wheel 1 in +x at gamma = 0
    assert np.degrees(np.arctan2(w1[0], w1[2])) == pytest.approx(45.0)  # eta_w
    turned = _rot(body_rotation(0.0, 0.0, np.pi / 2)[0]) @ w1
    assert turned[1] > 0 and abs(turned[0]) < 1e-12
    top = _rot(body_rotation(0.0, 0.1, np.pi / 2)[0]) @ up
    assert top[0] == pytest.approx(np.sin(0.1))
    # the poses take the angles from the trace's columns alpha, beta, gamma
    x = np.zeros((1, 11))
    x[0, 3] = 0.1
    wxyz, pos = ballbot_poses(x)["body"]
    assert (_rot(wxyz[0]) @ up)[0] == pytest.approx(np.sin(0.1))


def test_wheels_at_120_degrees_touch_the_ball():
    from tsstudio.plants.ballbot import wheel_angles

    c = wheel_contacts()
    np.testing.assert_allclose(np.linalg.norm(c, axis=1), R_BALL)
    az = np.arctan2(c[:, 1], c[:, 0]) % (2 * np.pi)
    np.testing.assert_allclose(az, wheel_angles(0.0) % (2 * np.pi), atol=1e-12)
    m = ballbot_meshes()
    top = m["frame"].bounds[1, 2] + R_BALL  # above the floor
    assert top == pytest.approx(2 * R_BALL + BODY_HEIGHT, abs=0.02)  # ~0.85 m
    assert m["ball_a"].bounds[1, 2] == pytest.approx(R_BALL, rel=1e-3)


def test_bad_trace_shape_is_refused():
    with pytest.raises(ValueError, match=r"trace_x: must be \(N, 11\)"):
        ballbot_poses(np.zeros((3, 8)))


def test_floor_point_of_a_ray():
    o = (1.0 + OFFSET[0], 2.0 + OFFSET[1], 5.0)
    assert floor_point(o, (0.0, 0.0, -1.0)) == pytest.approx((1.0, 2.0))
    assert floor_point(o, (1.0, 0.0, -1.0)) == pytest.approx((6.0, 2.0))
    assert floor_point(o, (1.0, 0.0, 0.0)) is None  # parallel
    assert floor_point(o, (0.0, 0.0, 1.0)) is None  # away from the floor
