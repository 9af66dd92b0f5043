"""ACC (Sec. 7.3): the hybrid automaton against its switched RFS, same initial states.

For each initial state [x m, v_r m/s] both loops run for T_END s (sample
0.1 s); printed per loop: max |v_r'| and the largest jump of v_r' between two
samples (m/s^2; /dt is the jerk) over the whole run and after the first cycle
(t >= 800 s), the RMS of v_r', the tail's x and v_r ranges, region stability
against the automaton's epsilon-region (t_p) and whether the tail lies in it.
Then the epsilon-region (derived from the flows) and the RFS's region
(rfs_region), and the wall time of each simulation.

By construction the blend of +a and -a never exceeds a, so over a run that
starts at or beyond the band edges (x <= 801 or x >= 3750, crisp memberships)
the RFS's max |v_r'| equals the automaton's (a = 1 m/s^2); smaller are its
RMS, its max |v_r'| and jump after the first cycle, and both over the whole run
from states inside the band.

    python bench/bench_acc.py
"""

from __future__ import annotations

import time

from tsstudio.plants import acc

T_END = 2000.0
T_TAIL = 800.0
P = acc.AccParams()
STARTS = [
    (3750.0, 0.0),
    (801.0, P.v_max),
    (5000.0, 0.0),
    (300.0, P.v_max),
    (2000.0, P.v_lead),
    (3000.0, 60 * acc.KMH),
    (1500.0, 30 * acc.KMH),
]


def main() -> None:
    lo, hi = acc.epsilon_region(P)
    rlo, rhi = acc.rfs_region(P)
    print(
        f"AccParams: v_l {P.v_lead:.3f} m/s, v_max {P.v_max:.3f} m/s, x_dec "
        f"{P.x_dec:g} m, x_acc {P.x_acc:g} m, a_dec {P.a_dec:g}, a_acc {P.a_acc:g} "
        f"m/s^2 (assumed), dt {P.dt:g} s, T_END {T_END:g} s"
    )
    print(
        f"automaton epsilon-region: x [{lo[0]:.2f}, {hi[0]:.2f}] m, "
        f"v_r [{lo[1]:.2f}, {hi[1]:.2f}] m/s"
    )
    print(
        f"RFS region (derived):     x [{rlo[0]:.2f}, {rhi[0]:.2f}] m, "
        f"v_r [{rlo[1]:.2f}, {rhi[1]:.2f}] m/s"
    )
    ha = acc.automaton(P)
    head = (
        f"{'x0 [m, m/s]':>18} {'loop':>4} | {'max|a|':>7} {'jump':>6} {'rms':>6} | "
        f"{'tail max|a|':>11} {'jump':>6} | {'tail x range m':>17} "
        f"{'tail v range':>13} | {'stable':>6} {'t_p s':>7} {'in eps':>6} {'sim s':>6}"
    )
    print(head)
    print("-" * len(head))
    for x0 in STARTS:
        for name, fn in (("aut", acc.simulate_automaton), ("rfs", acc.simulate_rfs)):
            t0 = time.perf_counter()
            tr = fn(x0, T_END, P)
            wall = time.perf_counter() - t0
            s = acc.stats(tr, P)
            st = acc.stats(tr, P, t_from=T_TAIL)
            ok, t_p = ha.region_stable(tr)
            print(
                f"({x0[0]:7.1f}, {x0[1]:6.2f}) {name:>4} | {s.max_acc:7.3f} "
                f"{s.max_jump:6.3f} {s.rms_acc:6.3f} | {st.max_acc:11.3f} "
                f"{st.max_jump:6.3f} | [{st.x_range[0]:7.1f}, {st.x_range[1]:7.1f}] "
                f"[{st.v_range[0]:5.2f}, {st.v_range[1]:5.2f}] | {ok!s:>6} "
                f"{t_p:7.1f} {st.inside!s:>6} {wall:6.2f}"
            )


if __name__ == "__main__":
    main()
