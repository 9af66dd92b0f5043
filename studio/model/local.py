"""Local (LO) T-S models by Jacobian linearisation, Def. 2.1.2, (2.15).
"""

from __future__ import annotations

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.model.tsmodel import GridBlending, TSModel
from tsstudio.plants.base import Plant

__all__ = ["local_model"]


def _jacobians(
    plant: Plant, x0: Array, u0: Array, h: float = 1e-6
) -> tuple[Array, ...]:
    n, m = plant.n, plant.m
    pts_x = np.concatenate([x0 + h * np.eye(n), x0 - h * np.eye(n)])
    fx = plant.vector_field(pts_x, np.repeat(u0[None, :], 2 * n, axis=0))
    A = ((fx[:n] - fx[n:]) / (2 * h)).T
    pts_u = np.concatenate([u0 + h * np.eye(m), u0 - h * np.eye(m)])
    fu = plant.vector_field(np.repeat(x0[None, :], 2 * m, axis=0), pts_u)
    B = ((fu[:m] - fu[m:]) / (2 * h)).T
    f0 = plant.vector_field(x0[None, :], u0[None, :])[0]
    return A, B, f0 - A @ x0 - B @ u0


def local_model(
    plant: Plant,
    premise: str,
    points: Array,
    inputs: Array | None = None,
    shape: str = "triangular",
    plateau: float = 0.0,
) -> TSModel:
    """LO T-S model by Jacobian linearisation at operating points, Def. 2.1.2 (2.15).

    Parameters
    ----------
    plant : Plant
    premise : str
        The premise state scheduling the rules.
    points : (r, n) float
        Operating points, sorted by the premise; a_i = 0 when they are equilibria.
    inputs : (r, m) float, optional
        Operating inputs (default zero).
    shape : "triangular" or "trapezoid"
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    r = points.shape[0]
    if r < 2:
        raise SpecError("local_model needs at least two operating points")
    inputs = np.zeros((r, plant.m)) if inputs is None else np.atleast_2d(inputs)
    if premise not in plant.premise_names:
        raise SpecError(f"premise {premise!r} is not one of {plant.premise_names}")
    k = plant.premise_names.index(premise)
    idx = plant.state_names.index(premise)
    cores = points[:, idx]
    if np.any(np.diff(cores) <= 0):
        raise SpecError("local_model points must be strictly increasing in the premise")
    mats = [_jacobians(plant, points[i], inputs[i]) for i in range(r)]
    return TSModel(
        A=np.stack([mm[0] for mm in mats]),
        B=np.stack([mm[1] for mm in mats]),
        a=np.stack([mm[2] for mm in mats]),
        state_names=plant.state_names,
        input_names=plant.input_names,
        plant=plant,
        blending=GridBlending(k, cores, shape, plateau),
        uod={premise: (float(cores[0]), float(cores[-1]))},
        kind="lo",
    )
