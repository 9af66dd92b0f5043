"""Export bundles reproduce in a fresh folder; tampering is reported."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tsstudio.cli import main
from tsstudio.errors import SpecError
from tsstudio.storage.bundle import verify_bundle


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "exp1"
    assert main(["export", "pendulum/exp-1", "--out", str(out), "--mc", "200"]) == 0
    return out


def test_bundle_contents(bundle):
    names = {p.name for p in bundle.iterdir()}
    assert names == {
        "project.json",
        "design.json",
        "gains.csv",
        "gains.npz",
        "trace.csv",
        "report.html",
        "reproduce.py",
        "manifest.json",
    }
    man = json.loads((bundle / "manifest.json").read_text())
    assert set(man["files"]) == names - {"manifest.json"}
    d = json.loads((bundle / "design.json").read_text())
    z = np.load(bundle / "gains.npz")
    assert np.allclose(z["F"], d["gains"]) and np.allclose(z["P"], d["P"])
    rows = (bundle / "gains.csv").read_text().splitlines()
    assert rows[0] == "vertex,channel,phi,x,x_dot,phi_dot,u" and len(rows) == 17
    html = (bundle / "report.html").read_text()
    for needle in (
        "Lyapunov (3.26), Thm 3.2.3",
        "det Q",
        "certified",
        "data:image/png;base64,",
        "Scenario",
    ):
        assert needle in html
    assert "<script" not in html and "http" not in html.split("<body>")[1][:2000]


def test_bundle_reproduces_in_a_fresh_folder(bundle, tmp_path):
    fresh = tmp_path / "copy"
    shutil.copytree(bundle, fresh)
    assert verify_bundle(fresh, mc_runs=200) == []
    p = subprocess.run(
        [sys.executable, "reproduce.py"],
        cwd=fresh,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0 and "reproduced within tolerance" in p.stdout
    assert main(["verify-bundle", str(fresh)]) == 0


def test_tampering_is_reported(bundle, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(bundle, bad)
    d = json.loads((bad / "design.json").read_text())
    d["det_Q"] *= 1.01
    (bad / "design.json").write_text(json.dumps(d))
    diffs = verify_bundle(bad, mc_runs=50)
    assert any("design.json: changed" in x for x in diffs)
    assert any(x.startswith("det_Q") for x in diffs)
    assert main(["verify-bundle", str(bad)]) == 4


def _sha(path):
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_an_edited_manifest_cannot_pass(bundle, tmp_path):
    # issue 9: the tolerances and the file list were taken from the manifest itself
    bad = tmp_path / "loose"
    shutil.copytree(bundle, bad)
    d = json.loads((bad / "design.json").read_text())
    d["det_Q"] *= 1.5
    (bad / "design.json").write_text(json.dumps(d))
    man = json.loads((bad / "manifest.json").read_text())
    man["tolerances"] = {"det_Q": 10.0, "P": 10.0, "eta": 10.0}
    man["files"]["design.json"] = _sha(bad / "design.json")
    (bad / "manifest.json").write_text(json.dumps(man))
    diffs = verify_bundle(bad, mc_runs=50)
    assert any(x.startswith("manifest.json: tolerances") for x in diffs)
    assert any(x.startswith("det_Q") for x in diffs)
    assert main(["verify-bundle", str(bad)]) == 4
    # dropping a file from the list does not drop it from the check
    gone = tmp_path / "gone"
    shutil.copytree(bundle, gone)
    man = json.loads((gone / "manifest.json").read_text())
    del man["files"]["design.json"]
    (gone / "manifest.json").write_text(json.dumps(man))
    diffs = verify_bundle(gone, mc_runs=50)
    assert "design.json: not listed in manifest.json (the manifest was edited)" in diffs
    assert "design.json: in the bundle but not in manifest.json" in diffs


def test_export_refuses_a_non_empty_folder(tmp_path, capsys):
    (tmp_path / "x").write_text("keep me")
    assert (
        main(["export", "textbook/ex-3.2.2", "--out", str(tmp_path), "--mc", "10"]) == 2
    )
    assert "not empty" in capsys.readouterr().err
    assert (tmp_path / "x").read_text() == "keep me"
    with pytest.raises(SpecError, match="no manifest"):
        verify_bundle(tmp_path)
    assert main(["verify-bundle", str(Path(tmp_path) / "nothing")]) == 2


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        ("rm project.json", "project.json: missing, nothing to reproduce"),
        ("det_Q str", "design.json: det_Q = '3.1', not a positive number"),
        ("det_Q gone", "design.json: det_Q = None, not a positive number"),
        ("det_Q zero", "design.json: det_Q = 0, not a positive number"),
        ("not json", "design.json: not JSON (JSONDecodeError), nothing compared"),
    ],
)
def test_an_edited_bundle_is_a_difference_never_a_crash(
    bundle, tmp_path, capsys, edit, expected
):
    bad = tmp_path / "edited"
    shutil.copytree(bundle, bad)
    d = json.loads((bad / "design.json").read_text())
    if edit == "rm project.json":
        (bad / "project.json").unlink()
    elif edit == "not json":
        (bad / "design.json").write_text("{not json")
    else:
        if edit == "det_Q gone":
            del d["det_Q"]
        else:
            d["det_Q"] = "3.1" if edit == "det_Q str" else 0
        (bad / "design.json").write_text(json.dumps(d))
    assert main(["verify-bundle", str(bad)]) == 4
    out = capsys.readouterr().out
    assert out.startswith("NOT reproduced:") and f"  - {expected}" in out


def test_export_checks_out_before_any_work(tmp_path, capsys):
    f = tmp_path / "a-file.json"
    f.write_text("keep")
    assert main(["export", "textbook/ex-3.2.2", "--out", str(f)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"tsstudio: error: --out {str(f)!r}: exists and is not a folder"
    )
    assert f.read_text() == "keep"
    assert main(["export", "textbook/ex-3.2.2", "--out", ""]) == 2
    assert "--out '': needs a folder name" in capsys.readouterr().err
