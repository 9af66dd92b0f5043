"""Sector nonlinearity (SE-NL) T-S models, Def. 2.1.1, (2.5)-(2.14).

Bounds of every nonlinearity on the UoD box (2.10), memberships (2.11), blending
functions as products (2.12), vertices by substituting the extreme values.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.model.tsmodel import SectorBlending, SectorBound, TSModel
from tsstudio.plants.base import Nonlinearity, Plant

__all__ = ["sector_bounds", "sector_model"]


def sector_bounds(nl: Nonlinearity, box: Array, grid: int | None = None) -> SectorBound:
    """Min and max of theta_k over a box, (2.10).

    Dense sampling on a grid, then bounded refinement (L-BFGS-B) from the best
    grid points. The grid contains the box centre and corners.

    Parameters
    ----------
    nl : Nonlinearity
    box : (q, 2) float
        [lo, hi] of each premise ``nl`` depends on, in ``nl.premises`` order.
    grid : int, optional
        Points per premise axis (default 4001 in 1-D, 401 in 2-D, 41 beyond).
    """
    box = np.asarray(box, dtype=float)
    q = box.shape[0]
    if grid is None:
        grid = {1: 4001, 2: 401}.get(q, 41)
    axes = [np.linspace(lo, hi, grid) for lo, hi in box]
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, q)
    vals = np.asarray(nl.fn(mesh), dtype=float)
    if not np.all(np.isfinite(vals)):
        raise SpecError(f"nonlinearity {nl.name} is not finite on the UoD box")

    def refine(sign: float) -> tuple[float, Array]:
        best_i = np.argsort(sign * vals)[:3]
        best_v, best_z = sign * vals[best_i[0]], mesh[best_i[0]]
        for i in best_i:
            res = optimize.minimize(
                lambda z: sign * float(nl.fn(z[None, :])[0]),
                mesh[i],
                method="L-BFGS-B",
                bounds=[tuple(b) for b in box],
            )
            if res.fun < best_v:
                best_v, best_z = float(res.fun), res.x
        return sign * best_v, best_z

    lo, zlo = refine(1.0)
    hi, zhi = refine(-1.0)
    return SectorBound(nl.name, lo, hi, tuple(map(float, zlo)), tuple(map(float, zhi)))


def _uod_box(plant: Plant, uod: dict[str, float | tuple[float, float]]) -> Array:
    box = []
    for z in plant.premise_names:
        if z not in uod:
            raise SpecError(f"uod.{z} is missing: every premise needs a UoD bound")
        b = uod[z]
        lo, hi = (-float(b), float(b)) if np.isscalar(b) else map(float, b)
        if not (np.isfinite(lo) and np.isfinite(hi)) or not lo < hi:
            raise SpecError(f"uod.{z} = {b!r}: need a finite interval lo < hi")
        if z in plant.state_names and not lo < 0 < hi:
            raise SpecError(f"uod.{z} = {b!r}: a state premise needs lo < 0 < hi (2.9)")
        box.append((lo, hi))
    return np.array(box)


def sector_model(
    plant: Plant,
    uod: dict[str, float | tuple[float, float]],
    order: str | None = None,
) -> TSModel:
    """SE-NL T-S model of ``plant`` on the UoD box, Def. 2.1.1, (2.5)-(2.14).

    Parameters
    ----------
    plant : Plant
    uod : dict
        Premise name -> symmetric bound b (meaning [-b, b]) or (lo, hi).
    order : "max-first" or "min-first", optional
        Vertex order (2.12); defaults to the plant's.
    """
    order = order or plant.vertex_order
    box = _uod_box(plant, uod)
    names = plant.premise_names
    bounds = tuple(
        sector_bounds(nl, box[[names.index(p) for p in nl.premises]])
        for nl in plant.nonlinearities
    )
    blending = SectorBlending(plant, bounds, box, order)
    p = len(bounds)
    r = 2**p
    bits = (np.arange(r)[:, None] >> np.arange(p)[None, :]) & 1
    lo = np.array([b.lo for b in bounds])
    hi = np.array([b.hi for b in bounds])
    first, second = (hi, lo) if order == "max-first" else (lo, hi)
    theta_v = np.where(bits == 0, first[None, :], second[None, :])
    A = plant.A_of(theta_v)
    B = plant.B_of(theta_v)
    return TSModel(
        A=A,
        B=B,
        a=np.zeros((r, plant.n)),
        state_names=plant.state_names,
        input_names=plant.input_names,
        plant=plant,
        blending=blending,
        uod={z: (float(box[k, 0]), float(box[k, 1])) for k, z in enumerate(names)},
        kind="se-nl",
        bounds=bounds,
    )
