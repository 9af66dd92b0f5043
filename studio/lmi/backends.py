"""Two solver paths for one LMIProblem: cvxpy (DPP, compiled once) and direct Clarabel.

The direct path assembles the conic data with numpy (PSD triangle cones for the
blocks, the log-det epigraph as cvxpy canonicalises it: one PSD block and n
exponential cones) and calls clarabel itself; it is the path for large
problems (docs/decisions.md §4).
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from tsstudio.arrays import Array
from tsstudio.lmi.problem import LMIBlock, LMIProblem, LMISolution, MatrixVar

__all__ = ["ClarabelBackend", "CvxpyBackend", "get_backend"]

_SQRT2 = np.sqrt(2.0)

# Clarabel's native status -> TS Studio status (cvxpy's clarabel_conif does the same).
_CLARABEL_STATUS = {
    "Solved": "optimal",
    "AlmostSolved": "optimal_inaccurate",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible",
    "DualInfeasible": "unbounded",
    "AlmostDualInfeasible": "unbounded",
    "InsufficientProgress": "numerically_hard",
    "NumericalError": "numerically_hard",
    "MaxIterations": "numerically_hard",
    "MaxTime": "numerically_hard",
}

_CVXPY_STATUS = {
    cp.OPTIMAL: "optimal",
    cp.OPTIMAL_INACCURATE: "optimal_inaccurate",
    cp.INFEASIBLE: "infeasible",
    cp.INFEASIBLE_INACCURATE: "infeasible",
    cp.UNBOUNDED: "unbounded",
    cp.UNBOUNDED_INACCURATE: "unbounded",
}


def _tril(n: int) -> tuple[Array, Array]:
    """Row-major lower triangle = column-major upper triangle (Clarabel svec)."""
    return np.tril_indices(n)


def _svec_rows(s: int) -> tuple[Array, Array, Array]:
    r, c = _tril(s)
    scale = np.where(r == c, 1.0, _SQRT2)
    return r, c, scale


def _term_coefficients(var: MatrixVar, L: Array, R: Array) -> Array:
    """C_k = L E_k R + (L E_k R)^T for every scalar k of ``var``: (K, s, s)."""
    if var.symmetric:
        a, b = _tril(var.rows)
        M = np.einsum("sk,kt->kst", L[:, a], R[b, :])
        off = a != b
        if np.any(off):
            M[off] += np.einsum("sk,kt->kst", L[:, b[off]], R[a[off], :])
    else:
        a, b = np.divmod(np.arange(var.rows * var.cols), var.cols)
        M = np.einsum("sk,kt->kst", L[:, a], R[b, :])
    return M + M.transpose(0, 2, 1)


class ClarabelBackend:
    """Direct Clarabel path: conic data assembled with numpy.

    Parameters
    ----------
    max_iter : int
    tol : float
        Clarabel's gap and feasibility tolerances.
    """

    name = "clarabel-direct"

    def __init__(self, max_iter: int = 300, tol: float = 1e-8) -> None:
        self.max_iter = max_iter
        self.tol = tol

    def solve(self, problem: LMIProblem) -> LMISolution:
        t0 = time.perf_counter()
        offsets: dict[str, int] = {}
        nz = 0
        for v in problem.variables:
            offsets[v.name] = nz
            nz += v.size
        Qv = problem.var(problem.logdet)
        nq = Qv.rows
        z_off = nz
        nz += nq * (nq + 1) // 2
        t_off = nz
        nz += nq

        rows: list[Array] = []
        cols: list[Array] = []
        vals: list[Array] = []
        bvec: list[Array] = []
        cones: list[Any] = []
        row0 = 0
        for blk in problem.blocks:
            row0 = self._add_block(blk, problem, offsets, row0, rows, cols, vals, bvec)
            cones.append(clarabel.PSDTriangleConeT(blk.size))

        # log det epigraph: [[diag(Z), Z^T], [Z, Q]] >= 0, Z lower triangular,
        # t_i <= log Z_ii (exponential cones).
        S = 2 * nq
        sr, sc, ss = _svec_rows(S)
        index = {
            (int(r), int(c)): k for k, (r, c) in enumerate(zip(sr, sc, strict=True))
        }
        za, zb = _tril(nq)
        ri, ci, vi = [], [], []
        for k, (a, b) in enumerate(zip(za, zb, strict=True)):
            if a == b:
                ri.append(index[(a, a)])
                ci.append(z_off + k)
                vi.append(-1.0)
            ri.append(index[(nq + a, b)])
            ci.append(z_off + k)
            vi.append(-_SQRT2)
            ri.append(index[(nq + a, nq + b)])
            ci.append(offsets[Qv.name] + k)
            vi.append(-(1.0 if a == b else _SQRT2))
        rows.append(row0 + np.array(ri))
        cols.append(np.array(ci))
        vals.append(np.array(vi))
        bvec.append(np.zeros(len(sr)))
        cones.append(clarabel.PSDTriangleConeT(S))
        row0 += len(sr)
        diag_k = np.flatnonzero(za == zb)
        for i in range(nq):
            rows.append(row0 + np.array([0, 2]))
            cols.append(np.array([t_off + i, z_off + diag_k[i]]))
            vals.append(np.array([-1.0, -1.0]))
            bvec.append(np.array([0.0, 1.0, 0.0]))
            cones.append(clarabel.ExponentialConeT())
            row0 += 3

        A = sp.csc_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(row0, nz),
        )
        b = np.concatenate(bvec)
        q = np.zeros(nz)
        q[t_off:] = -1.0
        P = sp.csc_matrix((nz, nz))
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.max_iter = self.max_iter
        settings.tol_gap_abs = settings.tol_gap_rel = self.tol
        settings.tol_feas = self.tol
        build_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        sol = clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()
        solve_s = time.perf_counter() - t1
        native = str(sol.status)
        status = _CLARABEL_STATUS.get(native, "numerically_hard")
        x = np.asarray(sol.x)
        values = {}
        for v in problem.variables:
            values[v.name] = _unpack(v, x[offsets[v.name] : offsets[v.name] + v.size])
        return LMISolution(
            values=values,
            status=status,
            solver=self.name,
            native_status=native,
            build_s=build_s,
            solve_s=solve_s,
            objective=float(np.sum(x[t_off:]))
            if status.startswith("optimal")
            else np.nan,
            iterations=int(sol.iterations),
            info={"rows": row0, "unknowns": nz, "nnz": A.nnz},
        )

    @staticmethod
    def _add_block(
        blk: LMIBlock,
        problem: LMIProblem,
        offsets: dict[str, int],
        row0: int,
        rows: list[Array],
        cols: list[Array],
        vals: list[Array],
        bvec: list[Array],
    ) -> int:
        sr, sc, ss = _svec_rows(blk.size)
        bvec.append(blk.const[sr, sc] * ss)
        for t in blk.terms:
            v = problem.var(t.var)
            C = _term_coefficients(v, t.left, t.right)[:, sr, sc] * ss  # (K, S)
            k_idx, s_idx = np.nonzero(C)
            rows.append(row0 + s_idx)
            cols.append(offsets[v.name] + k_idx)
            vals.append(-C[k_idx, s_idx])
        return row0 + len(sr)


def _unpack(v: MatrixVar, x: Array) -> Array:
    if v.symmetric:
        M = np.zeros((v.rows, v.rows))
        a, b = _tril(v.rows)
        M[a, b] = x
        M[b, a] = x
        return M
    return x.reshape(v.rows, v.cols).copy()


class CvxpyBackend:
    """cvxpy path with Clarabel underneath.

    With ``parametrize=True`` (default) every L is a cvxpy Parameter: a
    problem structure compiles once (DPP) and is re-solved for new data.
    ``parametrize=False`` is plain cvxpy, rebuilt on every call (benchmarks).
    The compiled problems live in this instance, not in module state.
    """

    def __init__(self, parametrize: bool = True, solver: str = "CLARABEL") -> None:
        self.parametrize = parametrize
        self.solver = solver
        self.name = f"cvxpy-{solver.lower()}" + ("" if parametrize else "-plain")
        self._cache: dict[tuple, tuple[cp.Problem, list[cp.Parameter], dict]] = {}

    def _build(
        self, problem: LMIProblem
    ) -> tuple[cp.Problem, list[cp.Parameter], dict]:
        cvars = {
            v.name: cp.Variable((v.rows, v.cols), symmetric=v.symmetric, name=v.name)
            for v in problem.variables
        }
        params: list[cp.Parameter] = []
        cons = []
        for blk in problem.blocks:
            expr = blk.const
            for t in blk.terms:
                if self.parametrize:
                    L = cp.Parameter(t.left.shape)
                    L.value = t.left
                    params.append(L)
                else:
                    L = t.left
                X = L @ cvars[t.var] @ t.right
                expr = expr + X + X.T
            cons.append((expr + expr.T) / 2 >> 0)
        prob = cp.Problem(cp.Maximize(cp.log_det(cvars[problem.logdet])), cons)
        return prob, params, cvars

    def solve(self, problem: LMIProblem) -> LMISolution:
        t0 = time.perf_counter()
        key = problem.structure_key() if self.parametrize else None
        if key is not None and key in self._cache:
            prob, params, cvars = self._cache[key]
            terms = [t for b in problem.blocks for t in b.terms]
            for p, t in zip(params, terms, strict=True):
                p.value = t.left
        else:
            prob, params, cvars = self._build(problem)
            prob.get_problem_data(getattr(cp, self.solver))
            if key is not None:
                self._cache[key] = (prob, params, cvars)
        build_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # status is mapped below
                prob.solve(solver=getattr(cp, self.solver))
            native = str(prob.status)
            status = _CVXPY_STATUS.get(prob.status, "numerically_hard")
        except cp.SolverError as err:
            native = f"SolverError: {err}"
            status = "numerically_hard"
        solve_s = time.perf_counter() - t1
        values = {
            name: (
                np.asarray(v.value) if v.value is not None else np.full(v.shape, np.nan)
            )
            for name, v in cvars.items()
        }
        stats = prob.solver_stats
        return LMISolution(
            values=values,
            status=status,
            solver=self.name,
            native_status=native,
            build_s=build_s,
            solve_s=solve_s,
            objective=float(prob.value) if status.startswith("optimal") else np.nan,
            iterations=int(stats.num_iters or 0) if stats is not None else 0,
        )


def get_backend(name: str) -> ClarabelBackend | CvxpyBackend:
    """Backend by name: ``"clarabel"`` (direct) or ``"cvxpy"``."""
    if name in ("clarabel", "clarabel-direct", "direct"):
        return ClarabelBackend()
    if name in ("cvxpy", "cvxpy-clarabel"):
        return CvxpyBackend()
    raise ValueError(f"unknown LMI backend {name!r}; use 'clarabel' or 'cvxpy'")
