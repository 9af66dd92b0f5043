"""Pendulum experiment I: a set-point change with GINA (Sec. 7.1)

The inverted pendulum on a cart, x = [phi, x, x_dot, phi_dot] plus the actuator
state u: a 16-vertex SE-NL model on the UoD (7.3), LQR gains per vertex (7.4),
u_max = 16 V, u_dot_max = 1000 V/s, alpha = 1.4. The cart moves from -0.2 m to
0.45 m. Without a governor the step demands far more than 16 V and the
pendulum falls; the GINA reference governor (Ch. 6) moves a temporary set
point x_t* along the equilibria so that the state never leaves the DA.

**Features:**

* ``ts.synthesize`` of ``pendulum/exp-1`` (200 Monte-Carlo runs instead of
  1000, 20 000 boundary samples instead of 100 000, to finish in seconds)
* ``ts.simulate(design, scenario=project, governor=...)`` for three
  strategies: Alg. 6.4.1 with (7.5) (the thesis's), Alg. 6.3.1, and none;
  4.5 s simulated instead of the preset's 6 s
* ``ts.summarize``: time until x_t* = x_d*, settling, peaks, violations

Thesis: x_t* = x_d* at t ~ 1.5 s with Alg. 6.4.1; unstable without GINA.
Reference design: det Q ~ 3.11 (Sec. 7.1, Fig. 7.2).
"""

from __future__ import annotations

import tsstudio as ts

STRATEGIES = ("fuzzy", "optimal", "none")


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def main() -> None:
    project = ts.open_project("pendulum/exp-1")
    design = ts.synthesize(project, mc_runs=200, samples=20_000)
    print(f"det Q        {design.det_Q:.4f}   (reference 3.11)")
    print(f"verification {design.verification.summary()}")
    print(
        f"{'governor':9} {'x_t*=x_d* [s]':>13} {'settled [s]':>11} "
        f"{'max |u| [V]':>11} {'max |phi|':>9}  violations"
    )
    for strategy in STRATEGIES:
        trace = ts.simulate(design, scenario=project, governor=strategy, t_end=4.5)
        s = ts.summarize(design, project.scenario.replace(governor=strategy), trace)
        print(
            f"{strategy:9} {_fmt(s['t_reach']):>13} {_fmt(s['settling_time']):>11} "
            f"{s['max_abs_u'][0]:11.2f} {s['max_abs_premise']['phi']:9.3f}  "
            f"{'; '.join(s['violations']) or 'none'}"
        )


if __name__ == "__main__":
    main()
