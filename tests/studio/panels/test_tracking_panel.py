"""The Tracking panel (issue 14): the tracking presets open in the studio, the
scenario's summary and a run show what ``scenario.run`` gives, a bad initial
error is refused and changes nothing, and the scene's geometry (the DA's
shadow, the plant at the actual state, the set point)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import wait_for
from tsstudio.ellipsoid import projection_shape
from tsstudio.panels import tracking as panel
from tsstudio.presets import get_preset, tracking_names
from tsstudio.scene.tracking import (
    da_outline,
    plane_positions,
    plant_names,
    position_axes,
)
from tsstudio.scene.trajectory import VTOL_LIFT, to_world
from tsstudio.session import Session


# -- geometry (no server) --------------------------------------------------------------
def test_da_outline_is_the_shadow_of_the_ellipsoid():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5, 5))
    P = A @ A.T + 0.5 * np.eye(5)
    out = da_outline(P, (0, 2), count=64)
    S = projection_shape(P, 1.0, (0, 2))
    vals = np.einsum("ki,ij,kj->k", out, np.linalg.inv(S), out)
    np.testing.assert_allclose(vals, 1.0, rtol=1e-10)
    np.testing.assert_allclose(out[0], out[-1])  # closed
    # the shadow's extent along e_0 is sqrt(P^-1[0, 0]) (support function)
    assert np.max(out[:, 0]) == pytest.approx(np.sqrt(np.linalg.inv(P)[0, 0]), 1e-3)
    bar = da_outline(P, (1,))
    r = np.sqrt(np.linalg.inv(P)[1, 1])
    np.testing.assert_allclose(bar, [[-r, 0.0], [r, 0.0]])


def test_position_axes_and_plane_positions():
    N = np.zeros((8, 2))
    N[0, 0] = N[2, 1] = 1.0
    assert position_axes(N) == (0, 2)
    names = ("e_x", "e_x_dot", "e_y", "e_y_dot", "e_theta", "e_theta_dot", "u1", "u2")
    assert plant_names(names)[:5] == ("x", "x_dot", "y", "y_dot", "theta")
    X = np.arange(16.0).reshape(2, 8)
    np.testing.assert_allclose(plane_positions(X, names), [[0, 2], [8, 10]])
    pend = ("phi", "x", "x_dot", "phi_dot")
    np.testing.assert_allclose(plane_positions(X[:, :4], pend), [[1, 0], [9, 0]])


@pytest.mark.parametrize("name", tracking_names())
def test_a_tracking_preset_opens_a_session(name, tmp_path):
    from tsstudio.storage.store import Store

    s = Session(name)  # was: "a TrackingScene has no outer DesignSpec to edit"
    assert s.tracking is get_preset(name).spec and s.trajectory is None
    store = Store(tmp_path / "store")
    store.save("p", s.to_project())  # the project file carries the preset's name
    t = Session("pendulum/exp-1", store=store)
    t.load_project(store.load("p"), "p")
    assert t.preset == name and t.tracking is s.tracking
    t.choose("pendulum/exp-1")
    assert t.tracking is None and t.tracking_scenario is None


# -- the panel (headless server) -------------------------------------------------------
def _ready(ui):
    wait_for(lambda: ui.session.tracking_scenario is not None, timeout=60)
    wait_for(lambda: not ui.sim.run.disabled and ui.sim.e0, timeout=10)
    return ui.session.tracking_scenario


def _run(ui, before=None):
    assert panel.run(ui, ui.sim)
    wait_for(
        lambda: (
            ui.session.tracking_trace is not before
            and ui.session.tracking_trace is not None
            and not ui.compute.jobs.busy()
        ),
        timeout=60,
    )
    wait_for(lambda: ui.sim.status.content.startswith("ran"), timeout=10)
    return ui.session.tracking_trace


def test_vtol_evasive_run_c_one_and_the_aircraft_follows(make_ui):
    ui = make_ui("vtol/evasive")
    h = ui.sim
    assert isinstance(h, panel.TrackingHandles) and ui.pendulum is None
    sc = _ready(ui)
    text = h.summary.content
    assert f"**α_L = {sc.alpha_L:.4g}** computed · thesis-reported 0.33" in text
    assert f"decay α = {sc.da.alpha:.4g}" in text
    assert "LISA condition NOT met" in text  # alpha 0.1007 < alpha_L 0.7334
    assert f"on the plant: **{sc.verdict}**" in text and sc.verdict == "refuted"
    assert f"on the error model: {sc.da.verdict}" in text and "**fails**" in text
    for r in sc.da.reasons:
        assert f"- {r}" in text
    assert tuple(h.e0) == panel.error_labels(sc)
    assert tuple(h.e0)[:3] == ("e_x", "e_x_dot", "e_y")
    assert h.e0["e_x"].value == "-50" and h.e0["e_y"].value == "-20"
    assert "|e0_i| ≤ 10000" in h.e0["e_x"].hint
    # before Run: the reference's path and the aircraft at x_T(0)
    view = ui.tracking_view
    assert view.run is None and view.previewed and view.view.path is not None
    np.testing.assert_allclose(
        np.array(view.plant["aircraft"].position, dtype=float),
        to_world("vtol-evasive", sc.x_T[:1, [0, 2]], VTOL_LIFT)[0],
        atol=1e-6,
    )
    # e0 = 1e9 is refused before the run, naming the field and the range
    h.e0["e_x"].value = "1e9"
    assert not panel.run(ui, h)
    assert "e0['e_x'] = 1e9: must lie in [-10000, 10000]" in h.status.content
    assert ui.session.tracking_trace is None
    h.e0["e_x"].value = "-50"
    tr = _run(ui)
    want = sc.run()
    assert tr.c_one_time() == pytest.approx(want.c_one_time(), abs=1e-12)
    assert 1.0 < want.c_one_time() < 20.0
    res = h.result.content
    assert f"**c = 1 at {want.c_one_time():.3f} s** (thesis-reported 9.6 s)" in res
    assert "| u_e_demand |" in res and "30, 93 (unsaturated amplitude)" in res
    for v in want.peaks["u_e_demand"]:
        assert f"{v:.4g}" in res
    assert {"input:v1", "input:v2", "states", "c", "alpha", "eta"} <= set(ui.plots)
    labels = [s_["label"] for s_ in ui.plots["input:v1"].series]
    assert {"v1_T + lo", "v1_T + hi", "+v1 max", "unsaturated demand"} <= set(labels)
    assert ui.plots["input:v1"].title.startswith(
        "v1: applied, feedforward, LISA (10.4)"
    )
    # the aircraft at the ACTUAL state, the DA scaled with sqrt(eta0(t))
    view = ui.tracking_view
    ui.player.playing = False
    node = view.plant["aircraft"]
    path, gap = [], []
    for k in np.linspace(0, tr.t.size - 1, 11).astype(int):
        view.show(k)
        p = np.array(node.position, dtype=float)  # a copy
        want_p = to_world("vtol-evasive", tr.x[k : k + 1, [0, 2]], VTOL_LIFT)[0]
        np.testing.assert_allclose(p, want_p, atol=1e-6)
        ref = np.array(view.view.reference.position, dtype=float)
        gap.append(np.hypot(*(p - ref)[[0, 2]]) / 0.1)  # [m] in the plane
        assert view.da.scale == pytest.approx(np.sqrt(tr.eta[k]))
        np.testing.assert_allclose(
            np.asarray(view.da.position), np.asarray(view.set_point.position)
        )
        np.testing.assert_allclose(
            np.asarray(view.set_point.position)[[0, 2]],
            0.1 * tr.x_set[k, [0, 2]],
            atol=1e-6,
        )
        path.append(p)
    end = to_world("vtol-evasive", np.array([[200.0, 100.0]]), VTOL_LIFT)[0]
    np.testing.assert_allclose(path[-1], end, atol=0.01)  # 0.1 m of 224 m
    assert gap[0] == pytest.approx(np.hypot(50.0, 20.0), rel=1e-6)  # e0
    assert max(gap[6:]) < 1.0  # on the path from t = 12 s on, within 1 m
    assert np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)) > 5.0  # 50 m flown
    # a bad e0: the message names the field, nothing changes
    kept = (ui.session.tracking_trace, h.result.content, view.da, view.sample)
    h.e0["e_y"].value = "abc"
    assert not panel.run(ui, h)
    assert "e0['e_y'] = 'abc': must be a finite number" in h.status.content
    assert "nothing changed" in h.status.content
    assert (ui.session.tracking_trace, h.result.content, view.da, view.sample) == kept
    h.e0["e_y"].value = "nan"
    assert not panel.run(ui, h)
    assert "e0['e_y'] = 'nan'" in h.status.content
    # the static allocation: its band named, no Table 12.3, the LISA run kept
    h.e0["e_y"].value = "-20"
    h.allocation.value = "static (2.50)"
    st = _run(ui, before=tr)
    assert st.allocation == "static"
    res = h.result.content
    assert "Table 12.3" not in res and "thesis-reported" not in res
    assert (
        f"previous run: allocation lisa, GINA on, c = 1 at {want.c_one_time():.3f} s"
        in res
    )
    assert ui.plots["input:v1"].title.startswith(
        "v1: applied, feedforward, static (2.50) band"
    )


def test_pendulum_static_without_gina_and_ballbot(make_ui):
    ui = make_ui("pendulum/tracking")
    sc = _ready(ui)
    h = ui.sim
    assert "thesis-reported 1" in h.summary.content
    assert "LISA condition holds" in h.summary.content
    assert tuple(h.e0) == ("e_phi", "e_x", "e_x_dot", "e_phi_dot")
    h.allocation.value = "static (2.50)"
    h.gina.value = False
    h.e0["e_x"].value = "0.8"
    tr = _run(ui)
    want = sc.run(allocation="static", governor=False, e0=[0, 0.8, 0, 0])
    assert tr.allocation == "static" and not tr.governor
    np.testing.assert_allclose(tr.e[0], [0, 0.8, 0, 0])
    np.testing.assert_allclose(tr.peaks["u"], want.peaks["u"], rtol=1e-12)
    assert "GINA off" in h.result.content and "thesis-reported" not in h.result.content
    assert ui.plots["c"].title == "c(t): GINA off (the desired error 0 at once)"
    assert f"| u | {want.peaks['u'][0]:.4g} |" in h.result.content
    panel.show_frame(ui, 3)  # the read-out names no c without GINA
    assert " · GINA off · η0 = " in h.readout.content and "c =" not in h.readout.content
    view = ui.tracking_view
    assert view.kind == "pendulum" and view.da is not None
    # a rebuild keeps the run shown; the fields show its e0
    ui.build()
    assert ui.sim.e0["e_x"].value == "0.8" and ui.tracking_view.run is not None
    # the Ballbot: tracked within 12 V
    ui.plant.preset.value = "ballbot/tracking"
    assert ui.session.tracking_trace is None and ui.tracking_view.kind == "ballbot"
    sc = _ready(ui)
    assert "no thesis value" in ui.sim.summary.content
    tr = _run(ui)
    assert not tr.failure and np.all(np.asarray(tr.peaks["u"]) <= 12.0 + 1e-9)
    assert {"input:u1", "input:u2", "input:u3"} <= set(ui.plots)
    ui.player.playing = False
    ui.tracking_view.show(tr.t.size - 1)
    # back to a design preset: the tracking scene goes, the pendulum comes
    ui.plant.preset.value = "pendulum/exp-1"
    assert ui.session.tracking is None and ui.tracking_view is None
    assert ui.pendulum is not None


# -- the texts on small runs (no server) -----------------------------------------------
def _fake(name="vtol/evasive", gain_times=None, verdict="sample-backed"):
    from types import SimpleNamespace

    N = np.zeros((8, 2))
    N[0, 0] = N[2, 1] = 1.0
    names = ("e_x", "e_x_dot", "e_y", "e_y_dot", "e_theta", "e_theta_dot", "u1", "u2")
    return SimpleNamespace(
        name=name, gain_times=gain_times, verdict=verdict, N=N, state_names=names,
        error_names=tuple(n if n.startswith("e_") else f"e_{n}" for n in names),
        u_max=np.array([40.0, 250.0]),
    )  # fmt: skip


def _trace(  # noqa: PLR0913
    e0, allocation="lisa", governor=True, c_end=1.0, settle=True, outside=np.nan
):
    from types import SimpleNamespace

    t = np.linspace(0.0, 20.0, 201)
    decay = np.exp(-t) if settle else np.full(t.size, 0.5)
    e = np.outer(decay, np.asarray(e0, dtype=float))
    c = np.minimum(t / 5.0, c_end) if governor else np.ones(t.size)

    def c_one_time():
        hit = np.flatnonzero(c >= 1.0 - 1e-12)
        return float(t[hit[0]]) if hit.size else float("nan")

    return SimpleNamespace(
        t=t, e=e, c=c, c_one_time=c_one_time, allocation=allocation,
        governor=governor, failure="", input_names=("v1", "v2"),
        peaks={"u_e_demand": np.array([29.1, 93.3]), "u_e_clip": np.zeros(2)},
        outside_da=lambda: (outside, 1.0 if np.isnan(outside) else 75.0),
    )  # fmt: skip


def test_table_12_3_only_beside_the_thesis_configuration():
    e0 = panel.THESIS_VTOL_E0
    assert "Table 12.3" in panel.result_text(_fake(), _trace(e0))
    assert "30, 93 (unsaturated amplitude)" in panel.result_text(_fake(), _trace(e0))
    for sc, tr in (
        (_fake(), _trace(e0, allocation="static")),
        (_fake(), _trace(e0, governor=False)),
        (_fake(gain_times=np.linspace(0, 12, 11)), _trace(e0)),  # co-designed
        (_fake(), _trace((-5.0, 0, -0.5, 0, 0, 0, 0, 0))),  # vtol/evasive-small
        (_fake(name="ballbot/tracking"), _trace(e0)),
    ):
        text = panel.result_text(sc, tr)
        # GINA off: the thesis's "unstable without GINA", not its Table 12.3
        rest = text.replace("thesis-reported: unstable without GINA", "")
        assert "Table 12.3" not in text and "thesis-reported" not in rest
        assert ("unstable without GINA" in text) == (not tr.governor)
        assert "| u_e_demand | 29.1 | 93.3 |" in text
        assert "u_e_clip what the band cut off, ∣demand − share∣" in text


def test_warnings_c_never_one_not_settled_refuted_and_the_previous_run():
    e0 = panel.THESIS_VTOL_E0
    ok = panel.result_text(_fake(), _trace(e0))
    assert "✘" not in ok and "**c = 1 at 5.000 s**" in ok
    slow = panel.result_text(_fake(), _trace(e0, c_end=0.7, settle=False))
    assert "✘ **c never reached 1 in 20 s**: GINA too slow for this DA" in slow
    assert "✘ **the position error is not removed by the end** (t = 20 s)" in slow
    left = 0.5 * np.hypot(50.0, 20.0)
    assert f"= {left:.3g} m left" in slow
    bad = panel.result_text(_fake(verdict="refuted"), _trace(e0))
    assert "✘ **the tracking design is refuted on the plant**" in bad
    from tsstudio.scene.tracking import run_key

    key = run_key(_fake(), _trace(e0, allocation="static", c_end=0.7, settle=False))
    assert key["allocation"] == "static" and np.isnan(key["c_one"])
    text = panel.result_text(_fake(), _trace(e0), previous=key)
    assert text.endswith(
        f"previous run: allocation static, GINA on, c never 1, not settled "
        f"({left:.3g} m left)"
    )
    key = run_key(_fake(), _trace(e0))
    assert key["c_one"] == 5.0 and 4.0 < key["settling"] < 20.0
    assert panel.key_line(key).startswith("allocation lisa, GINA on, c = 1 at 5.000 s")
    assert panel.band_name("static") == "static (2.50)"
    assert panel.band_name("lisa") == "LISA (10.4)"
    # GINA off on the thesis's VTOL run: the thesis's "unstable" beside this run
    off = panel.result_text(_fake(), _trace(e0, governor=False))
    assert "thesis-reported: unstable without GINA (Sec. 12.3)" in off
    assert "for good after **never**" in slow
    # the run's DA check: held (GINA keeps the error in E(P, eta(t))) or not
    assert "DA check: the error stays in E(P, η(t)) around e_t* at every" in ok
    out = panel.result_text(_fake(), _trace(e0, governor=False, outside=3.26))
    assert (
        "✘ **outside the DA until t = 3.260 s** (max V/η = 75): the error lay "
        "outside E(P, η(t)) around e_t* (0 without GINA), so no guarantee covers "
        "this run" in out
    )
    assert "DA check:" not in out
    # the thesis's "unstable without GINA" only beside its own start (12.22),
    # not beside the small error (12.23) or the co-designed gains
    small = (-5.0, 0, -0.5, 0, 0, 0, 0, 0)
    for sc, tr in (
        (_fake(), _trace(small, governor=False)),
        (_fake(gain_times=np.linspace(0, 12, 11)), _trace(e0, governor=False)),
    ):
        text = panel.result_text(sc, tr)
        assert "GINA off" in text and "unstable without GINA" not in text


def test_e0_beyond_the_range_is_refused_naming_the_field():
    from types import SimpleNamespace

    from tsstudio.errors import SpecError

    h = SimpleNamespace(e0={"e_x": SimpleNamespace(value="1e9")})
    with pytest.raises(
        SpecError, match=r"e0\['e_x'\] = 1e9: must lie in \[-10000, 10000\]"
    ):
        panel.read_e0(h)
    h.e0["e_x"].value = "-1e4"
    assert panel.read_e0(h) == (-1e4,)
    assert "|e0_i| ≤ 10000" in panel.E0_HINT
