"""Compute time of Algorithm 8.2.1 on the Ballbot waypoints (12.11) (issue 13).

Prints, for VCU damping (d_rot = 0.1, the model that reproduces Table 12.1) and
PCU damping (d_rot = 0.8), the total transition time, the piece durations, the
waypoint velocities, the peak use of each limit, and the compute time (best
and median of repeats) as a ratio to the goal 0.1 s (thesis: 0.76 s in MATLAB
on an i5-3230M). Then the optimiser of the waypoint velocities and piece times
(``tsstudio.tracking.optimise``, VCU damping, each method): its total beside the
thesis's pattern search (43.25 s) and its compute time (Algorithm 8.2.1 included)
as a ratio to the goal 1 s (thesis: 279.92 s), with the fine-grid peak use.
Run: .venv/bin/python bench/bench_trajectory.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from tsstudio.tracking.optimise import optimise
from tsstudio.tracking.waypoints import (
    BALLBOT_WAYPOINTS,
    TABLE_12_1,
    algorithm_821,
    ballbot_plant,
    sample,
)

GOAL_ALG = 0.1  # s, issue 13
GOAL_OPT = 1.0  # s, issue 13


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    thesis = TABLE_12_1["algorithm_821"]
    for label, d_rot, aux in (
        ("VCU damping d_rot = 0.1, joint auxiliary", 0.1, "joint"),
        ("VCU damping d_rot = 0.1, per-component auxiliary", 0.1, "per-component"),
        ("PCU damping d_rot = 0.8, joint auxiliary", 0.8, "joint"),
        ("PCU damping d_rot = 0.8, per-component auxiliary", 0.8, "per-component"),
    ):
        plant = ballbot_plant(d_rot=d_rot)
        algorithm_821(plant, BALLBOT_WAYPOINTS, auxiliary=aux)  # warm caches
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            r = algorithm_821(plant, BALLBOT_WAYPOINTS, auxiliary=aux)
            times.append(time.perf_counter() - t0)
        best, med = min(times), statistics.median(times)
        print(f"Algorithm 8.2.1, Ballbot (12.11)/(12.12), {label}:")
        print(
            f"  total {r.total_time:.4f} s (thesis {thesis['transition_time']} s, "
            f"{100 * (r.total_time / thesis['transition_time'] - 1):+.2f} %)"
        )
        print("  pieces [s]:", [round(p.duration, 4) for p in r.pieces])
        print("  waypoint velocities [m/s]:", np.round(r.velocities, 4).tolist())
        print("  clamped waypoints (90 % stationary input):", list(r.clamped))
        print(
            "  peak use:",
            ", ".join(
                f"{n} {v:.3f}" for n, v in zip(r.constraint_names, r.peak, strict=True)
            ),
        )
        print(
            f"  compute time: best {best * 1e3:.2f} ms, median {med * 1e3:.2f} ms over "
            f"{args.repeats}; {r.bisections} constraint evaluations; ratio to goal "
            f"{GOAL_ALG} s: {best / GOAL_ALG:.3f} (best), "
            f"{med / GOAL_ALG:.3f} (median); "
            f"thesis {thesis['computation_time']} s"
        )
    ps = TABLE_12_1["pattern_search"]
    plant = ballbot_plant(d_rot=0.1)
    C, lim = plant.constraint_matrix()
    for method in ("powell", "nelder-mead", "compass"):
        optimise(plant, BALLBOT_WAYPOINTS, budget=None, method=method)  # warm
        times, rows = [], []
        for _ in range(max(1, args.repeats // 4)):
            t0 = time.perf_counter()
            r, info = optimise(plant, BALLBOT_WAYPOINTS, budget=None, method=method)
            times.append(time.perf_counter() - t0)
            rows.append(r.total_time)
        _, x, u = sample(plant, r, per_piece=6000)
        fine = np.max(np.abs(C @ np.vstack([x, u])), axis=1) / lim
        best, med = min(times), statistics.median(times)
        print(f"optimiser ({method}, no budget, from Algorithm 8.2.1), VCU damping:")
        print(
            f"  total {r.total_time:.4f} s beside the thesis's pattern search "
            f"{ps['transition_time']} s ({r.total_time - ps['transition_time']:+.4f} s)"
            f"; Algorithm 8.2.1 {info.initial_total:.4f} s; totals over runs "
            f"{sorted(set(round(v, 6) for v in rows))}"
        )
        print("  pieces [s]:", [round(p.duration, 4) for p in r.pieces])
        print("  waypoint velocities [m/s]:", np.round(r.velocities, 4).tolist())
        print(
            "  peak use on 6000 points/piece:",
            ", ".join(
                f"{n} {v:.6f}" for n, v in zip(r.constraint_names, fine, strict=True)
            ),
        )
        print(
            f"  compute time: best {best:.3f} s, median {med:.3f} s over "
            f"{len(times)}; {info.evaluations} objective evaluations, "
            f"{info.piece_timings} piece searches; ratio to goal {GOAL_OPT} s: "
            f"{best / GOAL_OPT:.3f} (best), {med / GOAL_OPT:.3f} (median); thesis "
            f"{ps['computation_time']} s"
        )
    r, info = optimise(plant, BALLBOT_WAYPOINTS, budget=GOAL_OPT)
    print(
        f"optimiser (powell) with the default budget {GOAL_OPT} s: total "
        f"{r.total_time:.4f} s ({info.stopped}) in {info.compute_time:.3f} s"
    )


if __name__ == "__main__":
    main()
