"""Ellipsoids X(P, eta) = {x : (x - x*)^T P (x - x*) <= eta}, (2.38)-(2.39)."""

from __future__ import annotations

import numpy as np

from tsstudio.arrays import Array

__all__ = [
    "boundary_samples",
    "interior_samples",
    "level_values",
    "projection_shape",
    "section_shape",
    "unit_sphere",
]



def unit_sphere(n: int, count: int, rng: np.random.Generator) -> Array:
    """``count`` points uniform on the unit sphere in R^n: (count, n)."""
    w = rng.standard_normal((count, n))
    return w / np.linalg.norm(w, axis=1, keepdims=True)


def _inverse_root(P: Array) -> Array:
    """R^-1 with P = R^T R (upper Cholesky factor R)."""
    L = np.linalg.cholesky(P)  # P = L L^T, R = L^T
    return np.linalg.inv(L.T)


def boundary_samples(
    P: Array,
    eta: float,
    count: int,
    rng: np.random.Generator,
    center: Array | None = None,
) -> Array:
    """Points on the bounding level set dX(P, eta), (2.39): x = sqrt(eta) R^-1 w."""
    n = P.shape[0]
    x = np.sqrt(eta) * unit_sphere(n, count, rng) @ _inverse_root(P).T
    return x if center is None else x + center


def interior_samples(
    P: Array,
    eta: float,
    count: int,
    rng: np.random.Generator,
    center: Array | None = None,
) -> Array:
    """Points uniform in the volume of X(P, eta)."""
    n = P.shape[0]
    radius = rng.random(count) ** (1.0 / n)
    x = (
        np.sqrt(eta)
        * (unit_sphere(n, count, rng) * radius[:, None])
        @ _inverse_root(P).T
    )
    return x if center is None else x + center


def level_values(P: Array, x: Array, center: Array | None = None) -> Array:
    """V(x) = (x - x*)^T P (x - x*), (2.30), batched: (N, n) -> (N,)."""
    e = x if center is None else x - center
    # one GEMM, then the row sums: the 3-operand einsum is a naive loop (8x
    # slower on (5000, 5) rows; the Monte-Carlo calls this every observation)
    return np.einsum("...i,...i->...", e @ P, e)


def projection_shape(P: Array, eta: float, axes: tuple[int, ...]) -> Array:
    """Shape matrix S of the shadow of X(P, eta) on ``axes``: {y : y^T S^-1 y <= 1}.

    The projection of an ellipsoid with Q = eta P^-1 keeps the sub-block Q[axes, axes].
    """
    Q = eta * np.linalg.inv(P)
    idx = np.asarray(axes)
    return Q[np.ix_(idx, idx)]


def section_shape(P: Array, eta: float, axes: tuple[int, ...]) -> Array:
    """Shape matrix of the slice of X(P, eta) through its centre along ``axes``.

    The other coordinates are fixed at the centre: {y : y^T P[axes, axes] y <= eta}.
    """
    idx = np.asarray(axes)
    return eta * np.linalg.inv(P[np.ix_(idx, idx)])
