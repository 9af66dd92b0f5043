"""Compute time of Algorithm 8.2.1 on the Ballbot waypoints (12.11) (issue 13).

Prints, for VCU damping (d_rot = 0.1, the model that reproduces Table 12.1) and
PCU damping (d_rot = 0.8), the total transition time, the piece durations, the
waypoint velocities, the peak use of each limit, and the compute time (best
and median of repeats) as a ratio to the goal 0.1 s (thesis: 0.76 s in MATLAB
on an i5-3230M). The optimiser of issue 13 is not built yet: printed as such.
Run: .venv/bin/python bench/bench_trajectory.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from tsstudio.tracking.waypoints import (
    BALLBOT_WAYPOINTS,
    TABLE_12_1,
    algorithm_821,
    ballbot_plant,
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
    print(
        f"optimiser (waypoint velocities and piece times, goal {GOAL_OPT} s; "
        "thesis pattern "
        f"search {TABLE_12_1['pattern_search']['computation_time']} s to "
        f"{TABLE_12_1['pattern_search']['transition_time']} s): not built"
    )


if __name__ == "__main__":
    main()
