"""The arrow interior-point method (studio/lmi/arrow.py, docs/decisions.md §4.9)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import random_vertex_spec, vertices_project
from tsstudio.errors import InfeasibleError
from tsstudio.lmi import (
    ArrowBackend,
    AutoBackend,
    ClarabelBackend,
    arrow_backend,
    get_backend,
)
from tsstudio.lmi.problem import LMIBlock, LMIProblem, MatrixVar, Term
from tsstudio.presets import get_preset
from tsstudio.synthesis.solve import solve_da


class Recorder:
    """Passes solves through and keeps every (problem, solution)."""

    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.name = inner.name  # type: ignore[attr-defined]
        self.calls: list = []

    def solve(self, problem: LMIProblem):  # noqa: ANN201
        sol = self.inner.solve(problem)  # type: ignore[attr-defined]
        self.calls.append((problem, sol))
        return sol


@pytest.mark.parametrize(("r", "seed"), [(6, 0), (9, 1), (12, 2)])
def test_random_designs_match_the_direct_path(r: int, seed: int) -> None:
    spec = random_vertex_spec(r, 5, 2, seed, 0.2)
    arrow = Recorder(ArrowBackend())
    syn = solve_da(spec, backend=arrow)
    ref = solve_da(spec, backend=ClarabelBackend())
    problem, sol = arrow.calls[-1]
    assert sol.solver == "arrow-ipm" and "arrow" not in sol.info  # no hand-off
    assert sol.status == "optimal"
    assert sol.info["components"] == r  # one per controller
    # det Q as the direct path's, every LMI of the problem checked in numpy
    assert abs(syn.det_Q / ref.det_Q - 1) < 1e-4
    assert problem.min_eigenvalues(sol.values).min() >= 0.0
    # the reported gap bounds how far log det Q is below the direct optimum
    assert np.log(ref.det_Q) - np.log(syn.det_Q) <= sol.info["gap"] + 1e-6
    gaps = [h[0] for h in sol.info["history"]]
    assert gaps[-1] <= 1e-4 < gaps[0]


def test_pendulum_exp1_reaches_the_thesis_det_q() -> None:
    spec = get_preset("pendulum/exp-1").spec
    syn = solve_da(spec, backend=ArrowBackend())
    assert syn.solver.name == "arrow-ipm"
    assert abs(syn.det_Q / 3.10705 - 1) < 1e-3


def _two_blocks(lower_const: float, x_coef: float) -> LMIProblem:
    # Q <= I/2 (Q alone) and Q + x_coef (X + X^T) >= c I
    n = 2
    eye = np.eye(n)
    upper = LMIBlock("box", "Q <= I/2", 0.5 * eye, (Term("Q", -eye, 0.5 * eye),))
    lower = LMIBlock(
        "lyap",
        "Q >= cI",
        -lower_const * eye,
        (Term("Q", eye, 0.5 * eye), Term("X", x_coef * eye, eye)),
    )
    return LMIProblem(
        (MatrixVar("Q", n, n, symmetric=True), MatrixVar("X", n, n)),
        (upper, lower),
        "Q",
    )


def test_an_infeasible_problem_is_proven_by_the_direct_path_not_by_arrow() -> None:
    sol = arrow_backend().solve(_two_blocks(1.0, 0.0))
    assert sol.solver == "arrow-ipm -> clarabel-direct"
    assert sol.info["arrow"].startswith("handed to clarabel-direct")
    assert sol.status == "infeasible" and sol.info["certificate"].ok


def test_a_small_feasible_problem_is_solved_by_arrow() -> None:
    problem = _two_blocks(1.0, 0.1)
    sol = ArrowBackend().solve(problem)
    assert sol.solver == "arrow-ipm" and sol.status == "optimal"
    # max log det Q with Q <= I/2: Q = I/2 (only X makes the lower block hold)
    assert np.allclose(sol.values["Q"], 0.5 * np.eye(2), atol=1e-4)
    assert problem.min_eigenvalues(sol.values).min() >= 0.0


def test_without_the_structure_the_problem_is_handed_on() -> None:
    p = _two_blocks(1.0, 0.1)
    sub = LMIProblem(p.variables, p.blocks, "Q", {"Q": np.eye(3)[:, :1]})
    sol = arrow_backend().solve(sub)
    assert "restricted variable" in sol.info["arrow"] and sol.ok
    # controllers with different block sets: X in both blocks, Y in one
    n = 2
    eye = np.eye(n)
    b1 = LMIBlock(
        "a", "1", eye, (Term("Q", -eye, 0.1 * eye), Term("X", 0.1 * eye, eye))
    )
    b2 = LMIBlock(
        "a", "2", eye, (Term("Q", -eye, 0.1 * eye), Term("X", 0.1 * eye, eye))
    )
    b3 = LMIBlock(
        "a", "3", eye, (Term("Q", -eye, 0.1 * eye), Term("Y", 0.1 * eye, eye))
    )
    uneven = LMIProblem(
        (
            MatrixVar("Q", n, n, symmetric=True),
            MatrixVar("X", n, n),
            MatrixVar("Y", n, n),
        ),
        (b1, b2, b3),
        "Q",
    )
    sol = arrow_backend().solve(uneven)
    assert "different numbers of 2 x 2 blocks" in sol.info["arrow"] and sol.ok


def test_auto_takes_arrow_from_the_threshold_on() -> None:
    spec = get_preset("pendulum/exp-1").spec  # 82 LMIs
    small = Recorder(AutoBackend(threshold=83))
    large = Recorder(AutoBackend(threshold=82))
    a = solve_da(spec, backend=small)
    b = solve_da(spec, backend=large)
    assert a.solver.name == "clarabel-direct" and b.solver.name == "arrow-ipm"
    assert abs(a.det_Q / b.det_Q - 1) < 1e-4
    assert isinstance(get_backend(spec.backend), AutoBackend)  # the default
    assert isinstance(get_backend("arrow"), ArrowBackend)


def test_the_cascade_names_the_path_that_answered() -> None:
    # an infeasible DA problem through the default backend: the message names
    # the direct path (below the threshold), as before the automatic choice
    spec = get_preset("pendulum/exp-1").spec.replace(alpha=60.0)
    with pytest.raises(InfeasibleError) as err:
        solve_da(spec)
    assert err.value.tried[0].startswith("clarabel-direct: ")


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"fraction": 1.0}, "fraction"),
        ({"gap": 0.0}, "gap"),
        ({"max_iter": 0}, "max_iter"),
        ({"tol": -1.0}, "tol"),
    ],
)
def test_bad_settings_are_refused_by_name(kw: dict, field: str) -> None:
    with pytest.raises(ValueError, match=f"ArrowBackend.{field}"):
        ArrowBackend(**kw)
    with pytest.raises(ValueError, match="AutoBackend.threshold"):
        AutoBackend(threshold=0)


def test_without_a_fallback_an_unanswered_problem_is_numerically_hard() -> None:
    p = _two_blocks(1.0, 0.0)  # infeasible: the iteration cannot finish
    sol = ArrowBackend().solve(p)
    assert sol.status == "numerically_hard" and not sol.ok
    assert sol.info["arrow"].startswith("not answered: ")
    assert np.isnan(sol.values["Q"]).all()


def test_tsstudio_design_takes_arrow_for_a_large_project(tmp_path) -> None:
    import json

    from tsstudio.cli import main

    # 264 LMIs: above the 200 of the automatic choice
    project = vertices_project(tmp_path / "large.json", 20, 4, 2, 3, 0.1, True)
    out = {}
    for backend in ("auto", "clarabel"):
        f = tmp_path / f"{backend}.json"
        args = ["design", project, "--samples", "2000", "--mc", "20"]
        assert main([*args, "--backend", backend, "--out", str(f)]) == 0
        out[backend] = json.loads(f.read_text())
    assert out["auto"]["solver"]["name"] == "arrow-ipm"
    assert out["auto"]["solver"]["lmi_count"] == 264
    assert out["clarabel"]["solver"]["name"] == "clarabel-direct"
    assert abs(out["auto"]["det_Q"] / out["clarabel"]["det_Q"] - 1) < 1e-4
    assert out["auto"]["verification"]["verdict"] == "certified"


def test_a_forked_child_solves_with_its_own_threads() -> None:
    import multiprocessing as mp

    spec = random_vertex_spec(16, 4, 2, 0, 0.1)  # 208 LMIs: the threads are used
    before = solve_da(spec, backend=ArrowBackend())
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        det = pool.apply(_det_q_in_child, (spec,))
    assert det == pytest.approx(before.det_Q, rel=1e-9)


def _det_q_in_child(spec: object) -> float:
    return solve_da(spec, backend=ArrowBackend()).det_Q  # type: ignore[arg-type]


def test_an_ill_conditioned_elimination_still_converges() -> None:
    # controllers with two 2 x 2 blocks each, I - Q + sym(L X R) >= 0 and
    # Q + sym(L X R) >= I/10 (the reviewer's generator, second problem): near
    # the end a controller's block reaches a condition number of 1e16; with
    # explicit inverses the Schur complement of Q came out indefinite and the
    # run stopped at a point with dual residual 4e-4; triangular solves converge
    rng = np.random.default_rng(1)
    n = 2
    eye = np.eye(n)

    def problem(shapes: list[tuple[str, int, int]]) -> LMIProblem:
        variables = [MatrixVar("Q", n, n, symmetric=True)]
        blocks = []
        for name, r, c in shapes:
            variables.append(MatrixVar(name, r, c))
            for upper in (True, False):
                L = 0.3 * rng.standard_normal((n, r))
                R = rng.standard_normal((c, n))
                const, sign = (eye, -1.0) if upper else (-0.1 * eye, 1.0)
                terms = (Term("Q", sign * eye, 0.5 * eye), Term(name, L, R))
                blocks.append(LMIBlock("b", name, const, terms))
        return LMIProblem(tuple(variables), tuple(blocks), "Q")

    problem([("X", 2, 2), ("Y", 2, 1), ("W", 2, 2)])  # the first draw
    p = problem([("X", 2, 2), ("Y", 2, 2), ("W", 2, 2)])
    sol = ArrowBackend(parts=1).solve(p)
    ref = ClarabelBackend().solve(p)
    assert sol.solver == "arrow-ipm" and sol.native_status.startswith("converged")
    # below the optimum by no more than the gap it reports (<= 1e-4)
    assert -1e-7 <= ref.objective - sol.objective <= sol.info["gap"] <= 1e-4
    assert p.min_eigenvalues(sol.values).min() >= -1e-7


def test_the_cli_spells_the_backends_and_threshold_as_the_engine() -> None:
    from tsstudio.cli import _parser
    from tsstudio.lmi.arrow import ARROW_BLOCKS
    from tsstudio.lmi.backends import DESIGN_BACKENDS

    sub = next(a for a in _parser()._actions if a.dest == "cmd")
    backend = next(a for a in sub.choices["design"]._actions if a.dest == "backend")
    assert tuple(backend.choices) == DESIGN_BACKENDS
    assert f"below {ARROW_BLOCKS} LMIs" in backend.help
