"""The Python face (tsstudio.api, re-exported by the package root)."""

from __future__ import annotations

import dataclasses
import doctest
import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

import tsstudio as ts
import tsstudio.api

warnings.filterwarnings("ignore", module="cvxpy")

VERTEX_PROJECT = {
    "plant": {
        "type": "ts-vertices",
        "A": [[[0, 1], [1, -0.5]], [[0, 1], [2, -0.5]]],
        "B": [[[0], [1]], [[0], [1]]],
        "state_names": ["p", "v"],
    },
    "design": {"u_max": [2.0], "x_max": {"p": 1.0}, "alpha": 0.5, "mc_runs": 50},
}


@pytest.fixture(scope="module")
def ex322() -> ts.Design:
    return ts.synthesize(ts.open_project("textbook/ex-3.2.2"), mc_runs=100)


@pytest.fixture(scope="module")
def gina2() -> tuple[ts.Project, ts.Design]:
    project = ts.open_project("textbook/gina-2in")
    return project, ts.synthesize(project, mc_runs=50)


# -- the package root ---------------------------------------------------------


def test_root_is_lazy_and_complete():
    code = (
        "import sys, tsstudio\n"
        "before = sorted(k for k in sys.modules if k.startswith('tsstudio.'))\n"
        "spec = tsstudio.DesignSpec\n"
        "mid = 'tsstudio.storage.validate' in sys.modules\n"
        "tsstudio.open_project\n"
        "after = 'tsstudio.storage.validate' in sys.modules\n"
        "viser = any(k.split('.')[0] == 'viser' for k in sys.modules)\n"
        "print(before, mid, after, viser)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.split() == ["[]", "False", "True", "False"]
    for name in ts.__all__:
        assert getattr(ts, name) is not None
        assert name in dir(ts)
    assert ts.synthesize is tsstudio.api.synthesize
    assert issubclass(ts.SpecError, ValueError)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        ts.nope  # noqa: B018
    from tsstudio import errors  # submodules still import through the root

    assert errors.SpecError is ts.SpecError


def test_docstring_examples_run():
    res = doctest.testmod(tsstudio.api, optionflags=doctest.ELLIPSIS)
    assert res.attempted >= 20
    assert res.failed == 0


# -- open_project ---------------------------------------------------------------


def test_open_preset():
    p = ts.open_project("pendulum/exp-1")
    assert isinstance(p, ts.Project)
    assert p.source == "pendulum/exp-1"
    assert p.title.startswith("Pendulum experiment I")
    assert p.spec.plant == "pendulum"
    assert p.spec.u_max.tolist() == [16.0]
    assert p.scenario.governor == "fuzzy"
    np.testing.assert_allclose(p.scenario.x_d, [0, 0.45, 0, 0, 0])
    assert ts.open_project("textbook/ex-3.2.2").scenario is None
    assert "textbook/alg-3.2.1" in ts.preset_names()


def test_open_project_file(tmp_path):
    obj = {
        "preset": "pendulum/exp-1",
        "title": "slower",
        "design": {"u_max": [12], "alpha": 1.0},
        "scenario": {"x_d": {"x": 0.3}, "governor": "optimal", "t_end": 3},
    }
    path = tmp_path / "mine.tsproj.json"
    path.write_text(json.dumps(obj))
    p = ts.open_project(path)
    assert p.source == str(path)
    assert p.title == "slower"
    assert p.spec.u_max.tolist() == [12.0]
    assert p.spec.alpha == 1.0
    assert p.spec.udot_max.tolist() == [1000.0]  # the preset's, kept
    assert p.scenario.governor == "optimal"
    assert p.scenario.t_end == 3.0
    np.testing.assert_allclose(p.scenario.x_d, [0, 0.3, 0, 0, 0])
    np.testing.assert_allclose(p.scenario.x0, [0, -0.2, 0, 0, 0])  # the preset's
    same = ts.open_project(obj)  # the JSON object itself, not a file
    assert (same.source, same.title, same.spec.alpha) == ("", "slower", 1.0)
    np.testing.assert_array_equal(same.spec.u_max, p.spec.u_max)
    np.testing.assert_array_equal(same.scenario.x_d, p.scenario.x_d)


def test_open_project_bad_input(tmp_path):
    with pytest.raises(ts.SpecError, match="not a preset .*nor a readable file"):
        ts.open_project("pendulum/exp-9")
    with pytest.raises(ts.SpecError, match="must be a preset name, a file path"):
        ts.open_project(42)  # type: ignore[arg-type]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"preset": "pendulum/exp-1", "design": {"u_max": -3}}))
    with pytest.raises(ts.SpecError, match=r"design\.u_max\[0\] = -3 V: must be in"):
        ts.open_project(bad)
    with pytest.raises(ts.SpecError, match=r"unknown field.*colour"):
        ts.open_project({"preset": "pendulum/exp-1", "colour": "red"})
    with pytest.raises(ts.SpecError, match=r"scenario\.x_d\.y: unknown"):
        ts.open_project({"preset": "pendulum/exp-1", "scenario": {"x_d": {"y": 1}}})
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    with pytest.raises(ts.SpecError, match="invalid JSON at line 1"):
        ts.open_project(broken)


# -- synthesize and verify ------------------------------------------------------


def test_synthesize_reproduces_example_3_2_2(ex322):
    # O3, Ex. 3.2.2: det Q = 580.33, +-1 %
    assert ex322.det_Q == pytest.approx(580.33, rel=1e-2)
    assert ex322.eta == 1.0
    assert ex322.verification.ok
    assert ex322.verification.mc_runs == 100
    assert ex322.spec.mc_runs == 100
    assert ex322.gains.shape == (2, 1, 3)


def test_synthesize_takes_a_spec_and_a_file_project(tmp_path):
    path = tmp_path / "vertices.json"
    path.write_text(json.dumps(VERTEX_PROJECT))
    p = ts.open_project(path)
    d = ts.synthesize(p.spec)
    assert d.state_names == ("p", "v")
    assert d.verification.ok
    assert np.sqrt(d.Q[0, 0]) <= 1.0 + 1e-6  # x_max.p = 1 (3.5a)
    assert d.det_Q == pytest.approx(ts.synthesize(p).det_Q, rel=1e-9)
    tr = ts.simulate(d, {"p": 0.3})
    assert np.max(np.abs(tr.x[-1])) < 1e-4  # back at the origin after 10 s


def test_synthesize_bad_input():
    p = ts.open_project("textbook/ex-3.2.2")
    with pytest.raises(
        ts.SpecError, match=r"design\.mc_runs = -1: must be in \[0, 1000000\]"
    ):
        ts.synthesize(p, mc_runs=-1)
    with pytest.raises(ts.SpecError, match=r"design\.u_max\[0\] = -7.*\(0, inf\)"):
        ts.synthesize(p, u_max=[-7.0])
    with pytest.raises(ts.SpecError, match=r"design\.u_max has 2 entries"):
        ts.synthesize(p, u_max=[7.0, 7.0])
    with pytest.raises(ts.SpecError, match=r"design\.alpha = \"fast\": must be a"):
        ts.synthesize(p, alpha="fast")
    with pytest.raises(ts.SpecError, match=r"unknown field\(s\) alhpa; allowed: "):
        ts.synthesize(p, alhpa=1.0)
    with pytest.raises(ts.SpecError, match="expected a DesignSpec or a Project"):
        ts.synthesize("textbook/ex-3.2.2")  # type: ignore[arg-type]
    with pytest.raises(ts.InfeasibleError, match=r"Lyapunov.*alpha=20.*lower alpha"):
        ts.synthesize(ts.open_project("textbook/ex-2.2.3-p2"), alpha=20.0)


def test_verify_confirms_and_refutes(ex322):
    again = ts.verify(ex322, mc_runs=150, seed=3)
    assert again.ok
    assert again.mc_runs == 150
    assert again.min_margin == pytest.approx(ex322.verification.min_margin, abs=1e-9)
    # the same P at four times the level leaves the UoD: refuted by samples
    worse = ts.verify(dataclasses.replace(ex322, eta=4.0), mc_runs=100)
    assert not worse.ok
    assert not worse.vdot_ok
    assert worse.mc_violations > 0
    with pytest.raises(ts.SpecError, match=r"design\.samples = 5: must be in"):
        ts.verify(ex322, samples=5)
    with pytest.raises(ts.SpecError, match="expected a Design"):
        ts.verify(ex322.spec)  # type: ignore[arg-type]


# -- simulate -------------------------------------------------------------------


def test_simulate_scenario_with_gina(gina2):
    project, design = gina2
    tr = ts.simulate(design, scenario=project)
    assert isinstance(tr, ts.Trace)
    assert tr.c[-1] == 1.0
    np.testing.assert_allclose(tr.x[-1], project.scenario.x_d, atol=1e-4)
    s = ts.summarize(design, project, tr)
    assert s["converged"] and s["violations"] == []
    assert 1.0 < s["t_reach"] < 10.0
    assert max(s["max_abs_u"][0] / 2.0, s["max_abs_u"][1] / 3.0) <= 1 + 1e-6
    short = ts.simulate(
        design, [0.5, 0.5, 0, 0], scenario=project.scenario, governor="fuzzy", t_end=2
    )
    assert short.t[-1] == pytest.approx(2.0)
    np.testing.assert_allclose(short.x[0], [0.5, 0.5, 0, 0])


def test_simulate_free_run(ex322):
    tr = ts.simulate(ex322, {"x1": 0.5}, t_end=4.0)
    assert tr.t[-1] == pytest.approx(4.0)
    assert tr.x_t is None
    np.testing.assert_allclose(tr.x[0], [0.5, 0, 0])
    V = np.einsum("ki,ij,kj->k", tr.x, ex322.P, tr.x)
    assert np.all(np.diff(V) <= 1e-9)  # inside the DA V decreases
    assert np.max(np.abs(tr.u)) <= 7.0 + 1e-9


def test_simulate_bad_input(ex322, gina2):
    project, design = gina2
    with pytest.raises(ts.SpecError, match="give x0 or a scenario"):
        ts.simulate(ex322)
    with pytest.raises(ts.SpecError, match=r"x0 has shape \[2\]; expected \[3\]"):
        ts.simulate(ex322, [0.1, 0.2])
    with pytest.raises(ts.SpecError, match=r"x0\.x9: unknown; choose from x1, x2, u"):
        ts.simulate(ex322, {"x9": 1.0})
    with pytest.raises(ts.SpecError, match=r"t_end = 0 s: must be in \(0, 600\] s"):
        ts.simulate(ex322, [0.1, 0, 0], t_end=0)
    with pytest.raises(ts.SpecError, match="governor: needs a scenario"):
        ts.simulate(ex322, [0.1, 0, 0], governor="optimal")
    with pytest.raises(ts.SpecError, match="has no scenario"):
        ts.simulate(ex322, scenario=ts.open_project("textbook/ex-3.2.2"))
    with pytest.raises(ts.SpecError, match=r"scenario\.governor = 'greedy'"):
        ts.simulate(design, scenario=project, governor="greedy")


# -- bundles --------------------------------------------------------------------


def test_export_and_verify_bundle(tmp_path, gina2):
    project, design = gina2
    out = ts.export_bundle(tmp_path / "b", design, project)
    names = {p.name for p in out.iterdir()}
    assert {"project.json", "design.json", "trace.csv", "manifest.json"} <= names
    saved = json.loads((out / "design.json").read_text())
    assert saved["det_Q"] == pytest.approx(design.det_Q, rel=1e-12)
    assert ts.verify_bundle(out) == []
    (out / "gains.csv").write_text("vertex,channel\n")
    assert ts.verify_bundle(out) == [
        "gains.csv: changed since export (SHA-256 differs)"
    ]
    with pytest.raises(ts.SpecError, match="exists and is not empty"):
        ts.export_bundle(out, design)
    with pytest.raises(ts.SpecError, match="no manifest.json"):
        ts.verify_bundle(tmp_path)
    with pytest.raises(ts.SpecError, match="trace: needs its scenario"):
        ts.export_bundle(
            tmp_path / "c", design, trace=ts.simulate(design, [0, 0, 0, 0])
        )
