"""LMI solve times per path, one run, every ratio of issue 10 (docs/decisions.md §4.7).

Paths: plain cvxpy (CvxpyBackend(parametrize=False), rebuilt per call), the
direct Clarabel path, the arrow interior-point method (studio/lmi/arrow.py,
docs/decisions.md §4.9; ``auto``, the default, takes it from 200 LMIs on) and,
with ``--levers``, the working-set backend (constraint generation). Every
answer is verified against EVERY block of its full LMI problem (numpy smallest
eigenvalue, column ``min eig``); ``det Q`` is the design's.

Problems: the pendulum exp-1 design; random n = 8, m = 3 augmented T-S systems
with r = 8, 16, 32 vertices (r 3^m Lyapunov LMIs of size 11); a rotated family
A_k = R(psi_k) A R(psi_k)^T, B_k = R(psi_k) B R2(psi_k)^T on a 1-degree grid of
psi (r = 8, 16, 32, 359; n = 4 plant states, m = 2, a yaw-like symmetry); a
random 30-state, 2-input, 2-vertex system (42 LMIs).

Goal (issue 10): at r = 32 the winner >= 20x faster wall-to-wall than plain
cvxpy, det Q within 0.1 % (the "arrow vs plain cvxpy" line).

    python bench/bench_lmi.py            # everything (plain cvxpy at r = 32: minutes)
    python bench/bench_lmi.py --quick    # r = 8, 16; rotated r = 16, 90; no n = 30
    python bench/bench_lmi.py --levers   # also Clarabel settings and other solvers
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from tests.helpers import random_vertex_spec
from tsstudio.errors import InfeasibleError
from tsstudio.lmi import ArrowBackend, ClarabelBackend, CvxpyBackend, get_backend
from tsstudio.presets import get_preset
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.solve import solve_da

warnings.filterwarnings("ignore")


def random_spec(
    r: int, n: int = 8, m: int = 3, seed: int = 0, actuator: bool = True
) -> DesignSpec:
    """Random vertices A0 + 0.1 N(0, 1), a common B; rate limits if ``actuator``."""
    return random_vertex_spec(r, n, m, seed, 0.1, actuator)


def rotated_spec(r: int) -> DesignSpec:
    """A yaw-gridded family: planar position/velocity, world-frame inputs.

    A_k = R A R^T with R = blkdiag(R2, R2), B_k = R B R2^T, psi_k on a
    1-degree grid centred on 0 (r = 359: -179 ... 179 degrees). The augmented
    model has a common input matrix, so the i = j pairs of Thm 3.2.3 apply.
    """
    K1 = np.array([[0.5, 0.2], [-0.1, 0.3]])
    K2 = np.array([[-0.2, 0.1], [0.05, -0.1]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [K1, K2]])
    B = np.vstack([np.zeros((2, 2)), np.array([[1.0, 0.3], [-0.2, 0.8]])])
    As, Bs = [], []
    for p in np.deg2rad(np.arange(r) - (r - 1) / 2):
        c, s = np.cos(p), np.sin(p)
        R2 = np.array([[c, -s], [s, c]])
        R = np.kron(np.eye(2), R2)
        As.append(R @ A @ R.T)
        Bs.append(R @ B @ R2.T)
    names = ("px", "py", "vx", "vy")
    return DesignSpec(
        plant="ts-vertices",
        uod={},
        u_max=np.ones(2),
        alpha=0.1,
        udot_max=np.full(2, 10.0),
        tau=np.full(2, 50.0),
        vertices_A=np.stack(As),
        vertices_B=np.stack(Bs),
        state_names=names,
        x_max={s: 1.0 for s in names},
    )


class Recorder:
    """Passes solves through and keeps the last (problem, solution)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.name = inner.name
        self.last = None

    def solve(self, problem):
        sol = self.inner.solve(problem)
        self.last = (problem, sol)
        return sol


def timed(spec: DesignSpec, backend) -> dict:
    """Wall time, solver times, LMI count, det Q and full-set min eigenvalue."""
    rec = Recorder(backend)
    t0 = time.perf_counter()
    try:
        syn = solve_da(spec, backend=rec)
    except InfeasibleError as err:
        wall = time.perf_counter() - t0
        print(f"  ({backend.name}: {str(err)[:90]} after {wall:.1f} s)")
        return {
            "wall": wall,
            "det": np.nan,
            "count": 0,
            "build": np.nan,
            "solve": np.nan,
            "eig": np.nan,
            "info": "",
        }
    wall = time.perf_counter() - t0
    problem, sol = rec.last
    eig = float(problem.batched_min_eigenvalues(sol.values).min())
    info = ""
    if "working_set" in sol.info:
        info = (
            f"rounds {sol.info['rounds']}, set {sol.info['working_set']}"
            f"/{sol.info['full_set']}"
            + (" (fallback: full)" if "note" in sol.info else "")
        )
    if "arrow" in sol.info:
        info = sol.info["arrow"]
    elif "history" in sol.info:
        info = f"{sol.iterations} it., gap {sol.info['gap']:.1e}"
    return {
        "wall": wall,
        "build": syn.solver.build_s,
        "solve": syn.solver.solve_s,
        "count": syn.solver.lmi_count,
        "det": syn.det_Q,
        "eig": eig,
        "info": info,
        "status": syn.solver.status,
    }


def row(label: str, path: str, res: dict) -> None:
    print(
        f"{label:<22} {path:<16} {res['count']:>5} {res['build']:>8.2f} "
        f"{res['solve']:>8.2f} {res['wall']:>8.2f} {res['det']:>12.6g} "
        f"{res['eig']:>10.2e}  {res['info']}",
        flush=True,
    )


def ratio(label: str, ref: dict, ref_name: str, other: dict, name: str) -> None:
    print(
        f"{'':<22} {name} vs {ref_name}: wall {ref['wall'] / other['wall']:.1f}x "
        f"faster; det Q differ by {abs(other['det'] / ref['det'] - 1) * 100:.4f} %",
        flush=True,
    )


def levers(r: int) -> None:
    """Clarabel settings on the direct path and other solvers behind cvxpy."""
    import clarabel

    import tsstudio.lmi.backends as bk

    print(f"\nlevers at random r={r} (one solve_da each)")
    spec = random_spec(r)
    base = clarabel.DefaultSettings
    variants = {
        "default": {},
        "faer": {"direct_solve_method": "faer"},
        "qdldl": {"direct_solve_method": "qdldl"},
        "no equilibration": {"equilibrate_enable": False},
        "no chordal": {"chordal_decomposition_enable": False},
        "no presolve": {"presolve_enable": False},
        "static reg 1e-7": {"static_regularization_constant": 1e-7},
    }
    for name, kw in variants.items():

        def make(kw=kw):
            s = base()
            for k, v in kw.items():
                setattr(s, k, v)
            return s

        bk.clarabel.DefaultSettings = make
        try:
            row(f"r={r} clarabel", name, timed(spec, ClarabelBackend()))
        finally:
            bk.clarabel.DefaultSettings = base
    for solver in ("CVXOPT", "SCS"):
        row(f"r={r} cvxpy", solver.lower(), timed(spec, CvxpyBackend(solver=solver)))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="a short run")
    ap.add_argument("--levers", action="store_true", help="settings and solvers")
    args = ap.parse_args()
    print(
        f"{'problem':<22} {'path':<16} {'LMIs':>5} {'build s':>8} {'solve s':>8} "
        f"{'wall s':>8} {'det Q':>12} {'min eig':>10}  notes"
    )
    spec = get_preset("pendulum/exp-1").spec
    row("pendulum exp-1", "clarabel-direct", timed(spec, ClarabelBackend()))
    row("pendulum exp-1", "arrow", timed(spec, ArrowBackend()))
    row("pendulum exp-1", "auto (default)", timed(spec, get_backend("auto")))
    row("pendulum exp-1", "working-set", timed(spec, get_backend("working-set")))
    cv = CvxpyBackend()
    row("pendulum exp-1", "cvxpy first", timed(spec, cv))
    row("pendulum exp-1", "cvxpy re-solve", timed(spec.replace(alpha=1.3), cv))
    row("pendulum exp-1", "cvxpy plain", timed(spec, CvxpyBackend(parametrize=False)))
    for r in (8, 16) if args.quick else (8, 16, 32):
        spec = random_spec(r)
        label = f"random n=8 m=3 r={r}"
        d = timed(spec, ClarabelBackend())
        row(label, "clarabel-direct", d)
        a = timed(spec, ArrowBackend())
        row(label, "arrow", a)
        if args.levers:
            row(label, "working-set", timed(spec, get_backend("working-set")))
        if args.quick and r > 8:
            continue
        p = timed(spec, CvxpyBackend(parametrize=False))
        row(label, "cvxpy plain", p)
        ratio(label, p, "plain cvxpy", d, "direct")
        ratio(label, p, "plain cvxpy", a, "arrow")
    for r in (16, 90) if args.quick else (8, 16, 32, 359):
        spec = rotated_spec(r)
        label = f"rotated r={r}"
        d = timed(spec, ClarabelBackend())
        row(label, "clarabel-direct", d)
        a = timed(spec, ArrowBackend())
        row(label, "arrow", a)
        ratio(label, d, "direct", a, "arrow")
    if not args.quick:
        spec = random_spec(2, n=30, m=2, seed=1, actuator=False)
        label = "random n=30 m=2 r=2"
        d = timed(spec, ClarabelBackend())
        row(label, "clarabel-direct", d)
        a = timed(spec, ArrowBackend())
        row(label, "arrow", a)
        ratio(label, d, "direct", a, "arrow")
    if args.levers:
        levers(8)


if __name__ == "__main__":
    main()
