"""A sweep in the browser: 5 decay rates on the studio's workers, det Q against
alpha coloured by verdict, and one point's design loaded into the project."""

from __future__ import annotations

import re

import numpy as np
import pytest
from playwright.sync_api import expect

from tests.e2e.gui import open_tab
from tests.helpers import wait_for


def test_a_five_point_alpha_sweep_is_plotted_and_loads_a_design(page, studio):
    from tsstudio.panels.sweep import VERDICT_COLORS

    wait_for(lambda: len(studio.uis) > 0, 30)
    ui = list(studio.uis.values())[-1]
    # each point a full verified design; the Monte-Carlo part is not under test
    ui.session.update(mc_runs=0, samples=1_000)
    open_tab(page, "Design")

    # viser's text fields are not tied to their labels: the input after it
    box = page.locator("xpath=//label[normalize-space()='sweep']/following::input[1]")
    box.fill("alpha=0.5:4")  # no COUNT: refused with the field named
    box.press("Tab")
    page.get_by_role("button", name="Run sweep").click()
    page.get_by_text(re.compile(r"START:STOP:COUNT")).first.wait_for()
    assert ui.compute.last_sweep is None

    box.fill("alpha=0.5:4:5")
    box.press("Tab")
    page.get_by_role("button", name="Run sweep").click()
    loads = page.get_by_role("button", name=re.compile(r"^Load alpha = "))
    expect(loads).to_have_count(5, timeout=55_000)
    sw = ui.compute.last_sweep
    assert [p.value for p in sw.points] == pytest.approx([0.5, 1.375, 2.25, 3.125, 4])
    assert all(p.design is not None and p.verdict in VERDICT_COLORS for p in sw.points)
    # det Q falls as the required decay rate rises (a smaller invariant set)
    dq = np.array([p.det_Q for p in sw.points])
    assert np.all(np.diff(dq) < 0) and np.all(dq > 0)

    # the plot: x = alpha, one series per verdict holding exactly its points
    plot = ui.sweep.plot
    x, *ys = (np.asarray(a, dtype=float) for a in plot.data)
    assert x == pytest.approx([p.value for p in sw.points])
    for verdict, y in zip(VERDICT_COLORS, ys, strict=True):
        mine = np.array([p.verdict == verdict for p in sw.points])
        assert np.all(np.isnan(y[~mine]))
        assert y[mine] == pytest.approx(dq[mine], rel=1e-12)
    labels = [s["label"] for s in plot.series[1:]]
    assert labels == list(VERDICT_COLORS)
    fills = [s["points"]["fill"] for s in plot.series[1:]]
    assert fills == list(VERDICT_COLORS.values())

    point = sw.points[2]
    page.get_by_role(
        "button", name=f"Load alpha = 2.25 ({point.verdict})", exact=True
    ).click()
    page.get_by_text("Loaded alpha = 2.25").first.wait_for(timeout=30_000)
    wait_for(lambda: not ui.compute.jobs.busy(), 30)
    d = ui.session.design
    assert d is not None and d.loop is not None  # simulable: the loop was rebuilt
    assert d.det_Q == pytest.approx(point.det_Q, rel=1e-9)
    assert d.eta == point.eta and ui.session.spec.alpha == 2.25
    assert d.verification.verdict == point.verdict
    expect(page.get_by_label("alpha [1/s]", exact=True)).to_have_value("2.25")
    expect(
        page.get_by_text(re.compile(rf"det Q = {point.det_Q:.6g}")).first
    ).to_be_visible()
    # the sweep stays shown after the rebuild, and the load is undoable
    expect(loads).to_have_count(5)
    ui.session.undo()
    assert ui.session.spec.alpha == pytest.approx(1.4)
