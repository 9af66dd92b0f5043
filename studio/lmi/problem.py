"""Backend-independent LMI problems (2.42): max log det Q s.t. affine blocks >= 0.

Every block is ``const + sum_t (L_t V_t R_t + (L_t V_t R_t)^T) >= 0`` with
matrix variables V_t and constant matrices L_t, R_t. L carries the data (it
becomes a cvxpy Parameter); R is a fixed selector, so the cvxpy form is DPP
and a structure compiles once and re-solves for new data.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tsstudio.arrays import Array

__all__ = ["LMIBlock", "LMIProblem", "LMISolution", "MatrixVar", "Term"]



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
    """Maximise log det of ``logdet`` subject to every block >= 0."""

    variables: tuple[MatrixVar, ...]
    blocks: tuple[LMIBlock, ...]
    logdet: str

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

    def structure_key(self) -> tuple:
        """What a compiled cvxpy problem depends on, apart from the L data."""
        return (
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
