"""Parameter sweeps on dask (issue 10): each point is the direct design.

One LocalCluster of 2 workers for the module; the CLI test joins it through
``--scheduler ADDRESS``.
"""

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from tsstudio import cluster
from tsstudio.cli import main
from tsstudio.errors import SpecError
from tsstudio.presets import get_preset
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.sweep import Sweep, apply_param, parse_param, run_sweep

PRESET = "textbook/ex-2.2.3"


def _spec():
    return get_preset(PRESET).spec.replace(mc_runs=100, samples=2000)


@pytest.fixture(scope="module")
def client():
    c = cluster.connect(n_workers=2)
    yield c
    cluster.close(c)


def test_each_point_of_an_alpha_sweep_is_the_direct_design(client):
    spec = _spec()
    name, values = parse_param("alpha=0.5:2:3", spec)
    assert name == "alpha" and values.tolist() == [0.5, 1.25, 2.0]
    seen: list[float] = []
    sweep = run_sweep(spec, name, values, client=client, progress=seen.append)
    assert sweep.param == "alpha" and len(sweep.points) == 3
    assert sorted(seen) == pytest.approx([1 / 3, 2 / 3, 1.0])
    verdicts = []
    for p, v in zip(sweep.points, values, strict=True):
        direct = synthesize(spec.replace(alpha=float(v)))
        assert p.value == v and p.error is None and p.solve_s > 0
        assert p.det_Q == pytest.approx(direct.det_Q, rel=1e-6)
        assert p.eta == pytest.approx(direct.eta, rel=1e-9)
        assert p.verdict == direct.verification.verdict
        assert p.design is not None and p.design.alpha == v
        assert p.design.loop is None  # sent back without its closed loop
        verdicts.append(p.verdict)
    # the table means something: det Q falls as alpha rises (a faster decay
    # asks for a smaller DA), and the verdict changes along the way
    dq = [p.det_Q for p in sweep.points]
    assert dq[0] > dq[1] > dq[2] > 0
    assert verdicts == ["refuted", "refuted", "certified"]


def test_an_infeasible_point_is_a_row_not_a_crash(client):
    sweep = run_sweep(_spec(), "alpha", [2.0, 1e5], client=client)
    ok, bad = sweep.points
    assert ok.error is None and ok.verdict == "certified"
    assert bad.verdict == "infeasible" and math.isnan(bad.det_Q)
    assert "infeasible" in bad.error and "alpha" in bad.error
    assert bad.design is None


def test_apply_param_sets_the_named_field():
    spec = _spec()
    assert apply_param(spec, "u_max", 5.0).u_max.tolist() == [5.0]
    assert apply_param(spec, "u_max[0]", 4.0).u_max.tolist() == [4.0]
    assert apply_param(spec, "x_max.x2", 3.0).x_max == {"x2": 3.0}
    assert apply_param(spec, "uod.x1", 1.2).uod == {"x1": 1.2}
    assert apply_param(spec, "uod.x1.hi", 2.0).uod == {"x1": (-1.6, 2.0)}
    assert apply_param(spec, "uod.x1.lo", -1.0).uod == {"x1": (-1.0, 1.6)}
    assert spec.uod == {"x1": 1.6}  # the base spec is untouched
    _, vals = parse_param("u_max=1:4:4")
    np.testing.assert_allclose(vals, [1, 2, 3, 4])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("alpha", "NAME=START:STOP:COUNT"),
        ("beta=1:2:3", "unknown name; use one of alpha, u_max"),
        ("alpha=1:2", "START:STOP:COUNT"),
        ("alpha=-1:2:3", r"alpha = -1 1/s: must be in \[0, 1e\+06\] 1/s"),
        ("alpha=0:2:0", r"COUNT = 0: must be in \[1, 1000\]"),
        ("alpha=0:2:x", "COUNT = 'x': must be a whole number"),
        ("alpha=a:2:3", "alpha START = 'a': not a number"),
        ("u_max=0:2:3", "u_max = 0: must be > 0"),
        ("u_max[1]=1:2:2", r"input index must be in \[0, 0\]"),
        ("x_max.q=1:2:2", "'q' is not a state; use one of x1, x2"),
        ("uod.x2=1:2:2", "'x2' is not a premise; the UoD has x1"),
        ("uod.x1.lo=1:2:2", "must keep lo < hi"),
    ],
)
def test_parse_param_names_the_field_and_range(text, message):
    with pytest.raises(SpecError, match=message):
        parse_param(text, _spec())
    assert issubclass(SpecError, ValueError)


def test_the_cli_writes_csv_and_json(client, tmp_path):
    out = tmp_path / "sw"
    p = subprocess.run(
        [
            sys.executable, "-m", "tsstudio.cli", "sweep", PRESET,
            "--param", "alpha=1:2:2", "--mc", "100", "--samples", "2000",
            "--scheduler", client.scheduler.address, "--out", str(out) + ".csv",
        ],
        capture_output=True, text=True, timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert "2 points in" in p.stdout and "on dask (2 workers)" in p.stdout
    with open(tmp_path / "sw.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(Sweep.COLUMNS)
    assert [float(r["value"]) for r in rows] == [1.0, 2.0]
    assert [r["verdict"] for r in rows] == ["refuted", "certified"]
    d = json.loads((tmp_path / "sw.json").read_text())
    assert d["param"] == "alpha" and d["columns"] == list(Sweep.COLUMNS)
    assert [q["value"] for q in d["points"]] == [1.0, 2.0]
    for r, q in zip(rows, d["points"], strict=True):
        assert float(r["det_Q"]) == q["det_Q"] == q["design"]["det_Q"]
        assert q["design"]["alpha"] == q["value"] and q["error"] is None


def test_the_cli_rejects_a_bad_param_in_one_line(capsys):
    assert main(["sweep", PRESET, "--param", "zeta=1:2:2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'zeta': unknown name" in err
