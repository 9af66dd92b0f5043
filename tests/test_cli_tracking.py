"""``tsstudio simulate`` of the tracking presets (LISA-GINA, Ch. 10-12)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tsstudio.cli import EXIT_OK, EXIT_SPEC, EXIT_UNVERIFIED, main
from tsstudio.presets import TrackingScene, get_preset, preset_names, tracking_names


def test_tracking_presets_are_listed() -> None:
    assert tracking_names() == [
        "pendulum/tracking",
        "ballbot/tracking",
        "vtol/evasive",
        "vtol/evasive-small",
        "vtol/evasive-codesigned",
    ]
    for name in tracking_names():
        assert name in preset_names()
        scene = get_preset(name).spec
        assert isinstance(scene, TrackingScene) and scene.name == name
    assert get_preset("vtol/evasive").spec.e0[:3] == (-50.0, 0.0, -20.0)
    assert get_preset("pendulum/tracking").spec.e0[1] == 1.2


def _run(capsys, tmp_path, *extra: str) -> tuple[int, str, dict]:  # noqa: ANN001
    out = tmp_path / "t.json"
    rc = main(["simulate", "pendulum/tracking", *extra, "--out", str(out)])
    text = capsys.readouterr().out
    return rc, text, json.loads(out.read_text())


def test_pendulum_lisa_gina_against_static(tmp_path, capsys) -> None:  # noqa: ANN001
    rc, text, lisa = _run(capsys, tmp_path)
    assert rc == EXIT_OK
    assert "thesis-reported 1" in text and "c = 1 at" in text
    assert "error DA     certified on the error model (covers:" in text
    s = lisa["summary"]
    assert s["verdict"] == "certified" and s["verdict_reasons"]
    assert "LISA cond.   holds" in text and s["lisa_condition"] is True
    assert s["allocation"] == "lisa" and s["governor"] is True
    assert s["alpha_L"] == pytest.approx(1.0, abs=0.05) and s["alpha_L_thesis"] == 1.0
    for key in ("t", "x_T", "e", "e_t", "x_set", "c", "eta0_t", "alpha_t", "u_T"):
        assert len(lisa[key]) == len(lisa["t"])
    assert "u_e_demand" in lisa and lisa["alpha_L"] == s["alpha_L"]
    e = np.array(lisa["e"])
    assert e[0, 1] == pytest.approx(1.2)
    assert max(s["peaks"]["u_e_clip"]) == 0.0  # the demand never clipped
    assert "DA check     holds: the error stays in E(P, eta(t))" in text
    assert s["outside_da_until"] is None and s["max_V_over_eta"] <= 1.0 + 1e-9
    rc, _, static = _run(capsys, tmp_path, "--allocation", "static")
    assert rc == EXIT_OK
    # Sec. 12.1: LISA-GINA removes the error in about half the static time
    ratio = s["settling_time_1pct"] / static["summary"]["settling_time_1pct"]
    assert 0.3 < ratio < 0.7
    # the static share without GINA is unstable (the thesis: above 30 V)
    rc, text, bad = _run(
        capsys, tmp_path, "--allocation", "static", "--governor", "none"
    )
    assert rc == EXIT_UNVERIFIED and "FAILED" in text and "|phi|" in text
    assert "DA check     FAILS: the error lies outside E(P, eta(t))" in text
    assert bad["summary"]["outside_da_until"] > 0.0
    assert bad["summary"]["failure"].startswith("failed at")
    assert max(bad["summary"]["peaks"]["u_e_demand"]) > 30.0


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["simulate", "pendulum/exp-1", "--allocation", "static"], "--allocation"),
        (["simulate", "pendulum/tracking", "--governor", "curve"], "--governor"),
        (["simulate", "pendulum/tracking", "--t-end", "0"], "--t-end"),
    ],
)
def test_bad_options(argv, field, capsys) -> None:  # noqa: ANN001
    assert main(argv) == EXIT_SPEC
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["design", "vtol/evasive"], "tsstudio simulate vtol/evasive"),
        (["export", "pendulum/tracking", "--out", "b"], "tsstudio simulate"),
        (["simulate", "pendulum/tracking", "--out", ""], "--out ''"),
        (["simulate", "pendulum/tracking", "--mc", "5"], "--mc"),
        (["trajectory", "pendulum/trajectory", "--out", ""], "--out ''"),
    ],
)
def test_tracking_presets_refused_elsewhere(argv, field, capsys) -> None:  # noqa: ANN001
    assert main(argv) == EXIT_SPEC
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and field in err[0]
    assert captured.out == ""  # refused before any work


def test_a_run_outside_its_da_fails_its_check(tmp_path, capsys) -> None:  # noqa: ANN001
    # the Ballbot's 0.5 m start lies outside the error DA: with GINA the error
    # stays in E(P, eta(t)) around e_t* (exit 0); without GINA nothing covers
    # the first 0.45 s, so the run fails its check (exit 4) though it converges
    out = tmp_path / "b.json"
    argv = ["simulate", "ballbot/tracking", "--out", str(out)]
    assert main(argv) == EXIT_OK
    assert "DA check     holds" in capsys.readouterr().out
    assert json.loads(out.read_text())["summary"]["outside_da_until"] is None
    assert main([*argv, "--governor", "none"]) == EXIT_UNVERIFIED
    cap = capsys.readouterr()
    s = json.loads(out.read_text())["summary"]
    assert s["verdict"] == "certified" and s["failure"] == ""
    assert s["settling_time_1pct"] < 10.0  # it converges nonetheless
    assert 0.0 < s["outside_da_until"] < 2.0 and s["max_V_over_eta"] > 1.0
    assert (
        f"DA check     FAILS: the error lies outside E(P, eta(t)) around e_t* "
        f"(0 without GINA) until t = {s['outside_da_until']:.3f} s" in cap.out
    )
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and "outside the DA E(P, eta(t))" in err[0]
