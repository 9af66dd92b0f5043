"""GINA with two inputs: the binding input (Thm 6.4.2)

A planar mass on springs, x = [p1, p2, v1, v2], two force inputs with
u_max = [2, 3]; its equilibria form the position plane with u* = K p* != 0,
so the level (6.9) of a temporary set point depends on which input binds.
Linear feedback (one vertex), a DA avoiding saturation (2.49). Not from the
thesis: a small case where the four GINA strategies differ.

**Features:**

* ``ts.synthesize`` of ``textbook/gina-2in`` (200 Monte-Carlo runs instead
  of 1000)
* ``ts.simulate`` for each strategy: Alg. 6.3.1 (optimal), Thm 6.4.2
  (single-level), Alg. 6.4.1 (fuzzy) and Alg. 6.5.1 (curve)
* ``ts.summarize``: time until x_t* = x_d*, settling, input peaks
"""

from __future__ import annotations

import tsstudio as ts

STRATEGIES = ("optimal", "single-level", "fuzzy", "curve")


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def main() -> None:
    project = ts.open_project("textbook/gina-2in")
    design = ts.synthesize(project, mc_runs=200)
    print(f"det Q        {design.det_Q:.2f}")
    print(f"verification {design.verification.summary()}")
    print(
        f"{'governor':13} {'x_t*=x_d* [s]':>13} {'settled [s]':>11} "
        f"{'max |u1|':>8} {'max |u2|':>8}  violations"
    )
    for strategy in STRATEGIES:
        trace = ts.simulate(design, scenario=project, governor=strategy)
        s = ts.summarize(design, project.scenario.replace(governor=strategy), trace)
        u1, u2 = s["max_abs_u"]
        print(
            f"{strategy:13} {_fmt(s['t_reach']):>13} {_fmt(s['settling_time']):>11} "
            f"{u1:8.3f} {u2:8.3f}  {'; '.join(s['violations']) or 'none'}"
        )


if __name__ == "__main__":
    main()
