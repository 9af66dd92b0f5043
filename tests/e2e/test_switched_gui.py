"""Issue 11 in a real browser: a nested preset, synthesised, each level's
verdict shown, a run whose active level changes in the scene and the timeline."""

from __future__ import annotations

import re
import time

from tests.e2e.gui import open_tab, set_number
from tests.helpers import wait_for


def _ui(studio, page):
    """The StudioUI of the page's client (the last one connected)."""
    wait_for(lambda: len(studio.uis) > 0, timeout=30)
    return list(studio.uis.values())[-1]


def _active_seen(page, ui, seconds: float) -> tuple[set[str], set[int]]:
    """The active-level readouts in the DOM and the scene's highlighted levels
    seen while the animation loops for ``seconds``."""
    readout = page.get_by_text(re.compile(r"^active level: "))
    texts: set[str] = set()
    levels: set[int] = set()
    end = time.monotonic() + seconds
    while time.monotonic() < end and (len(texts) < 3 or len(levels) < 3):
        texts.add(readout.inner_text())
        levels.add(ui.nested.active)
        time.sleep(0.1)
    return texts, levels


def test_nested_levels_synthesise_run_and_switch(page, studio):
    ui = _ui(studio, page)
    page.get_by_role("combobox", name="Preset").click()
    page.get_by_role("option", name="textbook/table-4.1", exact=True).click()
    page.get_by_text("Table 4.1: nested DAs by Algorithm 4.2.1").first.wait_for()
    assert ui.session.structured is not None
    # synthesise (a small verification effort: the levels' verdicts, not the thesis's)
    open_tab(page, "Design")
    set_number(page, "boundary samples", "2000")
    set_number(page, "Monte-Carlo runs", "40")
    page.get_by_role("button", name="Run synthesis").click()
    page.get_by_text("levels together:").first.wait_for(timeout=240_000)
    sw = ui.session.switched
    assert sw is not None and len(sw.levels) == 3
    # each level's verdict, as a badge in its table row
    for q, d in enumerate(sw.levels):
        word = d.verification.verdict
        row = page.get_by_role("row").filter(
            has_text=re.compile(rf"^\s*q = {q + 1} \(α = {d.alpha:g}\)")
        )
        wait_for(lambda row=row: row.count() >= 1, timeout=30)
        assert word in row.first.inner_text()
    assert len(ui.nested.meshes) == 3  # one translucent mesh per level
    # run (5 s) from the outer level's boundary: the active level moves inwards
    open_tab(page, "Run")
    page.get_by_role("button", name="Simulate", exact=True).click()
    page.get_by_text(re.compile(r"^active level: \S")).wait_for(timeout=120_000)
    wait_for(lambda: ui.session.trace is not None and "mode" in ui.plots, timeout=120)
    tr = ui.session.trace
    assert tr.mode is not None and len(set(tr.mode.tolist())) >= 2
    assert all(b < a for _, a, b in tr.switches)  # nested: only inwards
    assert ui.session.trace_checks == []
    page.get_by_text(re.compile(r"^switches: ✔ all \d+ hold")).wait_for()
    texts, levels = _active_seen(page, ui, 20.0)
    assert len(texts) >= 2, texts  # the readout changes as the state moves
    assert len(levels) >= 2, levels  # and the scene highlights another level
    assert ui.nested.outlines[ui.nested.active].visible
    # the switching timeline beside Response / Rate
    page.get_by_role("tab", name="Switching").click()
    page.get_by_text("active controller / level (index, 0 = innermost)").wait_for()
    mode = ui.plots["mode"].data[1]
    assert mode[0] == 2 and mode[-1] == 0
    page.screenshot(path="/tmp/tsstudio-e2e-switched.png")


def test_exp3_synthesise_verdicts_run_and_switch(page, studio):
    ui = _ui(studio, page)
    page.get_by_role("combobox", name="Preset").click()
    page.get_by_role("option", name="pendulum/exp-3", exact=True).click()
    page.get_by_text("Pendulum experiment III", exact=True).first.wait_for()
    assert hasattr(ui.session.structured, "lyapunov")
    open_tab(page, "Design")
    page.get_by_role("button", name="Run synthesis").click()
    page.get_by_text("levels together:").first.wait_for(timeout=300_000)
    sw = ui.session.switched
    assert [lv.name for lv in sw.lyapunov] == ["V1", "V2", "V3"]
    # each Lyapunov function's verdict, in its row with its controllers
    for lv in sw.lyapunov:
        cell = page.get_by_role("cell", name=lv.name, exact=True)
        row = page.get_by_role("row").filter(has=cell)
        wait_for(lambda row=row: row.count() >= 1, timeout=30)
        assert lv.verdict in row.first.inner_text()
    assert len(ui.nested.meshes) == 3
    # run the experiment's schedule (44 s): the active V changes as it plays
    open_tab(page, "Run")
    page.get_by_role("button", name="Simulate", exact=True).click()
    page.get_by_text(re.compile(r"^44 s simulated")).wait_for(timeout=300_000)
    tr = ui.session.trace
    assert tr.mode is not None and len(set(tr.mode.tolist())) >= 3
    assert len(set(ui.session.trace_levels.tolist())) >= 2
    # the switched loop's own verdict: Thm 4.3.1 at every switch
    assert ui.session.trace_checks == []
    page.get_by_text(re.compile(r"^switches: ✔ all \d+ hold")).wait_for()
    page.get_by_role("combobox", name="Speed").click()
    page.get_by_role("option", name="2x", exact=True).click()
    texts, levels = _active_seen(page, ui, 30.0)
    assert len(texts) >= 2, texts
    assert len(levels) >= 2, levels
    # the timeline: the controller and its Lyapunov function over time
    page.get_by_role("tab", name="Switching").click()
    page.get_by_text("active controller / level (index, 0 = innermost)").wait_for()
    labels = [s["label"] for s in ui.plots["mode"].series[1:]]
    assert labels == ["controller", "Lyapunov fn"]
    page.screenshot(path="/tmp/tsstudio-e2e-exp3.png")
