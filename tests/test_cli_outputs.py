"""What every command writes, and what a refused command leaves alone.

Strict JSON out (no NaN/Infinity tokens), --out checked before any work,
atomic writes without stray temp files, and one-line refusals that name the
option (a careless user's tries, from the CLI review of 2026-12-14).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from tsstudio.cli import EXIT_OK, EXIT_SPEC, EXIT_UNVERIFIED, main


def _strict(path: Path) -> dict:
    def refuse(name: str) -> None:
        raise AssertionError(f"{path.name}: non-standard JSON constant {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_tracking_run_that_never_converges_exits_4_with_strict_json(
    tmp_path, capsys
) -> None:  # noqa: ANN001
    out = tmp_path / "t.json"
    rc = main(["simulate", "pendulum/tracking", "--t-end", "0.001", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == EXIT_UNVERIFIED
    assert "after never" in cap.out and "not removed within the run" in cap.err
    obj = _strict(out)
    assert obj["c_one_time"] is None


def test_a_project_with_nan_names_the_file_and_position(tmp_path, capsys) -> None:  # noqa: ANN001
    f = tmp_path / "j.json"
    f.write_text('{"preset": "pendulum/exp-1",\n "design": {"alpha": NaN}}')
    assert main(["design", str(f)]) == EXIT_SPEC
    err = capsys.readouterr().err
    assert err == (
        f"tsstudio: error: SPEC {str(f)!r}: line 2 column 22: JSON constant NaN is "
        "not allowed: numbers must be finite\n"
    )


def test_out_is_checked_before_any_work(tmp_path, capsys) -> None:  # noqa: ANN001
    folder = tmp_path / "isdir"
    folder.mkdir()
    for argv in (
        ["design", "pendulum/exp-1"],
        ["simulate", "pendulum/tracking"],
        ["trajectory", "ballbot/waypoints"],
    ):
        assert main([*argv, "--out", str(folder)]) == EXIT_SPEC
        assert capsys.readouterr().err == (
            f"tsstudio: error: --out {str(folder)!r}: is a folder; give a file name\n"
        )
    assert list(folder.iterdir()) == [] and list(tmp_path.iterdir()) == [folder]


def test_a_refused_sweep_leaves_both_files_alone(tmp_path, capsys) -> None:  # noqa: ANN001
    csv = tmp_path / "part.csv"
    csv.write_text("old\n")
    (tmp_path / "part.json").mkdir()
    before = _sha(csv)
    argv = ["sweep", "textbook/ex-3.2.2", "--scheduler", "none", "--mc", "10"]
    argv += ["--samples", "100", "--param", "alpha=0.1:0.5:2"]
    assert main([*argv, "--out", str(tmp_path / "part")]) == EXIT_SPEC
    assert "is a folder" in capsys.readouterr().err
    assert _sha(csv) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["part.csv", "part.json"]
    assert main([*argv, "--out", ""]) == EXIT_SPEC
    assert "--out '': needs a file name" in capsys.readouterr().err


def test_trajectory_out_is_atomic_and_makes_its_folder(tmp_path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "new" / "w.json"
    assert main(["trajectory", "pendulum/trajectory", "--out", str(out)]) == EXIT_OK
    obj = _strict(out)
    assert obj["total_time"] > 0
    assert [p.name for p in out.parent.iterdir()] == ["w.json"]  # no temp file
    capsys.readouterr()
    assert main(["trajectory", "pendulum/trajectory", "--budget", "3"]) == EXIT_SPEC
    assert capsys.readouterr().err == (
        "tsstudio: error: --budget: the optimiser's budget, given without --optimise\n"
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["simulate", "pendulum/tracking", "--scheduler", "tcp://127.0.0.1:1"],
            "--scheduler/--workers: a tracking run runs in this process",
        ),
        (
            ["simulate", "pendulum/tracking", "--workers", "3"],
            "--scheduler/--workers: a tracking run runs in this process",
        ),
        (
            ["sweep", "ballbot/exp-ts", "--param", "alpha=1:2:2"],
            "a Ballbot scene (three units); 'sweep' takes a single design",
        ),
        (
            ["sweep", "pendulum/tracking", "--samples", "200"]
            + ["--param", "alpha=1:2:2"],
            "a tracking preset (Ch. 10-12)",
        ),
    ],
)
def test_options_that_would_be_ignored_are_refused(argv, message, capsys) -> None:  # noqa: ANN001
    assert main(argv) == EXIT_SPEC
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_a_trajectory_project_names_the_preset_to_plan(tmp_path, capsys) -> None:  # noqa: ANN001
    f = tmp_path / "j5.json"
    f.write_text('{"schema_version": 2, "preset": "ballbot/waypoints"}')
    assert main(["simulate", str(f)]) == EXIT_SPEC
    assert "use 'tsstudio trajectory ballbot/waypoints'" in capsys.readouterr().err
