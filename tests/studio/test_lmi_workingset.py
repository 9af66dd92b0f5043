"""Working-set (constraint generation) LMI backend: same answer as the full solve."""

from __future__ import annotations

import numpy as np

from tests.helpers import random_vertex_spec
from tsstudio.lmi import AutoBackend, ClarabelBackend, WorkingSetBackend, get_backend
from tsstudio.lmi.problem import LMIBlock, LMIProblem, MatrixVar, Term, block_operator
from tsstudio.lmi.workingset import block_groups
from tsstudio.presets import get_preset
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.solve import solve_da


class Recorder:
    """Keeps every (problem, solution) a backend was asked for."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.name = inner.name
        self.calls: list = []

    def solve(self, problem):
        sol = self.inner.solve(problem)
        self.calls.append((problem, sol))
        return sol


def random_spec(r: int, n: int, m: int, spread: float, seed: int) -> DesignSpec:
    """Random augmented T-S vertices A0 + spread N(0, 1) (common B)."""
    return random_vertex_spec(r, n, m, seed, spread)


def test_block_operator_matches_the_loop() -> None:
    spec = random_spec(3, 2, 1, 0.3, 1)
    rec = Recorder(ClarabelBackend())
    solve_da(spec, backend=rec)
    problem, sol = rec.calls[-1]
    op = block_operator(problem)
    batched = op.min_eigenvalues(op.pack(sol.values))
    assert np.allclose(batched, problem.min_eigenvalues(sol.values), atol=1e-12)
    assert np.allclose(problem.batched_min_eigenvalues(sol.values), batched)
    # groups: blocks linked by a variable other than Q. With one input every
    # branch block holds one gain (F_j, H_j or J_j): 3 r groups; the state
    # boxes are in Q alone (group -1)
    gid = block_groups(problem)
    assert sorted(set(gid.tolist())) == list(range(-1, 9))
    core = np.flatnonzero(gid < 0)
    assert core.size == 2
    assert all(problem.blocks[k].family.startswith("state limit") for k in core)


def test_working_set_equals_the_full_solve_random_r16() -> None:
    spec = random_spec(16, 3, 2, 0.3, 0)
    full = Recorder(ClarabelBackend())
    ws = Recorder(WorkingSetBackend(ClarabelBackend()))
    syn_full = solve_da(spec, backend=full)
    syn_ws = solve_da(spec, backend=ws)
    assert abs(syn_ws.det_Q / syn_full.det_Q - 1) < 1e-3
    problem, sol = ws.calls[-1]
    assert sol.info["working_set"] < sol.info["full_set"] == len(problem.blocks)
    assert sol.info["rounds"] >= 2
    # every block of the full problem, checked independently of the backend
    assert problem.min_eigenvalues(sol.values).min() >= 0.0
    assert sol.info["full_min_eigenvalue"] >= 0.0


def test_pendulum_exp1_default_and_working_set() -> None:
    spec = get_preset("pendulum/exp-1").spec
    for backend in (
        get_backend(spec.backend),
        get_backend("auto"),
        WorkingSetBackend(ClarabelBackend()),
    ):
        syn = solve_da(spec, backend=backend)
        assert abs(syn.det_Q / 3.10705 - 1) < 1e-3, backend


def test_infeasible_subset_is_reported_with_the_inner_info() -> None:
    # Q <= I/2 and Q >= I (group of variable X): infeasible whatever X
    n = 2
    eye = np.eye(n)
    upper = LMIBlock("box", "Q <= I/2", 0.5 * eye, (Term("Q", -eye, 0.5 * eye),))
    lower = LMIBlock(
        "lyap", "Q >= I", -eye, (Term("Q", eye, 0.5 * eye), Term("X", 0 * eye, eye))
    )
    problem = LMIProblem(
        (MatrixVar("Q", n, n, symmetric=True), MatrixVar("X", n, n)),
        (upper, lower),
        "Q",
    )
    sol = WorkingSetBackend(ClarabelBackend()).solve(problem)
    assert sol.status == "infeasible"
    assert sol.info["rounds"] == 2  # the box alone is feasible; with X's group not
    assert sol.info["working_set"] == 2


def test_auto_threshold_and_bad_input() -> None:
    auto = AutoBackend(ClarabelBackend(), threshold=10)
    assert auto.threshold == 10
    for bad in (dict(add_groups=0), dict(tol=0.0)):
        try:
            WorkingSetBackend(ClarabelBackend(), **bad)
        except ValueError as err:
            assert next(iter(bad)) in str(err)
        else:  # pragma: no cover
            raise AssertionError(bad)
