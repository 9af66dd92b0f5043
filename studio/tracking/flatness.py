"""Flat outputs of linear SISO systems and polynomial pieces (Sec. 2.5, Ex. 2.5.1).

For a controllable pair (A, b) with n states the flat output is y_f = psi^T x with
psi^T = [0, ..., 0, 1] Q_s^-1, Q_s = [b, Ab, ..., A^(n-1) b] (2.60)/(2.61), scaled
here so that the coefficient of a chosen "lead" state (the position) is 1. Then
z_f = Psi x with Psi = [psi^T; psi^T A; ...; psi^T A^(n-1)] (2.63)/(2.64) holds the
derivatives y_f, ..., y_f^(n-1), and (2.65) with the division by
kappa = psi^T A^(n-1) b (methods-tracking F-3) gives the input

    u = (y_f^(n) - psi^T A^n Psi^-1 z_f) / kappa.

Pieces are polynomials in the normalised time s = (t - t0)/(t_e - t0) (2.56 as
corrected, F-1) whose derivatives 0..n are fixed at both ends (2n + 2
coefficients: degree 9 for n = 4, the thesis's sum over i = 0..9 in (12.2)); a
real-time derivative is y_f^(k)(t) = p^(k)(s) / T^k with T = t_e - t0.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import factorial

import numpy as np

from tsstudio.errors import SpecError

Array = np.ndarray

__all__ = [
    "FlatSystem",
    "TSFlatness",
    "boundary_flat",
    "derivative_basis",
    "flat_system",
    "hermite_coefficients",
    "poly_derivatives",
    "states_inputs",
    "ts_flatness",
]


@dataclass(frozen=True)
class FlatSystem:
    """A linear SISO system with its flat output (Ex. 2.5.1).

    Attributes
    ----------
    A, b : (n, n), (n,) the system x' = A x + b u.
    psi : (n,) the flat output y_f = psi^T x (lead coefficient 1 when ``lead`` is set).
    Psi, Psi_inv : (n, n) z_f = Psi x, (2.63)/(2.64).
    kappa : float, psi^T A^(n-1) b (F-3).
    a_row : (n,) psi^T A^n Psi^-1, so u = (y_f^(n) - a_row . z_f) / kappa (2.65).
    lead : int or None, the state whose coefficient in psi is 1.
    """

    A: Array
    b: Array
    psi: Array
    Psi: Array
    Psi_inv: Array
    kappa: float
    a_row: Array
    lead: int | None

    @property
    def n(self) -> int:
        """Number of states (the flat output's relative degree)."""
        return int(self.A.shape[0])


def flat_system(
    A: Array,
    b: Array,
    lead: int | None = None,
    field: str = "(A, b)",
    tol: float = 1e-9,
) -> FlatSystem:
    """The flat output of (A, b) by Ex. 2.5.1, with the flatness check.

    Parameters
    ----------
    A : (n, n) state matrix.
    b : (n,) or (n, 1) input vector.
    lead : index of the state whose coefficient in psi is scaled to 1 (the position
        for a mechanical system); None keeps kappa = 1 (psi^T A^(n-1) b = 1).
    field : name used in error messages.
    tol : a linear SISO system is flat iff it is controllable; the PBH margin
        (relative to the norm of [A, b]) must exceed ``tol``.

    Raises
    ------
    SpecError
        When (A, b) has the wrong shape, is not finite or is not controllable
        (then it is not flat), or the lead coefficient is zero.
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float).reshape(-1)
    n = A.shape[0] if A.ndim == 2 else -1
    if A.ndim != 2 or A.shape != (n, n) or b.shape != (n,) or n < 1:
        raise SpecError(
            f"{field}: A must be (n, n) and b (n,), got A {A.shape} and b {b.shape}"
        )
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
        raise SpecError(f"{field}: A and b must be finite")
    # PBH test: (A, b) is controllable iff [A - lambda I, b] has full rank at every
    # eigenvalue; scale-aware, unlike cond(Q_s), which is huge for stiff plants.
    scale = max(1.0, float(np.linalg.norm(np.column_stack([A, b]), 2)))
    worst = np.inf
    for lam in np.linalg.eigvals(A):
        M = np.column_stack([A - lam * np.eye(n), b])
        worst = min(worst, float(np.linalg.svd(M, compute_uv=False)[-1]) / scale)
    if worst < tol:
        raise SpecError(
            f"{field}: not flat: (A, b) is not controllable (PBH: the smallest "
            "singular "
            f"value of [A - lambda I, b] over the eigenvalues is {worst:.3g} < {tol:g} "
            f"relative to |[A, b]|), so no flat output y_f = psi^T x exists (Ex. 2.5.1)"
        )
    Qs = np.column_stack([np.linalg.matrix_power(A, k) @ b for k in range(n)])
    e_n = np.zeros(n)
    e_n[-1] = 1.0
    psi = np.linalg.solve(Qs.T, e_n)  # psi^T Qs = e_n^T
    if lead is not None:
        if not 0 <= lead < n:
            raise SpecError(f"{field}: lead must be in [0, {n - 1}], got {lead}")
        if abs(psi[lead]) < tol * np.max(np.abs(psi)):
            raise SpecError(
                f"{field}: the flat output does not contain state {lead} "
                "(coefficient 0), choose another lead state"
            )
        psi = psi / psi[lead]
    Psi = np.vstack([psi @ np.linalg.matrix_power(A, k) for k in range(n)])
    Psi_inv = np.linalg.inv(Psi)
    kappa = float(psi @ np.linalg.matrix_power(A, n - 1) @ b)
    a_row = psi @ np.linalg.matrix_power(A, n) @ Psi_inv
    return FlatSystem(A, b, psi, Psi, Psi_inv, kappa, a_row, lead)


def states_inputs(fs: FlatSystem, Y: Array) -> tuple[Array, Array]:
    """x(t), u(t) from y_f and its derivatives on a grid (2.55), vectorised.

    Parameters
    ----------
    Y : (n + 1, K) rows y_f, y_f', ..., y_f^(n) at K times.

    Returns
    -------
    x : (n, K) states, x = Psi^-1 z_f.
    u : (K,) input, (2.65) divided by kappa.
    """
    Y = np.asarray(Y, dtype=float)
    z = Y[: fs.n]
    return fs.Psi_inv @ z, (Y[fs.n] - fs.a_row @ z) / fs.kappa


def boundary_flat(fs: FlatSystem, x: Array, u: float) -> Array:
    """Flat derivatives (y_f, ..., y_f^(n)) of a boundary state x with input u."""
    z = fs.Psi @ np.asarray(x, dtype=float)
    return np.r_[z, fs.kappa * float(u) + fs.a_row @ z]


@lru_cache(maxsize=32)
def _hermite_inverse(r: int) -> Array:
    """Inverse of the map from the 2r coefficients to derivatives 0..r-1 at s = 0, 1."""
    q = 2 * r
    M = np.zeros((q, q))
    for k in range(r):
        M[k, k] = factorial(k)
        for j in range(k, q):
            M[r + k, j] = factorial(j) / factorial(j - k)
    Minv = np.linalg.inv(M)
    Minv.setflags(write=False)
    return Minv


def hermite_coefficients(y0: Array, ye: Array, T: float | Array) -> Array:
    """Coefficients of the minimal-degree piece in normalised time (2.56)/(2.57).

    Parameters
    ----------
    y0, ye : (..., r) derivatives 0..r-1 of y_f (real time) at t0 and t_e.
    T : duration t_e - t0 (> 0), scalar or broadcastable to (...).

    Returns
    -------
    p : (..., 2r) coefficients of p(s) = sum_j p_j s^j, s = (t - t0)/T, so that
        y_f^(k)(t) = p^(k)(s) / T^k meets both ends.
    """
    y0 = np.asarray(y0, dtype=float)
    ye = np.asarray(ye, dtype=float)
    r = y0.shape[-1]
    T = np.asarray(T, dtype=float)[..., None]
    scale = T ** np.arange(r)
    rhs = np.concatenate([y0 * scale, ye * scale], axis=-1)
    return rhs @ _hermite_inverse(r).T


@lru_cache(maxsize=64)
def _basis(q: int, order: int, K: int) -> Array:
    s = np.linspace(0.0, 1.0, K)
    return derivative_basis(q, order, s)


def derivative_basis(q: int, order: int, s: Array) -> Array:
    """(order + 1, K, q): d^k/ds^k s^j at the points s, for k = 0..order, j = 0..q-1."""
    s = np.asarray(s, dtype=float)
    out = np.zeros((order + 1, s.size, q))
    for k in range(order + 1):
        for j in range(k, q):
            out[k, :, j] = factorial(j) / factorial(j - k) * s ** (j - k)
    return out


def poly_derivatives(p: Array, T: float, order: int, s: Array | int = 200) -> Array:
    """y_f^(k)(t) for k = 0..order on a grid, scaled by T^-k.

    Parameters
    ----------
    p : (q,) or (m, q) coefficients in normalised time.
    T : the piece's duration.
    order : highest derivative.
    s : normalised times in [0, 1], or an int K for K equidistant points.

    Returns
    -------
    (order + 1, K) or (m, order + 1, K).
    """
    p = np.asarray(p, dtype=float)
    q = p.shape[-1]
    D = _basis(q, order, s) if isinstance(s, int) else derivative_basis(q, order, s)
    Y = np.einsum("dkj,...j->...dk", D, p)
    scale = float(T) ** -np.arange(order + 1)
    return Y * scale[:, None]


@dataclass(frozen=True)
class TSFlatness:
    """The flatness check of a single-input T-S model (App. E, Thm E.0.1/E.0.2).

    Attributes
    ----------
    psi : (n,) the common flat output y_f = psi^T x of every vertex.
    Psi : (r, n, n) Psi_i = [psi^T; psi^T A_i; ...; psi^T A_i^(n-1)] per vertex.
    constant : all Psi_i are equal (Thm E.0.1: flat for the nonlinear system).
    theorem : "E.0.1" (constant Psi) or "E.0.2" (Psi(theta) = sum h_i Psi_i, every
        Psi_i of full rank; the theorem also needs each nonlinearity in row j to be
        n - j + 1 times differentiable, which the matrices cannot show).
    """

    psi: Array
    Psi: Array
    constant: bool
    theorem: str


def ts_flatness(
    As: Array,
    bs: Array,
    lead: int | None = None,
    field: str = "model",
    tol: float = 1e-9,
) -> TSFlatness:
    """Common flat output of the vertex models (A_i, b_i) of a T-S model (App. E).

    Every vertex must be controllable and give the same psi (up to scale) by
    Ex. 2.5.1; psi is scaled to a unit lead coefficient (``lead``), or to the
    first vertex's kappa = 1.

    Raises
    ------
    SpecError
        A vertex is not controllable, or the vertices' flat outputs differ (then
        no common linear flat output exists; names the vertex).
    """
    As = np.asarray(As, dtype=float)
    bs = np.asarray(bs, dtype=float)
    if As.ndim != 3 or bs.shape[0] != As.shape[0]:
        raise SpecError(
            f"{field}: vertex matrices must be (r, n, n) and (r, n), got {As.shape} "
            f"and {bs.shape}"
        )
    flats = [
        flat_system(As[i], bs[i], lead=lead, field=f"{field}.vertex[{i}]", tol=tol)
        for i in range(As.shape[0])
    ]
    psi = flats[0].psi
    for i, fs in enumerate(flats[1:], start=1):
        q = fs.psi * (psi @ fs.psi) / (fs.psi @ fs.psi)  # same scale as psi
        if np.linalg.norm(q - psi) > 1e-7 * max(1.0, np.linalg.norm(psi)):
            raise SpecError(
                f"{field}.vertex[{i}]: its flat output {np.round(fs.psi, 6).tolist()} "
                f"differs from vertex 0's {np.round(psi, 6).tolist()}: no common flat "
                "output psi^T x (App. E)"
            )
    n = As.shape[1]
    Psi = np.stack(
        [np.vstack([psi @ np.linalg.matrix_power(A, k) for k in range(n)]) for A in As]
    )
    for i, P in enumerate(Psi):
        sv = np.linalg.svd(P, compute_uv=False)
        if sv[-1] < tol * sv[0]:
            raise SpecError(f"{field}.vertex[{i}]: Psi_i is singular (Thm E.0.2)")
    constant = bool(np.allclose(Psi, Psi[0], atol=1e-9 * max(1.0, np.abs(Psi).max())))
    return TSFlatness(psi, Psi, constant, "E.0.1" if constant else "E.0.2")
