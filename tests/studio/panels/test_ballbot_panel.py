"""The Ballbot in the studio (Sec. 7.2): the scene's poses (pure numpy), the set
points placed by floor clicks (refused when off the floor), and a run that fills
the read-outs and the unit timeline."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from tests.helpers import wait_for
from tsstudio.panels.verdict import BADGE
from tsstudio.scene.ballbot import (
    BODY_HEIGHT,
    OFFSET,
    R_BALL,
    ballbot_meshes,
    ballbot_poses,
    body_rotation,
    floor_point,
    point_labels,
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


# -- the panel (headless studio) -------------------------------------------------------
def _click(ui, x: float, y: float) -> None:
    """A click on the floor mesh at floor point (x, y): viser's per-node click
    event, its ray from 4 m above, slanted."""
    cb = ui.ballbot.floor._impl.click_cb[0].callback
    o = (x + OFFSET[0] - 0.5, y + OFFSET[1] - 1.0, OFFSET[2] + 4.0)
    cb(SimpleNamespace(ray_origin=o, ray_direction=(0.5, 1.0, -4.0)))


def test_floor_click_adds_or_moves_a_set_point(make_ui):
    ui = make_ui()
    ui.plant.preset.value = "ballbot/exp-linear"
    s = ui.session
    assert s.ballbot == "linear" and ui.ballbot is not None and ui.pendulum is None
    assert ui.cars is None and "Ballbot experiment (7.33)" in ui.plant.info.content
    pts = list(s.ballbot_points)
    assert len(pts) == 5 and (pts[1].x, pts[1].y) == (-9.0, 0.0)  # (7.33)
    _click(ui, 1.5, -0.5)
    assert len(s.ballbot_points) == 6
    new = s.ballbot_points[5]
    assert (new.x, new.y) == pytest.approx((1.5, -0.5))
    assert new.gamma == pts[4].gamma and new.after is None  # the previous yaw
    assert ui.sim.select.value == "new (append)"
    assert "| 6 | 1.5 | -0.5 | -30 | reached |" in ui.sim.table.content
    # a marker each, one label per place: 2, 3, 4 of (7.33) share (-9, 0)
    labels = [h for h in ui.ballbot.points if hasattr(h, "text")]
    assert len(ui.ballbot.points) - len(labels) == 6
    texts = sorted(h.text for h in labels)
    assert texts == sorted(
        t for _, _, t in point_labels([(p.x, p.y) for p in s.ballbot_points])
    )
    assert "2, 3, 4" in texts and len(labels) < 6
    # the floor's scale (top view): the 5 m lines labelled along two edges
    scale = [h.text for h in ui.ballbot.scale_labels]
    assert "x = -10 m" in scale and "y = 10 m" in scale and len(scale) == 10
    # with a set point chosen, a click moves it (its yaw and timing kept)
    ui.sim.select.value = "3"
    assert float(ui.sim.gamma.value) == pytest.approx(90.0)  # shown in degrees
    _click(ui, -8.0, 1.0)
    moved = s.ballbot_points[2]
    assert (moved.x, moved.y, moved.gamma, moved.after) == pytest.approx(
        (-8.0, 1.0, np.pi / 2, 4.0)
    )
    assert len(s.ballbot_points) == 6
    # edited in the panel: degrees in, radians kept
    ui.sim.select.value = "6"
    ui.sim.gamma.value = "45"
    ui.sim.apply.value = True
    assert s.ballbot_points[5].gamma == pytest.approx(np.pi / 4)
    ui.sim.delete.value = True
    assert len(s.ballbot_points) == 5
    # the start cannot be deleted (it is edited instead)
    ui.sim.select.value = "1"
    ui.sim.delete.value = True
    title, body, color = ui.client.notes[-1]
    assert (title, color) == (
        "Not deleted",
        "red",
    ) and "set point #1 is the start" in body
    assert len(s.ballbot_points) == 5 and (
        s.ballbot_points[0].x,
        s.ballbot_points[0].y,
    ) == (0.0, 0.0)
    ui.sim.clear.value = True
    assert [(p.x, p.y) for p in s.ballbot_points] == [(0.0, 0.0)]  # the start


def test_bad_set_points_are_refused_naming_the_field(make_ui):
    ui = make_ui("ballbot/exp-ts")
    s = ui.session
    before = list(s.ballbot_points)
    _click(ui, 12.0, 0.0)  # off the 20 m floor
    title, body, color = ui.client.notes[-1]
    assert title == "Set point refused" and color == "red"
    # numbered as the table shows it (#6), not 0-based
    assert body.startswith("set point #6 x = 12 m: must be in [-10, 10] m")
    ui.sim.select.value = "2"
    ui.sim.y.value = "nan"
    ui.sim.apply.value = True
    assert ui.client.notes[-1][:2] == (
        "Set point refused",
        "set point #2 y = 'nan': empty or not a number; nothing changed",
    )
    assert s.ballbot_points == before  # nothing changed (no silent reuse)
    ui.sim.y.value = ""  # an empty field: refused, not the last value reused
    ui.sim.apply.value = True
    assert ui.client.notes[-1][1] == (
        "set point #2 y = '': empty or not a number; nothing changed"
    )
    assert s.ballbot_points == before
    ui.sim.y.value = "0"
    ui.sim.x.value = "50"
    ui.sim.apply.value = True
    assert ui.client.notes[-1][1].startswith("set point #2 x = 50 m: must be in")
    assert s.ballbot_points == before
    ui.sim.x.value = "-9"
    ui.sim.after.value = "-5"
    ui.sim.apply.value = True
    body = ui.client.notes[-1][1]
    assert body.startswith("set point #2 after = -5 s: must be in (0, 3600] s")
    assert body.endswith("(in this field: 0 = when reached)")
    assert s.ballbot_points == before
    from tsstudio.errors import SpecError

    with pytest.raises(SpecError, match=r"ballbot\.set_points\[1\]\.after = -1 s"):
        s.set_ballbot_point(1, 0.0, 0.0, 0.0, -1.0)
    with pytest.raises(SpecError, match=r"ballbot\.yaw_models = 3: must be an int"):
        s.set_ballbot_models(3)
    assert s.ballbot_points == before and s.ballbot_models is None


def test_a_run_fills_the_readouts_and_the_unit_timeline(make_ui):
    ui = make_ui("ballbot/exp-linear")
    s = ui.session
    ui.sim.clear.value = True
    _click(ui, 1.5, 0.0)
    ui.sim.run.value = True
    wait_for(lambda: s.ballbot_trace is not None and not ui.compute.jobs.busy(), 120)
    wait_for(lambda: "set points reached" in ui.sim.result.content, timeout=30)
    tr = s.ballbot_trace
    text = ui.sim.result.content
    assert "2 of 2 set points reached" in text
    assert f"max |u_i| = **{np.max(np.abs(tr.u)):.3g} V** applied" in text
    peak = float(np.max(np.abs(tr.u_demand)))
    assert peak <= 12.0 and f"(demanded {peak:.3g} V)" in text
    assert text.startswith("**✔ OK**: inside the active unit's DA throughout")
    leg = tr.reached[1] - tr.activated[1]
    # a 1.5 m leg's 2 % band (3 cm) is tighter than the rule's 5 cm, and the run
    # ends 2 s after the rule: not settled within the trace, shown as "—"
    assert np.isnan(tr.settling_time(1)) and "| within 2 % [s] |" in text
    row = f"| 2 | {tr.activated[1]:.2f} | {tr.reached[1]:.2f} | {leg:.2f} | — |"
    assert row in text
    # the set-point table has the legs of this run
    wait_for(lambda: "leg [s]" in ui.sim.table.content, timeout=10)
    assert "| start | — |" in ui.sim.table.content
    assert f"| reached | {leg:.2f} |" in ui.sim.table.content
    # both units' verdicts, with their badge
    for unit in ("PCU", "VCU"):
        d = getattr(ui.sim.shown["run"].design, unit.lower())
        word = d.verification.verdict
        assert f"| {unit} | {BADGE[word]} {word} |" in ui.sim.units.content
    # the timeline: at least two units over time; the voltages with +-12 V
    unit = np.asarray(ui.plots["mode"].data[1])
    assert len(np.unique(unit)) >= 2 and set(np.unique(unit)) <= {0.0, 1.0, 2.0}
    assert [sr["label"] for sr in ui.plots["input"].series[1:]] == [
        "u1", "u2", "u3", "+u_max", "-u_max", "max |u| demanded"
    ]  # fmt: skip
    assert np.all(np.asarray(ui.plots["input"].data[4]) == 12.0)
    np.testing.assert_allclose(
        ui.plots["input"].data[6], np.max(np.abs(tr.u_demand), axis=1)
    )
    # x, y in m on one plot, the yaw in deg on its own
    assert [sr["label"] for sr in ui.plots["states"].series[1:]] == ["x [m]", "y [m]"]
    assert [sr["label"] for sr in ui.plots["rate"].series[1:]] == ["γ [deg]"]
    np.testing.assert_allclose(ui.plots["rate"].data[1], np.degrees(tr.x[:, 4]))
    # after the run the Ballbot camera looks at the robot (its start)
    assert ui.client.camera.look_at[:2] == pytest.approx(
        (tr.x[0, 0] + OFFSET[0], tr.x[0, 1] + OFFSET[1])
    )
    # the player: the read-outs and the robot follow the samples
    ui.player.playing = False
    seen = {}
    for t in (0.5, float(tr.t[-1]) - 0.5):
        ui.player.seek(t)
        k = ui.player.frame
        name = ("VCU", "braking", "PCU")[int(tr.unit[k])]
        assert ui.sim.readout.content.startswith(f"active unit: **{name}**")
        assert ui.ballbot.sample == k
        np.testing.assert_allclose(ui.ballbot.ball.position[:2], tr.x[k, :2])
        np.testing.assert_allclose(ui.ballbot.target.position[:2], tr.x_t[k, :2])
        seen[name] = tuple(ui.ballbot.ball.position)
    assert len(seen) == 2  # the unit changed between the two samples
    # the DA of the PCU on (x, y, alpha), then the VCU's on (x_dot, y_dot, beta)
    names = ui.da.names
    assert tuple(names[i] for i in ui.da.axes) == ("x", "y", "alpha")
    ui.ballbot_da.value = "VCU"
    assert tuple(ui.da.names[i] for i in ui.da.axes) == ("x_dot", "y_dot", "beta")
    # "active unit": the DA follows the played sample's unit
    ui.ballbot_da.value = "active unit"
    for t, want in (
        (0.5, ("x_dot", "y_dot", "beta")),
        (float(tr.t[-1]) - 0.5, ("x", "y", "alpha")),
    ):
        ui.player.seek(t)
        assert tuple(ui.da.names[i] for i in ui.da.axes) == want
    ui.ballbot_da.value = "off"
    assert "projection" not in ui.da.handles
    # the camera follows the robot while playing (offset kept)
    ui.ballbot_follow.value = True
    ui.player.seek(float(tr.t[-1]))
    k = ui.player.frame
    assert ui.client.camera.look_at[:2] == pytest.approx(
        (tr.x[k, 0] + OFFSET[0], tr.x[k, 1] + OFFSET[1]), abs=0.06
    )
    # another preset: the robot goes, the DA view's axes are the pendulum's again
    ui.plant.preset.value = "pendulum/exp-1"
    assert ui.ballbot is None and s.ballbot is None and ui.pendulum is not None
    assert ui.da.options.axes == (0, 1, 2)
    # and no Ballbot result stays on the pendulum's Run and Design tabs
    assert "set points reached" not in ui.sim.result.content
    assert ui.job_view("simulation").result is None
    assert "no run yet: Run ▸ Simulate" in ui.plot_panel.hints[0].content


def test_gina_off_leaves_the_da_and_says_so(make_ui):
    """The GINA checkbox reaches the run: without the governor the set point 1.5 m
    away is applied directly, the voltages hit 12 V and the state leaves the DA."""
    ui = make_ui("ballbot/exp-linear")
    s = ui.session
    ui.sim.clear.value = True
    _click(ui, 1.5, 0.0)
    ui.sim.gina.value = False
    ui.sim.run.value = True
    wait_for(lambda: s.ballbot_trace is not None and not ui.compute.jobs.busy(), 120)
    wait_for(lambda: "DA" in ui.sim.result.content, timeout=30)
    tr = s.ballbot_trace
    assert not tr.gina and not np.all(tr.in_da)
    text = ui.sim.result.content
    ratio = float(np.nanmax(tr.V / tr.eta))
    assert text.startswith(
        f"**✘ FAILED**: the DA of the active unit was left (max V/η {ratio:.3g})"
    )
    assert "GINA off: the set points applied directly" in text.splitlines()[0]
    peak = float(np.max(np.abs(tr.u_demand)))
    if peak > 12.0:  # the demand before the motors' clip is shown
        assert "and the motors over-saturated" in text.splitlines()[0]
        assert f"(demanded {peak:.3g} V, clipped at 12 V)" in text


def test_a_ballbot_project_reopens_as_a_ballbot_scene(store):
    from tsstudio.session import Session

    a = Session("ballbot/exp-ts", store=store)
    a.save("robot")
    b = Session("pendulum/exp-1", store=store)
    b.open("robot")
    assert b.ballbot == "ts" and b.preset == "ballbot/exp-ts" and b.name == "robot"
    assert len(b.ballbot_points) == 5 and b.spec.plant == "pendulum"  # kept, unshown
    b.choose("pendulum/exp-1")
    assert b.ballbot is None


def test_design_tab_yaw_models_and_unit_verdicts(make_ui):
    ui = make_ui("ballbot/exp-ts")
    s = ui.session
    h = ui.ballbot_units
    assert h.models is not None and h.models.value == 360
    ui.job_view("synthesis").set_result("| PCU | an old result |")
    ui.job_view("simulation").set_result("2 of 2 set points reached")
    h.models.value = 12
    assert s.ballbot_models == 12
    # the yaw-model count changed: the old texts go
    assert h.job.result.content == "" and ui.sim.result.content == ""
    assert ui.job_view("simulation").result is None
    assert "12 models at 30 deg (the thesis: 360)" in ui.sim.variant.content
    h.models.value = 3
    assert ui.client.notes[-1][:2] == (
        "Invalid yaw models",
        "ballbot.yaw_models = 3: must be an integer in [6, 360]",
    )
    assert s.ballbot_models == 12 and h.models.value == 12
    # the linear variant has no yaw models; its units' verdicts after Design
    ui.plant.preset.value = "ballbot/exp-linear"
    h = ui.ballbot_units
    assert h.models is None
    h.job.run.value = True
    wait_for(lambda: "| PCU |" in h.job.result.content, timeout=120)
    from tsstudio.setpoint.ballbot import design_units

    d = design_units("linear")
    text = h.job.result.content
    for unit in ("pcu", "vcu"):
        u = getattr(d, unit)
        word = u.verification.verdict
        assert f"| {unit.upper()} | {BADGE[word]} {word} |" in text
        assert (
            f"**{unit.upper()}**: designed in {d.seconds[unit]:.2f} s; one linear "
            f"model; {u.solver.lmi_count} LMIs solved in" in text
        )
    assert (
        u.solver.lmi_count == 4
        and "because:" in text
        and "- LMIs: all 4 needed" in text
    )
    assert "η0 = 1: the unit's DA is" in text
    assert ui.sim.units.content == text  # the Run tab knows the units are designed
    # a preset change: the linear design's texts go (Design and Run tabs)
    ui.plant.preset.value = "ballbot/exp-ts"
    assert ui.ballbot_units.job.result.content == ""
    assert ui.sim.units.content.startswith("units: designed on the first run")
    assert ui.job_view("synthesis").result is None


def test_cameras_look_at_the_set_points():
    from tsstudio.scene.ballbot import camera_targets

    cams = camera_targets([(-9.0, 0.0), (0.0, 2.5)])
    pos, look = cams["Top"]
    assert look == pytest.approx((-4.5 + OFFSET[0], 1.25 + OFFSET[1], 0.0))
    assert pos[2] > 10.0 and pos[:2] == pytest.approx(look[:2], abs=0.05)  # above
    pos, look = cams["Ballbot"]
    assert pos[1] < look[1] and pos[2] > look[2]  # oblique, from -y
    assert cams["DA"][1] == (0.0, 0.0, 0.0)
    # with the robot at (-9, 0): the Ballbot camera is close on it, Top frames it
    cams = camera_targets([(0.0, 2.5)], robot=(-9.0, 0.0))
    pos, look = cams["Ballbot"]
    assert look[:2] == pytest.approx((-9.0 + OFFSET[0], OFFSET[1]))
    assert np.linalg.norm(np.subtract(pos, look)) < 4.0  # its 0.85 m fill the view
    pos, look = cams["Top"]
    assert look[0] == pytest.approx(-4.5 + OFFSET[0])


def test_overlapping_set_point_labels_are_merged():
    pts = [(0.0, 0.0), (-9.0, 0.0), (-9.0, 0.01), (-9.0, 0.0), (2.0, 0.0)]
    assert point_labels(pts) == [
        (0.0, 0.0, "1"), (-9.0, 0.0, "2, 3, 4"), (2.0, 0.0, "5")
    ]  # fmt: skip


def _trace(**kw):
    """A small stand-in for a BallbotTrace (the fields the Run text reads)."""
    t = np.linspace(0.0, 10.0, 11)
    base = dict(
        t=t,
        x=np.zeros((11, 11)),
        u=np.full((11, 3), 3.0),
        u_demand=np.full((11, 3), 3.0),
        unit=np.array([0] * 5 + [2] * 6),
        target=np.zeros(11, int),
        V=np.full(11, 0.5),
        eta=np.ones(11),
        activated=np.array([0.0, 0.0, 4.01, 4.5, 7.0]),
        reached=np.array([0.0, np.nan, 6.0, 6.5, 9.0]),
        superseded=np.array([False, True, False, False, False]),
        fell=False,
        gina=True,
        u_max=11.0,
        set_points=(),
    )
    base.update(kw)
    tr = SimpleNamespace(**base)
    tr.in_da = tr.eta >= tr.V
    return tr


def test_superseded_set_points_and_the_failed_line():
    from tsstudio.panels.ballbot import BallbotRun, result_text

    text = result_text(BallbotRun(None, _trace()))
    lines = text.splitlines()
    assert lines[0].startswith("**✔ OK**: inside the active unit's DA throughout")
    assert (
        "4 of 4 set points reached (set point 1 is the start; set point 2 "
        "superseded at 4.01 s by 3)" in text
    )
    assert "| 2 | 0.00 | superseded | superseded |" in text
    assert "| 3 | 4.01 | 6.00 | 1.99 |" in text and "| 1 | 0.00 | 0.00 | — |" in text
    # GINA off: the DA left (V/eta 64.4) and a demand of 15.9 V clipped at 12 V
    ud = np.full((11, 3), 3.0)
    ud[6, 1] = -15.9
    V = np.full(11, 0.5)
    V[7] = 64.4
    text = result_text(
        BallbotRun(None, _trace(u_demand=ud, V=V, gina=False, u=np.clip(ud, -12, 12)))
    )
    assert text.splitlines()[0] == (
        "**✘ FAILED**: the DA of the active unit was left (max V/η 64.4) and the "
        "motors over-saturated · GINA off: the set points applied directly"
    )
    assert "max |u_i| = **12 V** applied (demanded 15.9 V, clipped at 12 V)" in text
