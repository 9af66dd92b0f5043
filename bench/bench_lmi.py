"""LMI build and solve times: cvxpy (DPP) vs plain cvxpy vs the direct Clarabel path.

Prints, for the pendulum exp-1 design (16 vertices, actuator, 48 + 34 LMIs)
and for random n = 8, m = 3 augmented T-S systems with 8, 16 and 32 vertices
(r 3^m Lyapunov LMIs of size 11), the build time, the solve time and
(build + solve) / solve per path, and the speed-up of the direct path.

Goals (issue 2): pendulum ratio <= 1.5 on the faster path; at 32 vertices the
direct path >= 20x faster than plain cvxpy.

    python bench/bench_lmi.py [--skip-plain-32]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from tsstudio.errors import InfeasibleError
from tsstudio.lmi import ClarabelBackend, CvxpyBackend
from tsstudio.presets import get_preset
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.solve import solve_da

warnings.filterwarnings("ignore")


def random_spec(r: int, n: int = 8, m: int = 3, seed: int = 0) -> DesignSpec:
    rng = np.random.default_rng(seed)
    A0 = rng.normal(size=(n, n))
    A0 -= (np.linalg.eigvals(A0).real.max() - 0.5) * np.eye(n)
    A = np.stack([A0 + 0.1 * rng.normal(size=(n, n)) for _ in range(r)])
    B = np.repeat(rng.normal(size=(1, n, m)), r, axis=0)
    names = tuple(f"x{i + 1}" for i in range(n))
    return DesignSpec(
        plant="ts-vertices",
        uod={},
        u_max=np.ones(m),
        alpha=0.1,
        udot_max=np.full(m, 10.0),
        tau=np.full(m, 50.0),
        vertices_A=A,
        vertices_B=B,
        state_names=names,
        x_max={s: 1.0 for s in names},
    )


def timed(spec: DesignSpec, backend) -> tuple:
    """(build s, solve s, wall s, LMI count, det Q) of one solve_da call."""
    t0 = time.perf_counter()
    try:
        syn = solve_da(spec, backend=backend)
    except InfeasibleError as err:
        wall = time.perf_counter() - t0
        print(f"  ({backend.name}: {str(err)[:90]} after {wall:.1f} s)")
        return (np.nan, np.nan, wall, 0, np.nan)
    wall = time.perf_counter() - t0
    return syn.solver.build_s, syn.solver.solve_s, wall, syn.solver.lmi_count, syn.det_Q


def row(label: str, path: str, res) -> None:
    b, s, wall, count, det = res
    print(
        f"{label:<22} {path:<16} {count:>5} {b:>9.3f} {s:>9.3f} {(b + s) / s:>8.2f} "
        f"{wall:>9.3f} {det:>12.5g}"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--skip-plain-32",
        action="store_true",
        help="skip plain cvxpy at 32 vertices (over 100 s, several GB)",
    )
    args = ap.parse_args()
    print(
        f"{'problem':<22} {'path':<16} {'LMIs':>5} {'build s':>9} {'solve s':>9} "
        f"{'(b+s)/s':>8} {'wall s':>9} {'det Q':>12}"
    )
    spec = get_preset("pendulum/exp-1").spec
    direct = timed(spec, ClarabelBackend())
    row("pendulum exp-1", "clarabel-direct", direct)
    cv = CvxpyBackend()
    row("pendulum exp-1", "cvxpy first", timed(spec, cv))
    row("pendulum exp-1", "cvxpy re-solve", timed(spec.replace(alpha=1.3), cv))
    row("pendulum exp-1", "cvxpy plain", timed(spec, CvxpyBackend(parametrize=False)))
    for r in (8, 16, 32):
        spec = random_spec(r)
        d = timed(spec, ClarabelBackend())
        row(f"random n=8 m=3 r={r}", "clarabel-direct", d)
        if r == 32 and args.skip_plain_32:
            continue
        p = timed(spec, CvxpyBackend(parametrize=False))
        row(f"random n=8 m=3 r={r}", "cvxpy plain", p)
        print(
            f"{'':<22} direct vs plain cvxpy: build {p[0] / d[0]:.1f}x faster, "
            f"wall {p[2] / d[2]:.1f}x faster; det Q differ by "
            f"{abs(p[4] / d[4] - 1) * 100:.3f} %"
        )


if __name__ == "__main__":
    main()
