"""How far the box-cover proof (issue 9) reaches against the sampled level.

Prints, per preset, the level the LMIs certify (verify), the sampled level of
Alg. 3.2.1 part 2 (thesis: 1.28 for Table 3.1), the level the box cover proves,
boxes, depth and seconds. Run: .venv/bin/python bench/bench_boxproof.py
"""

from __future__ import annotations

import time

from tsstudio.presets import get_preset
from tsstudio.synthesis import boxproof as bp
from tsstudio.synthesis.level import optimize_uod
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import solve_da
from tsstudio.synthesis.verify import check_lmis, exact_level

CASES = {
    "textbook/alg-3.2.1": 1.28,  # thesis's sampled level (Table 3.1)
    "pendulum/exp-1": 1.2,  # eta = eta0 = 1: how far beyond could it go?
    "pendulum/exp-2": None,
}


def main() -> None:
    budget = bp.BoxBudget(max_boxes=1000, max_depth=12, seconds=60.0, levels=6)
    print(f"budget: {budget}")
    for name, hi in CASES.items():
        spec = get_preset(name).spec
        d = synthesize(spec, verify=False)
        syn = optimize_uod(spec, None)[0] if spec.uod_search else solve_da(spec)
        margin, _, _ = check_lmis(d, syn)
        exact, _ = exact_level(d, syn)
        lmi_level = min(d.level.eta0, exact) if margin > 0 else 0.0
        top = max(d.eta, hi or 0.0)
        t = time.perf_counter()
        proof = bp.prove_level(d, syn, budget, lo=0.0, hi=top)
        secs = time.perf_counter() - t
        print(
            f"{name}: LMI level {lmi_level:.4g}, sampled eta~ {d.eta:.4g}"
            + (" (thesis 1.28)" if name.startswith("textbook") else "")
            + f", searched up to {top:.4g}: proven {proof.level:.4g} "
            f"({proof.boxes} boxes, depth {proof.depth}, {secs:.1f} s)"
        )
        print(f"  {proof.reason}")
        for c in proof.tried:
            print(
                f"    eta {c.eta:.4g}: {'proven' if c.ok else 'not proven'}, "
                f"{c.boxes} boxes, depth {c.depth}, {c.seconds:.2f} s: {c.reason}"
            )


if __name__ == "__main__":
    main()
