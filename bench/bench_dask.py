"""What dask.distributed costs and gains (issue 10): CLI calls and a sweep.

Prints, each measured in this run:

- the start-up of a LocalCluster of 2 workers (connect) and its close;
- ``tsstudio design PRESET`` wall time with ``--scheduler none`` (in-process,
  Monte-Carlo on forked workers) and ``--scheduler local`` (a LocalCluster
  started and closed), and their ratio;
- ``tsstudio sweep PRESET --param alpha=0.5:4:8`` with ``--scheduler none``
  (the points one after the other) and ``local`` (one dask task per point), and
  the ratio.

Run: .venv/bin/python bench/bench_dask.py [--quick]
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

TSSTUDIO = [sys.executable, "-m", "tsstudio.cli"]


def _wall(args: list[str]) -> float:
    t0 = time.perf_counter()
    p = subprocess.run([*TSSTUDIO, *args], capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if p.returncode not in (0, 4):
        raise SystemExit(f"{' '.join(args)} failed ({p.returncode}): {p.stderr}")
    return dt


def main() -> None:
    quick = "--quick" in sys.argv
    from tsstudio import cluster

    t0 = time.perf_counter()
    client = cluster.connect(n_workers=2)
    t1 = time.perf_counter()
    cluster.close(client)
    t2 = time.perf_counter()
    print(f"LocalCluster(2 workers): start {t1 - t0:.2f} s, close {t2 - t1:.2f} s")

    designs = ["textbook/ex-3.2.2"] + ([] if quick else ["pendulum/exp-1"])
    for preset in designs:
        with tempfile.TemporaryDirectory() as tmp:
            out = str(Path(tmp) / "d.json")
            none = _wall(["design", preset, "--out", out, "--scheduler", "none"])
            local = _wall(["design", preset, "--out", out, "--scheduler", "local"])
        print(
            f"design {preset}: none {none:.2f} s, local {local:.2f} s, "
            f"local/none = {local / none:.2f}"
        )

    points = "3" if quick else "8"
    for preset in ["textbook/ex-3.2.2"]:
        sweep = ["sweep", preset, "--param", f"alpha=0.5:4:{points}"]
        none = _wall([*sweep, "--scheduler", "none"])
        local = _wall([*sweep, "--scheduler", "local"])
        print(
            f"sweep {preset} alpha x{points}: none {none:.2f} s, local {local:.2f} s, "
            f"none/local speed-up = {none / local:.2f}"
        )


if __name__ == "__main__":
    main()
