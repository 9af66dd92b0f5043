"""Long jobs in the browser: a simulation and a set-point run show their progress,
Cancel stops each, and the GUI answers other clicks while they run."""

from __future__ import annotations

import re
import time

import pytest
from playwright.sync_api import expect

from tests.e2e.gui import open_tab, set_number
from tests.helpers import wait_for


@pytest.fixture
def slow_simulate(monkeypatch):
    """The real integrator, each progress checkpoint taking 0.1 s.

    LSODA runs the pendulum's 120 s in a fraction of a second here, too short
    to press Cancel deterministically in software-rendered Chromium; slowed
    checkpoints make it last minutes (as on a far slower machine).
    """
    import tsstudio.compute
    from tsstudio.sim.integrate import simulate

    def slow(*args, progress=None, **kw):
        def report(phase: str, frac: float) -> None:
            time.sleep(0.1)
            progress(phase, frac)

        return simulate(*args, progress=report, **kw)

    monkeypatch.setattr(tsstudio.compute, "simulate", slow)


def test_jobs_show_progress_cancel_and_the_gui_answers_meanwhile(
    page, studio, slow_simulate
):
    session = list(studio.uis.values())[-1].session
    open_tab(page, "Design")
    set_number(page, "Monte-Carlo runs", "100")
    page.get_by_role("button", name="Run synthesis").click()
    page.get_by_text("certified", exact=True).wait_for(timeout=120_000)
    ui = list(studio.uis.values())[-1]
    wait_for(lambda: not ui.compute.jobs.busy(), timeout=60)  # the job ended

    # a long simulation: its progress shows, the GUI answers a bad value meanwhile
    open_tab(page, "Run")
    page.get_by_label("t_end [s]", exact=True).first.fill("120")
    page.get_by_label("t_end [s]", exact=True).first.press("Tab")
    page.get_by_role("button", name="Simulate", exact=True).click()
    page.get_by_text(re.compile(r"^integrating… \d+ %$")).wait_for(timeout=30_000)
    expect(page.get_by_role("button", name="Simulate", exact=True)).to_be_disabled()
    open_tab(page, "Model")
    set_number(page, "u_max [V]", "-3")
    page.get_by_role("button", name="Apply limits").click()
    page.get_by_text(re.compile(r"u_max\[0\] = -3 V: must be in \(0")).first.wait_for()
    assert session.spec.u_max.tolist() == [16.0]
    open_tab(page, "Run")
    page.get_by_role("button", name="Cancel simulation").click()
    page.get_by_text("cancelled", exact=True).wait_for(timeout=30_000)
    page.get_by_text("Simulation cancelled").first.wait_for()
    assert session.trace is None
    expect(page.get_by_role("button", name="Simulate", exact=True)).to_be_enabled()

    # a long set-point run: progress, a tab switch shows its content, Cancel
    t_end = page.get_by_label("t_end [s]", exact=True).nth(1)
    t_end.fill("120")
    t_end.press("Tab")
    page.get_by_role("button", name="Run set-point change").click()
    page.get_by_text(re.compile(r"^simulating… \d+ %$")).wait_for(timeout=60_000)
    open_tab(page, "View")
    expect(page.get_by_role("button", name="Plant", exact=True)).to_be_visible()
    open_tab(page, "Run")
    assert studio.uis and list(studio.uis.values())[-1].compute.jobs.busy()
    page.get_by_role("button", name="Cancel set-point run").click()
    page.get_by_text("Set-point run cancelled").first.wait_for(timeout=60_000)
    expect(page.get_by_text("cancelled", exact=True)).to_have_count(2)
    expect(page.get_by_role("button", name="Run set-point change")).to_be_enabled()
    wait_for(lambda: not list(studio.uis.values())[-1].compute.jobs.busy(), 30)
    assert session.trace is None
