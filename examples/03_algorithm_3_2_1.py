"""Critical level value: Algorithm 3.2.1 (Table 3.1)

Example 3.2.2 enlarged in two steps. Part 1 searches the UoD bound x1max in
[0.8, 1.6]: a smaller UoD makes the vertex theta_max = 1 + x1max^2 less
conservative while the box Q11 <= x1max^2 tightens, so det Q peaks in between.
Part 2 raises the level eta while V' < 0 holds on samples of the level set on
the nonlinear plant (with both saturations). The controller keeps the PDC
blending of its 1.6 UoD, so its premise is approximate: the verification
then checks all vertex pairs, and where they fail only the sampled V' check
and the Monte-Carlo runs back the DA (not a proof).

**Features:**

* ``ts.synthesize`` of ``textbook/alg-3.2.1`` with its 200 000 boundary samples
  (part 2 is grid-sensitive, methods reference §8 O4b) and 200 Monte-Carlo
  runs instead of 1000
* ``design.uod`` (part 1's optimum), ``design.level`` (part 2's eta and stop)
* the scaling rule det Q(eta) = det Q(1) eta^n, n = 3

Thesis (Table 3.1): x1max = 1.27, det Q = 836.50; eta = 1.28, det Q = 1754.30.
"""

from __future__ import annotations

import tsstudio as ts


def main() -> None:
    design = ts.synthesize(ts.open_project("textbook/alg-3.2.1"), mc_runs=200)
    n = design.P.shape[0]
    x1max = design.uod["x1"][1]
    det_1 = design.det_Q / design.eta**n  # det Q at the LMI level eta0 = 1
    print("                      x1max   eta    det Q")
    print("Example 3.2.2          1.60   1.00   580.33   (thesis)")
    print(
        f"part 1 (lines 1-6)     {x1max:.2f}   1.00   {det_1:7.2f}   "
        "(thesis 1.27, 836.50)"
    )
    print(
        f"part 2 (enlarged)      {x1max:.2f}   {design.eta:.2f}  "
        f"{design.det_Q:7.2f}   (thesis 1.28, 1754.30)"
    )
    print(f"part 2 stopped         {design.level.stop}")
    print(f"verification           {design.verification.summary()}")


if __name__ == "__main__":
    main()
