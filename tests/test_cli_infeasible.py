"""The CLI on infeasible and numerically hard designs: one line, exit 3 (issue 10).

"infeasible" only with a checked certificate; "numerically hard, not shown
infeasible" with what was tried when every path stalls; a direct-path stall
that the cascade solves is a design (docs/decisions.md §4.y).
"""

from __future__ import annotations

import json

import pytest

from tests.helpers import vertices_project
from tsstudio.cli import main
from tsstudio.lmi import ClarabelBackend
from tsstudio.synthesis import pipeline
from tsstudio.synthesis import solve as solve_mod


def _vertices_project(tmp_path, seed: int) -> str:
    """A ts-vertices project JSON: the random common-B system of
    tests/studio/test_lmi_robust.py (n = 5, m = 2, r = 4, spread 0.5)."""
    return vertices_project(
        tmp_path / f"vertices-{seed}.json", 4, 5, 2, seed, 0.5, False
    )


def test_proven_infeasible_prints_the_certificate_and_exits_3(tmp_path, capsys):
    spec = _vertices_project(tmp_path, 11)
    assert main(["design", spec, "--out", str(tmp_path / "o.json")]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("tsstudio: infeasible: Lyapunov")
    assert "infeasible (certificate checked: " in err
    assert "||A^T z|| / |b^T z| = " in err and "tried: clarabel-direct" in err
    assert not (tmp_path / "o.json").exists()


def test_numerically_hard_is_not_called_infeasible(tmp_path, capsys, monkeypatch):
    # every path cut to 3 iterations on a feasible preset: no proof either way
    monkeypatch.setattr(
        pipeline, "get_backend", lambda name: ClarabelBackend(max_iter=3)
    )
    monkeypatch.setattr(solve_mod, "_other_path", lambda b: ClarabelBackend(max_iter=3))
    code = main(["design", "textbook/ex-3.2.2", "--out", str(tmp_path / "o.json")])
    assert code == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("tsstudio: numerically hard: ")
    assert "numerically hard, not shown infeasible" in err
    assert "tsstudio: infeasible" not in err
    tried = err.split("tried: ", 1)[1]
    assert tried.count("MaxIterations") >= 3 and tried.count(" s)") >= 4


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_direct_path_stall_still_designs(tmp_path, capsys, backend):
    # seed 7: the direct path stops with NumericalError, cvxpy solves it
    out = tmp_path / "o.json"
    args = ["design", _vertices_project(tmp_path, 7), "--out", str(out)]
    args += ["--mc", "100", "--samples", "5000", "--backend", backend]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "verdict      CERTIFIED" in text or "verdict      SAMPLE-BACKED" in text
    d = json.loads(out.read_text())
    assert d["det_Q"] > 0 and d["verification"]["mc_violations"] == 0
    if backend == "clarabel":
        assert d["solver"]["name"] == "cvxpy-clarabel"
        assert any("clarabel-direct: NumericalError" in n for n in d["notes"])
