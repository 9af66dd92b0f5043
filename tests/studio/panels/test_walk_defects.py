"""Defects a new user's walk through the Trajectory and Tracking panels found
(2026-12-14), each as the user met it."""

from __future__ import annotations

import pytest

from tsstudio.panels.ballbot import BallbotHandles


@pytest.mark.parametrize(
    "first", ["ballbot/tracking", "ballbot/waypoints", "acc/automaton"]
)
def test_a_ballbot_preset_after_one_without_a_design_panel_builds(make_ui, first):
    # was: RuntimeError "Cannot assign to 'content' on a removed GuiMarkdownHandle"
    # (the Design panel's job view still drew into the widgets of an earlier build)
    # and the GUI stayed on the old preset
    ui = make_ui("pendulum/exp-1")  # the studio opens on a set-point design
    ui.choose(first)
    ui.choose("ballbot/exp-linear")
    assert ui.session.ballbot is not None and isinstance(ui.sim, BallbotHandles)
    assert ui.job_view("synthesis").controls is not None  # bound to the new panel
    ui.choose("pendulum/exp-1")  # and back to a set-point preset
    assert ui.session.ballbot is None and ui.synthesis is not None


@pytest.mark.parametrize(
    ("preset", "W"),
    [
        ("ballbot/waypoints", [[-2, 0], [0, 4], [1e300, 10], [10, 5], [12, 0]]),
        ("pendulum/trajectory", [[0.0], [1e300]]),
        ("vtol/evasive-trajectory", [[100, 100], [1e300, 100]]),
    ],
)
def test_a_far_waypoint_is_refused_naming_it(preset, W):
    # was: accepted, planned with every peak use NaN (NaN > 1 is False in BISECT)
    from tsstudio.errors import SpecError
    from tsstudio.presets import get_preset
    from tsstudio.tracking.plan import plan

    i = next(k for k, w in enumerate(W) if 1e300 in w)
    j = W[i].index(1e300)
    want = rf"waypoints\[{i}\]\[{j}\] = 1e\+300: must lie in \[-100000, 100000\]"
    with pytest.raises(SpecError, match=want):
        plan(get_preset(preset).spec, W)


def test_bisect_counts_an_overflowed_piece_as_infeasible():
    import numpy as np

    from tsstudio.errors import SpecError
    from tsstudio.tracking.waypoints import bisect_time

    # a ratio that is NaN at every duration: never feasible, so "unreachable"
    with pytest.raises(SpecError, match="unreachable"):
        bisect_time(lambda t: np.array([np.nan, 0.5]), ("a", "b"), T0=20.0)


def test_an_edit_during_optimise_stays_and_the_result_is_dropped(make_ui):
    # was: the optimiser's result overwrote the waypoint applied while it ran
    from tests.helpers import wait_for
    from tsstudio.panels import trajectory as panel

    ui = make_ui("ballbot/waypoints")
    h = ui.sim
    panel.optimise(ui, h)
    assert h.optimise.disabled  # one optimisation at a time
    assert panel.move_waypoint(ui, h, 2, (6.0, 8.0))
    wait_for(lambda: "optimiser result dropped" in h.status.content, timeout=60)
    assert ui.session.trajectory.waypoints[2] == (6.0, 8.0)
    shown = ui.session.trajectory_plan  # the plan before, marked stale, or none
    assert shown is None or not shown.method.startswith("optimiser")
    assert not h.optimise.disabled


def test_a_tracking_run_can_be_cancelled_and_a_left_preset_shows_nothing(make_ui):
    # was: no Cancel, Run enabled during a run, the run not cancellable (a later
    # job on another preset was "busy"), "the scenario failed: Cancelled" and a
    # run started before leaving the preset shown after coming back
    from tests.helpers import wait_for
    from tsstudio.panels import tracking as panel

    ui = make_ui("vtol/evasive")
    h = ui.sim
    wait_for(lambda: not h.run.disabled, timeout=120)
    h.e0["e_x"].value = "-10"
    assert panel.run(ui, h)
    assert h.run.disabled and not h.cancel.disabled
    h.cancel.value = True  # a click
    wait_for(lambda: "run cancelled" in h.status.content, timeout=30)
    assert not h.run.disabled and h.cancel.disabled
    assert ui.session.tracking_trace is None
    # a run, the preset left and chosen again at once: nothing of it is shown
    assert panel.run(ui, h)
    ui.choose("vtol/evasive-small")
    ui.choose("vtol/evasive")
    wait_for(lambda: not ui.compute.jobs.busy(), timeout=120)
    h = ui.sim
    wait_for(lambda: not h.run.disabled, timeout=120)
    assert ui.session.tracking_trace is None
    assert "failed" not in h.status.content and "Cancelled" not in h.status.content


@pytest.mark.parametrize(
    ("preset", "field", "value", "rng"),
    [
        ("pendulum/tracking", "e_phi", "3", "[-1.571, 1.571]"),
        ("vtol/evasive", "e_theta", "2", "[-1.571, 1.571]"),
    ],
)
def test_a_start_beyond_the_plants_bound_is_refused(make_ui, preset, field, value, rng):
    # was: accepted; the run failed at t = 0 and the result blamed GINA
    from tests.helpers import wait_for
    from tsstudio.panels import tracking as panel

    ui = make_ui(preset)
    h = ui.sim
    wait_for(lambda: not h.run.disabled, timeout=120)
    h.e0[field].value = value
    assert not panel.run(ui, h)
    assert f"e0['{field}'] = {value}: must lie in {rng}" in h.status.content
    assert ui.session.tracking_trace is None and not h.run.disabled

