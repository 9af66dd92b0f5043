"""Switched runs on two nested co-designs of (3.22) (issue 11).

Prints the nesting margin (Lemma 4.2.1), the bridge of Thm 5.2.1 (status,
margins, at the full LMI level and at half of it), and for 5 starts on the
outer DA's boundary: the switch, the largest command jump at the switch for
hard switching, a (5.4) ramp of 0.2 s and a (5.1) bridge of 2 x 0.1 s (the
law gated to the bridge's proven sets X(P_w, 0.5 eta_0w), and, for contrast,
ungated at the full DA with the count of ``check_switches(smoothing=)``
reports), and ``check_switches``. Then the wall time of a switched run against one
``simulate_batch`` run of one loop (ratio; overhead of the law and recording).
Run: PYTHONPATH=. .venv/bin/python bench/bench_switching.py (it imports tests/helpers)
"""

from __future__ import annotations

import time

import numpy as np

from tests.helpers import ex223_actuator_spec
from tsstudio.setpoint.switching import (
    NestedSwitching,
    Smoothing,
    bridge_between,
    check_switches,
    switch_jumps,
)
from tsstudio.sim.integrate import simulate_batch, stable_step
from tsstudio.sim.switched import simulate_switched
from tsstudio.synthesis.pipeline import synthesize


def main() -> None:
    outer = synthesize(ex223_actuator_spec(0.0, 1.27), verify=False)
    inner = synthesize(ex223_actuator_spec(3.0, 0.81), verify=False)
    P = np.stack([inner.P, outer.P])
    eta = np.array([inner.level.eta0, outer.level.eta0])
    loops = [inner.loop, outer.loop]
    dt = min(stable_step(d.loop, d.model.A, d.model.B) for d in (inner, outer))
    margin = np.linalg.eigvalsh(P[0] / eta[0] - P[1] / eta[1]).min()
    print(f"det Q outer {outer.det_Q:.2f}, inner {inner.det_Q:.2f}; dt = {dt:g} s")
    print(f"nesting margin min eig(P_1/eta_1 - P_2/eta_2) = {margin:.3e}")
    for level in (1.0, 0.5):
        b = bridge_between(outer, inner, level=level)
        print(
            f"bridge at level {level:g}: {b.status}, LMI margin {b.margin:.3e}, "
            f"(5.3) numpy margin {b.lyapunov_margin:.3e}, {b.blocks} blocks"
        )
    br = bridge_between(outer, inner, level=0.5)
    rng = np.random.default_rng(1)
    d = rng.normal(size=(5, 3))
    d[:, 2] = 0.0
    starts = 0.99 * d / np.sqrt(np.einsum("ni,ij,nj->n", d, P[1], d))[:, None]
    names = ("x1", "x2", "u")
    sm = Smoothing(0.1, {(1, 0): br.gains}, {(1, 0): (0.5, 0.5)})
    print(
        "start | switch t hard | jump hard | ramp 0.2 s | bridge 2x0.1 s gated: "
        "switch t, jump | violations (Thm 4.3.1 + bridge sets) | ungated bridge: "
        "jump, reports outside the proven set"
    )
    for x0 in starts:
        hard = simulate_switched(loops, NestedSwitching(P, eta), x0, 6.0, dt, names)
        ramp = simulate_switched(
            loops, NestedSwitching(P, eta), x0, 6.0, dt, names, smoothing=Smoothing(0.2)
        )
        # the bridge is proven on X(P_w, 0.5 eta_0w): the gated law switches there
        brd = simulate_switched(
            loops, NestedSwitching(P, eta), x0, 8.0, dt, names, smoothing=sm
        )
        ungated = simulate_switched(
            loops,
            NestedSwitching(P, eta),
            x0,
            6.0,
            dt,
            names,
            smoothing=Smoothing(0.1, {(1, 0): br.gains}),
        )
        bad = sum(
            len(check_switches(tr, P, eta, every_sample=True, smoothing=own))
            for tr, own in ((hard, None), (ramp, Smoothing(0.2)), (brd, sm))
        )
        gap = len(check_switches(ungated, P, eta, smoothing=sm))
        print(
            f"{np.round(x0, 3)} | {hard.switches[0][0]:.2f} | "
            f"{switch_jumps(hard)[0]:.3f} | {switch_jumps(ramp, 0.2)[0]:.3f} | "
            f"{brd.switches[0][0]:.2f}, {switch_jumps(brd, 0.2)[0]:.3f} | {bad} | "
            f"{switch_jumps(ungated, 0.2)[0]:.3f}, {gap}"
        )
    x0 = starts[0]
    reps = 5
    t0 = time.perf_counter()
    for _ in range(reps):
        simulate_switched(loops, NestedSwitching(P, eta), x0, 6.0, dt, names)
    t_sw = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        simulate_batch(outer.loop, x0[None], 6.0, dt)
    t_one = (time.perf_counter() - t0) / reps
    print(
        f"switched run {t_sw * 1e3:.1f} ms, one loop simulate_batch "
        f"{t_one * 1e3:.1f} ms, ratio {t_sw / t_one:.2f}"
    )


if __name__ == "__main__":
    main()
