"""Every examples/*.py runs in a fresh interpreter and prints the numbers it promises.

The scripts run two at a time (2 cores) in a temporary folder; each test then
reads its script's output. Thesis numbers carry their source and tolerance.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))
CHECKED = {
    "01_running_benchmark.py",
    "02_rate_oversaturation.py",
    "03_algorithm_3_2_1.py",
    "04_pendulum_gina.py",
    "05_pendulum_limits.py",
    "06_pendulum_position.py",
    "07_two_input_gina.py",
    "08_pendulum_switched.py",
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """stdout of every example (each must exit 0)."""
    cwd = tmp_path_factory.mktemp("examples")
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}

    def run(path: Path) -> tuple[str, subprocess.CompletedProcess[str]]:
        proc = subprocess.run(
            [sys.executable, str(path)],
            cwd=cwd,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        return path.name, proc

    with ThreadPoolExecutor(max_workers=2) as pool:
        done = dict(pool.map(run, SCRIPTS))
    failed = {
        k: p.stderr.strip().splitlines()[-1:] for k, p in done.items() if p.returncode
    }
    assert failed == {}
    return {k: p.stdout for k, p in done.items()}


def _number(text: str, pattern: str) -> float:
    m = re.search(pattern, text, flags=re.MULTILINE)
    assert m, f"no match for {pattern!r} in:\n{text}"
    return float(m.group(1))


def test_every_example_is_checked_and_has_the_house_shape():
    assert {p.name for p in SCRIPTS} == CHECKED
    for p in SCRIPTS:
        src = p.read_text()
        doc = src.split('"""')[1]
        assert "**Features:**" in doc, p.name
        assert "import tsstudio as ts" in src, p.name
        assert "def main() -> None:" in src, p.name
        assert src.rstrip().endswith('if __name__ == "__main__":\n    main()'), p.name


def test_running_benchmark(runs):
    out = runs["01_running_benchmark.py"]
    # Ex. 2.2.3 (thesis): det P1 = 2.92, P2 = 12.006, P3 = 24.209; P5 8.9404
    for label, det in (("P1", 2.92), ("P2", 12.006), ("P3", 24.209), ("P5", 8.9404)):
        got = _number(out, rf"^{label} +\S+ +([\d.]+)")
        assert got == pytest.approx(det, rel=1e-2), label
    assert re.search(r"^P1 .* certified \(UoD 1.6: inside\)", out, re.M)
    assert re.search(r"^P2 .* refuted \(UoD 1.6: CROSSES\)", out, re.M)
    assert re.search(r"^P3 .* refuted \(UoD 1.6: CROSSES\)", out, re.M)
    assert re.search(r"^P5 .* certified \(UoD 1.6: inside\)", out, re.M)


def test_rate_oversaturation(runs):
    out = runs["02_rate_oversaturation.py"]
    # O3, Ex. 3.2.2 / Table 3.1 row 1: det Q = 580.33, +-1 %
    assert _number(out, r"^det Q +([\d.]+)") == pytest.approx(580.33, rel=1e-2)
    assert _number(out, r"^max \|x1\| +([\d.]+)") <= 1.6 + 1e-3
    # the DA holds over-saturating states: |v| > u_max = 7 at some vertex
    assert _number(out, r"^vertex 2 +max \|v\| = ([\d.]+)") > 7.0
    assert re.search(r"^verification certified:", out, re.M)
    assert re.search(r"^re-verified +certified on 800000 samples", out, re.M)


def test_algorithm_3_2_1(runs):
    out = runs["03_algorithm_3_2_1.py"]
    # O4a: det Q at x1max = 1.27 is 836.50, +-0.5 %; argmax in [1.2, 1.32]
    m = re.search(r"^part 1 \(lines 1-6\) +([\d.]+) +1\.00 +([\d.]+)", out, re.M)
    assert m, out
    assert 1.2 <= float(m.group(1)) <= 1.32
    assert float(m.group(2)) == pytest.approx(836.50, rel=5e-3)
    # O4b: eta in [1.2, 1.3] (thesis 1.28)
    eta = _number(out, r"^part 2 \(enlarged\) +[\d.]+ +([\d.]+)")
    assert 1.2 <= eta <= 1.3
    assert re.search(r"^part 2 stopped +V' >= 0 at eta=", out, re.M)


def test_pendulum_experiment_1(runs):
    out = runs["04_pendulum_gina.py"]
    # Sec. 7.1, exp-1 reference design: det Q ~ 3.11
    assert _number(out, r"^det Q +([\d.]+)") == pytest.approx(3.11, rel=1e-2)
    assert re.search(r"^verification certified:", out, re.M)
    for strategy in ("fuzzy", "optimal"):
        t_reach = _number(out, rf"^{strategy} +([\d.]+)")
        assert 1.0 < t_reach < 4.5, strategy
        assert re.search(rf"^{strategy} .* none$", out, re.M), strategy
    # without GINA the pendulum falls (Sec. 7.1): the UoD is left
    assert re.search(r"^none +- +- .*UoD left: max \|phi\|", out, re.M)


def test_pendulum_experiment_2(runs):
    out = runs["05_pendulum_limits.py"]
    assert _number(out, r"at eta = ([\d.]+)") > 1.0  # Alg. 3.2.1 part 2 enlarged
    # Fig. 7.3: x_r* lies on the side opposite to x_d* = +0.5 m
    assert _number(out, r"^x_r\* +([-+][\d.]+) m") < 0
    assert _number(out, r"final ([-+][\d.]+) m") == pytest.approx(0.5, abs=1e-2)
    assert 0 < _number(out, r"^x_t\* = x_d\* +at t = ([\d.]+) s") < 4.0
    assert _number(out, r"^max \|u\| +([\d.]+) V") <= 33.0 + 1e-6
    assert re.search(r"^violations +none$", out, re.M)


def test_pendulum_experiment_3(runs):
    out = runs["06_pendulum_position.py"]
    det = _number(out, r"^det Q +([\d.]+)")
    assert 0 < det < 3.11  # a tighter input limit than exp-1: a smaller DA
    assert re.search(r"^verification certified:", out, re.M)
    assert _number(out, r"V/eta = ([\d.]+)") == pytest.approx(0.9, abs=1e-3)
    assert _number(out, r"^max V/eta +([\d.]+)") <= 0.9 + 1e-3
    assert _number(out, r"^final \|x\| +([\d.e+-]+)") < 1e-3


def test_two_input_gina(runs):
    out = runs["07_two_input_gina.py"]
    assert re.search(r"^verification certified:", out, re.M)
    for strategy in ("optimal", "single-level", "fuzzy", "curve"):
        m = re.search(
            rf"^{strategy} +([\d.]+) +([\d.]+) +([\d.]+) +([\d.]+) +none$", out, re.M
        )
        assert m, (strategy, out)
        t_reach, settled, u1, u2 = map(float, m.groups())
        assert 0 < t_reach < settled < 20.0
        assert u1 <= 2.0 + 1e-6 and u2 <= 3.0 + 1e-6


def test_pendulum_switched(runs):
    out = runs["08_pendulum_switched.py"]
    # Sec. 7.1.2: V1, V2, V3 each common to two controllers, none for all four
    for name in ("V1", "V2", "V3"):
        assert re.search(rf"^{name} .* certified$", out, re.M), name
    assert re.search(r"^joint +all four controllers: infeasible$", out, re.M)
    for label in ("smooth", "hard"):
        block = re.split(rf"^{label} +run", out, flags=re.M)[1]
        assert _number(block, r"ramp error +([\d.]+) m") <= 5e-3
        # GINA keeps u far below u_max = 12 V (not by construction; 2.22 V)
        assert _number(block, r"max \|u\| +([\d.]+) V") <= 2.5
        assert _number(block, r"max V/eta +([\d.]+)") <= 1.0 + 1e-4
        assert re.search(r"Thm 4.3.1 +holds at every switch", block)
    # the jump of the command v and of the plant input u at a switch (measured
    # v 0.097 vs 1.11 V, u 0.094 vs 0.78 V)
    for sig, ratio in (("v", 0.15), ("u", 0.2)):
        on = _number(out, rf"^switch jump {sig} +smoothing ([\d.]+) V")
        off = _number(out, rf"^switch jump {sig} .* hard ([\d.]+) V")
        assert off > 0.5 and on < ratio * off, (sig, on, off)
