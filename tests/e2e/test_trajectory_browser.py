"""Issue 13 in a real browser: open ballbot/waypoints, move a waypoint in the
table, Generate, see the path and the peak use of the limits change to what
``plan`` gives; bad waypoints (NaN, two equal in a row) and an unreachable tilt
limit each show the engine's message and change nothing. A smoke check of the
VTOL and pendulum trajectory presets. Waits on DOM state, not on frames."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

from tests.e2e.conftest import serve_studio
from tests.e2e.gui import last_ui, open_tab, wait_ready
from tests.helpers import wait_for
from tsstudio.errors import SpecError
from tsstudio.presets import get_preset
from tsstudio.tracking.plan import plan


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    """A studio without worker processes (planning runs in the GUI's threads)."""
    yield from serve_studio(tmp_path_factory, workers=0)


def _ui(studio):
    return last_ui(studio)


def _preset(page, ui, name: str) -> None:
    page.get_by_role("combobox", name="Preset").click()
    page.get_by_role("option", name=name, exact=True).click()
    page.get_by_text("Waypoint trajectory (Ch. 8)").first.wait_for()
    wait_for(lambda: ui.session.trajectory is not None, timeout=10)
    assert ui.session.trajectory.name == name
    open_tab(page, "Run")


def _type(page, ui, label: str, value: str, handle) -> None:  # noqa: ANN001
    """Type into a text field and leave it; wait until the server has it.
    (viser 1.1's text field is not tied to its label: its ``for`` is not the
    input's id, so the input is found in the label's row.)"""
    tag = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$"))
    row = tag.locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
    box = row.locator("input").first
    box.fill(value)
    box.press("Tab")
    wait_for(lambda: handle.value == value, timeout=10)


def _choose(page, label: str, option: str) -> None:
    page.get_by_role("combobox", name=label).click()
    page.get_by_role("option", name=option, exact=True).click()


def _generate(page, ui, want) -> None:  # noqa: ANN001
    """Generate and wait for the summary of ``want`` (a Plan) in the page."""
    page.get_by_role("button", name="Generate").click()
    page.get_by_text(f"total time {want.total_time:.4f} s").first.wait_for()
    for r in want.peak:  # the peak use of every limit, as the summary shows it
        page.get_by_role("cell", name=f"{100 * r:.2f} %", exact=True).first.wait_for()
    wait_for(lambda: ui.session.trajectory_plan is not None, timeout=10)


def _kept(ui):
    s = ui.session
    return (
        s.trajectory,
        s.trajectory_plan,
        ui.sim.table.content,
        ui.trajectory_view.path,
    )


def test_ballbot_waypoints_edit_generate_and_refusals(page, studio):
    ui = _ui(studio)
    wait_ready(page)
    _preset(page, ui, "ballbot/waypoints")
    scene = get_preset("ballbot/waypoints").spec
    first = plan(scene)
    _generate(page, ui, first)
    path0 = ui.trajectory_view.path
    assert path0 is not None
    # move waypoint 3 from (5, 10) to (6, 8) in the table, then Generate
    _choose(page, "Waypoint", "3")
    wait_for(lambda: ui.sim.x.value == "5", timeout=10)
    _type(page, ui, "x [m]", "6", ui.sim.x)
    _type(page, ui, "y [m]", "8", ui.sim.y)
    page.get_by_role("button", name="Apply waypoint").click()
    page.get_by_role("cell", name="8", exact=True).first.wait_for()
    W = [list(w) for w in scene.waypoints]
    W[2] = [6.0, 8.0]
    want = plan(scene, W)
    assert want.total_time != pytest.approx(first.total_time)
    _generate(page, ui, want)
    p = ui.session.trajectory_plan
    assert p.total_time == pytest.approx(want.total_time, rel=1e-12)
    np.testing.assert_allclose(p.peak, want.peak, rtol=1e-9)
    assert ui.trajectory_view.path is not path0  # the new path is drawn
    np.testing.assert_allclose(ui.trajectory_view.plan.path, want.path, atol=1e-9)
    # a NaN waypoint: the engine's message, nothing changed
    kept = _kept(ui)
    _type(page, ui, "x [m]", "nan", ui.sim.x)
    page.get_by_role("button", name="Apply waypoint").click()
    page.get_by_text(
        "waypoints[2][0]: must be a finite number, got nan"
    ).first.wait_for()
    assert _kept(ui) == kept
    # two equal waypoints in a row (3 onto 2 at (0, 4))
    _type(page, ui, "x [m]", "0", ui.sim.x)
    _type(page, ui, "y [m]", "4", ui.sim.y)
    page.get_by_role("button", name="Apply waypoint").click()
    page.get_by_text("waypoints[2]: equal to waypoints[1]").first.wait_for()
    assert _kept(ui) == kept
    # an unreachable tilt limit: the message plan() gives, shown verbatim
    with pytest.raises(SpecError, match="unreachable") as err:
        plan(replace(ui.session.trajectory, tilt_limit_deg=1e-9), W)
    msg = str(err.value)
    assert msg.startswith("constraints['")
    _type(page, ui, "|α_T|, |β_T| max [deg]", "1e-9", ui.sim.limits["tilt_limit_deg"])
    page.get_by_role("button", name="Generate").click()
    page.get_by_text(msg.split(" (at ")[0]).first.wait_for()
    assert _kept(ui) == kept
    page.get_by_text(f"total time {want.total_time:.4f} s").first.wait_for()
    page.screenshot(path="/tmp/tsstudio-e2e-trajectory.png")


@pytest.mark.parametrize("name", ["vtol/evasive-trajectory", "pendulum/trajectory"])
def test_other_trajectory_presets_generate(page, studio, name):
    ui = _ui(studio)
    wait_ready(page)
    _preset(page, ui, name)
    want = plan(get_preset(name).spec)
    _generate(page, ui, want)
    assert ui.trajectory_view.kind == want.kind and ui.trajectory_view.path is not None


def test_pendulum_walk_fields_return_and_the_switching_tab(page, studio):
    """Issue 14's walk: a refused u_max returns the field to the last valid
    value (the next Generate plans), and after Generate the plots' Switching
    tab says that a plan has no switching."""
    from tsstudio.panels.trajectory import NO_SWITCHING

    ui = _ui(studio)
    wait_ready(page)
    _preset(page, ui, "pendulum/trajectory")
    scene = get_preset("pendulum/trajectory").spec
    field = ui.sim.limits["u_limit"]
    _type(page, ui, "u_max [V]", "46", field)
    page.get_by_role("button", name="Generate").click()
    page.get_by_text("must be in (0, 45]").first.wait_for()
    wait_for(lambda: field.value == f"{scene.u_limit:.10g}", timeout=10)
    _generate(page, ui, plan(scene))
    page.get_by_role("tab", name="Switching", exact=True).click()
    page.get_by_text(NO_SWITCHING).first.wait_for()
