"""Issue 9's GUI defects: the limits of every input, the Lyapunov pairs by their
real names, autosave errors, a run that stopped early, the export as a job."""

from __future__ import annotations

import dataclasses
import threading
import time

import pytest

from tests.helpers import wait_for


# -- 1. the limits of every input --------
def test_limits_show_and_apply_every_input(make_ui):
    ui = make_ui("textbook/gina-2in")
    lim = ui.limits
    assert list(lim.inputs) == ["u1", "u2"]
    assert [w.u_max.label for w in lim.inputs.values()] == ["u1_max [-]", "u2_max [-]"]
    assert [w.udot_max.label for w in lim.inputs.values()] == [
        "u1_dot_max [1/s]",
        "u2_dot_max [1/s]",
    ]
    assert [w.tau.label for w in lim.inputs.values()] == [
        "tau u1 [1/s]",
        "tau u2 [1/s]",
    ]
    assert [w.u_max.value for w in lim.inputs.values()] == [2.0, 3.0]
    lim.inputs["u2"].u_max.value = 4.5
    lim.apply.value = True  # a click
    assert lim.status.content == "limits applied"
    assert ui.session.spec.u_max.tolist() == [2.0, 4.5]


def test_a_bad_limit_of_the_second_input_names_it_and_changes_nothing(make_ui):
    ui = make_ui("textbook/gina-2in")
    lim = ui.limits
    before = ui.session.spec
    lim.inputs["u1"].u_max.value = 2.5
    lim.inputs["u2"].u_max.value = -1.0
    lim.apply.value = True
    assert ui.session.spec is before
    assert "u_max[1] = -1" in lim.status.content
    assert ui.client.notes[-1][0] == "Invalid limits"
    assert [w.u_max.value for w in lim.inputs.values()] == [2.0, 3.0]  # restored
    # a rate on one input only: the other's 0 is named
    lim.inputs["u1"].udot_max.value = 10.0
    lim.apply.value = True
    assert ui.session.spec is before
    assert "udot_max[1] = 0" in lim.status.content


def test_rate_limits_of_every_input_switch_the_actuator_on_and_off(make_ui):
    ui = make_ui("textbook/gina-2in")
    lim = ui.limits
    for name, rate, tau in (("u1", 10.0, 100.0), ("u2", 20.0, 200.0)):
        lim.inputs[name].udot_max.value = rate
        lim.inputs[name].tau.value = tau
    lim.apply.value = True
    assert lim.status.content == "limits applied", lim.status.content
    spec = ui.session.spec
    assert spec.udot_max.tolist() == [10.0, 20.0] and spec.tau.tolist() == [100, 200]
    for w in lim.inputs.values():
        w.udot_max.value = 0.0
    lim.apply.value = True
    assert lim.status.content == "limits applied", lim.status.content
    assert ui.session.spec.udot_max is None and ui.session.spec.tau is None


def test_the_pendulum_can_drop_its_actuator_model(make_ui):
    ui = make_ui()
    ui.limits.udot_max.value = 0.0
    ui.limits.apply.value = True
    assert ui.limits.status.content == "limits applied", ui.limits.status.content
    assert ui.session.spec.udot_max is None and ui.session.spec.tau is None


# -- 2. the Lyapunov pairs --------
@pytest.fixture
def no_synthesis(monkeypatch):
    """Run's settings are applied; the synthesis job itself is not started."""
    import tsstudio.panels.synthesis

    started: list[object] = []
    monkeypatch.setattr(tsstudio.panels.synthesis, "start", started.append)
    return started


@pytest.mark.parametrize(
    ("label", "value"),
    [
        ("auto (i = j where B is common)", "auto"),
        ("i = j (Thm 3.2.3)", "diagonal"),
        ("every pair (Thm 3.2.2)", "all"),
    ],
)
def test_pairs_labels_set_the_engine_values(make_ui, no_synthesis, label, value):
    ui = make_ui()
    assert ui.synthesis.pairs.value == "auto (i = j where B is common)"
    ui.synthesis.pairs.value = label
    ui.synthesis.run.value = True
    assert ui.session.spec.pairs == value
    assert len(no_synthesis) == 1
    ui.build()  # the rebuilt panel shows the project's value
    assert ui.synthesis.pairs.value == label


def test_diagonal_pairs_refused_where_b_differs_are_shown(make_ui, no_synthesis):
    ui = make_ui()
    ui.limits.udot_max.value = 0.0  # no actuator model: b(theta) differs
    ui.limits.apply.value = True
    before = ui.session.spec
    ui.synthesis.pairs.value = "i = j (Thm 3.2.3)"
    ui.synthesis.run.value = True
    assert ui.session.spec is before and before.pairs == "auto"
    phase = ui.synthesis.phase.content
    assert "design.pairs = 'diagonal'" in phase and "common input matrix" in phase
    assert ui.client.notes[-1][0] == "Invalid synthesis settings"
    assert ui.client.notes[-1][2] == "red"
    assert no_synthesis == []
    ui.synthesis.pairs.value = "every pair (Thm 3.2.2)"
    ui.synthesis.run.value = True
    assert ui.session.spec.pairs == "all" and len(no_synthesis) == 1


# -- 3. autosave errors --------
def test_a_failed_autosave_is_shown_in_red(make_ui, store, monkeypatch):
    ui = make_ui()
    ui.session.save("lab")

    def full(name: str, project: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(store, "save", full)
    ui.limits.u_max.value = 12.0
    ui.limits.apply.value = True  # touches the autosaver (1 s debounce)
    wait_for(lambda: any(n[0] == "Autosave failed" for n in ui.client.notes), 10)
    title, body, color = next(n for n in ui.client.notes if n[0] == "Autosave failed")
    assert color == "red" and "No space left on device" in body and "'lab'" in body
    assert isinstance(ui.session.autosaver.error, OSError)
    # the same failure again is not repeated; a working save clears it
    ui.limits.u_max.value = 11.0
    ui.limits.apply.value = True
    time.sleep(1.5)
    assert sum(n[0] == "Autosave failed" for n in ui.client.notes) == 1
    monkeypatch.undo()
    ui.limits.u_max.value = 10.0
    ui.limits.apply.value = True
    wait_for(lambda: ui.session.autosaver.error is None, 10)
    assert store.load("lab").design.u_max == [10.0]


# -- 4. a simulation that stopped early --------
def test_a_run_that_stopped_early_says_so(designed, monkeypatch):
    import tsstudio.compute
    from tsstudio.sim.integrate import simulate

    why = "LSODA stopped at t = 1 s of 5 s: step size too small (diverging)"

    def stops_early(loop, x0, t_end, names, n_points=2, progress=None):
        tr = simulate(loop, x0, 1.0, names, n_points=31, progress=progress)
        return dataclasses.replace(tr, failure=why, events=((1.0, why),))

    monkeypatch.setattr(tsstudio.compute, "simulate", stops_early)
    ui = designed
    ui.sim.run.value = True
    wait_for(lambda: any(n[0] == "Simulation stopped early" for n in ui.client.notes))
    note = next(n for n in ui.client.notes if n[0] == "Simulation stopped early")
    assert note[1] == why and note[2] == "red"
    wait_for(lambda: ui.sim.phase.content.startswith("⚠"), 10)
    assert "stopped early" in ui.sim.result.content and why in ui.sim.result.content
    assert ui.session.trace is not None and ui.session.trace.failure == why
    assert ui.player.trace is ui.session.trace  # the shorter run is still shown


def test_a_full_run_shows_no_failure(designed):
    ui = designed
    ui.sim.t_end.value = 1.0
    ui.sim.run.value = True
    wait_for(lambda: ui.sim.phase.content == "done")
    assert "stopped early" not in ui.sim.result.content
    assert "1 s simulated" in ui.sim.result.content
    assert not any("stopped early" in n[0] for n in ui.client.notes)


# -- 5. the export is a job --------
@pytest.fixture
def held_export(monkeypatch):
    """The real export_bundle, held until the returned event is set."""
    import tsstudio.storage.bundle

    gate = threading.Event()
    real = tsstudio.storage.bundle.export_bundle

    def held(*args: object, **kw: object):
        assert gate.wait(30)
        return real(*args, **kw)

    monkeypatch.setattr(tsstudio.storage.bundle, "export_bundle", held)
    yield gate
    gate.set()


def test_export_needs_a_design(make_ui):
    ui = make_ui()
    ui.project.export.value = True
    assert "run the synthesis first" in ui.project.export_phase.content
    assert not ui.compute.jobs.busy() and ui.client.downloads == []


def test_export_runs_as_a_job(designed, held_export):
    ui = designed
    p = ui.project
    t0 = time.perf_counter()
    p.export.value = True
    assert time.perf_counter() - t0 < 1.0  # the callback returns at once
    wait_for(lambda: "writing the bundle" in p.export_phase.content, 10)
    assert ui.compute.jobs.busy() and p.export.disabled and not p.export_cancel.disabled
    assert p.export_progress.visible and ui.client.downloads == []
    ui.limits.u_max.value = -1.0  # the GUI answers meanwhile
    ui.limits.apply.value = True
    assert "u_max[0] = -1" in ui.limits.status.content
    held_export.set()
    wait_for(lambda: ui.client.downloads, 60)
    name, data = ui.client.downloads[-1]
    assert name == "design-bundle.zip" and data[:2] == b"PK"
    wait_for(lambda: p.export_phase.content == "done", 10)
    assert "bundle exported" in p.export_result.content
    assert not p.export.disabled and p.export_cancel.disabled


def test_export_can_be_cancelled(designed, held_export):
    ui = designed
    p = ui.project
    p.export.value = True
    wait_for(lambda: ui.compute.jobs.busy(), 10)
    p.export_cancel.value = True
    held_export.set()
    wait_for(lambda: p.export_phase.content == "cancelled", 30)
    assert ui.client.downloads == []
    assert ui.client.notes[-1][0] == "Export cancelled"
