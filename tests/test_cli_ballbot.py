"""The Ballbot presets through the CLI (Sec. 7.2): design, simulate, unit per sample."""

from __future__ import annotations

import json

import numpy as np

from tsstudio.cli import EXIT_OK, EXIT_SPEC, EXIT_UNVERIFIED, main
from tsstudio.presets import BallbotScene, get_preset, preset_names


def test_presets_listed_and_built():
    for name in ("ballbot/exp-linear", "ballbot/exp-ts"):
        assert name in preset_names()
        scene = get_preset(name).spec
        assert isinstance(scene, BallbotScene) and len(scene.set_points) == 5
    assert get_preset("ballbot/exp-ts").spec.variant == "ts"


def test_design_writes_both_units(tmp_path, capsys):
    out = tmp_path / "d.json"
    assert main(["design", "ballbot/exp-linear", "--out", str(out)]) == EXIT_OK
    text = capsys.readouterr().out
    assert "verdict      CERTIFIED" in text and "9.75 V" in text
    obj = json.loads(out.read_text())
    assert obj["kind"] == "ballbot" and obj["variant"] == "linear"
    assert set(obj["units"]) == {"pcu", "vcu"}
    for rec in obj["units"].values():
        assert rec["verification"]["verdict"] == "certified"


def test_simulate_records_the_active_unit_per_sample(tmp_path, capsys):
    out = tmp_path / "t.json"
    assert main(["simulate", "ballbot/exp-linear", "--out", str(out)]) == EXIT_OK
    obj = json.loads(out.read_text())
    n = len(obj["t"])
    assert len(obj["unit"]) == n and np.shape(obj["x"]) == (n, 11)
    assert set(obj["unit"]) == {"VCU", "braking", "PCU"}
    assert obj["unit_names"] == ["VCU", "braking", "PCU"]
    s = obj["summary"]
    assert s["in_da"] and not s["fell"] and s["last_reached"]
    assert s["max_abs_u_demand"] <= 12.0
    assert obj["reached"][-1] is not None
    # the last leg's 2 % settling time, beside the reaching rule's leg
    settled, legs = s["settling_2pct"], s["legs"]
    assert len(settled) == len(legs) == 4 and settled[2] is None  # yaw only
    assert 0.7 * 21.1 <= settled[3] < legs[3]
    text = capsys.readouterr().out
    assert "set point 5" in text and f"within 2 % after {settled[3]:.2f} s" in text


def test_simulate_without_gina_fails_its_checks(tmp_path):
    out = tmp_path / "t0.json"
    argv = ["simulate", "ballbot/exp-linear", "--governor", "none", "--out", str(out)]
    assert main(argv) == EXIT_UNVERIFIED
    s = json.loads(out.read_text())["summary"]
    assert not s["gina"] and not s["in_da"] and s["max_abs_u_demand"] > 12.0


def test_bad_flags_are_one_line_errors(tmp_path, capsys):
    out = str(tmp_path / "x.json")
    argv = ["simulate", "ballbot/exp-ts", "--governor", "fuzzy", "--out", out]
    assert main(argv) == EXIT_SPEC
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--governor" in err[0]
    assert main(["design", "ballbot/exp-linear", "--samples", "1", "--out", out]) == 2
    assert "--samples" in capsys.readouterr().err
