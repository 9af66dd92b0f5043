"""Monte-Carlo throughput: 1e4 pendulum trajectories of 10 s from the exp-1 DA.

Prints the wall time of each integration path and its ratio to the goal
(issue 2: <= 2 s on 2 cores for 1e4 x 10 s):

* sampled, dt = 10 ms: command held per step, actuator (3.10) integrated
  exactly, plant by RK4 (``simulate_batch(method="sampled")``), on the two
  cores (forked workers) and on one;
* the same with the plain per-vertex weights (no multilinear blending), the
  baseline the blending replaces;
* continuous RK4 at the stability step (1 ms, tau = 1000 1/s), the path the
  verification uses (run on 1e3 trajectories and on 1e4).

    python bench/bench_mc.py [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings

import numpy as np

from tsstudio.ellipsoid import interior_samples, level_values
from tsstudio.presets import get_preset
from tsstudio.sim.integrate import simulate_batch, stable_step
from tsstudio.synthesis.solve import build_loop, solve_da

warnings.filterwarnings("ignore")
GOAL_S = 2.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the 1e4 continuous run")
    args = ap.parse_args()
    spec = get_preset("pendulum/exp-1").spec
    syn = solve_da(spec)
    loop = build_loop(syn, spec)
    P = np.linalg.inv(syn.sol.Q)
    rng = np.random.default_rng(0)
    x = interior_samples(P, 1.0, 40_000, rng)
    x0 = x[np.abs(x[:, 4]) <= 16.0][:10_000]
    dt_c = stable_step(loop, syn.model.A, syn.model.B)
    plain = dataclasses.replace(loop, controller_blend=None)

    def run(label: str, lp, x0, dt: float, method: str, workers: int = 1) -> float:
        t0 = time.perf_counter()
        xf = simulate_batch(lp, x0, 10.0, dt, method=method, workers=workers)
        s = time.perf_counter() - t0
        vmax = float(np.max(level_values(P, xf)))
        print(
            f"{label:<44} N={len(x0):>6} dt={dt:<7g} {s:8.2f} s  "
            f"ratio to goal {s / GOAL_S:5.2f}  max V(10 s) = {vmax:.1e}"
        )
        return s

    print(f"goal: 1e4 trajectories x 10 s in <= {GOAL_S} s")
    run("sampled, multilinear blending, 2 processes", loop, x0, 0.01, "sampled", 2)
    run("sampled, multilinear blending, 1 process", loop, x0, 0.01, "sampled")
    run("sampled, per-vertex weights (baseline)", plain, x0, 0.01, "sampled")
    t1 = run("continuous RK4 (verification path)", loop, x0[:1000], dt_c, "rk4")
    if not args.quick:
        run("continuous RK4 (verification path)", loop, x0, dt_c, "rk4")
    else:
        print(f"continuous RK4, 1e4 runs: not run (--quick); 1e3 took {t1:.2f} s")


if __name__ == "__main__":
    main()
