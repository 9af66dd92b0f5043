"""Symmetry reduction of a rotated vertex family vs the full problem (issue 12).

The synthetic family of ``tests/studio/test_symmetry.py``: 8 states in 4 planar
pairs rotated together (an inverted pendulum on a cart in x and y), A_i = A,
B_i = R(gamma_i) B, gamma_i = 360 i / r degrees (periodic), an LQR gain per
vertex, input boxes (saturation "avoid", Prop. 3.2.1-style fixed gains),
triangular memberships: vertex groups (i, i + 1 mod r), so 3 r Lyapunov pairs.

For r = 12, 24, 48, 96, 360 it prints the reduced solve (symmetry: 3 pair
orbits + one controller's boxes, Q in the 16-dimensional invariant subspace),
the full problem with the groups and no symmetry on the direct Clarabel path
(r <= 96) and through plain cvxpy (``CvxpyBackend(parametrize=False)``, r <= 48),
det Q of each relative to the reduced one, and the extrapolation of the full
paths to r = 360 from a power-law fit t = c r^p over the measured r (an
extrapolation, with the fitted exponent p). Then the whole pipeline at r = 360
(reduced solve + verification of all 1080 pairs and 720 input boxes).

    PYTHONPATH=. python bench/bench_symmetry.py            # everything
    PYTHONPATH=. python bench/bench_symmetry.py --quick    # r = 12, 24, 48, 360
    PYTHONPATH=. python bench/bench_symmetry.py --full-360 # also solve the full r = 360

Each solve_da may solve up to three times (the cascade re-scales a not-"optimal"
answer, docs/decisions.md §4.1): the ``status`` columns say how each ended.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings

import numpy as np

from tests.studio.test_symmetry import rotation_family
from tsstudio.lmi import ClarabelBackend, CvxpyBackend
from tsstudio.lmi.setpoint import da_problem
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import solve_da

warnings.filterwarnings("ignore")


def timed(spec, backend):  # noqa: ANN001, ANN201
    t0 = time.perf_counter()
    syn = solve_da(spec, backend=backend)
    return syn, time.perf_counter() - t0


def full_min_eig(red) -> float:  # noqa: ANN001
    """Smallest eigenvalue of every block of the FULL problem at the reduced Q."""
    data = dataclasses.replace(red.data, symmetry=None)
    Wi = np.linalg.inv(red.W)
    prob = da_problem(data, red.W)
    return float(prob.min_eigenvalues({"Q": Wi @ red.sol.Q @ Wi.T}).min())


def fit(rs: list[int], ts: list[float]) -> tuple[float, float]:
    """(p, t at r = 360) of t = c r^p, least squares in log-log."""
    p, logc = np.polyfit(np.log(rs), np.log(ts), 1)
    return float(p), float(np.exp(logc) * 360.0**p)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument(
        "--full-360",
        action="store_true",
        help="also solve the full r = 360 problem on the direct path (minutes)",
    )
    args = ap.parse_args()
    rs = (12, 24, 48, 360) if args.quick else (12, 24, 48, 96, 360)
    full_max = 360 if args.full_360 else (48 if args.quick else 96)
    cvx_max = 24 if args.quick else 48
    solve_da(rotation_family(12), backend=ClarabelBackend())  # warm imports
    print(
        f"{'r':>4} {'blocks full':>11} {'reduced':>7} {'reduced s':>10} "
        f"{'full direct s':>13} {'plain cvxpy s':>13} {'det full/red - 1':>17} "
        f"{'cvxpy/red - 1':>14}  status (reduced / full / cvxpy)"
    )
    fr, ft, cr, ct = [], [], [], []
    feas = []
    for r in rs:
        spec = rotation_family(r)
        red, t_red = timed(spec, ClarabelBackend())
        feas.append((r, full_min_eig(red)))
        full_s = cvx_s = "-"
        d_full = d_cvx = "-"
        st = [f"{red.solver.native_status} {red.solver.iterations} it."]
        if r <= full_max:
            full, t_full = timed(spec.replace(symmetry=None), ClarabelBackend())
            fr.append(r)
            ft.append(t_full)
            full_s = f"{t_full:.2f}"
            d_full = f"{full.det_Q / red.det_Q - 1:+.2e}"
            st.append(f"{full.solver.native_status} {full.solver.iterations} it.")
        if r <= cvx_max:
            cvx, t_cvx = timed(
                spec.replace(symmetry=None), CvxpyBackend(parametrize=False)
            )
            cr.append(r)
            ct.append(t_cvx)
            cvx_s = f"{t_cvx:.2f}"
            d_cvx = f"{cvx.det_Q / red.det_Q - 1:+.2e}"
            st.append(f"{cvx.solver.native_status} {cvx.solver.iterations} it.")
        print(
            f"{r:>4} {red.solver.reduced_from:>11} {red.solver.lmi_count:>7} "
            f"{t_red:>10.2f} {full_s:>13} {cvx_s:>13} {d_full:>17} {d_cvx:>14}  "
            + " / ".join(st),
            flush=True,
        )
    print()
    print(
        "the reduced Q in the full problem, smallest block eigenvalue: "
        + ", ".join(f"r = {r}: {e:+.2g}" for r, e in feas)
    )
    if 360 in fr:
        t = ft[fr.index(360)]
        print(f"full problem, direct path at r = 360: MEASURED {t:.1f} s")
    if len(fr) >= 2 and 360 not in fr:
        p, t = fit(fr, ft)
        print(
            f"full problem, direct path: EXTRAPOLATED to r = 360 from r = {fr}: "
            f"{t:.0f} s (fitted exponent p = {p:.2f}, t ~ r^p)"
        )
    if len(cr) >= 2:
        p, t = fit(cr, ct)
        print(
            f"full problem, plain cvxpy: EXTRAPOLATED to r = 360 from r = {cr}: "
            f"{t:.0f} s (fitted exponent p = {p:.2f}, t ~ r^p)"
        )
    spec = rotation_family(360, mc_runs=100, samples=20_000, mc_t_end=5.0)
    red, t_red = timed(spec, ClarabelBackend())
    t0 = time.perf_counter()
    d = synthesize(spec, backend=ClarabelBackend())
    wall = time.perf_counter() - t0
    v = d.verification
    print(
        f"r = 360 reduced: solve_da {t_red:.2f} s (LMI build {red.solver.build_s:.3f} s"
        f" + solve {red.solver.solve_s:.3f} s, {red.solver.lmi_count} of "
        f"{red.solver.reduced_from} LMIs); pipeline with verification {wall:.2f} s: "
        f"{v.verdict}, {v.lmi_checked} LMIs checked, margin {v.min_margin:.2g}, "
        f"{v.vdot_samples} V' samples, {v.mc_runs} Monte-Carlo runs"
    )


if __name__ == "__main__":
    main()
