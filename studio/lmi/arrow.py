"""A primal-dual interior-point method on the arrow structure of the DA LMIs (issue 10).

The DA problem (2.42) with co-designed gains has an arrow structure: every
block involves Q and the unknowns of one controller only (F_j, H_j, J_j of
vertex j in LMIs (3.24)-(3.26), (3.21b-c), Thm 3.2.3). A general conic solver
does not see it. Here the Newton matrix of the interior-point method,

    hess(-log det Q) + sum_k A_k^T (G_k (x) G_k) A_k,

has one dense diagonal block per controller, coupled only through Q's
n(n+1)/2 unknowns: each controller's unknowns are eliminated first (a
batched solve per controller), then Q's (one dense solve). A block's
contribution is one product of its dense data with the symmetric Kronecker
product of its scaling; the contributions of one controller's blocks are one
Gram matrix. The blocks are split in parts worked on by threads (one per
core), with BLAS on one thread inside.

The iteration is the Mehrotra predictor-corrector with Nesterov-Todd scaling
of Vandenberghe's CVXOPT cone-programming notes, with -log det Q as a smooth
convex objective (Vandenberghe, Boyd & Wu 1998, for max-det problems): at a
point with zero residuals, log det Q* - log det Q <= sum_k <s_k, z_k> (the
gap reported). Problems without the structure and problems it cannot finish
go to the direct Clarabel path, and ``info["arrow"]`` says why. It never
claims infeasibility: that needs the direct path's certificate
(docs/decisions.md §4.y, §4.9).
"""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solve_triangular
from scipy.sparse.csgraph import connected_components
from threadpoolctl import threadpool_limits

from tsstudio.arrays import Array
from tsstudio.lmi.problem import (
    POINT_TOL,
    LMIProblem,
    LMISolution,
    _svec_index,
    block_operator,
)

__all__ = ["ARROW_BLOCKS", "FALLBACK_TOL", "ArrowBackend"]

ARROW_BLOCKS = 200
"""Smallest number of LMIs for which ``AutoBackend`` takes the arrow method.

Every single-design preset's DA problem has at most 82 (pendulum exp-1), so
those stay on the direct path and its tested answers; exp-3's common-Q
problems (328) reach the arrow method (docs/decisions.md §4.9)."""

FALLBACK_TOL = 1e-7
"""Clarabel tolerance of the direct path the arrow method hands problems to
(docs/decisions.md §4.7: at 1e-8 the large random problems end "AlmostSolved"
and are re-solved; at 1e-7 "Solved", det Q within 0.001 %)."""

_STALL = 15
"""Iterations without a tenfold drop of the gap, the primal or the dual residual
after which the iteration ends (the direct path then answers)."""

_DIVERGED = 1e12
"""A duality gap or relative dual residual above this ends the iteration (an
infeasible or unbounded problem: the direct path then answers, with a proof)."""


def _smat(v: Array, n: int) -> Array:
    r, c, s = _svec_index(n)
    M = np.empty(v.shape[:-1] + (n, n))
    M[..., r, c] = v / s
    M[..., c, r] = v / s
    return M


def _sv(M: Array) -> Array:
    r, c, s = _svec_index(M.shape[-1])
    return M[..., r, c] * s


def _tr(M: Array) -> Array:
    return np.swapaxes(M, -1, -2)


def _sym(M: Array) -> Array:
    return 0.5 * (M + _tr(M))


def _kron_index(n: int) -> tuple[Any, ...]:
    """Flat indices into P (row-major) and weights for ``_symkron`` of side n."""
    r, c, s = _svec_index(n)
    a, b = r[:, None], c[:, None]
    cc, dd = r[None, :], c[None, :]
    w = (s[:, None] / s[None, :]) / np.where(cc == dd, 2.0, 1.0)
    flat = (
        (a * n + cc).ravel(),
        (b * n + dd).ravel(),
        (a * n + dd).ravel(),
        (b * n + cc).ravel(),
    )
    return (*flat, w.ravel(), r.size)


def _symkron(
    P: Array, idx: tuple[Any, ...], out: tuple[Array, Array] | None = None
) -> Array:
    """K with svec(P M P^T) = K svec(M) for symmetric M, for a stack of P.

    K[(ab), (cd)] = s_ab / s_cd (P_ac P_bd + P_ad P_bc) / (1 + delta_cd) in
    Clarabel's svec: the symmetrised Kronecker product of P with itself.
    """
    i1, i2, i3, i4, w, d = idx
    k = P.shape[0]
    Pf = P.reshape(k, -1)
    K = np.empty((k, d * d)) if out is None else out[0].reshape(k, d * d)
    tmp = np.empty((k, d * d)) if out is None else out[1].reshape(k, d * d)
    np.take(Pf, i1, axis=1, out=K)
    K *= np.take(Pf, i2, axis=1, out=tmp)
    np.take(Pf, i3, axis=1, out=tmp)
    tmp *= np.take(Pf, i4, axis=1)
    K += tmp
    K *= w
    return K.reshape(k, d, d)


def _cholesky(H: Array) -> Array:
    """Cholesky factor of a (stack of) Newton matrices, regularised if needed.

    The matrices are positive semidefinite in exact arithmetic; rounding can
    make a nearly singular one indefinite. Up to five tries add
    delta max(diag) I with delta = 1e-13 ... 1e-5 (the direction changes, the
    step rule still keeps every iterate inside the cones).
    """
    try:
        return np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        pass
    scale = np.max(np.abs(np.diagonal(H, axis1=-2, axis2=-1)), axis=-1)
    eye = np.eye(H.shape[-1])
    for delta in (1e-13, 1e-11, 1e-9, 1e-7, 1e-5):
        try:
            return np.linalg.cholesky(H + (delta * scale)[..., None, None] * eye)
        except np.linalg.LinAlgError:
            continue
    raise _Breakdown("the Newton matrix is not positive definite")


def _trsolve(L: Array, B: Array, trans: int = 0) -> Array:
    """L^-1 B (trans 1: L^-T B) for a stack of lower triangular L."""
    out = np.empty_like(B)
    for i in range(L.shape[0]):
        out[i] = solve_triangular(L[i], B[i], lower=True, trans=trans)
    return out


def _step_to_boundary(lam: Array, dM: Array) -> float:
    """Largest a with Lambda + a dM >= 0 for a stack (Lambda > 0 diagonal)."""
    r = 1.0 / np.sqrt(lam)
    lmin = np.linalg.eigvalsh(r[:, :, None] * dM * r[:, None, :])[:, 0].min()
    return np.inf if lmin >= 0 else -1.0 / lmin


@dataclass(frozen=True, slots=True)
class _Part:
    """Blocks of one side n: ``per`` blocks of each of the components
    ``comp0 .. comp0 + ncomp - 1`` in order (none: blocks in Q alone).

    ``T[k] @ [x_hub, x_private(component of k)]`` is block k's part of A x.
    """

    n: int
    T: Array  # (K, d, h + p), or (K, d, h) when compact
    rows: Array  # (K, d) rows of the global conic data
    comp0: int
    ncomp: int
    per: int
    kron: tuple[Any, ...]
    Tp: Array | None = None  # compact: (K, d, q) the private columns a block uses
    pcols: Array | None = None  # compact: (per, q) their places (p: padding)


class _Structure:
    """The arrow layout: hub columns (Q) and one component per controller.

    Components are the connected parts of the blocks' unknowns other than
    Q's. ``layout_error`` is set (and nothing dense is built) when a
    component has more than ``max_private`` unknowns or the controllers do
    not all have the same numbers of blocks of each size.
    """

    def __init__(self, problem: LMIProblem, parts: int, max_private: int) -> None:
        op = block_operator(problem)
        self.op = op
        self.A = op.A.tocsr()
        self.AT = op.A.T.tocsr()
        self.b = op.b
        nb = op.sizes.size
        hub = op.columns(problem.logdet)
        h = hub.size
        nx = op.unknowns
        is_hub = np.zeros(nx, dtype=bool)
        is_hub[hub] = True
        row_block = np.repeat(np.arange(nb), np.diff(op.starts))
        coo = self.A.tocoo()
        blk = row_block[coo.row]
        priv = ~is_hub[coo.col]
        graph = sp.coo_matrix(
            (np.ones(int(priv.sum())), (blk[priv], nb + coo.col[priv])),
            shape=(nb + nx, nb + nx),
        )
        _, labels = connected_components(graph, directed=False)
        has_priv = np.zeros(nb, dtype=bool)
        has_priv[blk[priv]] = True
        order = {
            int(lab): i for i, lab in enumerate(dict.fromkeys(labels[:nb][has_priv]))
        }
        block_comp = np.full(nb, -1)
        block_comp[has_priv] = [order[int(lab)] for lab in labels[:nb][has_priv]]
        C = len(order)
        used = np.zeros(nx, dtype=bool)
        used[coo.col] = True
        col_comp = np.full(nx, -1)
        pc = np.flatnonzero(~is_hub & used)
        col_comp[pc] = [order[int(labels[nb + c])] for c in pc]
        priv_cols = [np.flatnonzero(col_comp == c) for c in range(C)]
        p = max((c.size for c in priv_cols), default=0)
        gidx = np.full((C, p), nx)  # nx: a padding slot, always 0
        for c, cols in enumerate(priv_cols):
            gidx[c, : cols.size] = cols
        self.C, self.h, self.p, self.hub, self.gidx = C, h, p, hub, gidx
        self.pad = gidx == nx
        local = np.zeros(nx, dtype=int)
        local[hub] = np.arange(h)
        for cols in priv_cols:
            local[cols] = h + np.arange(cols.size)
        self.layout_error = ""
        if p > max_private:
            self.layout_error = f"{p} unknowns in one component (> {max_private})"
            return
        bounds = np.linspace(0, C, max(1, min(parts, C)) + 1).astype(int)
        out: list[_Part] = []
        for n in np.unique(op.sizes):
            ks = np.flatnonzero(op.sizes == n)
            comp = block_comp[ks]
            reg = ks[comp >= 0]
            reg = reg[np.argsort(block_comp[reg], kind="stable")]
            counts = np.bincount(block_comp[reg], minlength=C)
            if reg.size and np.any(counts != counts[0]):
                self.layout_error = (
                    f"controllers with different numbers of {n} x {n} blocks"
                )
                return
            per = int(counts[0]) if reg.size else 0
            groups = [
                (reg[c0 * per : c1 * per], c0, c1 - c0)
                for c0, c1 in zip(bounds[:-1], bounds[1:], strict=True)
                if per and c1 > c0
            ]
            if np.any(comp < 0):
                groups.append((ks[comp < 0], 0, 0))
            for sel_blocks, c0, nc in groups:
                out.append(
                    self._part(op, coo, blk, local, int(n), sel_blocks, c0, nc, per)
                )
        self.parts = out
        self.nu = float(op.sizes.sum())
        nq = problem.var(problem.logdet).rows
        self.nq = nq
        # svec(Q) = TQ @ x_hub (the packed lower triangle of the logdet variable)
        self.TQ = np.diag(_svec_index(nq)[2])
        self.kronQ = _kron_index(nq)

    def _part(
        self,
        op: Any,
        coo: sp.coo_matrix,
        blk: Array,
        local: Array,
        n: int,
        ks: Array,
        comp0: int,
        ncomp: int,
        per: int,
    ) -> _Part:
        d = n * (n + 1) // 2
        pos = np.full(op.sizes.size, -1)
        pos[ks] = np.arange(ks.size)
        T = np.zeros((ks.size, d, self.h + self.p))
        sel = pos[blk] >= 0
        T[
            pos[blk[sel]],
            coo.row[sel] - op.starts[blk[sel]],
            local[coo.col[sel]],
        ] = coo.data[sel]
        rows = op.starts[ks][:, None] + np.arange(d)[None, :]
        kron = _kron_index(n)
        if not ncomp:
            return _Part(n, T[:, :, : self.h], rows, 0, 0, 0, kron)
        # compact: position j of every component uses the same private columns
        used = (np.abs(T[:, :, self.h :]).sum(axis=1) > 0).reshape(ncomp, per, -1)
        if not np.all(used == used[:1]):
            return _Part(n, T, rows, comp0, ncomp, per, kron)
        q = max(1, int(used[0].sum(axis=1).max()))
        pcols = np.full((per, q), self.p)
        for j in range(per):
            cj = np.flatnonzero(used[0, j])
            pcols[j, : cj.size] = cj
        Tpad = np.concatenate([T[:, :, self.h :], np.zeros(T.shape[:2] + (1,))], axis=2)
        sel = np.tile(pcols, (ncomp, 1))
        Tp = np.take_along_axis(Tpad, sel[:, None, :], axis=2)
        return _Part(
            n, T[:, :, : self.h].copy(), rows, comp0, ncomp, per, kron, Tp, pcols
        )

    def private(self, x: Array) -> Array:
        """(C, p) private unknowns of every component (0 in the padding)."""
        return np.append(x, 0.0)[self.gidx]

    def join(self, dh: Array, dp: Array) -> Array:
        x = np.zeros(self.op.unknowns + 1)
        x[self.hub] = dh
        x[self.gidx] = dp
        return x[:-1]


_POOL: ThreadPoolExecutor | None = None


_POOL_LOCK = threading.Lock()


def _pool() -> ThreadPoolExecutor:
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            _POOL = ThreadPoolExecutor(
                max_workers=max(1, os.cpu_count() or 1), thread_name_prefix="arrow-ipm"
            )
        return _POOL


def _forget_pool() -> None:
    # a forked child has none of the parent's threads: it starts its own pool
    global _POOL
    _POOL = None


os.register_at_fork(after_in_child=_forget_pool)


class ArrowBackend:
    """Primal-dual interior-point method on the arrow structure of the DA problem.

    Problems without the structure (a restricted variable, controllers with
    different block sets, a component above ``max_private`` unknowns) and
    problems it cannot finish go to ``fallback``; ``info["arrow"]`` says why.

    Parameters
    ----------
    tol : float
        Relative primal residual at the answer.
    tol_dual : float
        Relative dual residual at the answer.
    gap : float
        Duality gap sum <s_k, z_k> at the answer (with zero residuals it
        bounds log det Q* - log det Q).
    gap_stall : float
        When the iteration stalls (a Newton matrix not positive definite),
        its best point (primal residual <= tol, dual <= 100 tol_dual) counts
        if its gap is below this, as "optimal_inaccurate" (the cascade then
        checks every block and re-solves re-scaled).
    max_iter : int
    fallback : backend or None
        Where a problem goes that this method cannot answer
        (``get_backend("arrow")`` passes the direct Clarabel path at
        ``FALLBACK_TOL``); None: such a problem is answered "numerically_hard".
    max_private : int
    parts : int or None
        Threads (default: the number of cores).
    fraction : float
        Share of the step to the cone's boundary taken.
    """

    name = "arrow-ipm"

    def __init__(
        self,
        tol: float = 1e-7,
        tol_dual: float = 1e-5,
        gap: float = 1e-4,
        gap_stall: float = 1e-4,
        max_iter: int = 80,
        fallback: Any = None,
        max_private: int = 1500,
        parts: int | None = None,
        fraction: float = 0.99,
    ) -> None:
        self.fraction = fraction
        self.tol = tol
        self.tol_dual = tol_dual
        self.gap = gap
        self.gap_stall = gap_stall
        self.max_iter = max_iter
        self.max_private = max_private
        self.parts = parts or max(1, os.cpu_count() or 1)
        self.fallback = fallback
        for name, v in (("tol", tol), ("tol_dual", tol_dual), ("gap", gap)):
            if not v > 0:
                raise ValueError(f"ArrowBackend.{name} must be > 0, got {v}")
        if not 0 < fraction < 1:
            raise ValueError(f"ArrowBackend.fraction must be in (0, 1), got {fraction}")
        if max_iter < 1:
            raise ValueError(f"ArrowBackend.max_iter must be >= 1, got {max_iter}")

    def solve(self, problem: LMIProblem) -> LMISolution:
        t0 = time.perf_counter()
        if problem.subspace:
            return self._handoff(problem, "a restricted variable (subspace)", t0)
        if not problem.blocks or not problem.var(problem.logdet).symmetric:
            return self._handoff(problem, "no blocks or a non-symmetric Q", t0)
        try:
            st = _Structure(problem, self.parts, self.max_private)
        except (ValueError, IndexError, np.linalg.LinAlgError) as err:
            return self._handoff(problem, f"no arrow layout ({err})", t0)
        if st.layout_error:
            return self._handoff(problem, st.layout_error, t0)
        build_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        run = _Run(st, self)
        try:
            with (
                threadpool_limits(limits=1, user_api="blas"),
                np.errstate(all="ignore"),
            ):
                x = run.solve()
        except _Breakdown as err:
            return self._handoff(problem, str(err), t0, run.iterations)
        except np.linalg.LinAlgError as err:  # e.g. an SVD of diverged iterates
            return self._handoff(
                problem, f"numerical failure ({err}) at iteration {run.iterations}", t0
            )
        solve_s = time.perf_counter() - t1
        lmin = float(st.op.min_eigenvalues(x).min())
        # "optimal": converged, and every block at the point >= -POINT_TOL
        # (b - A x = s - r_p with s > 0, so a bound block can dip below 0);
        # a stalled run's best point is never more than "optimal_inaccurate"
        ok = run.stop == "converged" and lmin >= -POINT_TOL
        return LMISolution(
            values=st.op.unpack(x),
            status="optimal" if ok else "optimal_inaccurate",
            solver=self.name,
            native_status=(
                f"{run.stop}: gap {run.gap:.1e}, residuals {run.res_p:.1e} / "
                f"{run.res_d:.1e}"
            ),
            build_s=build_s,
            solve_s=solve_s,
            objective=run.logdet,
            iterations=run.iterations,
            info={
                "gap": run.gap,
                "min_eig": lmin,
                "components": st.C,
                "private": st.p,
                "unknowns": st.op.unknowns,
                "history": tuple(run.history),
            },
        )

    def _handoff(
        self, problem: LMIProblem, why: str, t0: float, iterations: int = 0
    ) -> LMISolution:
        if self.fallback is None:
            return LMISolution(
                values={
                    v.name: np.full((v.rows, v.cols), np.nan) for v in problem.variables
                },
                status="numerically_hard",
                solver=self.name,
                native_status=why,
                build_s=0.0,
                solve_s=time.perf_counter() - t0,
                iterations=iterations,
                info={"arrow": f"not answered: {why}"},
            )
        sol = self.fallback.solve(problem)
        info = {**sol.info, "arrow": f"handed to {self.fallback.name}: {why}"}
        return LMISolution(
            values=sol.values,
            status=sol.status,
            solver=f"{self.name} -> {sol.solver}",
            native_status=sol.native_status,
            build_s=sol.build_s,
            solve_s=time.perf_counter() - t0 - sol.build_s,
            objective=sol.objective,
            iterations=sol.iterations + iterations,
            info=info,
        )


class _Breakdown(RuntimeError):
    pass


class _Run:
    """One solve: Mehrotra predictor-corrector with Nesterov-Todd scaling.

    Minimise f(x) = -log det Q(x) s.t. s_k = b_k - A_k x >= 0, dual z_k >= 0:
    r_d = grad f + A^T z, r_p = s + A x - b, and s_k z_k = mu I linearised
    in the scaled space R^-1 s R^-T = R^T z R = Lambda. The Newton matrix
    hess f + sum A_k^T (G_k (x) G_k) A_k, G_k = R_k^-T R_k^-1, is an arrow
    matrix.
    """

    def __init__(self, st: _Structure, be: ArrowBackend) -> None:
        self.st = st
        self.be = be
        self.iterations = 0
        self.gap = np.inf
        self.res_p = np.inf
        self.res_d = np.inf
        self.logdet = np.nan
        self.stop = ""
        self.history: list[tuple[float, float, float, float]] = []
        self._best: tuple = (np.inf,)
        # work arrays reused every iteration (fresh large arrays cost page faults)
        w = st.h + st.p
        kshape = [(pt.T.shape[0], pt.T.shape[1], pt.T.shape[1]) for pt in st.parts]
        self._K = [(np.empty(k), np.empty(k)) for k in kshape]
        self._B = [np.empty(pt.T.shape) for pt in st.parts]
        self._Bp = [None if pt.Tp is None else np.empty(pt.Tp.shape) for pt in st.parts]
        # the Gram matrices of the parts that form them in one product (the
        # compact parts assemble theirs from per-block products)
        self._H = [
            np.empty((st.h, st.h))
            if not pt.ncomp
            else np.empty((pt.ncomp, w, w))
            if pt.Tp is None
            else None
            for pt in st.parts
        ]

    def _map(self, fn: Any, *lists: list) -> list:
        if len(self.st.parts) == 1:
            return [fn(*a) for a in zip(*lists, strict=True)]
        return list(_pool().map(fn, *lists))

    def _per_part(self, v: Array) -> list[Array]:
        return [v[pt.rows] for pt in self.st.parts]

    def _global(self, vals: list[Array]) -> Array:
        v = np.zeros(self.st.b.size)
        for pt, w in zip(self.st.parts, vals, strict=True):
            v[pt.rows] = w
        return v

    def _Q(self, x: Array) -> Array:
        st = self.st
        return _smat(st.TQ @ x[st.hub], st.nq)

    def _scale(self, i: int, S: Array, Z: Array) -> tuple:
        """NT scaling of part i, its Kronecker factor and Hessian contribution."""
        pt = self.st.parts[i]
        try:
            Ls = np.linalg.cholesky(S)
            Lz = np.linalg.cholesky(Z)
        except np.linalg.LinAlgError as err:
            raise _Breakdown("an iterate left the cone") from err
        _, lam, Vt = np.linalg.svd(_tr(Lz) @ Ls)
        R = (Ls @ _tr(Vt)) / np.sqrt(lam)[:, None, :]
        P = (np.sqrt(lam)[:, :, None] * Vt) @ np.linalg.inv(Ls)
        K = _symkron(P, pt.kron, self._K[i])
        B = np.matmul(K, pt.T, out=self._B[i])
        h = self.st.h
        if not pt.ncomp:
            Bh = B.reshape(-1, h)
            return R, P, lam, K, np.matmul(Bh.T, Bh, out=self._H[i])
        if pt.Tp is None:
            Br = B.reshape(pt.ncomp, pt.per * B.shape[1], B.shape[2])
            H = np.matmul(_tr(Br), Br, out=self._H[i])
            return R, P, lam, K, (H[:, :h, :h], H[:, :h, h:], H[:, h:, h:])
        # compact: Q's columns dense, each block's own private columns
        Bp = np.matmul(K, pt.Tp, out=self._Bp[i])
        d = B.shape[1]
        Bq = B.reshape(pt.ncomp, pt.per * d, h)
        Hqq = np.matmul(_tr(Bq), Bq)
        B4 = B.reshape(pt.ncomp, pt.per, d, h)
        P4 = Bp.reshape(pt.ncomp, pt.per, d, -1)
        X = np.matmul(_tr(B4), P4)
        Y = np.matmul(_tr(P4), P4)
        p = self.st.p
        Hqp = np.zeros((pt.ncomp, h, p + 1))
        Hpp = np.zeros((pt.ncomp, p + 1, p + 1))
        for j, cj in enumerate(pt.pcols):
            Hqp[:, :, cj] += X[:, j]
            Hpp[:, cj[:, None], cj[None, :]] += Y[:, j]
        return R, P, lam, K, (Hqq, Hqp[:, :, :p], Hpp[:, :p, :p])

    def solve(self) -> Array:
        try:
            return self._solve()
        except _Breakdown:
            if not np.isfinite(self._best[0]):
                raise
            self.gap, x, self.res_p, self.res_d, self.logdet = self._best
            self.stop = "stalled at its best point"
            return x

    def _solve(self) -> Array:
        st, be = self.st, self.be
        parts = st.parts
        x = np.zeros(st.op.unknowns)
        r, c = np.tril_indices(st.nq)
        x[st.hub] = (r == c).astype(float)
        # start: Q = I, gains 0, s_k = the blocks there shifted to >= I, z_k = I
        S, Z = [], []
        for pt, v in zip(parts, self._per_part(st.b - st.A @ x), strict=True):
            M = _smat(v, pt.n)
            lmin = np.linalg.eigvalsh(M)[:, 0]
            S.append(M + np.maximum(0.0, 1.0 - lmin)[:, None, None] * np.eye(pt.n))
            Z.append(np.broadcast_to(np.eye(pt.n), M.shape).copy())
        for it in range(be.max_iter):
            self.iterations = it
            sy = self._system(x, S, Z)
            if sy is None:
                self.stop = "converged"
                return x
            lam2 = [
                sc[2][:, :, None] * np.eye(pt.n)[None] * sc[2][:, None, :]
                for sc, pt in zip(sy.scal, parts, strict=True)
            ]
            # predictor (affine direction), then Mehrotra's corrector
            dx, ds_t, dz_t = self._direction(sy, [-L2 for L2 in lam2])
            a_aff = min(1.0, self._step(sy, dx, ds_t, dz_t))
            mu_aff = 0.0
            for sc, pt, dS, dZ in zip(sy.scal, parts, ds_t, dz_t, strict=True):
                L = sc[2][:, :, None] * np.eye(pt.n)[None]
                mu_aff += float(np.sum((L + a_aff * dS) * (L + a_aff * dZ)))
            sigma = min(1.0, max(0.0, mu_aff / st.nu / sy.mu)) ** 3
            rhs = [
                sigma * sy.mu * np.eye(pt.n)[None] - L2 - _sym(dS @ dZ)
                for L2, dS, dZ, pt in zip(lam2, ds_t, dz_t, parts, strict=True)
            ]
            dx, ds_t, dz_t = self._direction(sy, rhs)
            a = min(1.0, be.fraction * self._step(sy, dx, ds_t, dz_t))
            x = x + a * dx
            S = [
                _sym(Sk + a * (sc[0] @ dS @ _tr(sc[0])))
                for Sk, sc, dS in zip(S, sy.scal, ds_t, strict=True)
            ]
            Z = [
                _sym(Zk + a * (_tr(sc[1]) @ dZ @ sc[1]))
                for Zk, sc, dZ in zip(Z, sy.scal, dz_t, strict=True)
            ]
        raise _Breakdown(
            f"{be.max_iter} iterations (gap {self.gap:.1e}, residuals "
            f"{self.res_p:.1e} / {self.res_d:.1e})"
        )

    def _system(self, x: Array, S: list[Array], Z: list[Array]) -> _System | None:
        """Residuals, scaling and the factored arrow matrix at (x, S, Z).

        None when (x, S, Z) meets the stopping rule.
        """
        st, be = self.st, self.be
        try:
            LQ = np.linalg.cholesky(self._Q(x))
        except np.linalg.LinAlgError as err:
            raise _Breakdown("Q left the cone") from err
        PQ = np.linalg.inv(LQ)
        gf = np.zeros(st.op.unknowns)
        gf[st.hub] = -st.TQ.T @ _sv(PQ.T @ PQ)
        rp = [
            _sv(Sk) + a - bk
            for Sk, a, bk in zip(
                S, self._per_part(st.A @ x), self._per_part(st.b), strict=True
            )
        ]
        rd = gf + st.AT @ self._global([_sv(Zk) for Zk in Z])
        scal = self._map(self._scale, list(range(len(st.parts))), S, Z)
        mu = sum(float(np.sum(sc[2] * sc[2])) for sc in scal) / st.nu
        self.gap = mu * st.nu
        self.res_p = max(float(np.abs(v).max()) for v in rp) / (
            1.0 + float(np.abs(st.b).max())
        )
        # relative to the larger of the two terms, never below 1: with a large Q
        # both are small, and r_d = grad f + A^T z would pass with any z
        aTz = rd - gf
        self.res_d = float(np.abs(rd).max()) / max(
            1.0, float(np.abs(gf).max()), float(np.abs(aTz).max())
        )
        self.logdet = float(2.0 * np.log(np.diag(LQ)).sum())
        self.history.append((self.gap, self.res_p, self.res_d, self.logdet))
        if not np.isfinite([self.gap, self.res_p, self.res_d, self.logdet]).all() or (
            self.gap > _DIVERGED or self.res_d > _DIVERGED
        ):
            raise _Breakdown(f"the iterates diverged at iteration {self.iterations}")
        if self.res_p <= be.tol and self.res_d <= be.tol_dual and self.gap <= be.gap:
            return None
        if len(self.history) > _STALL:
            # no tenfold drop of the gap or of a residual in _STALL iterations:
            # an infeasible or numerically hard problem (the direct path decides)
            then = self.history[-1 - _STALL]
            if all(
                now > then_k / 10
                for now, then_k in zip(self.history[-1][:3], then[:3], strict=True)
            ):
                raise _Breakdown(
                    f"no progress in {_STALL} iterations (gap {self.gap:.1e}, "
                    f"residuals {self.res_p:.1e} / {self.res_d:.1e})"
                )
        if (
            self.res_p <= be.tol
            and self.res_d <= 100 * be.tol_dual
            and self.gap <= be.gap_stall
            and self.gap < self._best[0]
        ):
            self._best = (self.gap, x, self.res_p, self.res_d, self.logdet)
        # the arrow matrix: Q's block, the coupling and each component's block
        h, p = st.h, st.p
        BQ = _symkron(PQ[None], st.kronQ)[0] @ st.TQ
        Hhh = BQ.T @ BQ
        Hhp = np.zeros((st.C, h, p))
        Hpp = np.zeros((st.C, p, p))
        for pt, sc in zip(st.parts, scal, strict=True):
            if not pt.ncomp:
                Hhh += sc[4]
                continue
            c = slice(pt.comp0, pt.comp0 + pt.ncomp)
            Hhh += sc[4][0].sum(axis=0)
            Hhp[c] += sc[4][1]
            Hpp[c] += sc[4][2]
        Hpp[st.pad] = 0.0
        ci, pi = np.nonzero(st.pad)
        Hpp[ci, pi, pi] = 1.0
        # triangular solves, no explicit inverses (a controller's block reaches
        # condition numbers of 1e16 near the end)
        Lp = _cholesky(Hpp)
        X = _trsolve(Lp, _tr(Hhp))
        Lsch = _cholesky(_sym(Hhh - np.einsum("cpi,cpj->ij", X, X)))
        return _System(scal, rp, rd, mu, PQ, Lp, X, Lsch)

    def _direction(
        self, sy: _System, rhs: list[Array]
    ) -> tuple[Array, list[Array], list[Array]]:
        """Newton direction for the scaled complementarity right-hand sides."""
        st = self.st
        Wu = self._map(_scaled_rhs, sy.scal, rhs, sy.rp)
        bx = -sy.rd - st.AT @ self._global([u for _, u in Wu])
        bh, bp = bx[st.hub], st.private(bx)
        v = _trsolve(sy.Lp, bp[:, :, None])[:, :, 0]
        rh = bh - np.einsum("cpi,cp->i", sy.X, v)
        dh = solve_triangular(
            sy.Lsch, solve_triangular(sy.Lsch, rh, lower=True), lower=True, trans=1
        )
        dp = _trsolve(sy.Lp, (v - np.einsum("cpi,i->cp", sy.X, dh))[:, :, None], 1)
        dx = st.join(dh, dp[:, :, 0])
        out = self._map(
            _scaled_steps, sy.scal, self._per_part(st.A @ dx), Wu, sy.rp, st.parts
        )
        return dx, [o[0] for o in out], [o[1] for o in out]

    def _step(self, sy: _System, dx: Array, ds_t: list, dz_t: list) -> float:
        """Largest step keeping every s_k, z_k and Q positive definite."""
        steps = self._map(_part_step, sy.scal, ds_t, dz_t)
        lq = np.linalg.eigvalsh(_sym(sy.PQ @ self._Q(dx) @ sy.PQ.T))[0]
        return min(min(steps), np.inf if lq >= 0 else -1.0 / lq)


class _System(NamedTuple):
    scal: list  # per part (R, P, lambda, K, Hessian contribution)
    rp: list[Array]
    rd: Array
    mu: float
    PQ: Array
    Lp: Array  # (C, p, p) Cholesky factors of the controllers' blocks
    X: Array  # (C, p, h) Lp^-1 H_ph
    Lsch: Array  # (h, h) Cholesky factor of Q's Schur complement


def _scaled_rhs(sc: tuple, rk: Array, rpk: Array) -> tuple[Array, Array]:
    """w = r_p + svec(R (Lambda <> rhs) R^T) and A-side vector K^T K w of a part."""
    R, _, lam, K, _ = sc
    E = R @ (2.0 * rk / (lam[:, :, None] + lam[:, None, :])) @ _tr(R)
    wk = rpk + _sv(E)
    return wk, np.matmul(_tr(K), np.matmul(K, wk[:, :, None]))[:, :, 0]


def _scaled_steps(
    sc: tuple, adx: Array, wu: tuple, rpk: Array, pt: _Part
) -> tuple[Array, Array]:
    """The scaled steps of a part: ds~ = -P (r_p + A dx) P^T, dz~ = P (A dx + w) P^T."""
    K = sc[3]
    ds = -_smat(np.matmul(K, (rpk + adx)[:, :, None])[:, :, 0], pt.n)
    dz = _smat(np.matmul(K, (adx + wu[0])[:, :, None])[:, :, 0], pt.n)
    return ds, dz


def _part_step(sc: tuple, dS: Array, dZ: Array) -> float:
    return min(_step_to_boundary(sc[2], dS), _step_to_boundary(sc[2], dZ))
