"""Time per governor step of every GINA strategy on the pendulum (exp-1).

The states of a governed run (1 ms samples while the governor is active) are
replayed through a fresh governor of each strategy; the time per ``step`` is
printed with its ratio to the goal (issue 10: <= 20 us per step for every
strategy), wall clock (best of 5) and CPU time of this process (best of 5;
on a shared machine the CPU column is the steadier one). The old Alg. 6.4.1
(the transcription kept in tests/studio/test_fuzzy_fast.py) is timed in the
same run, and the agreement of the new one with it is printed: lock step
(every sample from the same governor state) against the old float code and
the exact-V transcription, and the free-running drift, the old code against
itself re-associated ((e P) e -> e (P e)) for scale.

    python bench/bench_gina.py
"""

from __future__ import annotations

import importlib.util
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tsstudio.presets import get_preset
from tsstudio.setpoint import STRATEGIES, governor_for
from tsstudio.sim.governed import simulate_governed
from tsstudio.sim.integrate import stable_step
from tsstudio.synthesis.pipeline import synthesize

warnings.filterwarnings("ignore")
GOAL_US = 20.0
REPEATS = 5


def _reference_module():
    """tests/studio/test_fuzzy_fast.py: ReferenceFuzzy, ExactReference, lockstep."""
    path = Path(__file__).resolve().parents[1] / "tests/studio/test_fuzzy_fast.py"
    spec = importlib.util.spec_from_file_location("_fuzzy_reference", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def _time(make, xs) -> tuple[float, float]:
    """(wall, cpu) us per step, each the best of REPEATS replays."""
    wall = cpu = np.inf
    for _ in range(REPEATS):
        gov = make()
        t0, c0 = time.perf_counter(), time.process_time()
        for x in xs:
            gov.step(x)
        n = len(xs)
        wall = min(wall, (time.perf_counter() - t0) / n * 1e6)
        cpu = min(cpu, (time.process_time() - c0) / n * 1e6)
    return wall, cpu


def main() -> None:
    ref = _reference_module()
    p = get_preset("pendulum/exp-1")
    d = synthesize(p.spec, verify=False)
    dt = stable_step(d.loop, d.model.A, d.model.B)
    x_d = p.scenario.x_d
    opt = governor_for(d, x_d, "optimal")
    tr = simulate_governed(
        d.loop, p.scenario.x0, 2.0, dt, d.state_names, governor=opt, record_dt=dt
    )
    xs = list(tr.x[tr.c < 1.0])
    print(f"{len(xs)} active governor samples replayed per strategy")
    head = f"{'strategy':<13} {'wall us':>8} {'cpu us':>8}"
    print(f"{head}  ratio to {GOAL_US:g} us (wall, cpu)")
    fuzzy_times = (np.inf, np.inf)
    for strategy in STRATEGIES:
        wall, cpu = _time(lambda s=strategy: governor_for(d, x_d, s), xs)
        if strategy == "fuzzy":
            fuzzy_times = (wall, cpu)
        print(
            f"{strategy:<13} {wall:8.1f} {cpu:8.1f}  "
            f"{wall / GOAL_US:.2f}, {cpu / GOAL_US:.2f}"
        )
    old_wall, old_cpu = _time(
        lambda: ref.reference_like(governor_for(d, x_d, "fuzzy")), xs
    )
    print(
        f"{'fuzzy (old)':<13} {old_wall:8.1f} {old_cpu:8.1f}  "
        f"{old_wall / GOAL_US:.2f}, {old_cpu / GOAL_US:.2f}"
    )
    print(
        f"fuzzy speed-up over the old code: {old_wall / fuzzy_times[0]:.1f}x wall, "
        f"{old_cpu / fuzzy_times[1]:.1f}x cpu"
    )

    # agreement on the same states (max |difference| of c over the samples)
    def fast():
        return governor_for(d, x_d, "fuzzy")

    def old():
        return ref.reference_like(fast())

    def exact():
        return ref.reference_like(fast(), exact=True)

    # the states of the exp-1 run governed by the old Alg. 6.4.1 (as the test)
    run_gov = old()
    simulate_governed(
        d.loop,
        p.scenario.x0,
        3.0,
        dt,
        d.state_names,
        governor=run_gov,
        x_d=x_d,
        u_d=run_gov.u_d,
        every=max(1, int(round(1e-3 / dt))),
    )
    xs = run_gov.seen
    print(f"{len(xs)} samples of the old fuzzy governor's exp-1 run:")
    print("lock step, max |dc| (each sample from the lead's state):")
    for name, lead, follow in (
        ("new vs old", old, fast),
        ("new vs exact-V", exact, fast),
        ("old vs exact-V", exact, old),
    ):
        diff = ref.lockstep(lead(), follow(), xs)
        print(f"  {name:<16} {diff['c']:.3g} (x_t {diff['x_t']:.3g})")

    @dataclass
    class Reassociated(ref.ReferenceFuzzy):  # type: ignore[name-defined,misc]
        def V(self, x, x_t):
            e = x - x_t
            return float(e @ (self.P @ e))

    def drift(a, b) -> float:
        return max(abs(a.step(x).c - b.step(x).c) for x in xs)

    g = fast()
    re_old = Reassociated(
        P=g.P,
        eta0=g.eta0,
        equilibria=g.equilibria,
        x_d=g.x_d,
        u_max=g.u_max,
        x_max=g.x_max,
    )
    print("free running, max |dc| over the replay (rounding amplified):")
    print(f"  new vs old       {drift(fast(), old()):.3g}")
    print(f"  old vs old re-associated {drift(old(), re_old):.3g}")


if __name__ == "__main__":
    main()
