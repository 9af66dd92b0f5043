"""``tsstudio trajectory``: Algorithm 8.2.1 and the optimiser, Ballbot waypoints."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tsstudio.cli import EXIT_OK, EXIT_SPEC, main
from tsstudio.presets import (
    TrajectoryScene,
    get_preset,
    preset_names,
    trajectory_names,
)
from tsstudio.tracking.waypoints import BALLBOT_WAYPOINTS, ballbot_plant


def test_trajectory_presets() -> None:
    assert trajectory_names() == [
        "pendulum/trajectory",
        "ballbot/waypoints",
        "vtol/evasive-trajectory",
    ]
    for name in trajectory_names():
        assert name in preset_names()  # `tsstudio presets` and the studio list them
    pre = get_preset("ballbot/waypoints")
    assert isinstance(pre.spec, TrajectoryScene)
    assert pre.spec.d_rot == 0.1 and "VCU" in pre.note and "§9" in pre.note
    np.testing.assert_array_equal(np.asarray(pre.spec.waypoints), BALLBOT_WAYPOINTS)


def test_presets_command_unchanged(capsys) -> None:  # noqa: ANN001
    assert main(["presets"]) == EXIT_OK
    assert capsys.readouterr().out.split() == preset_names()


def test_algorithm_821(tmp_path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "t.json"
    assert main(["trajectory", "ballbot/waypoints", "--out", str(out)]) == EXIT_OK
    text = capsys.readouterr().out
    assert "total time   43.7500 s" in text
    assert "piece 4" in text and "waypoint 4" in text and "peak use" in text
    assert "compute time" in text
    obj = json.loads(out.read_text())
    assert obj["total_time"] == pytest.approx(43.75)
    assert len(obj["pieces"]) == 4
    plant = ballbot_plant(0.1)
    assert obj["state_names"] == list(plant.state_names)
    t, x, u = np.array(obj["t"]), np.array(obj["x_T"]), np.array(obj["u_T"])
    assert x.shape == (t.size, 8) and u.shape == (t.size, 3)
    assert t[0] == 0.0 and t[-1] == pytest.approx(43.75)
    np.testing.assert_allclose(x[0, [0, 4]], BALLBOT_WAYPOINTS[0], atol=1e-9)
    np.testing.assert_allclose(x[-1, [0, 4]], BALLBOT_WAYPOINTS[-1], atol=1e-9)
    assert np.max(np.abs(u)) <= 8.0 * (1 + 1e-9)
    d = np.array(obj["flat_outputs"]["derivatives"])
    assert d.shape == (2, 5, t.size)  # y_f and 4 derivatives per flat output
    # within piece 1 (500 samples): the listed y_f1' is the time derivative of y_f1
    k = slice(0, 500)
    grad = np.gradient(d[0, 0, k], t[k])
    np.testing.assert_allclose(grad[2:-2], d[0, 1, k][2:-2], atol=1e-3)


def test_optimise(tmp_path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "o.json"
    argv = ["trajectory", "ballbot/waypoints", "--optimise", "--out", str(out)]
    assert main([*argv, "--budget", "30"]) == EXIT_OK
    text = capsys.readouterr().out
    assert "optimiser" in text and "43.7500 s" in text
    obj = json.loads(out.read_text())
    assert obj["total_time"] <= 43.25
    assert obj["total_time"] == pytest.approx(42.42, abs=0.05)
    assert max(obj["peak"]) <= 1.0
    u = np.array(obj["u_T"])
    assert np.max(np.abs(u)) <= 8.0


def test_pendulum_trajectory(tmp_path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "p.json"
    assert main(["trajectory", "pendulum/trajectory", "--out", str(out)]) == EXIT_OK
    text = capsys.readouterr().out
    assert "piece 2" in text and "waypoint 2" in text
    assert "y_f = x - 0.25667 phi, computed" in text and "10.53 V" in text
    obj = json.loads(out.read_text())
    assert obj["state_names"] == ["phi", "x", "x_dot", "phi_dot"]
    assert np.max(np.abs(np.array(obj["u_T"]))) <= 8.4
    np.testing.assert_allclose(
        obj["flat_outputs"]["psi"][0], [-0.25667, 1.0, 0.0, 0.0], atol=1e-5
    )


def test_vtol_evasive(tmp_path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "v.json"
    argv = ["trajectory", "vtol/evasive-trajectory", "--out", str(out)]
    assert main(argv) == EXIT_OK
    text = capsys.readouterr().out
    assert "total time   10.0000 s" in text and "v1 14.97" in text
    obj = json.loads(out.read_text())
    assert obj["total_time"] == pytest.approx(10.0)
    assert max(obj["peak"]) <= 1.0 and len(obj["pieces"]) == 1
    assert np.array(obj["x_T"]).shape == (len(obj["t"]), 6)


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["trajectory", "pendulum/exp-1"], "SPEC"),
        (["trajectory", "nope"], "SPEC"),
        (["trajectory", "vtol/evasive-trajectory", "--optimise"], "--optimise"),
        (
            ["trajectory", "ballbot/waypoints", "--optimise", "--budget", "0"],
            "--budget",
        ),
        # a file where the folder should be (a missing folder is made, as for
        # every command's --out)
        (["trajectory", "ballbot/waypoints", "--out", f"{__file__}/t.json"], "--out"),
    ],
)
def test_errors(argv, field, capsys) -> None:  # noqa: ANN001
    assert main(argv) == EXIT_SPEC
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]


@pytest.mark.parametrize("cmd", ["design", "simulate", "export"])
def test_other_commands_refuse_trajectory_presets(cmd, tmp_path, capsys) -> None:  # noqa: ANN001
    argv = [cmd, "pendulum/trajectory"]
    if cmd == "export":
        argv += ["--out", str(tmp_path / "b")]
    assert main(argv) == EXIT_SPEC
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tsstudio trajectory pendulum/trajectory" in err[0]
    assert not (tmp_path / "b").exists()
