"""Four DAs of the running benchmark (Examples 2.2.3 and 3.2.1)

The textbook system (2.44), theta_1 = x1^2 + 1 on the UoD |x1| <= 1.6 with
u_max = 7, designed four ways: P1 avoids saturation with co-designed PDC gains
and alpha = 1.5 (2.46); P2 fixes the gains (2.47) at alpha = 0; P3 lets the
input over-saturate (Lemma 2.2.2); P5 adds the UoD as an LMI (3.8), Thm 3.2.1.
P2 and P3 cross the UoD, where the T-S model no longer describes the plant, so
their verification fails; P5 is the largest DA that stays inside.

**Features:**

* ``ts.open_project`` on four presets, ``ts.synthesize`` with fewer
  Monte-Carlo runs (100 instead of the presets' 1000) to finish in seconds
* ``design.det_Q`` and ``design.Q``: the DA's volume measure and its reach in x1
* ``design.verification``: the independent verdict

Thesis (methods reference §8, O6): det Q of P1 = 2.92, P2 = 12.006,
P3 = 24.209; sqrt(Q11) of P2, P3 = 2.75, 2.88 > 1.6; P5 = 8.9404.
"""

from __future__ import annotations

import numpy as np

import tsstudio as ts

PRESETS = {
    "P1": "textbook/ex-2.2.3",
    "P2": "textbook/ex-2.2.3-p2",
    "P3": "textbook/ex-2.2.3-p3",
    "P5": "textbook/ex-3.2.1",
}


def main() -> None:
    print(f"{'':3} {'preset':22} {'det Q':>8} {'max |x1|':>9}  verdict")
    for label, name in PRESETS.items():
        design = ts.synthesize(ts.open_project(name), mc_runs=100)
        reach = float(np.sqrt(design.Q[0, 0]))  # max |x1| over the DA
        ver = design.verification
        inside = "inside" if reach <= 1.6 * (1 + 1e-6) else "CROSSES"
        print(
            f"{label:3} {name:22} {design.det_Q:8.4f} {reach:9.3f}  "
            f"{ver.verdict} (UoD 1.6: {inside})"
        )


if __name__ == "__main__":
    main()
