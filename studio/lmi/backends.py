"""Two solver paths for one LMIProblem: cvxpy (DPP, compiled once) and direct Clarabel.

The direct path assembles the conic data with numpy (PSD triangle cones for the
blocks, the log-det epigraph as cvxpy canonicalises it: one PSD block and n
exponential cones) and calls clarabel itself; it is the path for large
problems (docs/decisions.md §4).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from tsstudio.arrays import Array
from tsstudio.lmi.arrow import ARROW_BLOCKS, FALLBACK_TOL, ArrowBackend
from tsstudio.lmi.certificate import (
    RayCheck,
    check_infeasibility,
    clip_ray,
    polish_ray,
)
from tsstudio.lmi.problem import (
    LMIBlock,
    LMIProblem,
    LMISolution,
    MatrixVar,
    _svec_index,
    _term_coefficients,
)

__all__ = [
    "DESIGN_BACKENDS",
    "AutoBackend",
    "ClarabelBackend",
    "ConicData",
    "CvxpyBackend",
    "arrow_backend",
    "get_backend",
]

_SQRT2 = np.sqrt(2.0)

# Clarabel's native status -> TS Studio status. PrimalInfeasible becomes
# "infeasible" only when numpy confirms the ray (studio/lmi/certificate.py);
# an unconfirmed or "almost" ray is numerically hard (docs/decisions.md §4.y).
_CLARABEL_STATUS = {
    "Solved": "optimal",
    "AlmostSolved": "optimal_inaccurate",
    "PrimalInfeasible": "numerically_hard",
    "AlmostPrimalInfeasible": "numerically_hard",
    "DualInfeasible": "unbounded",
    "AlmostDualInfeasible": "unbounded",
    "InsufficientProgress": "numerically_hard",
    "NumericalError": "numerically_hard",
    "MaxIterations": "numerically_hard",
    "MaxTime": "numerically_hard",
}

# cvxpy returns no ray for an infeasible problem, so its "infeasible" is not a
# proof: numerically hard until the direct path confirms a certificate.
_CVXPY_STATUS = {
    cp.OPTIMAL: "optimal",
    cp.OPTIMAL_INACCURATE: "optimal_inaccurate",
    cp.INFEASIBLE: "numerically_hard",
    cp.INFEASIBLE_INACCURATE: "numerically_hard",
    cp.UNBOUNDED: "unbounded",
    cp.UNBOUNDED_INACCURATE: "unbounded",
}


def _tril(n: int) -> tuple[Array, Array]:
    """Row-major lower triangle = column-major upper triangle (Clarabel svec)."""
    return np.tril_indices(n)


@dataclass(frozen=True, slots=True)
class ConicData:
    """The conic problem the direct path hands Clarabel: s = b - A x in K.

    ``cones`` lists (kind, size) in row order, kind "psd" (size = matrix
    side) or "exp" (size 3): the input of ``check_infeasibility``.
    """

    A: sp.csc_matrix
    b: Array
    cones: tuple[tuple[str, int], ...]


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

    aux_max_iter = 100
    """Iteration cap of the retry formulations (phase 1, Farkas): a healthy solve
    of them takes 15-40 iterations; beyond that they are stalled too."""

    def _settings(self, max_iter: int | None = None) -> Any:
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.max_iter = self.max_iter if max_iter is None else max_iter
        settings.tol_gap_abs = settings.tol_gap_rel = self.tol
        settings.tol_feas = self.tol
        return settings

    def assemble(self, problem: LMIProblem) -> tuple[ConicData, list[Any], dict]:
        """The conic data of ``problem`` (max log det), Clarabel's cones, layout.

        The layout holds ``offsets`` (first column of each variable), ``t_off``
        (the log-det epigraph's t columns), ``block_rows`` (rows of the LMI
        blocks, which come first) and ``var_cols`` (columns of the variables).
        """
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
        kinds: list[tuple[str, int]] = []
        row0 = 0
        for blk in problem.blocks:
            row0 = self._add_block(blk, problem, offsets, row0, rows, cols, vals, bvec)
            cones.append(clarabel.PSDTriangleConeT(blk.size))
            kinds.append(("psd", blk.size))

        # log det epigraph: [[diag(Z), Z^T], [Z, Q]] >= 0, Z lower triangular,
        # t_i <= log Z_ii (exponential cones).
        S = 2 * nq
        sr, sc, ss = _svec_index(S)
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
        kinds.append(("psd", S))
        row0 += len(sr)
        diag_k = np.flatnonzero(za == zb)
        for i in range(nq):
            rows.append(row0 + np.array([0, 2]))
            cols.append(np.array([t_off + i, z_off + diag_k[i]]))
            vals.append(np.array([-1.0, -1.0]))
            bvec.append(np.array([0.0, 1.0, 0.0]))
            cones.append(clarabel.ExponentialConeT())
            kinds.append(("exp", 3))
            row0 += 3

        A = sp.csc_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(row0, nz),
        )
        b = np.concatenate(bvec)
        layout = {
            "offsets": offsets,
            "t_off": t_off,
            "block_rows": sum(bk.size * (bk.size + 1) // 2 for bk in problem.blocks),
            "var_cols": z_off,
            "expand": None,
        }
        if problem.subspace:
            # a restricted variable V = unpack(U y): substitute its columns, so
            # solve, feasibility and farkas all see only the unknowns y
            Tv = _subspace_map(problem, offsets, z_off)
            nv = Tv.shape[1]
            T = sp.block_diag([Tv, sp.identity(nz - z_off)], format="csc")
            A = (A @ T).tocsc()
            A.eliminate_zeros()
            layout["expand"] = Tv.tocsr()
            layout["var_cols"] = nv
            layout["t_off"] = t_off - (z_off - nv)
        return ConicData(A, b, tuple(kinds)), cones, layout

    def solve(self, problem: LMIProblem) -> LMISolution:
        t0 = time.perf_counter()
        conic, cones, layout = self.assemble(problem)
        A, b = conic.A, conic.b
        t_off = layout["t_off"]
        row0, nz = A.shape
        q = np.zeros(nz)
        q[t_off:] = -1.0
        P = sp.csc_matrix((nz, nz))
        build_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        sol = clarabel.DefaultSolver(P, q, A, b, cones, self._settings()).solve()
        solve_s = time.perf_counter() - t1
        native = str(sol.status)
        status = _CLARABEL_STATUS.get(native, "numerically_hard")
        info: dict[str, Any] = {"rows": row0, "unknowns": nz, "nnz": A.nnz}
        info["conic"] = conic
        if native in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
            ray, check = _checked_ray(conic, np.asarray(sol.z, dtype=float))
            info["ray"] = ray
            info["certificate"] = check
            if native == "PrimalInfeasible" and check.ok:
                status = "infeasible"
        x = np.asarray(sol.x)
        values = _values(problem, layout, x)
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
            info=info,
        )

    def feasibility(self, problem: LMIProblem) -> LMISolution:
        """Phase 1: maximise t s.t. every block >= t I, t <= 1 (no log det).

        A formulation to retry when the log-det problem stalls. ``objective``
        is t*. With t* > 0 the values are a strictly feasible point (its Q
        re-scales the log-det problem); with t* < 0 the blocks' dual z is a
        Farkas ray of the blocks alone, and padded with zeros on the log-det
        rows it is one of the full direct-path data (``assemble``): the
        status is "infeasible" only when ``check_infeasibility`` confirms it
        there (``info["certificate"]``).
        """
        t0 = time.perf_counter()
        conic, _, layout = self.assemble(problem)
        nb, nv = layout["block_rows"], layout["var_cols"]
        Ab = conic.A[:nb, :nv]
        eye = np.zeros(nb)
        row = 0
        for blk in problem.blocks:
            r, c = _tril(blk.size)
            eye[row + np.flatnonzero(r == c)] = 1.0
            row += r.size
        A1 = sp.vstack(
            [
                sp.hstack([Ab, sp.csc_matrix(eye[:, None])]),
                sp.csc_matrix(([1.0], ([0], [nv])), shape=(1, nv + 1)),
            ]
        ).tocsc()
        b1 = np.concatenate([conic.b[:nb], [1.0]])
        cones1 = [clarabel.PSDTriangleConeT(bk.size) for bk in problem.blocks]
        cones1.append(clarabel.NonnegativeConeT(1))
        q1 = np.zeros(nv + 1)
        q1[nv] = -1.0
        build_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        sol = clarabel.DefaultSolver(
            sp.csc_matrix((nv + 1, nv + 1)),
            q1,
            A1,
            b1,
            cones1,
            self._settings(min(self.max_iter, self.aux_max_iter)),
        ).solve()
        solve_s = time.perf_counter() - t1
        native = str(sol.status)
        x = np.asarray(sol.x)
        t_star = float(x[nv]) if x.size else float("nan")
        info: dict[str, Any] = {"conic": conic, "phase1": True}
        status = "numerically_hard"
        if native in ("Solved", "AlmostSolved") and t_star > 0:
            status = "optimal" if native == "Solved" else "optimal_inaccurate"
        elif np.isfinite(t_star) and t_star < 0 and len(sol.z) == b1.size:
            # whatever Clarabel's status, the ray is a proof only if numpy says so
            ray = np.zeros(conic.b.size)
            ray[:nb] = np.asarray(sol.z)[:nb]
            ray, check = _checked_ray(conic, ray)
            info["ray"] = ray
            info["certificate"] = check
            if check.ok:
                status = "infeasible"
        if x.size == 0:
            x = np.full(nv + 1, np.nan)
        values = _values(problem, layout, x)
        return LMISolution(
            values=values,
            status=status,
            solver=self.name + " phase-1",
            native_status=native,
            build_s=build_s,
            solve_s=solve_s,
            objective=t_star,
            iterations=int(sol.iterations),
            info=info,
        )

    def farkas(self, problem: LMIProblem) -> LMISolution:
        """Look for the Farkas ray itself: z in K*, A^T z = 0, b^T z = -1.

        Only the LMI blocks' rows (the log-det rows of the ray are 0), as a
        conic feasibility problem in z whose interior-point iterates lie inside
        the dual cone; numpy then checks the ray on the full direct-path data
        of ``problem`` (``assemble``), after a least-squares polish onto
        A^T z = 0 when needed. Status "infeasible" only when the check passes;
        otherwise "numerically_hard" (no ray found: the problem may be
        feasible or only weakly infeasible).
        """
        t0 = time.perf_counter()
        conic, _, layout = self.assemble(problem)
        nb, nv = layout["block_rows"], layout["var_cols"]
        Ab = conic.A[:nb, :nv].tocsc()
        bb = conic.b[:nb]
        A1 = sp.vstack(
            [Ab.T, sp.csr_matrix(bb[None, :]), -sp.identity(nb, format="csr")]
        ).tocsc()
        b1 = np.concatenate([np.zeros(nv), [-1.0], np.zeros(nb)])
        cones1: list[Any] = [clarabel.ZeroConeT(nv + 1)]
        cones1 += [clarabel.PSDTriangleConeT(bk.size) for bk in problem.blocks]
        build_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        sol = clarabel.DefaultSolver(
            sp.csc_matrix((nb, nb)),
            np.zeros(nb),
            A1,
            b1,
            cones1,
            self._settings(min(self.max_iter, self.aux_max_iter)),
        ).solve()
        solve_s = time.perf_counter() - t1
        native = str(sol.status)
        info: dict[str, Any] = {"conic": conic, "farkas": True}
        status = "numerically_hard"
        y = np.asarray(sol.x, dtype=float)
        if y.size == nb and np.all(np.isfinite(y)):
            ray = np.zeros(conic.b.size)
            ray[:nb] = y
            ray, check = _checked_ray(conic, ray)
            info["ray"] = ray
            info["certificate"] = check
            if check.ok:
                status = "infeasible"
        return LMISolution(
            values={},
            status=status,
            solver=self.name + " farkas",
            native_status=native,
            build_s=build_s,
            solve_s=solve_s,
            iterations=int(sol.iterations),
            info=info,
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
        sr, sc, ss = _svec_index(blk.size)
        bvec.append(blk.const[sr, sc] * ss)
        for t in blk.terms:
            v = problem.var(t.var)
            C = _term_coefficients(v, t.left, t.right)[:, sr, sc] * ss  # (K, S)
            k_idx, s_idx = np.nonzero(C)
            rows.append(row0 + s_idx)
            cols.append(offsets[v.name] + k_idx)
            vals.append(-C[k_idx, s_idx])
        return row0 + len(sr)


def _checked_ray(conic: ConicData, ray: Array) -> tuple[Array, RayCheck]:
    """The ray as given if numpy confirms it, else the first confirmed of its
    cleaned forms (alternately polished onto A^T z = 0 and clipped into the
    dual cone, ten rounds); the returned check is always numpy's verdict on
    the returned ray, and the raw ray's check if none passes."""
    cones = list(conic.cones)
    check = check_infeasibility(conic.A, conic.b, cones, ray)
    if check.ok or not np.all(np.isfinite(ray)):
        return ray, check
    cand = ray
    for _ in range(10):
        for step in (polish_ray, clip_ray):
            cand = step(conic.A, cand) if step is polish_ray else step(cand, cones)
            c2 = check_infeasibility(conic.A, conic.b, cones, cand)
            if c2.ok:
                return cand, c2
    return ray, check


def _subspace_map(
    problem: LMIProblem, offsets: dict[str, int], nv: int
) -> sp.csc_matrix:
    """Full variable columns = T y: identity, a basis U for restricted variables."""
    parts = []
    for v in problem.variables:
        U = problem.subspace.get(v.name)
        parts.append(
            sp.identity(v.size, format="csc")
            if U is None
            else sp.csc_matrix(np.asarray(U, dtype=float))
        )
    T = sp.block_diag(parts, format="csc")
    assert T.shape[0] == nv
    return T


def _values(problem: LMIProblem, layout: dict, x: Array) -> dict[str, Array]:
    """Full variable values from the solver's unknowns (expanded if restricted)."""
    nv = layout["var_cols"]
    xv = np.asarray(x, dtype=float)[:nv]
    if layout.get("expand") is not None:
        xv = layout["expand"] @ xv
    off = layout["offsets"]
    return {
        v.name: _unpack(v, xv[off[v.name] : off[v.name] + v.size])
        for v in problem.variables
    }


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
        cvars: dict[str, Any] = {}
        for v in problem.variables:
            U = problem.subspace.get(v.name)
            if U is None:
                cvars[v.name] = cp.Variable(
                    (v.rows, v.cols), symmetric=v.symmetric, name=v.name
                )
                continue
            # restricted: V = unpack(U y), vec(V) = M y with M constant
            U = np.asarray(U, dtype=float)
            y = cp.Variable(U.shape[1], name=f"{v.name}.y")
            a, b = np.tril_indices(v.rows)
            M = np.zeros((v.rows, v.rows, U.shape[1]))
            M[a, b] = U
            M[b, a] = U
            vec = M.reshape(v.rows * v.rows, -1)
            cvars[v.name] = cp.reshape(vec @ y, (v.rows, v.rows), order="C")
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
        Qx = cvars[problem.logdet]
        if problem.logdet in problem.subspace:
            Qx = (Qx + Qx.T) / 2  # symmetric by construction; cvxpy cannot tell
        prob = cp.Problem(cp.Maximize(cp.log_det(Qx)), cons)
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
            native = f"SolverError: {str(err).split('.')[0]}"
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


class AutoBackend:
    """The direct path below ``threshold`` LMIs, the arrow method from it on.

    A problem with a restricted variable (a symmetry reduction) always takes
    the direct path. The default of ``DesignSpec.backend`` (docs/decisions.md
    §4.9).
    """

    name = "auto"

    def __init__(
        self, direct: Any = None, large: Any = None, threshold: int = ARROW_BLOCKS
    ) -> None:
        if threshold < 1:
            raise ValueError(f"AutoBackend.threshold must be >= 1, got {threshold}")
        self.direct = direct if direct is not None else ClarabelBackend()
        self.large = large if large is not None else arrow_backend()
        self.threshold = threshold

    def solve(self, problem: LMIProblem) -> LMISolution:
        if len(problem.blocks) >= self.threshold and not problem.subspace:
            return self.large.solve(problem)
        return self.direct.solve(problem)


def arrow_backend() -> ArrowBackend:
    """The arrow method with the direct path (tol ``FALLBACK_TOL``) behind it."""
    return ArrowBackend(fallback=ClarabelBackend(tol=FALLBACK_TOL))


DESIGN_BACKENDS = ("auto", "clarabel", "cvxpy", "arrow")
"""The values of ``design.backend`` and ``--backend``."""

BACKENDS = (*DESIGN_BACKENDS, "working-set")
"""Names ``get_backend`` takes (the working set only from code)."""


def get_backend(name: str) -> Any:
    """Backend by name (docs/decisions.md §4.7, §4.9).

    ``"auto"`` (the default): the direct Clarabel path below
    ``arrow.ARROW_BLOCKS`` LMIs, the arrow interior-point method from there;
    ``"clarabel"`` the direct path always; ``"cvxpy"``; ``"arrow"`` the arrow
    method always (the direct path where it cannot answer); ``"working-set"``
    constraint generation.
    """
    if name in ("clarabel", "clarabel-direct", "direct"):
        return ClarabelBackend()
    if name in ("cvxpy", "cvxpy-clarabel"):
        return CvxpyBackend()
    if name in ("auto", "arrow", "arrow-ipm"):
        return AutoBackend() if name == "auto" else arrow_backend()
    if name == "working-set":
        from tsstudio.lmi.workingset import WorkingSetBackend

        return WorkingSetBackend(ClarabelBackend())
    raise ValueError(f"unknown LMI backend {name!r}; use one of {', '.join(BACKENDS)}")
