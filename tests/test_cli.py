"""The tsstudio CLI contract: presets, design, exit codes, one-line errors."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from tsstudio.cli import main

TSSTUDIO = [sys.executable, "-m", "tsstudio.cli"]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*TSSTUDIO, *args], capture_output=True, text=True, timeout=300
    )


def test_presets_lists_the_thesis_presets():
    p = run("presets")
    assert p.returncode == 0
    names = p.stdout.split()
    for n in (
        "textbook/ex-2.2.3",
        "textbook/ex-3.2.2",
        "textbook/alg-3.2.1",
        "pendulum/exp-1",
    ):
        assert n in names


def test_design_writes_the_design_json(tmp_path):
    out = tmp_path / "d.json"
    p = run(
        "design",
        "textbook/ex-3.2.2",
        "--out",
        str(out),
        "--mc",
        "200",
        "--samples",
        "20000",
    )
    assert p.returncode == 0, p.stderr
    assert "det Q" in p.stdout
    assert re.search(r"^verdict +CERTIFIED$", p.stdout, re.M), p.stdout
    d = json.loads(out.read_text())
    for key in ("P", "eta", "det_Q", "uod", "alpha", "gains", "state_names"):
        assert key in d
    assert d["det_Q"] == pytest.approx(580.33, rel=1e-2)
    assert d["uod"] == {"x1": pytest.approx(1.6)}
    assert d["state_names"] == ["x1", "x2", "u"]
    v = d["verification"]
    assert v["certificate_ok"] and v["vdot_ok"] and v["mc_runs"] == 200
    assert v["mc_violations"] == 0 and v["min_margin"] > 0
    assert v["verdict"] == "certified" and v["certified_level"] == pytest.approx(1.0)
    assert v["counterexample"] is None and v["lmi_ok"] and v["bounds_proven"]
    assert set(d["solver"]) >= {"name", "status", "build_s", "solve_s"}
    assert len(d["P"]) == 3 and len(d["gains"]) == 2


def test_project_file_round_trip(tmp_path):
    # the project echoed in the Design JSON reproduces the design
    out = tmp_path / "d.json"
    assert (
        main(
            [
                "design",
                "textbook/ex-2.2.3",
                "--out",
                str(out),
                "--mc",
                "50",
                "--samples",
                "1000",
            ]
        )
        == 0
    )
    proj = tmp_path / "p.json"
    proj.write_text(json.dumps(json.loads(out.read_text())["project"]))
    out2 = tmp_path / "d2.json"
    assert main(["design", str(proj), "--out", str(out2)]) == 0
    a, b = json.loads(out.read_text()), json.loads(out2.read_text())
    assert b["det_Q"] == pytest.approx(a["det_Q"], rel=1e-9)


@pytest.mark.parametrize("gains", ["co-design", "linear"])
def test_ts_vertices_project(tmp_path, gains):
    proj = {
        "plant": {
            "type": "ts-vertices",
            "A": [[[0, 1], [1, -0.5]], [[0, 1], [2, -0.5]]],
            "B": [[[0], [1]], [[0], [1]]],
            "state_names": ["p", "v"],
        },
        "design": {
            "u_max": [2.0],
            "x_max": {"p": 1.0},
            "alpha": 0.5,
            "gains": gains,
            "mc_runs": 200,
            "samples": 5000,
        },
    }
    f = tmp_path / "p.json"
    f.write_text(json.dumps(proj))
    out = tmp_path / "d.json"
    assert main(["design", str(f), "--out", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["verification"]["ok"] and d["state_names"] == ["p", "v"]
    assert len(d["gains"]) == 2
    # "linear": one gain F for both vertices (Sec. 12.3); PDC: one per vertex
    assert (d["gains"][0] == d["gains"][1]) == (gains == "linear")


BAD = [
    (
        {"preset": "pendulum/exp-1", "design": {"u_max": ["a"]}},
        r"design\.u_max\[0\]: expected `float`",
    ),
    (
        {"preset": "pendulum/exp-1", "design": {"u_max": [0]}},
        r"design\.u_max\[0\] = 0 V: must be in \(0",
    ),
    ({"preset": "pendulum/exp-1", "design": {"u_max": [-3]}}, r"u_max\[0\] = -3 V"),
    (
        {"preset": "pendulum/exp-1", "design": {"u_max": [16, 2]}},
        r"u_max has 2 entries",
    ),
    ({"preset": "pendulum/exp-1", "design": {"alpha": -1}}, r"design\.alpha = -1"),
    ({"preset": "pendulum/exp-1", "design": {"uod": {"phi": 0}}}, r"design\.uod\.phi"),
    (
        {"preset": "pendulum/exp-1", "design": {"x_max": {"zeta": 1}}},
        r"x_max\.zeta: unknown",
    ),
    (
        {"preset": "pendulum/exp-1", "design": {"gains": [[1, 2]]}},
        r"design\.gains has shape",
    ),
    (
        {"preset": "pendulum/exp-1", "design": {"gains": "linaer"}},
        r'design\.gains = "linaer": must be one of co-design, linear, lqr',
    ),
    (
        {"preset": "pendulum/exp-1", "design": {"lqr": {"Q": [[1]]}}},
        r"lqr\.Q has shape",
    ),
    ({"preset": "pendulum/exp-1", "design": {"frobnicate": 1}}, r"unknown field"),
    ({"preset": "nope"}, r"preset = \"nope\""),
    (
        {"plant": {"type": "ts-vertices", "A": [[[0, 1]]], "B": [[[0]]]}},
        r"plant\.A has shape",
    ),
    (
        {
            "plant": {
                "type": "ts-vertices",
                "A": [[[0, 1], [1, 0]]],
                "B": [[[0], [1], [2]]],
            },
            "design": {"u_max": 1},
        },
        r"plant\.B has shape",
    ),
    ({"plant": "mars-rover"}, r"plant\.type"),
    ([1, 2, 3], r"must be a JSON object"),
]


@pytest.mark.parametrize(("obj", "pattern"), BAD)
def test_bad_project_exits_2_with_one_line(tmp_path, capsys, obj, pattern):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(obj))
    code = main(["design", str(f), "--out", str(tmp_path / "o.json")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert re.search(pattern, err), err
    assert not (tmp_path / "o.json").exists()


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (
            '{"preset": "pendulum/exp-1", "design": {"u_max": [NaN]}}',
            r"NaN is not allowed",
        ),
        (
            '{"preset": "pendulum/exp-1", "design": {"u_max": [1e999]}}',
            r"u_max\[0\] = inf",
        ),
        (
            '{"preset": "pendulum/exp-1", "design": {"u_max": [16]',
            r"invalid JSON at line 1",
        ),
        ("[" * 100_000 + "]" * 100_000, r"nested too deeply|invalid JSON"),
        ("\x00\xff garbage", r"invalid JSON|cannot read"),
    ],
)
def test_unreadable_json_exits_2(tmp_path, capsys, text, pattern):
    f = tmp_path / "bad.json"
    f.write_text(text, encoding="utf-8", errors="surrogateescape")
    assert main(["design", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(pattern, err), err


def test_unknown_preset_and_missing_file(capsys):
    assert main(["design", "pendulum/exp-99"]) == 2
    assert "not a preset" in capsys.readouterr().err
    assert main(["design", "/nonexistent/file.json"]) == 2


def test_bad_flags_exit_2():
    p = run("design", "pendulum/exp-1", "--mc", "lots")
    assert p.returncode == 2 and p.stderr.count("\n") == 1
    assert "Traceback" not in p.stderr


def test_infeasible_exits_3_naming_the_family(tmp_path, capsys):
    f = tmp_path / "p.json"
    f.write_text(json.dumps({"preset": "pendulum/exp-1", "design": {"alpha": 50}}))
    assert main(["design", str(f), "--out", str(tmp_path / "o.json")]) == 3
    err = capsys.readouterr().err
    assert "Lyapunov" in err and "alpha=50" in err and err.count("\n") == 1


def test_unverified_design_exits_4(tmp_path):
    out = tmp_path / "o.json"
    assert (
        main(
            [
                "design",
                "textbook/ex-2.2.3-p2",
                "--out",
                str(out),
                "--mc",
                "100",
                "--samples",
                "5000",
            ]
        )
        == 4
    )
    v = json.loads(out.read_text())["verification"]
    assert v["ok"] is False and v["verdict"] == "refuted"
    x = np.array(v["counterexample"])  # a state in the claimed DA
    P = np.array(json.loads(out.read_text())["P"])
    assert x @ P @ x <= 1.0 + 1e-9


def test_require_grades_the_exit_code(tmp_path, capsys):
    # issue 9: Table 3.1's DA is what the thesis does (a level enlarged on the
    # nonlinear plant, backed by samples): exit 0 by default, 4 when certified is
    # required; pendulum exp-1 is certified.
    out = tmp_path / "o.json"
    args = ["design", "textbook/alg-3.2.1", "--out", str(out), "--mc", "100"]
    assert main(args) == 0
    assert re.search(r"^verdict +SAMPLE-BACKED$", capsys.readouterr().out, re.M)
    v = json.loads(out.read_text())["verification"]
    # the LMIs prove nothing (approximate PDC); the box proof may reach part of
    # the way (within its time budget), never the sampled level
    assert v["verdict"] == "sample-backed"
    d = json.loads(out.read_text())
    assert 0.0 <= v["certified_level"] < d["eta"]
    assert main([*args, "--require", "certified"]) == 4
    args = ["design", "pendulum/exp-1", "--out", str(out), "--mc", "100"]
    assert main([*args, "--require", "certified", "--samples", "20000"]) == 0
    assert json.loads(out.read_text())["verification"]["verdict"] == "certified"


def test_large_file_is_refused(tmp_path, capsys):
    f = tmp_path / "big.json"
    f.write_text('{"note": "' + "x" * (11 * 1024 * 1024) + '"}')
    assert main(["design", str(f)]) == 2
    assert "limited to" in capsys.readouterr().err


def test_unwritable_out(tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    code = main(
        [
            "design",
            "textbook/ex-2.2.3",
            "--out",
            str(blocker / "x.json"),
            "--mc",
            "10",
            "--samples",
            "1000",
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    # refused before any work: a file stands where a folder is needed
    assert err == f"tsstudio: error: --out {str(blocker / 'x.json')!r}: " + (
        f"{str(blocker)!r} is not a folder\n"
    )


def test_simulate_writes_the_trace_json(tmp_path):
    out = tmp_path / "t.json"
    p = run(
        "simulate",
        "pendulum/exp-1",
        "--out",
        str(out),
        "--mc",
        "100",
        "--governor",
        "optimal",
        "--t-end",
        "4",
    )
    assert p.returncode == 0, p.stderr
    assert "x_t* = x_d*" in p.stdout and "violations   none" in p.stdout
    tr = json.loads(out.read_text())
    for key in ("t", "x", "u", "x_t", "c", "state_names", "events", "summary"):
        assert key in tr
    assert tr["t"][-1] == pytest.approx(4.0)
    assert 0.5 <= tr["summary"]["t_reach"] <= 4.0
    assert max(tr["c"]) == 1.0 and len(tr["x"]) == len(tr["t"])


def test_simulate_without_governor_exits_4(tmp_path):
    out = tmp_path / "t.json"
    code = main(
        [
            "simulate",
            "pendulum/exp-1",
            "--out",
            str(out),
            "--mc",
            "50",
            "--governor",
            "none",
            "--t-end",
            "3",
        ]
    )
    assert code == 4
    assert "UoD left" in " ".join(json.loads(out.read_text())["summary"]["violations"])


def test_simulate_scenario_validation(tmp_path, capsys):
    f = tmp_path / "p.json"
    f.write_text(
        json.dumps(
            {"preset": "pendulum/exp-1", "scenario": {"x_d": {"x": 0.3, "phi": 0.1}}}
        )
    )
    assert (
        main(["simulate", str(f), "--out", str(tmp_path / "t.json"), "--mc", "0"]) == 2
    )
    assert "not an allowed equilibrium" in capsys.readouterr().err
    f.write_text(
        json.dumps({"preset": "pendulum/exp-1", "scenario": {"governor": "warp"}})
    )
    assert main(["simulate", str(f)]) == 2
    assert "scenario.governor" in capsys.readouterr().err
    f.write_text(json.dumps({"preset": "textbook/ex-3.2.2"}))
    assert main(["simulate", str(f)]) == 2
    assert "no scenario" in capsys.readouterr().err
    # an absurd start is refused by name (was: run, with an infinite summary)
    f.write_text(
        json.dumps({"preset": "pendulum/exp-1", "scenario": {"x0": {"phi": 1e300}}})
    )
    assert main(["simulate", str(f)]) == 2
    assert "scenario.x0.phi = 1e+300: must be in [-1e+06, 1e+06]" in (
        capsys.readouterr().err
    )


def _ctrl_c_default() -> None:
    """In the server child: SIGINT at its default, so Ctrl-C (SIGINT) stops it.

    A test run started in the background of a non-interactive shell (``make
    test &``) ignores SIGINT, and an ignored SIGINT is inherited: the server
    then never saw the tests' Ctrl-C and the tests timed out waiting for it.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_serve_starts_the_studio_and_reads_the_port_back(tmp_path):
    import os
    import signal
    import time
    import urllib.request

    proc = subprocess.Popen(
        [
            *TSSTUDIO,
            "serve",
            "--port",
            "0",
            "--store",
            str(tmp_path / "store"),
            "--project",
            "textbook/ex-3.2.2",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        preexec_fn=_ctrl_c_default,
    )
    try:
        deadline = time.monotonic() + 60
        line = ""
        while "TS Studio on" not in line and time.monotonic() < deadline:
            line = proc.stdout.readline()
        url = line.split()[3]
        assert url.startswith("http://127.0.0.1:") and not url.endswith(":0")
        assert str(tmp_path / "store") in line
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)


def test_serve_on_another_host_warns(tmp_path):
    import signal

    proc = subprocess.Popen(
        [
            *TSSTUDIO,
            "serve",
            "--host",
            "0.0.0.0",
            "--port",
            "0",
            "--store",
            str(tmp_path),
            "--project",
            "textbook/ex-3.2.2",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_ctrl_c_default,
    )
    try:
        err = proc.stderr.readline()
        assert "warning: serving on 0.0.0.0" in err and "no authentication" in err
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
