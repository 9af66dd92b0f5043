"""Pendulum experiment III: a tight input limit (Sec. 7.1, Fig. 7.4)

u_max = 12 V with the position-oriented weights Q_LQR,1 of Table 7.1: the DA
shrinks with the input limit. A free run back to the origin from inside the
DA, near its state of largest phi (at V / eta = 0.9), shows the loop with
both saturations. The switched architecture of the experiment comes with the
switching work; this is its single-controller design.

**Features:**

* ``ts.synthesize`` of ``pendulum/exp-3-single`` (200 Monte-Carlo runs instead of
  1000, 20 000 boundary samples instead of 100 000)
* ``ts.simulate(design, x0)``: a free run of the nonlinear loop (LSODA)
* the level V(x) / eta along the run, from ``design.P``

Thesis: no DA volume reported for this design; compare with experiment I
(u_max = 16 V, det Q ~ 3.11).
"""

from __future__ import annotations

import numpy as np

import tsstudio as ts


def main() -> None:
    design = ts.synthesize(
        ts.open_project("pendulum/exp-3-single"), mc_runs=200, samples=20_000
    )
    print(f"det Q        {design.det_Q:.4f}   (u_max = 12 V)")
    print(f"verification {design.verification.summary()}")
    i = design.state_names.index("phi")
    Q = design.Q
    x0 = np.sqrt(0.9) * Q[:, i] / np.sqrt(Q[i, i])  # largest phi, at V/eta = 0.9
    trace = ts.simulate(design, x0, t_end=8.0)
    level = np.einsum("ki,ij,kj->k", trace.x, design.P, trace.x) / design.eta
    print(f"start        {np.round(x0, 3).tolist()}, V/eta = {level[0]:.3f}")
    print(f"max V/eta    {np.max(level):.3f}   (<= 1: stays in the DA)")
    print(f"max |u|      {np.max(np.abs(trace.u)):.2f} V (u_max 12)")
    print(f"final |x|    {np.max(np.abs(trace.x[-1])):.2e}")


if __name__ == "__main__":
    main()
