"""Project panel: files, history, undo/redo, uploads, stored designs, export."""

import io
import json
import zipfile

import numpy as np
import pytest

from tests.helpers import wait_for


def test_save_open_rename_delete(make_ui, store):
    ui = make_ui()
    ui.limits.u_max.value = 12.0
    ui.limits.apply.value = True
    ui.project.name.value = "../escape"
    ui.project.save_as.value = True
    assert "project name" in ui.project.status.content and store.names() == []
    ui.project.name.value = "demo"
    ui.project.save_as.value = True
    assert (
        store.names() == ["demo"] and "saved as **demo**" in ui.project.status.content
    )
    other = make_ui()
    assert other.project.recent.value == "demo"
    other.project.open.value = True
    assert other.session.name == "demo" and other.session.spec.u_max[0] == 12.0
    assert other.limits.u_max.value == 12.0  # the widgets show the opened project
    other.project.name.value = "demo2"
    other.project.rename.value = True
    assert store.names() == ["demo2"]
    other.project.delete.value = True  # asks first
    modal, yes, no = other.delete_modal
    no.value = True
    assert store.names() == ["demo2"]
    other.project.delete.value = True
    other.delete_modal[1].value = True
    assert (
        store.names() == [] and store.load_version("demo2").preset == "pendulum/exp-1"
    )


def test_undo_redo_every_change_and_autosave(make_ui, store):
    ui = make_ui()
    ui.project.name.value = "auto"
    ui.project.save_as.value = True
    for v in (12.0, 10.0):
        ui.limits.u_max.value = v
        ui.limits.apply.value = True
    ui.synthesis.alpha.value = 0.8
    ui.synthesis.lqr_q.value = "1, 1, 0, 0"
    ui.session.update(alpha=0.8)  # a design change through the same path
    assert ui.session.spec.alpha == 0.8
    ui.project.undo.value = True
    assert ui.session.spec.alpha == 1.4 and ui.session.spec.u_max[0] == 10.0
    ui.project.undo.value = True
    assert ui.limits.u_max.value == 12.0
    ui.project.redo.value = True
    assert ui.limits.u_max.value == 10.0
    wait_for(lambda: ui.session.autosaver.saves >= 1, timeout=10)
    assert store.load("auto").design.u_max == [10.0]


def test_upload_and_download(make_ui, store):
    ui = make_ui()
    ui.limits.u_max.value = 9.0
    ui.limits.apply.value = True
    ui.project.download.value = True
    name, data = ui.client.downloads[-1]
    assert name == "project.tsproj.json" and json.loads(data)["design"]["u_max"] == [
        9.0
    ]
    other = make_ui()
    from viser._gui_handles import UploadedFile

    other.project.upload._impl.value = UploadedFile("mine.tsproj.json", data)
    for cb in other.project.upload._impl.update_cb:
        cb(
            type(
                "E",
                (),
                {"client": None, "client_id": None, "target": other.project.upload},
            )()
        )
    assert other.session.spec.u_max[0] == 9.0 and other.session.name == "mine"
    assert "mine" in store.names()
    # a malformed upload shows its message and changes nothing
    before = other.session.spec
    other.project.upload._impl.value = UploadedFile(
        "bad.json", b'{"schema_version": 9}'
    )
    for cb in other.project.upload._impl.update_cb:
        cb(
            type(
                "E",
                (),
                {"client": None, "client_id": None, "target": other.project.upload},
            )()
        )
    assert other.session.spec is before
    assert "schema_version = 9" in other.client.notes[-1][1]


def test_stored_designs_compare_overlay_and_export(make_ui):
    ui = make_ui(mc_runs=50, samples=2_000)
    ui.project.store_design.value = True
    assert "run the synthesis first" in ui.project.status.content
    for name, u in (("16 V", 16.0), ("12 V", 12.0)):
        ui.limits.u_max.value = u
        ui.limits.apply.value = True
        ui.synthesis.run.value = True
        wait_for(lambda: ui.session.design is not None and not ui.compute.jobs.busy())
        ui.project.design_name.value = name
        ui.project.store_design.value = True
    table = ui.project.table.content
    assert "| | 16 V | 12 V |" in table and "det Q" in table and "3.107" in table
    ui.project.a.value = "16 V"
    ui.project.b.value = "12 V"
    ui.project.overlay.value = True
    assert {"overlayA", "overlayB"} <= set(ui.da.handles)
    # the faster (lower u_max) design's DA is smaller: its mesh lies inside
    va = ui.da.handles["overlayA"].vertices
    vb = ui.da.handles["overlayB"].vertices
    assert np.abs(vb).max() < np.abs(va).max()
    ui.project.overlay.value = False
    assert "overlayA" not in ui.da.handles and "overlayB" not in ui.da.handles
    ui.project.export.value = True  # a job: the download follows
    wait_for(lambda: ui.client.downloads, timeout=60)
    name, data = ui.client.downloads[-1]
    assert name.endswith("-bundle.zip")
    files = zipfile.ZipFile(io.BytesIO(data)).namelist()
    assert "bundle/report.html" in files and "bundle/manifest.json" in files
    assert "bundle/trace.csv" not in files  # no scenario run yet is exported


@pytest.mark.parametrize("bad", ["", "a" * 70])
def test_design_names_are_checked(make_ui, bad):
    ui = make_ui(mc_runs=20, samples=1_000)
    ui.synthesis.run.value = True
    wait_for(lambda: ui.session.design is not None and not ui.compute.jobs.busy())
    ui.project.design_name.value = bad
    ui.project.store_design.value = True
    assert "design name" in ui.project.status.content


def test_gui_layout_is_kept_with_the_project(make_ui, store):
    ui = make_ui()
    ui.view.axes[0].value = "u"
    ui.view.layers["slabs"].value = False
    ui.project.name.value = "layout"
    ui.project.save_as.value = True
    assert store.load("layout").gui.axes == ["u", "x", "x_dot"]
    other = make_ui()
    other.session.open("layout")
    other.build()
    assert other.da.options.axes == (4, 1, 2) and other.da.options.slabs is False
    assert other.view.axes[0].value == "u"


def test_stored_design_keeps_its_trace(make_ui, store):
    ui = make_ui(mc_runs=20, samples=1_000)
    ui.synthesis.run.value = True
    wait_for(lambda: ui.session.design is not None and not ui.compute.jobs.busy())
    ui.sim.run.value = True
    wait_for(lambda: ui.session.trace is not None and not ui.compute.jobs.busy())
    ui.project.design_name.value = "with run"
    ui.project.store_design.value = True
    ui.project.name.value = "traces"
    ui.project.save_as.value = True
    p = store.load("traces")
    assert [t.name for t in p.traces] == ["with run"]
    assert len(p.traces[0].t) == len(ui.session.trace.t)
    assert p.designs[0].design.det_Q == pytest.approx(ui.session.design.det_Q)
