"""Error dynamics (Ch. 9, Sec. 12.3): the numbers of docs/decisions.md §11.e.

Printed: O6 (the printed gain (12.21) as v = v_T + F (x_hat_T - x_hat) on the
r = 11 LO model of the t_e = 10 s evasive trajectory: spectral abscissa per
sample, hover, the +F poles); O9 (Ex. 9.2.1 bounds and its synthesis: verdict
and wall time); the VTOL LO design (static split 25 - 15, 45 - 30, alpha =
0.66, over-saturating) for r = 11, 21, 41: verdict, log det Q, the margin
between the samples (401 times) and the wall time of each.

    python bench/bench_error.py
"""

from __future__ import annotations

import time

import numpy as np

from tsstudio.synthesis.pipeline import synthesize
from tsstudio.tracking.error import (
    VTOL_F_12_21,
    design_error,
    ex_9_2_1_spec,
    project_gain,
    senl_bounds,
    vtol_error_model,
    vtol_jacobians,
)
from tsstudio.tracking.vtol import evaluate, evasive_trajectory


def main() -> None:
    traj = evasive_trajectory()
    m = vtol_error_model(traj, 11)
    Fp = project_gain(VTOL_F_12_21)
    ab = m.abscissae(Fp)
    th = evaluate(traj.coefficients, traj.t_e, m.t)["x"][4]
    print(f"O6  t_e = {traj.t_e:g} s, r = 11, v = v_T + F (x_hat_T - x_hat)")
    for k in range(m.r):
        flag = "" if ab[k] <= -0.33 else "   > -0.33"
        print(
            f"    t = {m.t[k]:5.2f} s  theta_T = {th[k]:+.3f}  "
            f"abscissa {ab[k]:+.4f}{flag}"
        )
    ev = np.sort(np.linalg.eigvals(m.closed_loop(-Fp)[0]).real)
    print(f"    +F at hover: largest poles {ev[-1]:.1f}, {ev[-2]:.1f}")

    t = np.linspace(0.0, 1.0, 1001)
    b = senl_bounds(np.stack([t**2 + 1.0, t + (1.0 + t)], axis=1), t)
    print(f"O9  theta lo {b.lo.tolist()}, hi {b.hi.tolist()}, r = {b.r}")
    t0 = time.perf_counter()
    d = synthesize(ex_9_2_1_spec(mc_runs=1000))
    print(
        f"    Ex. 9.2.1 synthesis: {d.verification.verdict} "
        f"({time.perf_counter() - t0:.2f} s, 1000 runs)"
    )

    def jac(tt: float) -> tuple[np.ndarray, np.ndarray]:
        o = evaluate(traj.coefficients, traj.t_e, np.array([tt]))
        return vtol_jacobians(o["x"][:, 0], o["u"][:, 0])

    for r in (11, 21, 41):
        t0 = time.perf_counter()
        ed = design_error(
            vtol_error_model(traj, r),
            u_max=[10.0, 10.0],
            udot_max=[15.0, 15.0],
            alpha=0.66,
            A_of_t=lambda tt: jac(tt)[0],
            B_of_t=lambda tt: jac(tt)[1],
            between_samples=401,
            mc_runs=20,
            samples=2000,
        )
        print(
            f"VTOL LO design r = {r}: {ed.verdict}, log det Q = "
            f"{np.log(ed.design.det_Q):.3f}, between samples (401 times) spare "
            f"{ed.between_margin:+.4f} 1/s (V' <= -{ed.between_decay:.3f} V), "
            f"{time.perf_counter() - t0:.1f} s"
        )


if __name__ == "__main__":
    main()
