"""Rate over-saturation (Example 3.2.2)

The running benchmark with an actuator: x_hat = [x1, x2, u], u_dot = tau
(sat(v) - u) with tau = 50, u_max = 7, u_dot_max = 50 (3.10)-(3.12), the PDC
gains (3.23) fixed, and the LMIs (3.24) with i = j (Thm 3.2.3). The DA it
certifies contains states where the command over-saturates both the amplitude
and the rate, and it stays inside the UoD |x1| <= 1.6.

**Features:**

* ``ts.open_project("textbook/ex-3.2.2")`` and ``ts.synthesize``
  (200 Monte-Carlo runs instead of 1000, to finish in seconds)
* the reach of the command v = F_j x_hat and of its rate over the DA
  (sqrt(g Q g^T) for a row g), against the limits
* ``ts.verify`` with more samples than the synthesis used

Thesis: det Q = 580.33 (Table 3.1, row 1); reproduced within 1 % (methods
reference §8, O3).
"""

from __future__ import annotations

import numpy as np

import tsstudio as ts

THESIS_DET_Q = 580.33


def main() -> None:
    project = ts.open_project("textbook/ex-3.2.2")
    design = ts.synthesize(project, mc_runs=200)
    Q = design.Q
    tau = float(design.spec.tau[0])
    print(
        f"det Q        {design.det_Q:.2f}   (thesis {THESIS_DET_Q}, "
        f"{100 * (design.det_Q / THESIS_DET_Q - 1):+.2f} %)"
    )
    print(f"eta          {design.eta:g}")
    print(f"max |x1|     {np.sqrt(Q[0, 0]):.3f}   (UoD 1.6)")
    for j, F in enumerate(design.gains):
        v_reach = float(np.sqrt(F[0] @ Q @ F[0]))
        g = tau * (F[0] - np.array([0.0, 0.0, 1.0]))  # u_dot = tau (v - u)
        rate_reach = float(np.sqrt(g @ Q @ g))
        print(
            f"vertex {j + 1}     max |v| = {v_reach:.2f} (u_max 7), "
            f"max |tau (v - u)| = {rate_reach:.1f} (u_dot_max 50)"
        )
    print(f"verification {design.verification.summary()}")
    again = ts.verify(design, samples=400_000, mc_runs=400)
    print(
        f"re-verified  {again.verdict} on "
        f"{again.vdot_samples} samples and {again.mc_runs} runs"
    )


if __name__ == "__main__":
    main()
