"""Table 4.1 by Algorithm 4.2.1 (preset textbook/table-4.1): the numbers and the time.

Prints per level q: decay rate, UoD, level value, det Q, det Q at eta = 1, the
stop reason of the enlargement and the nesting margin min eig(P_q/eta_q -
P_q+1/eta_q+1), beside the thesis's Table 4.1; then the wall time of the
nested synthesis without the verification and with it (each level verified),
and what the UoD search of Alg. 4.2.1 line 8 finds for the inner levels.

    PYTHONPATH=. .venv/bin/python bench/bench_nested.py [--quick]

``--quick``: 100 Monte-Carlo runs per level instead of the preset's 1000.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from tsstudio.presets import get_preset
from tsstudio.synthesis.nested import LevelSpec, synthesize_nested

THESIS = {
    3: (0.0, 1.27, 1.28, 1754.30, None),
    2: (1.5, 1.09, 1.23, 543.55, 9.93e-6),
    1: (3.0, 0.81, 1.38, 181.26, 8.84e-6),
}


def table(nd) -> None:
    print(
        f"{'q':>2} {'alpha':>5} {'x1max':>6} {'eta':>6} {'det Q':>9} {'det@1':>8} "
        f"{'margin':>9} | thesis {'eta':>5} {'det Q':>8} {'margin':>8} | verdict, stop"
    )
    for q, d in enumerate(nd.levels, start=1):
        a, x, eta, det, mg = THESIS[q]
        ours = nd.nesting_margins[q - 1] if q <= len(nd.nesting_margins) else None
        det1 = float(np.linalg.det(d.level.eta0 * np.linalg.inv(d.P)))
        verdict = d.verification.verdict if d.verification else "-"
        print(
            f"{q:>2} {d.alpha:>5g} {d.uod['x1'][1]:>6.4g} {d.eta:>6.4g} "
            f"{d.det_Q:>9.2f} {det1:>8.2f} "
            f"{'-' if ours is None else f'{ours:.3g}':>9} | "
            f"{eta:>12.2f} {det:>8.2f} {'-' if mg is None else f'{mg:.3g}':>8} | "
            f"{verdict}, {d.level.stop}"
        )
    for q in (1, 2):
        d = nd.levels[q - 1]
        _, _, eta, det, _ = THESIS[q]
        print(
            f"q = {q}: eta - thesis = {d.eta - eta:+.3f} (tolerance 0.02), "
            f"det Q / thesis = {d.det_Q / det:.3f} (tolerance 0.9 .. 1.1)"
        )
    print(f"nested verdict: {nd.verdict}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    spec = get_preset("textbook/table-4.1").spec
    if args.quick:
        spec = spec.replace(mc_runs=100)
    t0 = time.perf_counter()
    synthesize_nested(spec, verify=False)
    t_first = time.perf_counter() - t0  # includes the first solves' set-up
    t0 = time.perf_counter()
    plain = synthesize_nested(spec, verify=False)
    t_plain = time.perf_counter() - t0
    t0 = time.perf_counter()
    nd = synthesize_nested(spec)
    t_full = time.perf_counter() - t0
    table(nd)
    runs = nd.levels[0].verification.mc_runs
    print(
        f"time: nested synthesis {t_plain:.2f} s without the verification "
        f"(first call in the process {t_first:.2f} s), "
        f"{t_full:.2f} s with it ({runs} Monte-Carlo runs per level); "
        f"ratio {t_full / t_plain:.1f}"
    )
    same = all(
        a.eta == b.eta and np.allclose(a.P, b.P)
        for a, b in zip(plain.levels, nd.levels, strict=True)
    )
    print(f"same levels with and without the verification: {same}")
    search = dataclasses.replace(
        spec,
        inner=(
            LevelSpec(alpha=1.5, uod_search={"x1": (0.4, 1.6)}),
            LevelSpec(alpha=3.0, uod_search={"x1": (0.3, 1.6)}),
        ),
    )
    t0 = time.perf_counter()
    found = synthesize_nested(search, verify=False)
    t_search = time.perf_counter() - t0
    print(f"UoD search of the inner levels (Alg. 4.2.1 line 8, {t_search:.2f} s):")
    for q in (1, 2):
        d = found.levels[q - 1]
        det1 = float(np.linalg.det(np.linalg.inv(d.P)))
        print(
            f"  q = {q}: x1max = {d.uod['x1'][1]:.4f} (thesis {THESIS[q][1]}), "
            f"det Q at eta 1 = {det1:.2f}, enlarged eta = {d.eta:.4g}, "
            f"det Q = {d.det_Q:.2f}, {d.level.stop}"
        )


if __name__ == "__main__":
    main()
