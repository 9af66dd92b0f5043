"""Issue 12 in a real browser: open ballbot/exp-ts, place a set point by clicking
the floor in the 3D view, run, see the Ballbot move and the active unit change."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

from tests.e2e.conftest import serve_studio
from tests.e2e.gui import last_ui, open_tab, wait_ready
from tests.helpers import wait_for
from tsstudio.scene.ballbot import OFFSET

TARGET = (1.5, 0.0)
"""The set point placed by the click: 1.5 m from the start (a short run)."""
YAW_MODELS = 360
"""The preset's T-S models over the yaw (1 deg, Sec. 7.2.3)."""


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    """A studio without worker processes (the Ballbot run is a thread job)."""
    yield from serve_studio(tmp_path_factory, workers=0)


def _ui(studio):
    return last_ui(studio)


def _click_floor(page, ui, x: float, y: float) -> None:
    """Look straight down at floor point (x, y) and click the canvas's centre:
    the browser's ray through the centre meets the floor there."""
    look = (x + OFFSET[0], y + OFFSET[1], OFFSET[2])
    cam = ui.client.camera
    cam.position = (look[0], look[1] - 0.05, look[2] + 6.0)  # moves look_at too
    cam.look_at = look
    wait_for(lambda: np.allclose(ui.client.camera.look_at, look, atol=1e-3), timeout=10)
    time.sleep(0.5)  # the camera's move is drawn
    box = page.locator("canvas").first.bounding_box()
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)


def test_ballbot_click_a_set_point_run_and_watch(page, studio):
    ui = _ui(studio)
    wait_ready(page)
    page.get_by_role("combobox", name="Preset").click()
    page.get_by_role("option", name="ballbot/exp-ts", exact=True).click()
    page.get_by_text("Ballbot experiment (7.33)").first.wait_for()
    s = ui.session
    # the scene is built after the Model text (a first, cold page can lag)
    wait_for(lambda: ui.ballbot is not None, timeout=30)
    assert s.ballbot == "ts" and ui.ballbot is not None
    assert s.ballbot_models in (None, YAW_MODELS)  # the preset's own (None: 360)
    open_tab(page, "Run")
    page.get_by_role("button", name="Clear targets (keep the start)").click()
    wait_for(lambda: len(s.ballbot_points) == 1, timeout=10)
    # the click on the floor (a real mouse click: viser's raycast, then on_click)
    _click_floor(page, ui, *TARGET)
    wait_for(lambda: len(s.ballbot_points) == 2, timeout=20)
    sp = s.ballbot_points[1]
    assert (sp.x, sp.y) == pytest.approx(TARGET, abs=0.05)
    page.get_by_role("cell", name=f"{sp.x:.3g}", exact=True).first.wait_for()
    # run: the units' design (T-S over yaw) and the 1.5 m run
    page.get_by_role("button", name="Run Ballbot").click()
    page.get_by_text(re.compile(r"2 of 2 set points reached")).wait_for(timeout=240_000)
    tr = s.ballbot_trace
    assert ui.sim.shown["run"].design.pcu.gains.shape[0] == YAW_MODELS
    assert tr is not None and {0, 2} <= set(np.unique(tr.unit).tolist())
    assert "mode" in ui.plots and "input" in ui.plots
    # the robot moves: the ball's pose differs between two samples while playing
    page.get_by_role("combobox", name="Speed").click()
    page.get_by_role("option", name="4x", exact=True).click()
    readout = page.get_by_text(re.compile(r"^active unit: "))
    texts: set[str] = set()
    poses: set[tuple[float, float]] = set()
    end = time.monotonic() + 30.0
    while time.monotonic() < end and (len(texts) < 2 or len(poses) < 2):
        texts.add(readout.first.inner_text().split("·")[0].strip())
        poses.add(tuple(round(float(v), 3) for v in ui.ballbot.ball.position[:2]))
        time.sleep(0.1)
    assert len(poses) >= 2, poses
    assert {"active unit: VCU", "active unit: PCU"} <= texts, texts
    page.screenshot(path="/tmp/tsstudio-e2e-ballbot.png")
