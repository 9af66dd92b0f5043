"""Design times of the Ballbot's units (issue 12): the 360-model problem, PCU, VCU.

Prints, in one run:

1. each unit's design of both variants through
   ``tsstudio.synthesis.pipeline.synthesize`` (the LMI solve, and the whole
   with its verification);
2. the T-S units' 360-model problem (2160 LMIs: 1080 neighbour pairs, 360 x 3
   input boxes) solved by its rotation symmetry (one orbit, 6 LMIs, a
   rotation-invariant Q) on the direct Clarabel path;
3. the same family without the symmetry: the direct path and plain cvxpy
   (``CvxpyBackend(parametrize=False)``, rebuilt per call) at r = 12, 24, 48 (and
   96 for the direct path) and at r = 360 itself (minutes; a path that fails
   is printed with its error and the time it took), plus a power-law fit
   t = c r^p over the smaller r and its extrapolation to r = 360 (said as
   such); ``--quick`` skips the full r = 360 solves;
4. the ratios: plain cvxpy (measured, or extrapolated with ``--quick``) over
   the symmetric solve.

    PYTHONPATH=. python bench/bench_ballbot.py [--quick]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from tsstudio.lmi import ClarabelBackend, CvxpyBackend
from tsstudio.setpoint.ballbot import VARIANTS, unit_spec
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import solve_da

warnings.filterwarnings("ignore")


def solve(spec, backend):  # noqa: ANN001, ANN201
    t0 = time.perf_counter()
    syn = solve_da(spec, backend=backend)
    return syn, time.perf_counter() - t0


def fit(rs: list[int], ts: list[float], at: int = 360) -> tuple[float, float]:
    """(p, t at r = ``at``) of t = c r^p, least squares in log-log."""
    p, logc = np.polyfit(np.log(rs), np.log(ts), 1)
    return float(p), float(np.exp(logc) * at**p)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="no full r = 360 solves")
    args = ap.parse_args()
    full_360 = not args.quick

    print("1. unit designs (synthesize: LMI solve, then the verification)")
    print(
        f"   {'variant':<8}{'unit':<6}{'solve s':>9}{'total s':>9}  det Q      verdict"
    )
    for v in VARIANTS:
        for unit in ("pcu", "vcu"):
            t0 = time.perf_counter()
            d = synthesize(unit_spec(unit, v))
            total = time.perf_counter() - t0
            s = d.solver
            print(
                f"   {v:<8}{unit:<6}{s.build_s + s.solve_s:>9.3f}{total:>9.2f}  "
                f"{d.det_Q:<10.4g} {d.verification.verdict} "
                f"({d.verification.lmi_checked} LMIs checked)"
            )

    print("\n2./3. the T-S units' problem over r yaw models (direct = clarabel-direct)")
    header = (
        f"   {'unit':<5}{'r':>5}{'LMIs':>6}  {'symmetric s':>11}  {'direct s':>9}  "
        f"{'cvxpy s':>8}  det Q ratios (direct, cvxpy) / symmetric"
    )
    print(header)
    sym360: dict[str, float] = {}
    measured: dict[tuple[str, str], float] = {}
    for unit in ("pcu", "vcu"):
        rs_d, ts_d, rs_c, ts_c = [], [], [], []
        for r in (12, 24, 48, 96, 360):
            spec = unit_spec(unit, "ts", models=r)
            syn_s, t_s = solve(spec, ClarabelBackend())
            full = spec.replace(symmetry=None)
            n_lmi = syn_s.solver.reduced_from or syn_s.solver.lmi_count
            row = f"   {unit:<5}{r:>5}{n_lmi:>6}  {t_s:>11.3f}  "
            ratios = []
            failed: dict[str, str] = {}
            for name, limit, backend, rs, ts in (
                ("direct", 96, ClarabelBackend, rs_d, ts_d),
                ("cvxpy", 48, lambda: CvxpyBackend(parametrize=False), rs_c, ts_c),
            ):
                if r <= limit or (r == 360 and full_360):
                    t0 = time.perf_counter()
                    try:
                        syn, t = solve(full, backend())
                    except Exception as err:  # noqa: BLE001 (a bench reports it)
                        t = time.perf_counter() - t0
                        failed[name] = (
                            f"{type(err).__name__} after {t:.1f} s: {str(err)[:60]}"
                        )
                        row += (
                            f"{'FAILS':>9}  " if name == "direct" else f"{'FAILS':>8}  "
                        )
                        continue
                    if r < 360:
                        rs.append(r)
                        ts.append(t)
                    else:
                        measured[(unit, name)] = t
                    w = 9 if name == "direct" else 8
                    row += f"{t:>{w}.2f}  "
                    ratios.append(f"{syn.det_Q / syn_s.det_Q:.6f}")
                else:
                    row += f"{'-':>9}  " if name == "direct" else f"{'-':>8}  "
            if failed:
                ratios.append("; ".join(f"{k}: {v}" for k, v in failed.items()))
            print(row + ", ".join(ratios))
            if r == 360:
                sym360[unit] = t_s
        p, t = fit(rs_d, ts_d)
        print(
            f"   {unit}: direct path without symmetry, EXTRAPOLATED to r = 360 "
            f"from r = {rs_d}: t ~ r^{p:.2f} -> {t:.1f} s"
            + (
                f" (measured: {measured[(unit, 'direct')]:.1f} s)"
                if (unit, "direct") in measured
                else ""
            )
        )
        p, t = fit(rs_c, ts_c)
        print(
            f"   {unit}: plain cvxpy, EXTRAPOLATED to r = 360 from r = {rs_c}: "
            f"t ~ r^{p:.2f} -> {t:.1f} s = {t / sym360[unit]:.0f}x the symmetric "
            f"solve ({sym360[unit]:.3f} s)"
        )
        if (unit, "cvxpy") in measured:
            t = measured[(unit, "cvxpy")]
            print(
                f"   {unit}: plain cvxpy MEASURED at r = 360: {t:.1f} s = "
                f"{t / sym360[unit]:.0f}x the symmetric solve"
            )


if __name__ == "__main__":
    main()
