"""``tsstudio.tracking.plan``: the trajectory presets, rate limits and replanning."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.presets import TrajectoryScene, get_preset, preset_names, trajectory_names
from tsstudio.tracking.plan import Plan, pendulum_plant, plan, replan
from tsstudio.tracking.waypoints import algorithm_821, make_plant, sample


def _scene(name: str) -> TrajectoryScene:
    scene = get_preset(name).spec
    assert isinstance(scene, TrajectoryScene)
    return scene


def test_trajectory_presets_are_listed() -> None:
    assert trajectory_names() == [
        "pendulum/trajectory",
        "ballbot/waypoints",
        "vtol/evasive-trajectory",
    ]
    for name in trajectory_names():
        assert name in preset_names()
        assert _scene(name).name == name


def test_pendulum_flat_output_o4() -> None:
    """O4: Ex. 2.5.1 on (12.1) gives y_f = x - (4/3) a phi = x - 0.25667 phi."""
    fs = pendulum_plant().subsystems[0]
    np.testing.assert_allclose(fs.psi, [-4.0 / 3.0 * 0.1925, 1.0, 0.0, 0.0], atol=1e-4)
    assert -fs.psi[0] == pytest.approx(0.25667, abs=1e-4)


def test_pendulum_trajectory() -> None:
    p = plan(_scene("pendulum/trajectory"))
    assert isinstance(p, Plan) and p.kind == "pendulum-trajectory"
    # 0 -> 1 m -> 0, rest at the reversal, each piece on 95-100 % of 8.4 V
    np.testing.assert_array_equal(p.waypoints[:, 0], [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(p.velocities, 0.0)
    assert p.limits == {"u": pytest.approx(8.4)}
    assert 0.95 <= p.peak[list(p.constraint_names).index("u")] <= 1.0
    assert np.max(np.abs(p.u)) <= 8.4
    assert p.total_time == pytest.approx(20.0, abs=0.5)
    i = p.state_names.index("x")
    assert p.x[i, 0] == 0.0 and p.x[i, -1] == pytest.approx(0.0, abs=1e-9)
    # the cart x = y_f + 0.25667 phi overshoots the monotone flat output a little
    assert 1.0 <= np.max(p.x[i]) <= 1.0 + 1e-4
    # the degree-9 pieces: 10 coefficients (Sigma_{i=0}^{9} p_i t^i, (12.2))
    assert len(p.json["pieces"][0]["coefficients"][0]) == 10
    # the thesis's 8 s needs 10.53 V (methods-tracking §2.1), shown as a note
    assert any("10.53 V" in n and "0.88" in n for n in p.notes)
    # u_dot is the time derivative of u
    k = slice(5, 495)
    np.testing.assert_allclose(
        np.gradient(p.u[0, :500], p.t[:500])[k], p.u_dot[0, k], rtol=0, atol=2e-3
    )


def test_rate_limit_binds_and_is_kept() -> None:
    """A rate limit |u_dot_T| <= 0.7 * 2 V/s (order-1 constraints) lengthens the
    pieces and is kept on a fine grid."""
    free = algorithm_821(pendulum_plant(), np.array([[0.0], [1.0]]))
    rated = pendulum_plant(rate_limit=2.0)
    assert rated.order == 1 and rated.constraints[-1].name == "u_dot"
    res = algorithm_821(rated, np.array([[0.0], [1.0]]))
    assert res.total_time > free.total_time * 1.2
    assert 0.95 <= res.peak[-1] <= 1.0
    t, x, u = sample(rated, res, per_piece=20000)
    du = np.gradient(u[0], t)
    assert np.max(np.abs(du)) <= 1.4 * (1 + 1e-3)
    with pytest.raises(SpecError, match="rate_limit"):
        pendulum_plant(rate_limit=0.0)
    with pytest.raises(SpecError, match=r"constraints\['nope'\]"):
        A = np.array([[0.0, 1.0], [0.0, 0.0]])
        make_plant(
            [(A, np.array([0.0, 1.0]), 0)],
            np.eye(1),
            ("x", "v"),
            ("u",),
            {},
            {"u": 1},
            {"nope": 1.0},
        )


def test_optimiser_keeps_rate_limits() -> None:
    from tsstudio.tracking.optimise import optimise

    plant = pendulum_plant(rate_limit=2.0)
    W = np.array([[0.0], [0.5], [1.0]])
    first = algorithm_821(plant, W)
    best, _ = optimise(plant, W, initial=first, budget=10.0)
    assert best.total_time <= first.total_time + 1e-9
    t, x, u = sample(plant, best, per_piece=20000)
    assert np.max(np.abs(u)) <= 8.4 * (1 + 1e-6)
    for tk, uk in zip(t.reshape(-1, 20000), u[0].reshape(-1, 20000), strict=True):
        assert np.max(np.abs(np.gradient(uk, tk))) <= 1.4 * (1 + 2e-3)


def test_ballbot_plan_matches_algorithm_821() -> None:
    p = plan(_scene("ballbot/waypoints"))
    assert p.total_time == pytest.approx(43.75, abs=1e-6)
    assert p.path.shape == (p.t.size, 2)
    np.testing.assert_allclose(p.path[0], [-2.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(p.path[-1], [12.0, 0.0], atol=1e-9)
    assert set(p.limits) == {"u1", "u2", "u3"} and p.rate_limits == {}
    assert any("0.30184" in n and "0.35" in n for n in p.notes)  # O18
    assert np.max(p.peak) <= 1.0


def test_vtol_plan() -> None:
    p = plan(_scene("vtol/evasive-trajectory"))
    assert p.total_time == pytest.approx(10.0, abs=0.05)
    assert p.limits == {"v1": 15.0, "v2": 15.0}
    assert p.rate_limits == {"v1": 30.0, "v2": 30.0}
    assert np.max(np.abs(p.u[0])) == pytest.approx(14.97, abs=0.05)
    assert np.max(np.abs(p.u_dot)) <= 5.0
    with pytest.raises(SpecError, match="optimise"):
        plan(_scene("vtol/evasive-trajectory"), optimise=True)
    with pytest.raises(SpecError, match="replan"):
        replan(_scene("vtol/evasive-trajectory"), p, 5.0)


def test_replan_continues_the_plan() -> None:
    scene = _scene("ballbot/waypoints")
    p = plan(scene)
    t = 15.0
    q = replan(scene, p, t)
    assert q.replanned_at == t
    # before t it is the old plan; at t it starts from x_T(t)
    keep = p.t < t
    np.testing.assert_array_equal(q.t[: keep.sum()], p.t[keep])
    np.testing.assert_allclose(q.x[:, keep.sum()], p.at(t)[0], atol=2e-3)
    np.testing.assert_allclose(q.path[-1], [12.0, 0.0], atol=1e-9)
    assert np.all(np.diff(q.t) >= 0.0)
    assert np.max(q.peak) <= 1.0 and np.max(np.abs(q.u)) <= 8.0 * (1 + 1e-9)
    assert len(q.waypoints) == len(p.waypoints) + 0  # passed ones kept, rest replanned
    # a moved remaining waypoint is used
    moved = np.array(p.waypoints[2:], dtype=float)
    moved[0] += [0.5, -0.5]
    r = replan(scene, p, t, remaining=moved)
    np.testing.assert_allclose(r.waypoints[-len(moved) :], moved)
    with pytest.raises(SpecError, match=r"t: must be inside"):
        replan(scene, p, 100.0)


@pytest.mark.parametrize(
    ("waypoints", "field"),
    [
        ([[0.0, 0.0], [np.nan, 1.0]], r"waypoints\[1\]\[0\]: must be a finite number"),
        ([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0]], r"waypoints\[2\]: equal"),
        ([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], r"waypoints: need .* of shape \(2, 3\)"),
    ],
)
def test_bad_waypoints_name_the_field(waypoints, field) -> None:  # noqa: ANN001
    with pytest.raises(SpecError, match=field):
        plan(_scene("ballbot/waypoints"), waypoints=waypoints)


def test_unreachable_constraint_names_it() -> None:
    scene = dataclasses.replace(_scene("ballbot/waypoints"), tilt_limit_deg=1e-9)
    with pytest.raises(SpecError, match=r"constraints\['(alpha|beta)'\].*unreachable"):
        plan(scene)
    with pytest.raises(SpecError, match="budget"):
        plan(_scene("ballbot/waypoints"), optimise=True, budget=0.0)


@pytest.mark.parametrize(
    ("waypoints", "field"),
    [
        (
            [[100.0, 100.0], [np.nan, 1.0]],
            r"waypoints\[1\]\[0\]: must be a finite number",
        ),
        ([[100.0, 100.0], [100.0, 100.0]], r"waypoints\[1\]: equal"),
        ([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], r"waypoints: the evasive manoeuvre"),
    ],
)
def test_vtol_bad_waypoints_name_the_field(waypoints, field) -> None:  # noqa: ANN001
    with pytest.raises(SpecError, match=field):
        plan(_scene("vtol/evasive-trajectory"), waypoints=waypoints)


@pytest.mark.parametrize("t", [5.0, 15.0, 19.0, 21.0, 40.0])
def test_replan_on_the_plan_returns_about_the_plan(t) -> None:  # noqa: ANN001
    """Replanning from x_T(t) through the same waypoints keeps the plan's
    velocities and starts the first bisection at the time the plan had left:
    about the plan's own total (the walk found +18 s, or a refusal at 19 s,
    before), every constraint kept."""
    scene = _scene("ballbot/waypoints")
    p = plan(scene)
    q = replan(scene, p, t)
    assert abs(q.total_time - p.total_time) <= 0.05 * p.total_time
    assert np.max(q.peak) <= 1.0


def test_infeasible_waypoint_velocity_is_halved() -> None:
    """A waypoint whose computed velocity makes the next piece infeasible for
    every duration (pitfall 2): the velocity is halved until the piece is
    feasible (found by clicking (6.841, 1.359) in the studio)."""
    W = [(-2.0, 0.0), (0.0, 4.0), (6.841, 1.359), (10.0, 5.0), (12.0, 0.0)]
    p = plan(_scene("ballbot/waypoints"), waypoints=W)
    assert 3 in p.result.clamped
    assert np.max(p.peak) <= 1.0
    np.testing.assert_allclose(p.path[-1], [12.0, 0.0], atol=1e-9)
