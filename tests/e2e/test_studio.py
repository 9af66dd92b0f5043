"""The studio in a real browser, used as a control engineer would (walkthrough.md)."""

from __future__ import annotations

import re
import time

from tests.e2e.gui import open_tab, set_number, wait_ready
from tests.helpers import wait_for


def _session_of(studio, count_before: int):
    wait_for(lambda: len(studio.uis) > count_before, timeout=30)
    return list(studio.uis.values())[-1].session


def test_pick_plant_change_limits_synthesize_and_simulate(page, studio):
    session = list(studio.uis.values())[-1].session
    # pick a plant: another preset, then the pendulum again
    page.get_by_role("combobox", name="Preset").click()
    page.get_by_role("option", name="textbook/ex-3.2.2", exact=True).click()
    page.get_by_text("2 vertices").wait_for()
    page.get_by_role("combobox", name="Preset").click()
    page.get_by_role("option", name="pendulum/exp-1", exact=True).click()
    page.get_by_text("16 vertices").wait_for()
    assert session.preset == "pendulum/exp-1"
    # change u_max and apply
    set_number(page, "u_max [V]", "14")
    page.get_by_role("button", name="Apply limits").click()
    page.get_by_text("limits applied").wait_for()
    assert session.spec.u_max.tolist() == [14.0]
    # run the synthesis: det Q and the verdict "certified" appear in the panel
    open_tab(page, "Design")
    set_number(page, "Monte-Carlo runs", "200")
    page.get_by_role("button", name="Run synthesis").click()
    # the proof's verdict shows first, the sampled checks running ...
    page.get_by_text(re.compile("the sampled checks are running")).wait_for(
        timeout=120_000
    )
    page.get_by_text("certified", exact=True).wait_for()
    # ... then the final verdict with the Monte-Carlo runs, and the job ends
    page.get_by_text(re.compile(r"^Monte-Carlo: 0 of 200 runs")).wait_for(
        timeout=120_000
    )
    assert page.get_by_text(re.compile(r"det Q = \d")).count() >= 1
    ui = list(studio.uis.values())[-1]
    wait_for(lambda: not ui.compute.jobs.busy(), timeout=60)
    assert session.design is not None
    assert session.design.verification.verdict == "certified"
    # simulate: the animation frame advances
    open_tab(page, "Run")
    page.get_by_role("button", name="Simulate", exact=True).click()
    clock = page.get_by_text(re.compile(r"^frame \d+, t = "))
    clock.wait_for()
    wait_for(lambda: int(clock.inner_text().split()[1].rstrip(",")) > 0, timeout=30)
    f1 = int(clock.inner_text().split()[1].rstrip(","))
    time.sleep(1.0)
    f2 = int(clock.inner_text().split()[1].rstrip(","))
    assert f2 > f1
    page.screenshot(path="/tmp/tsstudio-e2e.png")


def test_bad_value_shows_message_and_changes_nothing(page, studio):
    session = list(studio.uis.values())[-1].session
    before = session.spec
    set_number(page, "u_max [V]", "-3")
    page.get_by_role("button", name="Apply limits").click()
    page.get_by_text(re.compile(r"u_max\[0\] = -3 V: must be in \(0")).first.wait_for()
    assert session.spec is before
    wait_for(
        lambda: page.get_by_label("u_max [V]", exact=True).input_value() == "16",
        timeout=10,
    )


def test_two_contexts_do_not_see_each_other(browser, studio):
    pages = []
    for _ in range(2):
        ctx = browser.new_context(viewport={"width": 1280, "height": 900})
        pg = ctx.new_page()
        pg.set_default_timeout(30_000)
        n = len(studio.uis)
        pg.goto(f"http://127.0.0.1:{studio.port}/")
        wait_ready(pg)
        pages.append((ctx, pg, _session_of(studio, n)))
    (ca, a, sa), (cb, b, sb) = pages
    assert sa is not sb
    set_number(a, "u_max [V]", "10")
    a.get_by_role("button", name="Apply limits").click()
    a.get_by_text("limits applied").wait_for()
    assert sa.spec.u_max.tolist() == [10.0]
    assert sb.spec.u_max.tolist() == [16.0]
    assert b.get_by_label("u_max [V]", exact=True).input_value() == "16"
    assert b.get_by_text("limits applied").count() == 0
    ca.close()
    cb.close()
