"""Pendulum experiment II: a tilted start and the full Algorithm 3.2.1 (Sec. 7.1)

u_max = 33 V, u_dot_max = 1000 V/s, alpha = 1.4; the DA is enlarged by
Algorithm 3.2.1 part 2 on the nonlinear pendulum. The run starts tilted,
x0 = [0.26 rad, 0, 0, 1.1 rad/s, 0], and goes to the cart position 0.5 m with
GINA by Alg. 6.3.1: the reference equilibrium x_r* lies on the side opposite
to x_d*, so the cart first moves away from its goal.

**Features:**

* ``ts.synthesize`` of ``pendulum/exp-2`` (200 Monte-Carlo runs instead of
  1000; its 100 000 level samples kept, part 2 is grid-sensitive)
* ``design.level``: the enlarged level eta and why part 2 stopped
* ``ts.simulate`` and ``ts.summarize`` of the preset's scenario (4 s simulated
  instead of 6 s), and the cart's first move from the trace

Thesis (Fig. 7.3): x_r* opposite to x_d*, the limits kept.
"""

from __future__ import annotations

import numpy as np

import tsstudio as ts


def main() -> None:
    project = ts.open_project("pendulum/exp-2")
    design = ts.synthesize(project, mc_runs=200)
    print(
        f"det Q        {design.det_Q:.2f} at eta = {design.eta:.2f} "
        f"(Alg. 3.2.1 part 2: {design.level.stop})"
    )
    print(f"verification {design.verification.summary()}")
    trace = ts.simulate(design, scenario=project, t_end=4.0)
    s = ts.summarize(design, project, trace)
    cart = trace.x[:, trace.state_names.index("x")]
    x_t = trace.x_t[:, trace.state_names.index("x")]
    print(f"x_r*         {x_t[0]:+.3f} m (x_d* = +0.5 m)")
    print(f"cart         min {np.min(cart):+.3f} m, final {cart[-1]:+.3f} m")
    print(
        f"x_t* = x_d*  at t = {s['t_reach']:.2f} s"
        if s["t_reach"] is not None
        else "x_t* = x_d*  not reached"
    )
    print(
        f"max |u|      {s['max_abs_u'][0]:.2f} V (u_max 33), max |u_dot| "
        f"{s['max_abs_udot'][0]:.0f} V/s (1000)"
    )
    print(f"violations   {'; '.join(s['violations']) or 'none'}")


if __name__ == "__main__":
    main()
