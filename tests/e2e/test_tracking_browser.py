"""Issue 14 in a real browser: open vtol/evasive, Run, see c(t) reach 1 at the
time ``scenario.run()`` gives and the aircraft follow the path (its scene node,
server side, along the reference path and at the trajectory's end when the
playback ends); a bad initial error shows a message naming the field and
changes nothing. A smoke run of pendulum/tracking and ballbot/tracking. Waits
on DOM state, not on frames."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

from tests.e2e.conftest import serve_studio
from tests.e2e.gui import last_ui, open_tab, wait_ready
from tests.helpers import wait_for
from tsstudio.scene.trajectory import VTOL_LIFT, VTOL_SCALE, to_world


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    """A studio without worker processes (the runs go in the GUI's job thread)."""
    yield from serve_studio(tmp_path_factory, workers=0)


def _ui(studio):
    return last_ui(studio)


def _open(page, ui, name: str):  # noqa: ANN001
    """Choose a tracking preset and wait for its prepared scenario's summary."""
    page.get_by_role("combobox", name="Preset").click()
    page.get_by_role("option", name=name, exact=True).click()
    page.get_by_text("Trajectory tracking (Ch. 10-12)").first.wait_for()
    wait_for(lambda: ui.session.tracking is not None, timeout=10)
    assert ui.session.tracking.name == name
    open_tab(page, "Run")
    wait_for(lambda: ui.session.tracking_scenario is not None, timeout=90)
    sc = ui.session.tracking_scenario
    page.get_by_text(f"α_L = {sc.alpha_L:.4g}").first.wait_for()
    page.get_by_role("button", name="Run tracking").wait_for()
    wait_for(lambda: not ui.sim.run.disabled, timeout=10)
    return sc


def _field(page, label: str):  # noqa: ANN001, ANN202
    """A text field's input, found in its label's row."""
    tag = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$"))
    row = tag.locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
    return row.locator("input").first


def _type(page, label: str, value: str, handle) -> None:  # noqa: ANN001
    """Type into a text field (found in its label's row) and leave it."""
    box = _field(page, label)
    box.fill(value)
    box.press("Tab")
    wait_for(lambda: handle.value == value, timeout=10)


def _run(page, ui):  # noqa: ANN001
    before = ui.session.tracking_trace
    page.get_by_role("button", name="Run tracking").click()
    wait_for(
        lambda: (
            ui.session.tracking_trace is not None
            and ui.session.tracking_trace is not before
        ),
        timeout=90,
    )
    tr = ui.session.tracking_trace
    page.get_by_text(f"ran: {tr.allocation}, GINA on").first.wait_for()
    return tr


def _distance_to_path(p: np.ndarray, path: np.ndarray) -> float:
    """Distance [m] of plane point p to the densely sampled path (K, 2)."""
    return float(np.min(np.linalg.norm(path - p[None, :], axis=1)))


def test_vtol_evasive_c_reaches_one_and_the_aircraft_follows(page, studio):
    ui = _ui(studio)
    wait_ready(page)
    sc = _open(page, ui, "vtol/evasive")
    page.get_by_text("LISA condition NOT met").first.wait_for()
    # before Run: the path and the aircraft at x_T(0) (server side)
    wait_for(lambda: ui.tracking_view.previewed, timeout=10)
    assert ui.tracking_view.view.path is not None
    page.get_by_text(sc.verdict, exact=True).first.wait_for()  # bold: on the plant
    want = sc.run()  # what the engine gives, beside the studio's run
    c1 = want.c_one_time()
    assert np.isfinite(c1)
    _choose_speed(page)
    tr = _run(page, ui)
    assert tr.c_one_time() == pytest.approx(c1, abs=1e-12)
    page.get_by_text(f"c = 1 at {c1:.3f} s").first.wait_for()
    page.get_by_text("(thesis-reported 9.6 s)").first.wait_for()
    for v in want.peaks["u_e_demand"]:  # the peaks' table beside Table 12.3
        page.get_by_role("cell", name=f"{v:.4g}", exact=True).first.wait_for()
    page.get_by_role("cell", name="30, 93 (unsaturated amplitude)").first.wait_for()
    page.get_by_text("the tracking design is refuted on the plant").first.wait_for()
    # the aircraft follows the path: its node while the run plays
    node = ui.tracking_view.plant["aircraft"]
    path = tr.x_T[:, [0, 2]]
    seen = []  # (frame, plane point [m]) while it plays, from its start
    ui.player.playing = False
    ui.player.seek(0.0)
    ui.player.playing = True
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60:
        k = ui.player.frame
        q = np.array(node.position, dtype=float)
        seen.append((k, q[[0, 2]] / VTOL_SCALE))
        if k >= tr.t.size - 20:  # the playback's end (8x: 13 samples per tick)
            break
        time.sleep(0.01)
    ui.player.playing = False
    end = np.array(node.position, dtype=float)
    assert ui.player.frame >= tr.t.size - 20
    goal = to_world("vtol-evasive", np.array([[200.0, 100.0]]), VTOL_LIFT)[0]
    np.testing.assert_allclose(end, goal, atol=0.05)  # 0.5 m of a 224 m flight
    first = [p for k, p in seen if tr.t[k] < 1.0]
    late = [p for k, p in seen if tr.t[k] > 12.0]
    assert len(late) > 5
    # from 54 m off (e0) onto the path: within 1 m of it from t = 12 s on
    assert max(_distance_to_path(p, path) for p in first) > 20.0
    assert max(_distance_to_path(p, path) for p in late) < 1.0
    pts = np.array([p for _, p in seen])
    assert np.ptp(pts[:, 0]) > 40.0  # it flew (x from 150 m to 200 m)
    # a bad e0: the message names the field, nothing changes
    kept = (ui.session.tracking_trace, ui.sim.result.content, ui.tracking_view.da)
    _type(page, "e_y", "abc", ui.sim.e0["e_y"])
    page.get_by_role("button", name="Run tracking").click()
    page.get_by_text("e0['e_y'] = 'abc': must be a finite number").first.wait_for()
    assert (
        ui.session.tracking_trace,
        ui.sim.result.content,
        ui.tracking_view.da,
    ) == kept
    _type(page, "e_y", "-20", ui.sim.e0["e_y"])
    _type(page, "e_x", "1e9", ui.sim.e0["e_x"])  # beyond the range: refused
    page.get_by_role("button", name="Run tracking").click()
    page.get_by_text("e0['e_x'] = 1e9: must lie in [-10000, 10000]").first.wait_for()
    assert ui.session.tracking_trace is kept[0]
    page.get_by_text(f"c = 1 at {c1:.3f} s").first.wait_for()
    page.screenshot(path="/tmp/tsstudio-e2e-tracking.png")


def _choose_speed(page) -> None:  # noqa: ANN001
    page.get_by_role("combobox", name="Speed").click()
    page.get_by_role("option", name="8x", exact=True).click()


@pytest.mark.parametrize("name", ["pendulum/tracking", "ballbot/tracking"])
def test_other_tracking_presets_run(page, studio, name):
    ui = _ui(studio)
    wait_ready(page)
    _open(page, ui, name)
    tr = _run(page, ui)
    assert not tr.failure
    assert np.all(np.abs(tr.u) <= np.asarray(ui.session.tracking_scenario.u_max) + 1e-9)
    c1 = tr.c_one_time()
    page.get_by_text(f"c = 1 at {c1:.3f} s").first.wait_for()
    assert ui.tracking_view.run is not None


_HIT_JS = """
([x, y]) => { const e = document.elementFromPoint(x, y); return e ? e.tagName : null }
"""


def test_the_e0_fields_stay_usable_after_preset_changes_and_runs(page, studio):
    # a browser walk: after a preset change and a run, the e0 folder kept a
    # 4 px height and its fields lay under the Run button (filled while its tab
    # was hidden, viser's folder transition never ended)
    ui = _ui(studio)
    for name in ("vtol/evasive", "ballbot/tracking", "pendulum/tracking"):
        open_tab(page, "Model")
        _open(page, ui, name)
        _run(page, ui)
        box = _field(page, next(iter(ui.sim.e0)))
        box.scroll_into_view_if_needed()
        bb = box.bounding_box()
        assert bb is not None and bb["height"] > 10
        mid = [bb["x"] + bb["width"] / 2, bb["y"] + bb["height"] / 2]
        assert page.evaluate(_HIT_JS, mid) == "INPUT", name  # not under a button
        assert "the fields come with the scenario" not in page.content()
