"""Time per governor step of every GINA strategy on the pendulum (exp-1).

The states of a governed run (1 ms samples while the governor is active) are
replayed through a fresh governor of each strategy; the time per ``step`` is
printed with its ratio to the goal (issue 4: <= 20 us per step for
Algorithm 6.3.1).

    python bench/bench_gina.py
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from tsstudio.presets import get_preset
from tsstudio.setpoint import STRATEGIES, governor_for
from tsstudio.sim.governed import simulate_governed
from tsstudio.sim.integrate import stable_step
from tsstudio.synthesis.pipeline import synthesize

warnings.filterwarnings("ignore")
GOAL_US = 20.0


def main() -> None:
    p = get_preset("pendulum/exp-1")
    d = synthesize(p.spec, verify=False)
    dt = stable_step(d.loop, d.model.A, d.model.B)
    ref = governor_for(d, p.scenario.x_d, "optimal")
    tr = simulate_governed(
        d.loop, p.scenario.x0, 2.0, dt, d.state_names, governor=ref, record_dt=dt
    )
    xs = tr.x[tr.c < 1.0]
    print(f"{len(xs)} active governor samples replayed per strategy")
    for strategy in STRATEGIES:
        best = np.inf
        for _ in range(3):
            gov = governor_for(d, p.scenario.x_d, strategy)
            t0 = time.perf_counter()
            for x in xs:
                gov.step(x)
            best = min(best, (time.perf_counter() - t0) / len(xs) * 1e6)
        goal = f"  ratio to goal {best / GOAL_US:.2f}" if strategy == "optimal" else ""
        print(f"{strategy:<13} {best:8.1f} us per step{goal}")


if __name__ == "__main__":
    main()
