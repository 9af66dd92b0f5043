"""Constraint generation for large LMI problems (docs/decisions.md §4.7).

The DA problem (2.42) of a T-S model with r vertices has r 3^m Lyapunov blocks
(Thm 3.2.3) but only a few of them bind at the optimum. ``WorkingSetBackend``
solves the problem on a working set of blocks, checks every other block at
the answer with numpy, adds the violated ones and repeats; it stops only when
every block of the full problem holds.

The variables split into the log-det variable Q, shared by every block, and
groups of other variables (the gains F_j, H_j, J_j of controller j) linked
only through Q. A block outside the working set may hold only for gains
other than the sub-problem's, so a group that fails at the sub-problem's
answer is first *completed*: with Q fixed, the group's gains are re-chosen to
maximise the smallest eigenvalue over all its blocks (a small SDP). A group
that cannot be completed puts its most violated blocks into the working set.

Soundness. The sub-problem is a relaxation: its log det Q is an upper bound.
When every group is completed, the point (Q, completed gains) satisfies every
block (checked with numpy), so it is optimal for the full problem. An
infeasible sub-problem proves the full problem infeasible (the inner
backend's certificate is passed on). Clarabel has no warm start, so each
round is a cold solve.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import clarabel
import numpy as np
import scipy.sparse as sp

from tsstudio.arrays import Array
from tsstudio.lmi.problem import (
    BlockOperator,
    LMIBlock,
    LMIProblem,
    LMISolution,
    Term,
    block_operator,
)

__all__ = ["WorkingSetBackend", "block_groups"]


def block_groups(problem: LMIProblem) -> Array:
    """Group of every block: blocks sharing a variable other than the log-det one.

    Returns
    -------
    (blocks,) int
        Group id per block, -1 for blocks in the log-det variable alone.
    """
    parent: dict[str, str] = {}

    def find(a: str) -> str:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    names = []
    for blk in problem.blocks:
        vs = sorted({t.var for t in blk.terms} - {problem.logdet})
        for v in vs:
            parent.setdefault(v, v)
        for v in vs[1:]:
            ra, rb = find(vs[0]), find(v)
            if ra != rb:
                parent[rb] = ra
        names.append(vs[0] if vs else None)
    roots: dict[str, int] = {}
    out = np.full(len(problem.blocks), -1, dtype=int)
    for k, v in enumerate(names):
        if v is not None:
            out[k] = roots.setdefault(find(v), len(roots))
    return out


@dataclass(frozen=True, slots=True)
class _Group:
    blocks: Array
    cols: Array
    rows: Array
    transport: tuple[tuple[Array, int, int], ...]  # (cols, rows, n) of V = K Q
    signature: tuple  # shapes of the group's variables, in order


class WorkingSetBackend:
    """Constraint generation around an inner backend (direct Clarabel by default).

    Parameters
    ----------
    inner : backend with ``solve(LMIProblem) -> LMISolution``
        Solves the working-set sub-problems (``get_backend("working-set")``
        gives the direct Clarabel path).
    add_groups : int
        Groups that cannot be completed, taken whole into the working set in
        the first round (most violated first); the quota doubles every round.
        Taking single blocks of a group leaves its other gains unbounded in
        the sub-problem (numerically hard) and needs many more rounds
        (measured, docs/decisions.md §4.7).
    max_rounds : int
        After this many rounds the full problem is handed to ``inner``.
    tol : float
        A block holds when its smallest eigenvalue is >= -tol (the DA blocks
        carry their own strictness margin, ``DAData.strict``).
    rescale : bool
        Solve each round in the coordinates of sqrtm of the previous Q.
    gap_tol : float
        When a sub-problem is numerically hard but every block holds at its
        last iterate, that point is accepted (``optimal_inaccurate``) if its
        log det Q is within ``gap_tol`` of the last solved relaxation (an
        upper bound on the optimum); 5e-4 is 0.05 % in det Q.
    """

    name = "working-set"

    def __init__(
        self,
        inner: Any,
        add_groups: int = 4,
        max_rounds: int = 60,
        tol: float = 1e-7,
        rescale: bool = True,
        gap_tol: float = 5e-4,
    ) -> None:
        if add_groups < 1:
            raise ValueError(f"add_groups = {add_groups}: must be >= 1")
        if not tol > 0:
            raise ValueError(f"tol = {tol}: must be > 0")
        self.inner = inner
        self.add_groups = add_groups
        self.max_rounds = max_rounds
        self.tol = tol
        self.rescale = rescale
        self.gap_tol = gap_tol

    # -- pieces ---------------------------------------------------------------

    @staticmethod
    def _groups(problem: LMIProblem, op: BlockOperator) -> tuple[Array, list[_Group]]:
        gid = block_groups(problem)
        nq = problem.var(problem.logdet).rows
        out = []
        for g in range(int(gid.max()) + 1 if gid.size else 0):
            blocks = np.flatnonzero(gid == g)
            names = sorted(
                {t.var for k in blocks for t in problem.blocks[k].terms}
                - {problem.logdet},
                key=[v.name for v in problem.variables].index,
            )
            cols = np.concatenate([op.columns(v) for v in names])
            transport = tuple(
                (op.columns(v), problem.var(v).rows, nq)
                for v in names
                if not problem.var(v).symmetric and problem.var(v).cols == nq
            )
            sig = tuple(
                (problem.var(v).rows, problem.var(v).cols, problem.var(v).symmetric)
                for v in names
            )
            out.append(_Group(blocks, cols, op.rows(blocks), transport, sig))
        return gid, out

    @staticmethod
    def _subproblem(problem: LMIProblem, work: Array, S: Array | None) -> LMIProblem:
        """The working-set blocks; with ``S``, in the coordinates Q = S Q' S^T.

        Gains V with as many columns as Q become V = V' S^T (same K = V Q^-1),
        like the sqrtm re-scaling of solve_da (docs/decisions.md §4.1): the
        sub-problem is then well conditioned near the previous round's answer.
        """
        blocks = tuple(problem.blocks[k] for k in np.sort(work))
        used = {t.var for b in blocks for t in b.terms} | {problem.logdet}
        variables = tuple(v for v in problem.variables if v.name in used)
        if S is not None:
            nq = S.shape[0]
            moved = {
                v.name
                for v in variables
                if v.name != problem.logdet and not v.symmetric and v.cols == nq
            }
            blocks = tuple(
                LMIBlock(
                    b.family,
                    b.label,
                    b.const,
                    tuple(
                        Term(t.var, t.left @ S, S.T @ t.right)
                        if t.var == problem.logdet
                        else Term(t.var, t.left, S.T @ t.right)
                        if t.var in moved
                        else t
                        for t in b.terms
                    ),
                )
                for b in blocks
            )
        return LMIProblem(variables, blocks, problem.logdet)

    @staticmethod
    def _unscale(
        problem: LMIProblem, values: dict[str, Array], S: Array | None
    ) -> dict[str, Array]:
        if S is None:
            return values
        nq = S.shape[0]
        out = {}
        for k, V in values.items():
            v = problem.var(k)
            if k == problem.logdet:
                out[k] = S @ V @ S.T
            elif not v.symmetric and v.cols == nq:
                out[k] = V @ S.T
            else:
                out[k] = V
        return out

    def _complete(
        self, op: BlockOperator, grp: _Group, x: Array, qcols: Array
    ) -> tuple[bool, Array | None, float]:
        """Max-margin gains of one group with Q fixed: (solved, gains, margin)."""
        A = op.A[grp.rows]
        b = op.b[grp.rows] - A[:, qcols] @ x[qcols]
        Ag = A[:, grp.cols].tocoo()
        # column of the margin t: s = b - A y - t svec(I)
        d_rows = []
        for k in grp.blocks:
            s = int(op.sizes[k])
            r, c = np.tril_indices(s)
            d_rows.append(np.flatnonzero(r == c))
        pos = np.concatenate(
            [[0], np.cumsum(op.sizes[grp.blocks] * (op.sizes[grp.blocks] + 1) // 2)]
        )
        diag = np.concatenate([p + dr for p, dr in zip(pos[:-1], d_rows, strict=True)])
        ny = grp.cols.size
        nrow = grp.rows.size
        Afull = sp.csc_matrix(
            (
                np.concatenate([Ag.data, np.ones(diag.size), [1.0]]),
                (
                    np.concatenate([Ag.row, diag, [nrow]]),
                    np.concatenate([Ag.col, np.full(diag.size, ny), [ny]]),
                ),
            ),
            shape=(nrow + 1, ny + 1),
        )
        bfull = np.concatenate([b, [1.0]])  # t <= 1 (scaled data are O(1))
        q = np.zeros(ny + 1)
        q[-1] = -1.0
        cones = [clarabel.PSDTriangleConeT(int(op.sizes[k])) for k in grp.blocks]
        cones.append(clarabel.NonnegativeConeT(1))
        st = clarabel.DefaultSettings()
        st.verbose = False
        st.max_iter = 200
        sol = clarabel.DefaultSolver(
            sp.csc_matrix((ny + 1, ny + 1)), q, Afull, bfull, cones, st
        ).solve()
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return False, None, -np.inf
        y = np.asarray(sol.x)
        return True, y[:ny], float(y[-1])

    @staticmethod
    def _share(
        op: BlockOperator,
        groups: list[_Group],
        g: int,
        x: Array,
        pending: set[int],
        thr: float,
        basis: dict[int, Array],
        Qn: Array,
    ) -> int:
        """Try group g's completed gains on every pending group of the same shape.

        A completion maximises the margin, so its gains often hold for similar
        groups too (neighbouring vertices of a gridded family); checked exactly.
        """
        same = [h for h in pending if groups[h].signature == groups[g].signature]
        if not same:
            return 0
        xt = x.copy()
        for h in same:
            xt[groups[h].cols] = x[groups[g].cols]
        blocks = np.concatenate([groups[h].blocks for h in same])
        eig = op.min_eigenvalues(xt, blocks)
        ends = np.cumsum([groups[h].blocks.size for h in same])
        taken = 0
        for h, e in zip(same, np.split(eig, ends[:-1]), strict=True):
            if e.min() >= -thr:
                x[groups[h].cols] = xt[groups[h].cols]
                basis[h] = Qn
                pending.discard(h)
                taken += 1
        return taken

    # -- the loop -------------------------------------------------------------

    def solve(self, problem: LMIProblem) -> LMISolution:
        if problem.subspace:
            raise ValueError(
                "WorkingSetBackend: LMIProblem.subspace (a symmetry reduction, "
                f"restricted {', '.join(sorted(problem.subspace))}) is not supported; "
                "the reduced problem is small: use the direct path"
            )
        t0 = time.perf_counter()
        op = block_operator(problem)
        gid, groups = self._groups(problem, op)
        qcols = op.columns(problem.logdet)
        core = np.flatnonzero(gid < 0)
        work = set(core.tolist())
        x = np.zeros(op.unknowns)
        basis: dict[int, Array] = {}  # Q at which a group's gains were chosen
        solve_s = 0.0
        completions = transported = shared = 0
        inner_iters = 0
        history: list[int] = []
        sol: LMISolution | None = None
        S: Array | None = None
        upper = np.inf
        for rnd in range(1, self.max_rounds + 1):
            w = np.array(sorted(work), dtype=int)
            sub = self._subproblem(problem, w, S)
            sol = self.inner.solve(sub)
            sol = replace(sol, values=self._unscale(problem, sol.values, S))
            solve_s += sol.solve_s
            inner_iters += sol.iterations
            history.append(len(w))
            if sol.status == "unbounded":
                rest = [
                    g
                    for g in range(len(groups))
                    if not work >= set(groups[g].blocks.tolist())
                ]
                if not rest:
                    return self._finish(
                        problem,
                        op,
                        sol,
                        sol.values,
                        t0,
                        solve_s,
                        rnd,
                        w,
                        history,
                        completions,
                        (transported, shared),
                        inner_iters,
                        sol.status,
                    )
                # a relaxation says nothing when unbounded: take groups spread out
                pick = np.unique(np.linspace(0, len(rest) - 1, self.add_groups).round())
                for k in pick.astype(int):
                    work.update(groups[rest[k]].blocks.tolist())
                continue
            if sol.status == "infeasible":
                # an infeasible subset proves the full problem infeasible; the
                # inner solution (and its certificate) is passed on as it is
                return self._finish(
                    problem,
                    op,
                    sol,
                    sol.values,
                    t0,
                    solve_s,
                    rnd,
                    w,
                    history,
                    completions,
                    (transported, shared),
                    inner_iters,
                    sol.status,
                )
            hard = not sol.ok
            if hard and not all(np.all(np.isfinite(v)) for v in sol.values.values()):
                break  # no usable point: the full problem below
            # a numerically hard sub-problem's last iterate only guides the next
            # round; it never certifies optimality (see ``if not adds`` below)
            inaccurate = sol.status != "optimal"
            in_sub = {v.name for v in sub.variables}
            xs = op.pack({k: v for k, v in sol.values.items() if k in in_sub})
            mask = np.zeros(op.unknowns, dtype=bool)
            for name in in_sub:
                mask[op.columns(name)] = True
            x = np.where(mask, xs, x)
            Qn = sol.values[problem.logdet]
            Qn = 0.5 * (Qn + Qn.T)
            lam, U = np.linalg.eigh(Qn)
            if self.rescale and lam[0] > 1e-8 * lam[-1] and len(w) > len(core):
                S = (U * np.sqrt(lam / lam.max())) @ U.T  # sqrtm(Q) / ||.||^1/2
            eig = op.min_eigenvalues(x)
            # round-off of the sub-problem itself sets the acceptance threshold
            thr = max(self.tol, 10.0 * max(0.0, -float(eig[w].min(initial=0.0))))
            gmin = np.full(len(groups), np.inf)
            if groups:
                np.minimum.at(gmin, gid[gid >= 0], eig[gid >= 0])
            for g, grp in enumerate(groups):
                if mask[grp.cols].any():  # gains chosen by this sub-problem
                    basis[g] = Qn
            failing = [int(g) for g in np.argsort(gmin) if gmin[g] < -thr]
            # 1) cheap: same feedback K = V Q^-1 as where the gains were chosen
            still = []
            for g in failing:
                grp = groups[g]
                Qb = basis.get(g)
                if Qb is not None and grp.transport and not np.allclose(Qb, Qn):
                    M = np.linalg.solve(Qb, Qn)
                    xt = x.copy()
                    for cols, rows, n in grp.transport:
                        xt[cols] = (x[cols].reshape(rows, n) @ M).ravel()
                    if op.min_eigenvalues(xt, grp.blocks).min() >= -thr:
                        x[grp.cols] = xt[grp.cols]
                        basis[g] = Qn
                        transported += 1
                        continue
                still.append(g)
            # 2) complete the groups (Q fixed), most violated first
            adds: list[int] = []
            stuck = 0
            pending = set(still)
            # the quota doubles every round: few rounds when many groups bind
            quota = self.add_groups * 2 ** min(rnd - 1, 30)
            for g in still:
                if g not in pending:
                    continue  # took the gains of a completed group
                pending.discard(g)
                grp = groups[g]
                t1 = time.perf_counter()
                ok, y, margin = self._complete(op, grp, x, qcols)
                solve_s += time.perf_counter() - t1
                completions += 1
                if ok and margin >= -thr:
                    xt = x.copy()
                    xt[grp.cols] = y
                    if op.min_eigenvalues(xt, grp.blocks).min() >= -thr:
                        x = xt
                        basis[g] = Qn
                        shared += self._share(op, groups, g, x, pending, thr, basis, Qn)
                        continue
                new = [int(k) for k in grp.blocks if int(k) not in work]
                if not new:  # whole group in already: round-off of the sub-problem
                    continue
                adds += new  # the whole group
                stuck += 1
                if stuck >= quota:
                    break
            lower = float(np.linalg.slogdet(Qn)[1])
            if not hard:
                upper = min(upper, lower)  # a relaxation bounds the optimum above
            if not adds and hard:
                # every block holds at the hard round's point (a lower bound);
                # accepted when within gap_tol of the last solved relaxation
                if upper - lower <= self.gap_tol:
                    return self._finish(
                        problem,
                        op,
                        sol,
                        op.unpack(x),
                        t0,
                        solve_s,
                        rnd,
                        w,
                        history,
                        completions,
                        (transported, shared),
                        inner_iters,
                        "optimal_inaccurate",
                        note=f"log det gap {upper - lower:.2e}",
                    )
                break  # no optimality bound: the full problem below
            if not adds:
                return self._finish(
                    problem,
                    op,
                    sol,
                    op.unpack(x),
                    t0,
                    solve_s,
                    rnd,
                    w,
                    history,
                    completions,
                    (transported, shared),
                    inner_iters,
                    "optimal_inaccurate" if inaccurate else "optimal",
                )
            work.update(adds)
        # no convergence or a hard sub-problem: the full problem, as inner solves it
        full = self.inner.solve(problem)
        return self._finish(
            problem,
            op,
            full,
            full.values,
            t0,
            solve_s + full.solve_s,
            len(history),
            np.arange(len(problem.blocks)),
            history,
            completions,
            (transported, shared),
            inner_iters + full.iterations,
            full.status,
            note=f"working set stopped ({sol.status if sol else 'none'} after "
            f"{len(history)} rounds); full problem solved",
        )

    def _finish(
        self,
        problem: LMIProblem,
        op: BlockOperator,
        sol: LMISolution,
        values: dict[str, Array],
        t0: float,
        solve_s: float,
        rounds: int,
        work: Array,
        history: list[int],
        completions: int,
        reused: tuple[int, int],
        iterations: int,
        status: str,
        note: str = "",
    ) -> LMISolution:
        full_values = {**op.unpack(op.pack(values)), **values}
        margin = (
            float(op.min_eigenvalues(op.pack(full_values)).min())
            if status in ("optimal", "optimal_inaccurate")
            else float("nan")
        )
        info = {
            **sol.info,  # the inner solve's (an infeasibility certificate, if any)
            "rounds": rounds,
            "working_set": int(len(work)),
            "full_set": len(problem.blocks),
            "working_set_history": history,
            "completions": completions,
            "transported": reused[0],
            "shared": reused[1],
            "full_min_eigenvalue": margin,
        }
        if note:
            info["note"] = note
        if status in ("optimal", "optimal_inaccurate") and margin < -max(
            self.tol, 1e-6
        ):
            status = "numerically_hard"
            info["note"] = f"full set not certified: smallest eigenvalue {margin:.3g}"
        total = time.perf_counter() - t0
        return LMISolution(
            values=full_values,
            status=status,
            solver=f"{self.name}({sol.solver})",
            native_status=sol.native_status,
            build_s=max(total - solve_s, 0.0),
            solve_s=solve_s,
            objective=float(np.linalg.slogdet(full_values[problem.logdet])[1])
            if status.startswith("optimal")
            else float("nan"),
            iterations=iterations,
            info=info,
        )
