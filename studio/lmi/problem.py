"""Backend-independent LMI problems (2.42): max log det Q s.t. affine blocks >= 0.

Every block is ``const + sum_t (L_t V_t R_t + (L_t V_t R_t)^T) >= 0`` with
matrix variables V_t and constant matrices L_t, R_t. L carries the data (it
becomes a cvxpy Parameter); R is a fixed selector, so the cvxpy form is DPP
and a structure compiles once and re-solves for new data.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from tsstudio.arrays import Array

__all__ = [
    "POINT_TOL",
    "BlockOperator",
    "LMIBlock",
    "LMIProblem",
    "LMISolution",
    "MatrixVar",
    "Term",
    "block_operator",
    "pack",
    "unpack",
]


POINT_TOL = 1e-7
"""Smallest block eigenvalue of an accepted point (scaled form, data O(1)): the
cascade keeps an optimal_inaccurate point above it (``synthesis.solve.accepted``)
and the arrow method calls only such a point "optimal"; the verification grades
every point independently afterwards."""


@dataclass(frozen=True, slots=True)
class MatrixVar:
    """A matrix decision variable; symmetric ones are stored by their lower triangle."""

    name: str
    rows: int
    cols: int
    symmetric: bool = False

    def __post_init__(self) -> None:
        if self.symmetric and self.rows != self.cols:
            raise ValueError(f"symmetric variable {self.name} must be square")

    @property
    def size(self) -> int:
        """Number of scalar unknowns."""
        return (
            self.rows * (self.rows + 1) // 2
            if self.symmetric
            else self.rows * self.cols
        )


@dataclass(frozen=True, slots=True)
class Term:
    """Contributes ``L V R + (L V R)^T`` to its block; L (s, p), R (q, s)."""

    var: str
    left: Array
    right: Array


@dataclass(frozen=True, slots=True)
class LMIBlock:
    """One LMI ``const + sum of terms >= 0`` with its thesis family and label."""

    family: str
    label: str
    const: Array
    terms: tuple[Term, ...]

    @property
    def size(self) -> int:
        return self.const.shape[0]


@dataclass(frozen=True, slots=True)
class LMIProblem:
    """Maximise log det of ``logdet`` subject to every block >= 0.

    ``subspace`` maps a symmetric variable's name to a basis U (size x k) of its
    packed coordinates (``pack``): the variable is restricted to ``unpack(U y)``
    with k unknowns y (the G-invariant Q of a symmetric family,
    ``tsstudio.lmi.symmetry``). Empty: every variable is free. Values (given
    to ``evaluate``, returned by a backend) are always the full matrices.
    """

    variables: tuple[MatrixVar, ...]
    blocks: tuple[LMIBlock, ...]
    logdet: str
    subspace: dict[str, Array] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = {v.name: v for v in self.variables}
        for name, U in self.subspace.items():
            v = names.get(name)
            if v is None:
                raise ValueError(f"LMIProblem.subspace[{name!r}]: no such variable")
            if not v.symmetric:
                raise ValueError(
                    f"LMIProblem.subspace[{name!r}]: not a symmetric variable"
                )
            if np.ndim(U) != 2 or np.shape(U)[0] != v.size:
                raise ValueError(
                    f"LMIProblem.subspace[{name!r}]: basis of shape {np.shape(U)}, "
                    f"need ({v.size}, k)"
                )

    def var(self, name: str) -> MatrixVar:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)

    def evaluate(self, values: dict[str, Array]) -> list[Array]:
        """Block matrices at given variable values (for independent checks)."""
        out = []
        for b in self.blocks:
            M = np.array(b.const, dtype=float, copy=True)
            for t in b.terms:
                X = t.left @ values[t.var] @ t.right
                M += X + X.T
            out.append(M)
        return out

    def min_eigenvalues(self, values: dict[str, Array]) -> Array:
        """Smallest eigenvalue of each block at ``values`` (>= 0 means satisfied)."""
        return np.array([np.linalg.eigvalsh(M)[0] for M in self.evaluate(values)])

    def batched_min_eigenvalues(self, values: dict[str, Array]) -> Array:
        """``min_eigenvalues`` vectorised: one sparse product, batched eigvalsh."""
        op = block_operator(self)
        return op.min_eigenvalues(op.pack(values))

    def structure_key(self) -> tuple:
        """What a compiled cvxpy problem depends on, apart from the L data."""
        key = (
            tuple((v.name, v.rows, v.cols, v.symmetric) for v in self.variables),
            self.logdet,
            tuple(
                (
                    b.const.shape,
                    b.const.tobytes(),
                    tuple((t.var, t.left.shape, t.right.tobytes()) for t in b.terms),
                )
                for b in self.blocks
            ),
        )
        if not self.subspace:
            return key
        sub = tuple(
            (k, np.shape(U), np.asarray(U, dtype=float).tobytes())
            for k, U in sorted(self.subspace.items())
        )
        return (*key, sub)


@dataclass(frozen=True, slots=True)
class LMISolution:
    """A solver's answer. ``status`` is one of optimal, optimal_inaccurate,
    infeasible, unbounded, numerically_hard."""

    values: dict[str, Array]
    status: str
    solver: str
    native_status: str
    build_s: float
    solve_s: float
    objective: float = float("nan")
    iterations: int = 0
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status in ("optimal", "optimal_inaccurate")


_SQRT2 = np.sqrt(2.0)


def _svec_index(s: int) -> tuple[Array, Array, Array]:
    """Lower triangle, row-major (Clarabel's svec order), with the sqrt 2 scale."""
    r, c = np.tril_indices(s)
    return r, c, np.where(r == c, 1.0, _SQRT2)


def _term_coefficients(var: MatrixVar, L: Array, R: Array) -> Array:
    """C_k = L E_k R + (L E_k R)^T for every scalar k of ``var``: (K, s, s)."""
    if var.symmetric:
        a, b = np.tril_indices(var.rows)
        M = np.einsum("sk,kt->kst", L[:, a], R[b, :])
        off = a != b
        if np.any(off):
            M[off] += np.einsum("sk,kt->kst", L[:, b[off]], R[a[off], :])
    else:
        a, b = np.divmod(np.arange(var.rows * var.cols), var.cols)
        M = np.einsum("sk,kt->kst", L[:, a], R[b, :])
    return M + M.transpose(0, 2, 1)


def pack(var: MatrixVar, M: Array) -> Array:
    """Scalar unknowns of ``var`` (lower triangle if symmetric, else row-major)."""
    M = np.asarray(M, dtype=float)
    if var.symmetric:
        return M[np.tril_indices(var.rows)]
    return M.reshape(-1)


def unpack(var: MatrixVar, x: Array) -> Array:
    """Inverse of ``pack``."""
    if var.symmetric:
        M = np.zeros((var.rows, var.rows))
        a, b = np.tril_indices(var.rows)
        M[a, b] = x
        M[b, a] = x
        return M
    return np.asarray(x, dtype=float).reshape(var.rows, var.cols).copy()


@dataclass(frozen=True, slots=True)
class BlockOperator:
    """Every block of a problem as one affine map: svec(block_k) = (b - A x)[rows_k].

    Same sign and svec conventions as Clarabel's ``s = b - A x`` (lower
    triangle row-major, off-diagonals times sqrt 2), so a sub-matrix of ``A``
    is conic data as it stands.

    Attributes
    ----------
    A : sparse CSR, (sum of svec sizes, number of scalar unknowns)
    b : svec of every block's constant
    starts : (blocks + 1,) first row of every block
    sizes : (blocks,) block sizes
    offsets : first column of every variable
    """

    problem: LMIProblem
    A: sp.csr_matrix
    b: Array
    starts: Array
    sizes: Array
    offsets: dict[str, int]

    @property
    def unknowns(self) -> int:
        return self.A.shape[1]

    def columns(self, name: str) -> Array:
        """Columns of a variable."""
        o = self.offsets[name]
        return np.arange(o, o + self.problem.var(name).size)

    def rows(self, blocks: Array) -> Array:
        """Rows of some blocks, concatenated in the order given."""
        blocks = np.asarray(blocks, dtype=int)
        if blocks.size == 0:
            return np.zeros(0, dtype=int)
        return np.concatenate(
            [np.arange(self.starts[k], self.starts[k + 1]) for k in blocks]
        )

    def pack(self, values: dict[str, Array]) -> Array:
        x = np.zeros(self.unknowns)
        for v in self.problem.variables:
            if v.name in values:
                o = self.offsets[v.name]
                x[o : o + v.size] = pack(v, values[v.name])
        return x

    def unpack(self, x: Array) -> dict[str, Array]:
        return {
            v.name: unpack(v, x[self.offsets[v.name] : self.offsets[v.name] + v.size])
            for v in self.problem.variables
        }

    def min_eigenvalues(self, x: Array, blocks: Array | None = None) -> Array:
        """Smallest eigenvalue of every block (or of ``blocks``) at the unknowns ``x``.

        One sparse product, then one batched ``eigvalsh`` per block size.
        """
        idx = (
            np.arange(self.sizes.size)
            if blocks is None
            else np.asarray(blocks, dtype=int)
        )
        out = np.empty(idx.size)
        if idx.size == 0:
            return out
        rows = self.rows(idx)
        s = self.b[rows] - self.A[rows] @ x
        sz = self.sizes[idx]
        pos = np.concatenate([[0], np.cumsum(sz * (sz + 1) // 2)])
        for size in np.unique(self.sizes[idx]):
            which = np.flatnonzero(self.sizes[idx] == size)
            r, c, scale = _svec_index(int(size))
            k = r.size
            sv = s[pos[which][:, None] + np.arange(k)[None, :]] / scale
            M = np.zeros((which.size, size, size))
            M[:, r, c] = sv
            M[:, c, r] = sv
            out[which] = np.linalg.eigvalsh(M)[:, 0]
        return out


def block_operator(problem: LMIProblem) -> BlockOperator:
    """The affine map of all blocks of ``problem`` (see ``BlockOperator``)."""
    offsets: dict[str, int] = {}
    nz = 0
    for v in problem.variables:
        offsets[v.name] = nz
        nz += v.size
    rows, cols, vals, bvec = [], [], [], []
    sizes = np.array([b.size for b in problem.blocks], dtype=int)
    starts = np.concatenate([[0], np.cumsum(sizes * (sizes + 1) // 2)]).astype(int)
    for k, blk in enumerate(problem.blocks):
        sr, sc, ss = _svec_index(blk.size)
        bvec.append(blk.const[sr, sc] * ss)
        for t in blk.terms:
            v = problem.var(t.var)
            C = _term_coefficients(v, t.left, t.right)[:, sr, sc] * ss
            k_idx, s_idx = np.nonzero(C)
            rows.append(starts[k] + s_idx)
            cols.append(offsets[v.name] + k_idx)
            vals.append(-C[k_idx, s_idx])
    A = sp.csr_matrix(
        (
            np.concatenate(vals) if vals else np.zeros(0),
            (
                np.concatenate(rows) if rows else np.zeros(0, int),
                np.concatenate(cols) if cols else np.zeros(0, int),
            ),
        ),
        shape=(int(starts[-1]), nz),
    )
    b = np.concatenate(bvec) if bvec else np.zeros(0)
    return BlockOperator(problem, A, b, starts, sizes, offsets)
