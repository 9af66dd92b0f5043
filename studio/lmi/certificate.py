"""Independent check of a primal infeasibility certificate (a Farkas ray), pure numpy.

The direct path hands Clarabel the conic problem

    minimise q^T x  subject to  s = b - A x,  s in K,

K a product of cones (PSD triangles for the LMI blocks and the log-det
epigraph, exponential cones for t_i <= log Z_ii, docs/decisions.md §4). The
Farkas alternative says that exactly one of these holds:

    (P)  some x has b - A x in K;
    (D)  some z has z in K* (the dual cone), A^T z = 0 and b^T z < 0.

If (D) holds, any x of (P) would give 0 <= z^T (b - A x) = b^T z - x^T A^T z
= b^T z < 0, a contradiction. A solver's ray only satisfies A^T z = 0 up to a
residual, so with z normalised to b^T z = -1, z in K* and ||A^T z|| = rho the
same argument gives 0 <= -1 + ||x|| rho: no x with ||x|| < 1 / rho is
feasible. ``check_infeasibility`` confirms that b^T z < 0, that
rho = ||A^T z|| / |b^T z| is small (so 1 / rho is far beyond any point the
scaled LMI problem could have, its data being O(1)), and that z lies in K*:

- a PSD triangle slice (Clarabel's svec: the upper triangle by columns, the
  off-diagonal entries times sqrt 2; the PSD cone is self-dual in it) unpacked
  to a symmetric matrix has its smallest eigenvalue >= -tol max |z_i|;
- an exponential slice (u, v, w) lies in the dual of Clarabel's
  K_exp = cl{(x, y, z): y > 0, y exp(x / y) <= z}, which is
  K_exp* = {(u, v, w): u < 0, -u exp(v / u) <= e w} u {(0, v, w): v, w >= 0},
  checked in logarithms (no overflow);
- nonnegative slices are >= 0, second-order slices (t, y) have t >= ||y||, zero
  cones (whose dual is the whole space) need nothing.

Nothing here calls a solver: the ray, the matrix A, the vector b and the cone
list are the data, so the check is independent of the solver that found it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from tsstudio.arrays import Array

__all__ = [
    "RayCheck",
    "check_infeasibility",
    "clip_ray",
    "polish_ray",
    "svec_to_matrix",
]

_SQRT2 = np.sqrt(2.0)
CONE_KINDS = ("psd", "exp", "nonneg", "soc", "zero")


@dataclass(frozen=True, slots=True)
class RayCheck:
    """What the numpy check of a Farkas ray found.

    Attributes
    ----------
    ok : bool
        Every condition holds: b^T z < 0, residual <= its tolerance, every
        slice in its dual cone.
    bz : float
        b^T z of the ray as given.
    residual : float
        ||A^T z||_2 / |b^T z| (inf when b^T z >= 0).
    radius : float
        1 / residual: no point x with ||x||_2 below it is feasible.
    cone_violation : float
        The worst violation of the dual cone over the slices relative to
        max |z_i|, minus the tolerance (<= 0: inside); ``worst_cone`` names it.
    worst_cone : str
    reason : str
        Why the ray is rejected ("" when ok).
    """

    ok: bool
    bz: float
    residual: float
    radius: float
    cone_violation: float
    worst_cone: str
    reason: str

    def summary(self) -> str:
        """One line: the numbers the check rests on."""
        return (
            f"b^T z = {self.bz:.3g}, ||A^T z|| / |b^T z| = {self.residual:.2g}, "
            f"worst dual-cone violation {max(self.cone_violation, 0.0):.2g} "
            f"({self.worst_cone}); excludes every point with ||x|| < "
            f"{self.radius:.3g}"
        )


def svec_to_matrix(v: Array, s: int) -> Array:
    """A symmetric (s, s) matrix from Clarabel's PSD-triangle svec.

    The upper triangle by columns (= the lower triangle by rows), off-diagonal
    entries scaled by sqrt 2.
    """
    v = np.asarray(v, dtype=float)
    if v.size != s * (s + 1) // 2:
        raise ValueError(
            f"svec of a {s}x{s} matrix has {s * (s + 1) // 2} entries, got {v.size}"
        )
    r, c = np.tril_indices(s)
    vals = np.where(r == c, v, v / _SQRT2)
    M = np.zeros((s, s))
    M[r, c] = vals
    M[c, r] = vals
    return M


def _cone_dim(kind: str, size: int) -> int:
    if kind == "psd":
        return size * (size + 1) // 2
    if kind == "exp":
        return 3
    return size


def _exp_dual_violation(
    u: float, v: float, w: float, tol: float, scale: float
) -> float:
    """Violation of (u, v, w) in K_exp* relative to ``scale`` (<= 0 inside)."""
    u, v, w = u / scale, v / scale, w / scale
    if u > tol:
        return u
    if u >= -tol:  # the face u = 0: v >= 0 and w >= 0
        return max(-v, -w, 0.0) - tol
    # u < 0: -u exp(v / u) <= e w  <=>  log(-u) + v / u <= 1 + log w (w > 0)
    if w <= 0:
        return -w + tol
    gap = np.log(-u) + v / u - 1.0 - np.log(w)
    return float(np.expm1(gap)) * w - tol if gap < 50 else float("inf")


def check_infeasibility(
    A: Array | sp.spmatrix,
    b: Array,
    cones: list[tuple[str, int]],
    z: Array,
    tol_residual: float = 1e-6,
    tol_cone: float = 1e-7,
) -> RayCheck:
    """Check a Farkas ray z of ``s = b - A x in K`` (see the module docstring).

    Parameters
    ----------
    A : (rows, unknowns) dense or sparse
    b : (rows,)
    cones : [(kind, size), ...]
        In row order; kind one of "psd" (size = matrix side), "exp" (size 3),
        "nonneg", "soc", "zero" (size = rows).
    z : (rows,)
        The ray (Clarabel's ``sol.z`` at PrimalInfeasible).
    tol_residual : float
        Largest accepted ||A^T z|| / |b^T z| (the excluded radius is its inverse).
    tol_cone : float
        Largest accepted dual-cone violation, relative to max |z_i|.

    Returns
    -------
    RayCheck
    """
    z = np.asarray(z, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    rows = sum(_cone_dim(k, s) for k, s in cones)
    if z.size != rows or b.size != rows or A.shape[0] != rows:
        raise ValueError(
            f"ray, b and A must have the cones' {rows} rows; got z {z.size}, "
            f"b {b.size}, A {A.shape[0]}"
        )
    for k, _ in cones:
        if k not in CONE_KINDS:
            raise ValueError(f"cone kind {k!r}: use one of {', '.join(CONE_KINDS)}")
    if not np.all(np.isfinite(z)):
        return RayCheck(
            False,
            float("nan"),
            float("inf"),
            0.0,
            float("inf"),
            "-",
            "the ray has non-finite entries",
        )
    bz = float(b @ z)
    Atz = np.asarray(A.T @ z).ravel()
    residual = float(np.linalg.norm(Atz) / abs(bz)) if bz < 0 else float("inf")
    worst, worst_name = -float("inf"), "-"
    zscale = max(float(np.max(np.abs(z))), 1e-300)
    row = 0
    for idx, (kind, size) in enumerate(cones):
        d = _cone_dim(kind, size)
        sl = z[row : row + d]
        row += d
        if kind == "psd":
            eig = np.linalg.eigvalsh(svec_to_matrix(sl, size))
            viol = -eig[0] / zscale - tol_cone
        elif kind == "exp":
            viol = _exp_dual_violation(sl[0], sl[1], sl[2], tol_cone, zscale)
        elif kind == "nonneg":
            viol = -sl.min() / zscale - tol_cone
        elif kind == "soc":
            viol = (np.linalg.norm(sl[1:]) - sl[0]) / zscale - tol_cone
        else:
            viol = -tol_cone
        if viol > worst:
            worst, worst_name = float(viol), f"cone {idx} ({kind} {size})"
    reason = ""
    if bz >= 0:
        reason = f"b^T z = {bz:.3g} is not negative"
    elif residual > tol_residual:
        reason = (
            f"||A^T z|| / |b^T z| = {residual:.3g} exceeds {tol_residual:.1g} "
            "(the ray does not separate)"
        )
    elif worst > 0:
        reason = f"the ray leaves the dual cone at {worst_name} by {worst:.3g}"
    radius = 1.0 / residual if residual > 0 else float("inf")
    return RayCheck(reason == "", bz, residual, radius, worst, worst_name, reason)


def polish_ray(A: Array | sp.spmatrix, z: Array) -> Array:
    """z minus its least-norm correction dz with A^T dz = A^T z (A^T z -> 0).

    Only the rows where z is nonzero move (a slice the ray leaves at zero,
    which is in every dual cone, stays there).

    A solver's ray leaves a residual A^T z of the size of its tolerance; the
    polished ray has none (up to rounding) and moves by ||dz||, which the
    dual-cone check of ``check_infeasibility`` then judges. The polish is a
    proposal, never a proof: the check decides.
    """
    import scipy.sparse.linalg as spla

    z = np.asarray(z, dtype=float).ravel()
    rows = np.flatnonzero(z != 0)
    At = sp.csr_matrix(A).T.tocsc()
    r = np.asarray(At @ z).ravel()
    Ats = At[:, rows]
    dz = spla.lsqr(Ats, r, atol=1e-14, btol=1e-14, iter_lim=20 * rows.size)[0]
    out = z.copy()
    out[rows] -= dz
    return out


def clip_ray(z: Array, cones: list[tuple[str, int]]) -> Array:
    """z with each PSD slice's negative eigenvalues set to 0 (nonnegative slices
    clipped at 0), so those slices lie in the dual cone exactly; the residual
    A^T z this costs is for ``check_infeasibility`` to judge."""
    out = np.asarray(z, dtype=float).copy()
    row = 0
    for kind, size in cones:
        d = _cone_dim(kind, size)
        sl = out[row : row + d]
        if kind == "psd" and np.any(sl):
            lam, V = np.linalg.eigh(svec_to_matrix(sl, size))
            if lam[0] < 0:
                M = (V * np.maximum(lam, 0.0)) @ V.T
                r, c = np.tril_indices(size)
                out[row : row + d] = np.where(r == c, M[r, c], M[r, c] * _SQRT2)
        elif kind == "nonneg":
            out[row : row + d] = np.maximum(sl, 0.0)
        row += d
    return out
