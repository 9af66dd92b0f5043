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
RMS over the whole run, its max |v_r'| and jump over [T_SMOOTH, T_END] and
[T_TAIL, T_END], and both over the whole run from states inside the band.
Per RFS run also: the last time |v_r'| > 0.25 and the last jump > 0.26 (the
end of its transient), the samples outside the epsilon-region before and
after t_p, and max |x_rfs - x_aut| before t_p (the RFS acts as the automaton
beyond the band edges, where its memberships are crisp). Per start also the
samples where Def. 5.3.1 rule 3 fails on the run (net flows of the rule base,
``tsstudio.model.rfs.interpolation_order``) and the largest jump of v_r'
followed by such a sample against the largest other jump.

    python bench/bench_acc.py
"""

from __future__ import annotations

import time

import numpy as np

from tsstudio.plants import acc

T_END = 2000.0
T_SMOOTH = 250.0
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
    rb = acc.rule_base(P)
    head = (
        f"{'x0 [m, m/s]':>18} {'loop':>4} | {'max|a|':>7} {'jump':>6} {'rms':>6} | "
        f"{'>=250 max|a|':>12} {'jump':>6} | {'>=800 max|a|':>12} {'jump':>6} | "
        f"{'tail x range m':>17} {'tail v range':>13} | {'stable':>6} {'t_p s':>7} "
        f"{'out<=tp':>7} {'out>tp':>6} {'dx<tp':>8} | {'t|a|>.25':>8} "
        f"{'tjump>.26':>9} {'sim s':>6}"
    )
    print(head)
    print("-" * len(head))
    for x0 in STARTS:
        runs = {}
        for name, fn in (("aut", acc.simulate_automaton), ("rfs", acc.simulate_rfs)):
            t0 = time.perf_counter()
            runs[name] = fn(x0, T_END, P)
            runs[name + "_wall"] = time.perf_counter() - t0
        for name in ("aut", "rfs"):
            tr = runs[name]
            s = acc.stats(tr, P)
            sw = acc.stats(tr, P, t_from=T_SMOOTH)
            st = acc.stats(tr, P, t_from=T_TAIL)
            ok, t_p = ha.region_stable(tr)
            ins = np.all((tr.x >= lo - 1e-9) & (tr.x <= hi + 1e-9), axis=1)
            pre = tr.t <= t_p + 1e-9
            out_pre = int(np.sum(~ins[pre])) if t_p > 0 else 0
            out_post = int(np.sum(~ins[~pre]))
            dx = (
                float(np.max(np.abs(tr.x[pre] - runs["aut"].x[pre])))
                if t_p > 0
                else 0.0
            )
            a = tr.u[:, 0]
            big = np.flatnonzero(np.abs(a) > 0.25)
            jb = np.flatnonzero(np.abs(np.diff(a)) > 0.26)
            t_a = float(tr.t[big[-1]]) if big.size else 0.0
            t_j = float(tr.t[jb[-1] + 1]) if jb.size else 0.0
            print(
                f"({x0[0]:7.1f}, {x0[1]:6.2f}) {name:>4} | {s.max_acc:7.3f} "
                f"{s.max_jump:6.3f} {s.rms_acc:6.3f} | {sw.max_acc:12.3f} "
                f"{sw.max_jump:6.3f} | {st.max_acc:12.3f} {st.max_jump:6.3f} | "
                f"[{st.x_range[0]:7.1f}, {st.x_range[1]:7.1f}] "
                f"[{st.v_range[0]:5.2f}, {st.v_range[1]:5.2f}] | {ok!s:>6} "
                f"{t_p:7.1f} {out_pre:7d} {out_post:6d} {dx:8.1e} | {t_a:8.1f} "
                f"{t_j:9.1f} {runs[name + '_wall']:6.2f}"
            )
        ratio = acc.stats(runs["rfs"], P).rms_acc / acc.stats(runs["aut"], P).rms_acc
        tr = runs["rfs"]
        U = tr.x[:, ::-1]  # the RFS inputs [v_r, x]
        F = rb.flows(tr.blend[:-1], U[1:])
        N = F - np.transpose(F, (0, 2, 1))
        bad = ((N > 1e-9).any(axis=1) & (N > 1e-9).any(axis=2)).any(axis=1)
        jump = np.abs(np.diff(tr.u[:, 0]))
        followed = np.zeros_like(bad)
        followed[:-1] = bad[1:]
        off = float(jump[~followed].max()) if (~followed).any() else 0.0
        on = float(jump[followed].max()) if followed.any() else 0.0
        print(
            f"{'':>18} rfs/aut: rms {ratio:.3f}; Def. 5.3.1 rule 3 fails at "
            f"{int(bad.sum())} samples; largest jump of v_r' followed by a failure "
            f"{on:.3f}, otherwise {off:.1e}"
        )


if __name__ == "__main__":
    main()
