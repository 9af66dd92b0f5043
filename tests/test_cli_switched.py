"""The switched presets through the CLI: pendulum/exp-3 (H4) and the ACC scenes (H3)."""

import dataclasses
import json

import numpy as np
import pytest

from tsstudio.cli import EXIT_OK, EXIT_SPEC, main
from tsstudio.presets import AccScene, get_preset, preset_names
from tsstudio.setpoint.exp3 import EXP3, MODES
from tsstudio.synthesis import switched
from tsstudio.synthesis.switched import SwitchedSpec


@pytest.fixture(scope="module")
def exp3_design():
    # the preset's switched design, with fewer samples and runs per member
    spec = dataclasses.replace(
        EXP3.spec, base=EXP3.spec.base.replace(samples=2000, mc_runs=5)
    )
    return switched.synthesize_switched(spec)


@pytest.fixture
def cached(monkeypatch, exp3_design):
    # the CLI's synthesis of pendulum/exp-3 returns the module's design
    seen = []

    def fake(spec, *a, **kw):
        seen.append(spec)
        return exp3_design

    monkeypatch.setattr(switched, "synthesize_switched", fake)
    return seen


def test_the_new_presets_are_listed(capsys):
    assert main(["presets"]) == EXIT_OK
    names = capsys.readouterr().out.split()
    for n in (
        "textbook/table-4.1",
        "pendulum/exp-3",
        "pendulum/exp-3-single",
        "acc/automaton",
        "acc/rfs",
    ):
        assert n in names and n in preset_names()
    assert isinstance(get_preset("pendulum/exp-3").spec, SwitchedSpec)
    assert get_preset("pendulum/exp-3").switched_scenario == EXP3.scenario
    assert isinstance(get_preset("acc/rfs").spec, AccScene)


def test_design_exp3_writes_levels(cached, exp3_design, tmp_path, capsys):
    out = tmp_path / "e3.json"
    code = main(["design", "pendulum/exp-3", "--out", str(out), "--mc", "5"])
    assert cached and cached[0].base.mc_runs == 5  # --mc reached the base spec
    obj = json.loads(out.read_text())
    assert obj["kind"] == "switched" and obj["verdict"] == exp3_design.verdict
    assert [lv["name"] for lv in obj["switched"]["lyapunov"]] == ["V1", "V2", "V3"]
    members = sum(len(lv.controllers) for lv in exp3_design.lyapunov)
    assert len(obj["levels"]) == members
    for rec in obj["levels"]:
        for key in ("P", "eta", "det_Q", "uod", "alpha", "gains", "verification"):
            assert key in rec, key
        assert rec["verification"]["verdict"] in ("certified", "sample-backed")
        assert rec["lyapunov"] in ("V1", "V2", "V3")
    assert obj["switched"]["joint"]["status"] == exp3_design.joint.status
    assert code == EXIT_OK
    assert "V1: controllers" in capsys.readouterr().out


def test_simulate_exp3_writes_the_mode(cached, tmp_path, capsys):
    out = tmp_path / "trace.json"
    code = main(["simulate", "pendulum/exp-3", "--t-end", "3", "--out", str(out)])
    obj = json.loads(out.read_text())
    t = np.array(obj["t"])
    mode = np.array(obj["mode"])
    assert t[-1] == pytest.approx(3.0, abs=0.02)
    assert mode.shape == t.shape and obj["mode_names"] == list(MODES)
    assert set(mode.tolist()) <= set(range(len(MODES)))
    assert np.array(obj["blend"]).shape == (len(t), len(MODES))
    s = obj["summary"]
    assert s["lyapunov_check"] == []  # Thm 4.3.1 at every switch
    assert s["max_abs_u"] <= 12.0 + 1e-9 and s["max_da_ratio"] <= 1 + 1e-6
    assert code == EXIT_OK
    assert "Thm 4.3.1    holds at every switch" in capsys.readouterr().out


@pytest.mark.parametrize("kind", ["automaton", "rfs"])
def test_acc_scenes(kind, tmp_path, capsys):
    name = f"acc/{kind}"
    d = tmp_path / "d.json"
    assert main(["design", name, "--out", str(d)]) == EXIT_OK
    obj = json.loads(d.read_text())
    assert obj["kind"] == "acc-scene" and obj["modes"] == ["f1", "f2", "f3", "f4"]
    assert obj["rule_base"] and "reconstruction" in obj["note"]
    tr = tmp_path / "t.json"
    assert main(["simulate", name, "--t-end", "600", "--out", str(tr)]) == EXIT_OK
    run = json.loads(tr.read_text())
    assert run["mode_names"] == ["f1", "f2", "f3", "f4"]
    assert len(run["mode"]) == len(run["t"]) and run["t"][-1] == pytest.approx(600)
    assert run["summary"]["inside_epsilon_region"] is True
    assert run["summary"]["max_abs_acc"] <= 1.0 + 1e-12
    if kind == "rfs":
        w = np.array(run["blend"])
        assert np.allclose(w.sum(axis=1), 1.0)
    capsys.readouterr()
    # no LMI design: the design flags are refused by name
    assert main(["design", name, "--out", str(d), "--mc", "5"]) == EXIT_SPEC
    assert "--mc: this preset has no LMI design" in capsys.readouterr().err
