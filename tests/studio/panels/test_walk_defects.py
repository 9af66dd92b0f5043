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
