"""'Infeasible' only with a proof: what the solve cascade makes of stalled problems.

For random common-B systems without an actuator model (n = 5, m = 2, r = 4,
vertices spread 0.5 around an unstable centre, |x_i| <= 1, alpha = 0.1; the
generator of tests/studio/test_lmi_robust.py) it counts, over seeds, the
problems where the chosen (direct Clarabel) path stalls - where the landed
code answered "infeasible or numerically hard" - and what the cascade answers
instead: a design, infeasible with a numpy-checked certificate, or
"numerically hard, not shown infeasible"; with the wall time of each answer.
Then the issue's case, random n = 8, m = 3, r = 32 without actuator
(bench_lmi.random_spec, seed 0), through the cascade.

    python bench/bench_lmi_robust.py [--seeds 40] [--skip-32]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from tests.helpers import random_vertex_spec
from tsstudio.errors import InfeasibleError, NumericallyHardError
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.solve import solve_da

sys.path.insert(0, str(Path(__file__).parent))
from bench_lmi import random_spec  # noqa: E402

warnings.filterwarnings("ignore")


def spread_spec(seed: int, n: int = 5, m: int = 2, r: int = 4) -> DesignSpec:
    return random_vertex_spec(r, n, m, seed, 0.5, actuator=False)


def outcome(spec: DesignSpec) -> tuple[str, bool, float, str]:
    """(answer, chosen path stalled, wall s, detail) of one solve_da call."""
    t0 = time.perf_counter()
    try:
        syn = solve_da(spec)
    except NumericallyHardError as err:
        return "numerically hard", True, time.perf_counter() - t0, err.tried[-1]
    except InfeasibleError as err:
        wall = time.perf_counter() - t0
        detail = err.certificate.summary() if err.certificate is not None else str(err)
        return "infeasible (proven)", bool(err.tried), wall, detail
    wall = time.perf_counter() - t0
    stalled = any(n.startswith("LMI solve: the chosen path stalled") for n in syn.notes)
    return "design", stalled, wall, f"{syn.solver.name} {syn.solver.status}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--skip-32", action="store_true", help="skip the r = 32 case")
    args = ap.parse_args()
    print("random n=5 m=2 r=4, spread 0.5, no actuator: seeds where the direct path")
    print("stalls (the landed code said 'infeasible or numerically hard' for each)")
    print(f"{'seed':>4} {'answer':<20} {'wall s':>7}  detail")
    counts: dict[str, int] = {}
    walls: dict[str, list[float]] = {}
    total = 0
    for seed in range(args.seeds):
        answer, stalled, wall, detail = outcome(spread_spec(seed))
        if not stalled:
            continue
        total += 1
        counts[answer] = counts.get(answer, 0) + 1
        walls.setdefault(answer, []).append(wall)
        print(f"{seed:>4} {answer:<20} {wall:>7.2f}  {detail[:90]}")
    print(f"stalled on the direct path: {total} of {args.seeds} seeds")
    for k, v in counts.items():
        w = walls[k]
        med = float(np.median(w))
        print(f"  {k:<20} {v:>3}   wall median {med:.2f} s, max {max(w):.2f} s")
    if not args.skip_32:
        spec = random_spec(32).replace(udot_max=None, tau=None)
        answer, stalled, wall, detail = outcome(spec)
        print(
            f"random n=8 m=3 r=32 no actuator (seed 0): {answer}, chosen path "
            f"{'stalled' if stalled else 'did not stall'}, {wall:.1f} s, {detail}"
        )


if __name__ == "__main__":
    main()
