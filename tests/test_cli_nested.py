"""Nested designs through the CLI, the Python API and the project store (issue 11)."""

import contextlib
import io
import json
from pathlib import Path

import msgspec
import numpy as np
import pytest

import tsstudio as ts
from tsstudio.cli import EXIT_OK, EXIT_SPEC, EXIT_UNVERIFIED, main
from tsstudio.storage.schema import (
    SCHEMA_VERSION,
    DesignRecord,
    Project,
    StoredDesign,
    decode_project,
    encode_project,
)
from tsstudio.storage.store import Store
from tsstudio.storage.validate import design_record, load_project
from tsstudio.synthesis.nested import NestedDesign, NestedSpec

FIXTURE = Path(__file__).parent / "fixtures" / "project-v1.json"
PRESET = "textbook/table-4.1"
FAST = ["--samples", "5000", "--mc", "10"]


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("nested") / "t41.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["design", PRESET, "--out", str(out), *FAST])
    return code, json.loads(out.read_text()), printed.getvalue()


@pytest.fixture(scope="module")
def api_design():
    # a project on the nested preset: the design fields go to the outer level
    spec = ts.open_project(
        {"preset": PRESET, "design": {"samples": 5000, "mc_runs": 10}}
    ).spec
    return spec, ts.synthesize(spec, mc_runs=5)


def test_presets_lists_the_nested_preset(capsys):
    assert main(["presets"]) == EXIT_OK
    assert PRESET in capsys.readouterr().out.split()
    assert isinstance(ts.open_project(PRESET).spec, NestedSpec)


def test_design_writes_levels(cli_run):
    code, obj, printed = cli_run
    assert "SAMPLE-BACKED (the nested set)" in printed
    assert "nesting (Lemma 4.2.1) at eta=" in printed
    levels = obj["levels"]
    assert [lv["q"] for lv in levels] == [1, 2, 3]
    for lv in levels:
        for key in ("P", "eta", "det_Q", "uod", "alpha", "gains", "verification"):
            assert key in lv, key
        assert lv["verification"]["verdict"] in ("certified", "sample-backed")
        assert lv["verification"]["reasons"]
        P = np.array(lv["P"])
        assert lv["det_Q"] == pytest.approx(np.linalg.det(lv["eta"] * np.linalg.inv(P)))
    assert [lv["alpha"] for lv in levels] == [3.0, 1.5, 0.0]
    assert [lv["uod"]["x1"] for lv in levels] == pytest.approx([0.81, 1.09, 1.27])
    assert levels[0]["level"]["stop"].startswith("nesting (Lemma 4.2.1)")
    assert levels[1]["level"]["stop"].startswith("nesting (Lemma 4.2.1)")
    assert levels[2]["nesting_margin"] is None
    nested = obj["nested"]
    assert nested["zeta"] == 3
    assert nested["nesting_margins"] == [lv["nesting_margin"] for lv in levels[:2]]
    assert all(m > 0 for m in nested["nesting_margins"])
    # the record's own fields are the outermost level's
    assert obj["P"] == levels[2]["P"] and obj["eta"] == levels[2]["eta"]
    assert nested["verdict"] == "sample-backed" and code == EXIT_OK
    # the file is a typed DesignRecord (what a project keeps)
    rec = msgspec.convert(obj, DesignRecord)
    assert len(rec.levels) == 3 and rec.nested.verdict == "sample-backed"


def test_require_certified_exits_by_the_nested_verdict(
    api_design, tmp_path, monkeypatch, capsys
):
    # the CLI's exit code follows the nested verdict (sample-backed here)
    import tsstudio.synthesis.nested as nested_mod

    _, nd = api_design
    assert nd.verdict == "sample-backed"
    monkeypatch.setattr(nested_mod, "synthesize_nested", lambda spec: nd)
    out = tmp_path / "d.json"
    code = main(["design", PRESET, "--out", str(out), "--require", "certified"])
    assert code == EXIT_UNVERIFIED
    assert main(["design", PRESET, "--out", str(out)]) == EXIT_OK
    assert json.loads(out.read_text())["nested"]["verdict"] == "sample-backed"
    assert "SAMPLE-BACKED (the nested set)" in capsys.readouterr().out


def test_single_design_commands_refuse_a_nested_spec(tmp_path, capsys):
    code = main(["simulate", PRESET, "--out", str(tmp_path / "t.json")])
    assert code == EXIT_SPEC
    assert "nested design" in capsys.readouterr().err
    code = main(["export", PRESET, "--out", str(tmp_path / "b")])
    assert code == EXIT_SPEC


def test_api_and_project_round_trip(api_design, tmp_path):
    spec, nd = api_design
    assert isinstance(spec, NestedSpec)
    assert spec.outer.samples == 5000 and spec.outer.mc_runs == 10
    assert len(spec.inner) == 2
    assert isinstance(nd, NestedDesign)
    assert nd.outer.spec.mc_runs == 5 and nd.levels[0].spec.mc_runs == 5
    assert all(m > 0 for m in nd.nesting_margins)
    rec = design_record(nd)
    project = Project(
        schema_version=SCHEMA_VERSION,
        name="nested",
        preset=PRESET,
        designs=[StoredDesign(name="table 4.1", design=rec)],
    )
    back = decode_project(encode_project(project))
    assert back == project
    got = back.designs[0].design
    assert [lv.q for lv in got.levels] == [1, 2, 3]
    assert got.levels[0].verification.verdict == nd.levels[0].verification.verdict
    assert got.nested.nesting_margins == pytest.approx(list(nd.nesting_margins))
    # through the project store on disk
    store = Store(tmp_path / "store")
    store.save("nested", project)
    assert store.load("nested") == project
    # an old project (no levels anywhere) still loads
    old = decode_project(FIXTURE.read_bytes())
    assert old.schema_version == SCHEMA_VERSION and old.designs == []
    spec1, _ = load_project(str(FIXTURE))
    assert spec1.plant == "pendulum"
