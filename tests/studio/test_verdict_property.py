"""Property (issue 9): a design called certified has no counterexample.

Fifty random T-S problems: vertex systems with common and non-common input
matrices, every ``pairs`` setting, both saturation treatments, fixed (LQR) and
co-designed gains, enlarged levels; and the SE-NL plant of Ex. 2.2.3 on random
UoDs with ``uod_in_lmi`` on and off, with and without the actuator. Every design
the studio calls certified is checked again with fresh seeds on 1e4 Monte-Carlo
runs and 1e5 V' samples of the nonlinear loop: none may be refuted.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tsstudio.errors import InfeasibleError, SpecError
from tsstudio.presets import get_preset
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import build_loop, solve_da
from tsstudio.synthesis.verify import verify

PAIRS = ("auto", "all", "diagonal")


def _vertex_problem(rng: np.random.Generator) -> DesignSpec:
    n = int(rng.integers(2, 4))
    m = int(rng.integers(1, 3))
    r = int(rng.integers(2, 5))
    A0 = rng.normal(size=(n, n))
    A0 -= (np.max(np.linalg.eigvals(A0).real) + rng.uniform(-0.5, 0.5)) * np.eye(n)
    A = A0 + 0.3 * rng.normal(size=(r, n, n))
    B0 = rng.normal(size=(n, m))
    common = bool(rng.integers(0, 2))
    B = np.repeat(B0[None], r, axis=0)
    if not common:
        B = B + 0.3 * rng.normal(size=(r, n, m))
    gains = "lqr" if rng.integers(0, 3) == 0 else "co-design"
    return DesignSpec(
        plant="ts-vertices",
        uod={},
        u_max=rng.uniform(0.5, 3.0, size=m),
        alpha=float(rng.uniform(0.0, 1.0)),
        vertices_A=A,
        vertices_B=B,
        state_names=tuple(f"x{k + 1}" for k in range(n)),
        gains=gains,
        saturation="avoid" if rng.integers(0, 4) == 0 else "over",
        pairs=PAIRS[int(rng.integers(0, 3))],
        x_max={"x1": float(rng.uniform(1.0, 5.0))} if rng.integers(0, 2) else {},
        enlarge=bool(rng.integers(0, 4) == 0),
        samples=5000,
        mc_runs=200,
        mc_t_end=3.0,
        seed=int(rng.integers(0, 1000)),
    )


def _textbook_problem(rng: np.random.Generator) -> DesignSpec:
    base = get_preset(
        "textbook/ex-3.2.2" if rng.integers(0, 2) else "textbook/ex-2.2.3"
    ).spec
    return base.replace(
        uod={"x1": float(rng.uniform(1.0, 2.0))},
        alpha=float(rng.uniform(0.0, 1.0)),
        uod_in_lmi=bool(rng.integers(0, 2)),
        pairs=PAIRS[int(rng.integers(0, 3))],
        gains="co-design",
        samples=5000,
        mc_runs=200,
        mc_t_end=3.0,
        seed=int(rng.integers(0, 1000)),
    )


def test_no_certified_design_has_a_counterexample():
    rng = np.random.default_rng(2026)
    verdicts: dict[str, int] = {}
    skipped = 0
    for k in range(50):
        spec = _textbook_problem(rng) if k % 5 == 4 else _vertex_problem(rng)
        try:
            d = synthesize(spec)
        except (InfeasibleError, SpecError):
            skipped += 1  # infeasible, or diagonal pairs refused where B differs
            continue
        v = d.verification
        verdicts[v.verdict] = verdicts.get(v.verdict, 0) + 1
        if v.verdict != "certified":
            continue
        assert v.lmi_ok and v.bounds_proven and v.certified_level >= d.eta
        again = dataclasses.replace(d, spec=d.spec.replace(seed=d.spec.seed + 7919))
        syn = solve_da(spec)
        check = verify(
            again, syn, build_loop(syn, spec), samples=50_000, mc_runs=10_000
        )
        assert check.vdot_samples >= 100_000 and check.mc_runs >= 9_000
        assert check.verdict != "refuted", (k, spec, check.reasons)
    # the property saw both kinds of design (it can fail)
    assert verdicts.get("certified", 0) >= 10, verdicts
    assert sum(verdicts.values()) - verdicts.get("certified", 0) >= 3, verdicts
    assert skipped <= 25, (skipped, verdicts)


@pytest.mark.parametrize("pairs", ["diagonal"])
def test_diagonal_is_refused_for_every_non_common_b(pairs):
    rng = np.random.default_rng(5)
    for _ in range(5):
        spec = _vertex_problem(rng)
        B = spec.vertices_B + 0.3 * rng.normal(size=spec.vertices_B.shape)
        with pytest.raises(SpecError, match="common input matrix"):
            synthesize(spec.replace(vertices_B=B, pairs=pairs))
