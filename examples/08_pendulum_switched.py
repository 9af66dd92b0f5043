"""Pendulum experiment III: switched RFS with multiple Lyapunov functions (Sec. 7.1.2)

The four LQR controllers of Table 7.1 (R = 10, u_max = 12 V), three Lyapunov
functions each common to two of them (V1: Sigma1, Sigma2; V2 = x^T P2 x:
Sigma2, Sigma3, erratum P-6; V3: Sigma_check4, Sigma_check1 on the integrator
state), and the proof that no P is common to all four. A switched RFS with
the inputs (7.7) and cores (7.8) and the rule base rebuilt from the structure
of Table D.1 picks the mode; Thm 4.3.1 gates every change of Lyapunov
function; GINA (Alg. 6.5.1) moves the set point on the active function's DA.
Set points 0.25 m, a ramp to 0.15 m during 12-18 s, -0.3 m at 24 s (rebuilt
from Fig. 7.4), once with smoothing (5.4) and once with hard switching.

**Features:**

* ``synthesize_switched(EXP3.spec)``: one max-det DA problem per Lyapunov
  function with a shared Q (``tsstudio.lmi.common``), each member controller
  verified; the all-four problem with a numpy-checked Farkas ray
* ``run_exp3``: the nonlinear pendulum under ``simulate_switched``
* ``lyapunov_check``: ``check_switches`` on every set-point task
* ``switch_jumps``: the largest jump of the command v and of the plant input u
  at a switch (``switching.switch_jumps``, 0.1 s window, switches with a
  constant set point)

Thesis: no numbers for this experiment (Fig. 7.4 only); reconstructions are
listed in docs/decisions.md §8 (helper H4).
"""

from __future__ import annotations

import dataclasses

import numpy as np

import tsstudio as ts
from tsstudio.setpoint.exp3 import (
    EXP3,
    EXP3_SCHEDULE,
    MODES,
    lyapunov_check,
    run_exp3,
    switch_jump_table,
    switch_jumps,
)
from tsstudio.synthesis.switched import synthesize_switched


def main() -> None:
    print(f"preset       {EXP3.name} (a preset name: {EXP3.name in ts.preset_names()})")
    design = synthesize_switched(EXP3.spec)
    for lv in design.lyapunov:
        members = ", ".join(design.spec.controllers[j].name for j in lv.controllers)
        ext = np.sqrt(np.diag(np.linalg.inv(lv.P) * lv.eta))[1]
        print(
            f"{lv.name}           {members:15s} alpha {lv.alpha:.2f}  "
            f"det Q {lv.det_Q:.3e}  |x| reach {ext:.4f} m  {lv.verdict}"
        )
    print(f"joint        all four controllers: {design.joint.status}")
    print(f"certificate  {design.joint.certificate}")
    jumps = {}
    for label, sm in (("smooth", EXP3.scenario.smoothing), ("hard", None)):
        run = run_exp3(design, dataclasses.replace(EXP3.scenario, smoothing=sm))
        tr = run.trace
        seq = [MODES[int(tr.mode[0])]] + [MODES[b] for _, _, b in tr.switches]
        print(f"{label:6s} run   {len(tr.switches)} switches: {' > '.join(seq)}")
        for t0, t1, a, b in EXP3_SCHEDULE.segments:
            k = int(np.searchsorted(tr.t, t1 - 0.05))
            print(
                f"  {t0:4.0f}-{t1:2.0f} s  x_d* {a:+.2f} -> {b:+.2f} m   "
                f"x({t1 - 0.05:.2f}) = {tr.x[k, 1]:+.4f} m"
            )
        sel = (tr.t >= 14.0) & (tr.t <= 18.0)
        ramp = float(np.max(np.abs(tr.x[sel, 1] - run.x_d[sel])))
        print(f"  ramp error   {ramp:.4f} m (max |x - x_d*| on 14-18 s)")
        print(f"  max |u|      {np.max(np.abs(tr.u)):.3f} V (u_max 12)")
        print(f"  max V/eta    {np.max(run.da_ratio):.4f} (active DA, <= 1)")
        print(f"  Thm 4.3.1    {lyapunov_check(run) or 'holds at every switch'}")
        jumps[label] = switch_jumps(run)
        counted = switch_jump_table(run)[2]
        print(
            f"  switches     {int(counted.sum())} of {counted.size} with constant x_t*"
        )
    for k, sig in enumerate(("v", "u")):
        print(
            f"switch jump {sig}  smoothing {jumps['smooth'][k]:.4f} V, "
            f"hard {jumps['hard'][k]:.4f} V (largest |{sig}(k) - {sig}(k-1)| within "
            "0.1 s of a switch)"
        )


if __name__ == "__main__":
    main()
