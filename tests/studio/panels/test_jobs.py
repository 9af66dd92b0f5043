"""Every long job goes through the client's job runner: progress, Cancel, one at a
time, and its state survives a rebuild of the panels; the layout of the GUI."""

import ast
import time
from pathlib import Path

import pytest

from tests.helpers import wait_for

PANELS = Path(__file__).resolve().parents[3] / "studio" / "panels"


@pytest.fixture
def slow_simulate(monkeypatch):
    """The real integrator, each progress checkpoint taking 0.1 s (a slow machine)."""
    import tsstudio.compute
    from tsstudio.sim.integrate import simulate

    def slow(*args, progress=None, **kw):
        def report(phase: str, frac: float) -> None:
            time.sleep(0.1)
            progress(phase, frac)

        return simulate(*args, progress=report, **kw)

    monkeypatch.setattr(tsstudio.compute, "simulate", slow)


def test_simulation_shows_progress_and_cancels(designed, slow_simulate):
    ui = designed
    sim = ui.sim
    sim.t_end.value = 120.0
    sim.run.value = True
    wait_for(lambda: "integrating" in sim.phase.content, timeout=30)
    assert sim.progress.visible and sim.run.disabled and not sim.cancel.disabled
    assert ui.compute.jobs.busy()
    sim.cancel.value = True
    wait_for(lambda: sim.phase.content == "cancelled", timeout=30)
    assert ui.session.trace is None and ui.plots == {}
    assert ui.client.notes[-1][0] == "Simulation cancelled"
    assert not sim.run.disabled and sim.cancel.disabled and not sim.progress.visible


def test_set_point_run_shows_progress_and_cancels(designed):
    ui = designed
    g = ui.governor
    g.t_end.value = 120.0  # about a minute of RK4 steps with GINA: cancellable
    g.run.value = True
    wait_for(lambda: "simulating" in g.phase.content, timeout=60)
    wait_for(lambda: g.progress.value > 0, timeout=60)
    g.cancel.value = True
    wait_for(lambda: g.phase.content == "cancelled", timeout=60)
    assert ui.session.trace is None and "c" not in ui.plots
    assert ui.client.notes[-1][0] == "Set-point run cancelled"


def test_one_job_at_a_time_and_rebuilds_keep_its_state(designed):
    ui = designed
    g = ui.governor
    g.t_end.value = 120.0
    g.run.value = True
    wait_for(lambda: "simulating" in g.phase.content, timeout=60)
    ui.sim.run.value = True  # refused while the set-point run runs
    assert ui.client.notes[-1][0] == "Busy"
    assert "set-point run is still running" in ui.sim.phase.content
    ui.synthesis.run.value = True
    assert ui.client.notes[-1][0] == "Busy"
    # a project change rebuilds the panels: the new ones show the running job
    ui.limits.u_max.value = 15.0
    ui.limits.apply.value = True
    ui.project.undo.value = True
    assert ui.governor is not g
    new = ui.governor
    assert new.run.disabled and not new.cancel.disabled and new.progress.visible
    new.cancel.value = True
    wait_for(lambda: new.phase.content == "cancelled", timeout=60)
    assert not new.run.disabled


def test_a_bad_value_is_answered_while_a_job_runs(designed):
    ui = designed
    ui.governor.t_end.value = 120.0
    ui.governor.run.value = True
    wait_for(lambda: "simulating" in ui.governor.phase.content, timeout=60)
    before = ui.session.spec
    ui.limits.u_max.value = -3.0
    ui.limits.apply.value = True
    assert "u_max[0] = -3 V" in ui.limits.status.content
    assert ui.session.spec is before and ui.compute.jobs.busy()
    ui.governor.cancel.value = True
    wait_for(lambda: not ui.compute.jobs.busy(), timeout=60)


def test_da_axes_are_labelled_with_state_unit_and_range(designed):
    ui = designed
    texts = [ui.da.handles[f"label{k}"].text for k in range(3)]
    assert texts[0].startswith("φ [deg] ±") and texts[1].startswith("x [m] ±")
    assert texts[2].startswith("x\u0307 [m/s] ±")  # ẋ
    Q = ui.session.design.Q
    assert texts[1] == f"x [m] ±{Q[1, 1] ** 0.5:.3g}"


def test_plots_have_a_panel_of_their_own(designed):
    ui = designed
    ui.sim.run.value = True
    wait_for(lambda: ui.session.trace is not None and not ui.compute.jobs.busy())
    assert set(ui.plots) == {"states", "input", "rate", "level"}
    assert ui.plot_panel.tabs["states"] is not ui.plot_panel.tabs["rate"]
    ui.plant.preset.value = "textbook/ex-3.2.2"  # a new plant: the plots go
    assert ui.plots == {}


def test_panels_import_neither_the_app_nor_numpy():
    for path in sorted(PANELS.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            for n in names:
                assert n != "tsstudio.app" and n.split(".")[0] != "numpy", (
                    f"{path.name} imports {n}"
                )


def test_studio_ui_is_a_studio_context(make_ui):
    from tsstudio.panels.context import PlayerControl, StudioContext

    ui = make_ui()
    for proto, obj in ((StudioContext, ui), (PlayerControl, ui.player)):
        names = set(proto.__annotations__) | {
            n for n in vars(proto) if not n.startswith("_")
        }
        assert [n for n in sorted(names) if not hasattr(obj, n)] == []


def test_a_run_of_a_replaced_design_is_discarded(designed, monkeypatch):
    import threading

    import tsstudio.compute
    from tsstudio.sim.integrate import simulate

    entered, release = threading.Event(), threading.Event()

    def gated(*args, **kw):
        entered.set()
        release.wait(30)
        return simulate(*args, **kw)

    monkeypatch.setattr(tsstudio.compute, "simulate", gated)
    ui = designed
    ui.sim.run.value = True
    assert entered.wait(30)
    ui.session.new_project()  # the design goes (a new project) while it runs
    release.set()
    wait_for(lambda: not ui.compute.jobs.busy(), timeout=60)
    assert ui.session.trace is None and ui.plots == {}
    assert "discarded" in ui.sim.phase.content
