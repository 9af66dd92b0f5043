"""The Trajectory panel (issue 13): the trajectory presets open in the studio,
the waypoint table and plane clicks are checked by ``plan``, Generate /
Optimise / Replan show what ``tracking.plan`` gives, refusals change nothing,
and the scene's geometry (planes, VTOL pose, arrows, use of the limits)."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from tests.helpers import wait_for
from tsstudio.panels import trajectory as panel
from tsstudio.panels.plots import TABS
from tsstudio.presets import get_preset
from tsstudio.scene.trajectory import (
    OFFSET,
    STRIP_Z,
    VTOL_SCALE,
    arrow_segments,
    from_world,
    passed_count,
    plane_point,
    to_world,
    use_series,
    vtol_pose,
)
from tsstudio.tracking.plan import plan, replan


def _quat_matrix(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


# -- geometry (no server) --------------------------------------------------------------
@pytest.mark.parametrize("kind", ["ballbot-waypoints", "vtol-evasive"])
def test_plane_maps_round_trip_and_a_ray_meets_the_plane(kind):
    p = np.array([[100.0, 120.0], [-3.0, 4.5]])
    np.testing.assert_allclose(from_world(kind, to_world(kind, p)), p)
    target = to_world(kind, p[:1])[0] + np.asarray(OFFSET)
    origin = target + np.array([0.3, -5.0, 2.0])
    assert plane_point(kind, origin, target - origin) == pytest.approx(tuple(p[0]))
    assert plane_point(kind, origin, origin - target) is None  # pointing away


def test_vtol_in_the_vertical_plane_and_its_roll():
    """The plane's y is the world's z (x-z plane, 10 m per unit); theta > 0
    turns the thrust (body z) towards -x, as x'' = -u1 sin(theta) (12.14)."""
    pos, q = vtol_pose(150.0, 120.0, 0.3)
    np.testing.assert_allclose(pos, [150 * VTOL_SCALE, 0.0, 120 * VTOL_SCALE])
    up = _quat_matrix(q) @ [0.0, 0.0, 1.0]
    np.testing.assert_allclose(up, [-np.sin(0.3), 0.0, np.cos(0.3)], atol=1e-12)


def test_arrows_follow_the_waypoint_velocities():
    W = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    V = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.5]])
    segs = arrow_segments("ballbot-waypoints", W, V)
    assert segs.shape == (6, 2, 3)  # two arrows, shaft and two barbs each
    shafts = segs[::3]
    np.testing.assert_allclose(shafts[:, 0, :2], W[1:])
    d = shafts[:, 1, :2] - shafts[:, 0, :2]
    np.testing.assert_allclose(np.linalg.norm(d[0]), 0.12 * 4.0)  # the longest
    np.testing.assert_allclose(d[1] / np.linalg.norm(d[1]), [0.0, 1.0])
    assert np.linalg.norm(d[1]) == pytest.approx(0.5 * np.linalg.norm(d[0]))


@pytest.mark.parametrize(
    "name", ["ballbot/waypoints", "pendulum/trajectory", "vtol/evasive-trajectory"]
)
def test_use_of_every_limit_peaks_at_the_plans_peak(name):
    p = plan(get_preset(name).spec)
    use = use_series(p)
    assert tuple(use) == tuple(p.constraint_names)
    peaks = np.array([np.max(use[n]) for n in p.constraint_names])
    np.testing.assert_allclose(peaks, p.peak, rtol=2e-3)


# -- the panel (headless server) -------------------------------------------------------
def test_open_each_trajectory_preset_and_generate(make_ui):
    ui = make_ui()
    for name in ("ballbot/waypoints", "pendulum/trajectory", "vtol/evasive-trajectory"):
        ui.plant.preset.value = name
        s = ui.session
        scene = get_preset(name).spec
        assert s.trajectory == scene and isinstance(ui.sim, panel.TrajectoryHandles)
        assert ui.trajectory_view.kind == scene.kind and ui.pendulum is None
        assert panel.generate(ui, ui.sim)
        want = plan(scene)
        got = s.trajectory_plan
        assert got.total_time == pytest.approx(want.total_time, rel=1e-12)
        np.testing.assert_allclose(got.peak, want.peak, rtol=1e-9)
        text = ui.sim.summary.content
        assert f"**total time {want.total_time:.4f} s**" in text
        for n, r in zip(want.constraint_names, want.peak, strict=True):
            assert f"| {n} | {100 * r:.2f} % |" in text
        for note in want.notes:
            assert f"- {note}" in text
        assert {"input", "rate", "level", "states"} <= set(ui.plots)
        assert ui.trajectory_view.path is not None
    # the Ballbot's note shows the computed coefficient beside the thesis's
    ui.plant.preset.value = "ballbot/waypoints"
    panel.generate(ui, ui.sim)
    assert "0.30184" in ui.sim.summary.content and "0.35" in ui.sim.summary.content
    # the VTOL's rate plot has its +-30 limits
    ui.plant.preset.value = "vtol/evasive-trajectory"
    panel.generate(ui, ui.sim)
    labels = [s_["label"] for s_ in ui.plots["rate"].series]
    assert "+v1_dot max" in labels and "-v2_dot max" in labels
    # back to a design preset: the trajectory scene goes, the pendulum comes
    ui.plant.preset.value = "pendulum/exp-1"
    assert ui.session.trajectory is None and ui.trajectory_view is None
    assert ui.pendulum is not None


def test_move_a_waypoint_in_the_table_then_generate(make_ui):
    ui = make_ui("ballbot/waypoints")
    h, s = ui.sim, ui.session
    assert panel.generate(ui, h)
    before = s.trajectory_plan
    h.select.value = "3"
    assert (h.x.value, h.y.value) == ("5", "10")
    h.x.value, h.y.value = "6", "8"
    h.apply.value = True
    W = [list(w) for w in get_preset("ballbot/waypoints").spec.waypoints]
    W[2] = [6.0, 8.0]
    assert [list(w) for w in s.trajectory.waypoints] == W
    assert "| 3 | 6 | 8 |" in h.table.content
    assert s.trajectory_plan is before and "Generate to plan" in h.summary.content
    h.generate.value = True
    want = plan(s.trajectory)
    assert s.trajectory_plan.total_time == pytest.approx(want.total_time)
    assert want.total_time != pytest.approx(before.total_time)
    for n, r in zip(want.constraint_names, want.peak, strict=True):
        assert f"| {n} | {100 * r:.2f} % |" in h.summary.content
    np.testing.assert_allclose(s.trajectory_plan.waypoints[2], [6.0, 8.0])


def _state(ui):
    h = ui.sim
    return (
        ui.session.trajectory,
        ui.session.trajectory_plan,
        h.table.content,
        h.summary.content,
        ui.trajectory_view.path,
    )


def test_refusals_name_the_field_and_change_nothing(make_ui):
    ui = make_ui("ballbot/waypoints")
    h = ui.sim
    assert panel.generate(ui, h)
    kept = _state(ui)
    h.select.value = "2"
    h.x.value = "nan"
    h.apply.value = True
    assert "waypoints[1][0]: must be a finite number, got nan" in h.status.content
    assert _state(ui) == kept
    h.x.value, h.y.value = "-2", "0"  # equal to waypoint 1
    h.apply.value = True
    assert "waypoints[1]: equal to waypoints[0]" in h.status.content
    assert _state(ui) == kept
    h.x.value = "two"
    h.apply.value = True
    assert "waypoints[1] x = 'two': not a number" in h.status.content
    h.limits["tilt_limit_deg"].value = "1e-9"
    h.generate.value = True
    assert "constraints['alpha']: unreachable" in h.status.content
    assert _state(ui) == kept
    h.limits["tilt_limit_deg"].value = "95"
    h.generate.value = True
    assert "constraints['tilt'] = '95'" in h.status.content
    assert "must be in (0, 90)" in h.status.content
    h.limits["tilt_limit_deg"].value = "10"
    h.limits["u_limit"].value = "-1"
    h.generate.value = True
    assert "must be in (0, 12]" in h.status.content
    assert _state(ui) == kept
    assert any(n[2] == "red" and "nothing changed" in n[1] for n in ui.client.notes)


def test_pendulum_rho_out_of_range_is_the_engines_message(make_ui):
    ui = make_ui("pendulum/trajectory")
    h = ui.sim
    h.limits["rho"].value = "0.999"
    assert panel.generate(ui, h)  # inside (0, 1)
    assert ui.session.trajectory.rho == pytest.approx(0.999)
    kept = _state(ui)
    h.limits["rho"].value = "1"
    assert not panel.generate(ui, h)
    assert "constraints['rho'] = '1'" in h.status.content and _state(ui) == kept


def _click(ui, x, y):
    """A click on the plane mesh at plane point (x, y): viser's per-node click
    event with a slanted ray."""
    view = ui.trajectory_view
    cb = view.plane._impl.click_cb[0].callback
    target = to_world(view.kind, np.array([[x, y]]))[0] + np.asarray(OFFSET)
    origin = target + np.array([-0.5, -1.0, 4.0])
    cb(SimpleNamespace(ray_origin=tuple(origin), ray_direction=tuple(target - origin)))


def test_plane_clicks_append_or_move_a_waypoint(make_ui):
    ui = make_ui("ballbot/waypoints")
    s, h = ui.session, ui.sim
    n = len(s.trajectory.waypoints)
    _click(ui, 14.0, 3.0)
    assert len(s.trajectory.waypoints) == n + 1
    assert s.trajectory.waypoints[-1] == pytest.approx((14.0, 3.0), abs=2e-3)
    h.select.value = "2"
    _click(ui, 1.0, 3.0)
    assert s.trajectory.waypoints[1] == pytest.approx((1.0, 3.0), abs=2e-3)
    assert len(s.trajectory.waypoints) == n + 1
    kept = s.trajectory
    _click(ui, -2.0, 0.0)  # onto waypoint 1: two equal in a row, refused
    assert s.trajectory is kept and "equal to waypoints[0]" in h.status.content
    ui.plant.preset.value = "vtol/evasive-trajectory"
    ui.sim.select.value = "2"
    _click(ui, 180.0, 110.0)
    assert ui.session.trajectory.waypoints[1] == pytest.approx((180.0, 110.0), abs=2e-3)
    # the pendulum: a click on its strip (below the cart) moves a cart position
    ui.plant.preset.value = "pendulum/trajectory"
    ui.sim.select.value = "2"
    view = ui.trajectory_view
    target = to_world(view.kind, np.array([[0.6, 0.0]]))[0] + np.asarray(OFFSET)
    target[2] += STRIP_Z
    origin = target + np.array([-0.5, -1.0, 4.0])
    view.plane._impl.click_cb[0].callback(
        SimpleNamespace(ray_origin=tuple(origin), ray_direction=tuple(target - origin))
    )
    assert ui.session.trajectory.waypoints[1] == pytest.approx((0.6,), abs=2e-3)


def test_playback_moves_the_plant_along_the_reference(make_ui):
    ui = make_ui("ballbot/waypoints")
    assert panel.generate(ui, ui.sim)
    p = ui.session.trajectory_plan
    ui.player.playing = False
    ui.player.seek(20.0)
    view = ui.trajectory_view
    k = view.sample
    assert p.t[k] == pytest.approx(20.0, abs=p.t[1] - p.t[0] + 0.05)
    np.testing.assert_allclose(view.parts["ball"].position[:2], p.path[k], atol=1e-9)
    np.testing.assert_allclose(view.reference.position[:2], p.path[k], atol=1e-9)
    assert f"t = {p.t[k]:.3f} s" in ui.sim.clock.content


def test_replan_from_the_current_time(make_ui):
    ui = make_ui("ballbot/waypoints")
    h, s = ui.sim, ui.session
    assert panel.generate(ui, h)
    first = s.trajectory_plan
    ui.player.playing = False
    ui.player.seek(10.0)
    t = ui.player.t
    assert panel.replan(ui, h)
    want = replan(s.trajectory, first, t)
    got = s.trajectory_plan
    assert got.replanned_at == pytest.approx(t)
    assert got.total_time == pytest.approx(want.total_time)
    assert f"replanned at t = {t:.3f} s" in h.summary.content
    # an edited waypoint ahead is the one replanned through
    h.select.value = "4"
    h.x.value, h.y.value = "9", "6"
    h.apply.value = True
    ui.player.seek(12.0)
    t = ui.player.t
    assert passed_count(got, t) == 2
    assert panel.replan(ui, h)
    np.testing.assert_allclose(s.trajectory_plan.waypoints[3], [9.0, 6.0])
    # outside the trajectory: the engine's message, nothing changed
    kept = _state(ui)
    assert not panel.replan(ui, h, 0.0)
    assert "t: must be inside the trajectory" in h.status.content
    assert _state(ui) == kept


def test_optimise_beats_the_pattern_search(make_ui):
    ui = make_ui("ballbot/waypoints")
    h, s = ui.sim, ui.session
    h.optimise.value = True
    wait_for(lambda: "optimised" in h.status.content, timeout=60)
    p = s.trajectory_plan
    # the optimiser's own test holds it to 43.25 s; its budget may stop it
    # earlier on a busy machine, still below Algorithm 8.2.1's 43.75 s
    assert p.total_time < plan(s.trajectory).total_time
    assert np.all(p.peak <= 1.0 + 1e-6)
    assert p.method.startswith("optimiser") and p.method in h.summary.content


def test_constraint_fields_reach_the_plan(make_ui):
    ui = make_ui("ballbot/waypoints")
    h = ui.sim
    h.limits["u_limit"].value = "6"
    assert panel.generate(ui, h)
    want = plan(replace(get_preset("ballbot/waypoints").spec, u_limit=6.0))
    assert ui.session.trajectory_plan.total_time == pytest.approx(want.total_time)
    assert "| u1 |" in h.summary.content and "| 6 |" in h.summary.content


# -- a new user's walk (issue 14) ----------------------------------------------------
def test_pendulum_constraint_fields_ranges_and_last_valid_value(make_ui):
    ui = make_ui("pendulum/trajectory")
    h, scene = ui.sim, ui.session.trajectory
    # |phi_T| shown with two decimals; kept exactly while it shows the scene's
    assert h.limits["tilt_limit_deg"].value == f"{scene.tilt_limit_deg:.2f}" == "25.21"
    assert panel.generate(ui, h)
    assert ui.session.trajectory.tilt_limit_deg == scene.tilt_limit_deg
    assert ui.session.trajectory_plan.total_time == pytest.approx(
        plan(scene).total_time, rel=1e-12
    )
    kept = _state(ui)
    # u_max: Table C.1's (0, 45] V; 45 passes, 46 is refused and the field returns
    h.limits["u_limit"].value = "46"
    assert not panel.generate(ui, h)
    assert "constraints['u_limit'] = '46'" in h.status.content
    assert "must be in (0, 45]" in h.status.content and _state(ui) == kept
    assert h.limits["u_limit"].value == f"{scene.u_limit:.10g}"
    assert panel.generate(ui, h)  # the next Generate is not refused again
    # not a number: says so, not the range
    h.limits["tilt_limit_deg"].value = "abc"
    assert not panel.generate(ui, h)
    assert "constraints['tilt'] = 'abc'" in h.status.content
    assert "must be a number" in h.status.content
    assert "must be in" not in h.status.content
    assert h.limits["tilt_limit_deg"].value == "25.21"
    # refused by the engine (unreachable): the fields return as well
    h.limits["tilt_limit_deg"].value = "1e-9"
    assert not panel.generate(ui, h) and "unreachable" in h.status.content
    assert h.limits["tilt_limit_deg"].value == "25.21"
    h.limits["u_limit"].value = "45"
    assert panel.generate(ui, h)
    assert ui.session.trajectory.u_limit == 45.0
    assert h.limits["u_limit"].value == "45"


def test_new_append_fields_follow_the_choice_and_the_click(make_ui):
    ui = make_ui("ballbot/waypoints")
    h, s = ui.sim, ui.session
    h.select.value = "3"
    assert (h.x.value, h.y.value) == ("5", "10")
    h.select.value = panel.NEW
    assert (h.x.value, h.y.value) == ("", "")  # not the previous waypoint's
    _click(ui, 14.0, 3.0)
    assert h.select.value == panel.NEW
    assert (float(h.x.value), float(h.y.value)) == pytest.approx(
        s.trajectory.waypoints[-1]
    )
    assert s.trajectory.waypoints[-1] == pytest.approx((14.0, 3.0), abs=2e-3)
    h.select.value = "2"
    _click(ui, 1.0, 3.0)  # move the chosen one: the fields show it
    assert (float(h.x.value), float(h.y.value)) == pytest.approx(
        s.trajectory.waypoints[1]
    )


def test_plots_of_a_plan_position_and_switching_tab(make_ui):
    ui = make_ui("pendulum/trajectory")
    assert panel.generate(ui, ui.sim)
    labels = [s_["label"] for s_ in ui.plots["states"].series]
    assert labels == ["t [s]", "x [m]"]  # the pendulum's path has no y
    switching = [
        hint
        for (label, _, _), hint in zip(TABS, ui.plot_panel.hints, strict=True)
        if label == "Switching"
    ][0]
    assert switching.content == panel.NO_SWITCHING != panel.PLOT_HINT
    ui.plant.preset.value = "ballbot/waypoints"
    assert panel.generate(ui, ui.sim)
    labels = [s_["label"] for s_ in ui.plots["states"].series]
    assert labels == ["t [s]", "x [m]", "y [m]"]


def test_optimised_summary_beside_table_12_1_and_a_budget_stop():
    p = plan(get_preset("ballbot/waypoints").spec)
    assert "Table 12.1" not in panel.summary_text(p)
    opt = replace(p, method="optimiser (Powell ...; 12 evaluations, converged)")
    text = panel.summary_text(opt)
    assert "pattern search 43.25 s in 279.92 s" in text
    assert "Algorithm 8.2.1 44.93 s in 0.76 s" in text and "budget" not in text
    opt = replace(p, method="optimiser (Powell ...; 12 evaluations, budget)")
    assert (
        "stopped at the 5 s budget: the result is the best found so far"
        in panel.summary_text(opt)
    )
