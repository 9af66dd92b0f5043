"""Sector nonlinearity (SE-NL) T-S models, Def. 2.1.1, (2.5)-(2.14).

Bounds of every nonlinearity on the UoD box (2.10), memberships (2.11), blending
functions as products (2.12), vertices by substituting the extreme values.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.model.bounds import proven_bounds
from tsstudio.model.tsmodel import SectorBlending, SectorBound, TSModel
from tsstudio.plants.base import Nonlinearity, Plant

__all__ = ["sector_bounds", "sector_model"]


def sector_bounds(
    nl: Nonlinearity,
    box: Array,
    grid: int | None = None,
    tol: float = 1e-10,
    max_boxes: int = 20_000,
) -> SectorBound:
    """Min and max of theta_k over a box, (2.10), proven where possible.

    Sampling first: a dense grid (which contains the box centre and corners),
    then bounded refinement (L-BFGS-B) from the best grid points; these are
    values theta_k takes, and sampling alone may miss an extreme. When
    ``nl.form`` exists, a branch and bound with interval arithmetic
    (``bounds.proven_bounds``) then encloses theta_k on the box, seeded with the
    sampled extremes; the bound's ``lo``/``hi`` (the vertex values) are that
    enclosure and ``proven`` is set. Without a form, or when the enclosure is
    unbounded, ``lo``/``hi`` are the sampled extremes and ``proven`` is False.

    Parameters
    ----------
    nl : Nonlinearity
    box : (q, 2) float
        [lo, hi] of each premise ``nl`` depends on, in ``nl.premises`` order.
    grid : int, optional
        Points per premise axis (default 4001 in 1-D, 401 in 2-D, 41 beyond).
    tol : float
        Relative tolerance of the proof (``proven_bounds``).
    max_boxes : int
        Budget of the proof, in box enclosures.

    Returns
    -------
    SectorBound
        ``sampled_lo``/``sampled_hi`` hold the sampled extremes in every case;
        ``tight`` says whether the proof came within ``tol`` of them.

    Raises
    ------
    SpecError
        If theta_k is not finite on the grid.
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
        return float(sign * best_v), best_z

    lo, zlo = refine(1.0)
    hi, zhi = refine(-1.0)
    sampled = SectorBound(
        nl.name, lo, hi, tuple(map(float, zlo)), tuple(map(float, zhi)), lo, hi
    )
    if nl.form is None:
        return sampled
    pb = proven_bounds(nl, box, tol=tol, max_boxes=max_boxes, points=[zlo, zhi])
    if not (np.isfinite(pb.lo) and np.isfinite(pb.hi)):
        return sampled
    # the proof samples too (box centres): keep the better extremes
    s_lo, s_hi = min(lo, pb.sampled_lo), max(hi, pb.sampled_hi)
    return SectorBound(
        name=nl.name,
        lo=min(pb.lo, s_lo),
        hi=max(pb.hi, s_hi),
        argmin=pb.argmin if pb.sampled_lo < lo else sampled.argmin,
        argmax=pb.argmax if pb.sampled_hi > hi else sampled.argmax,
        sampled_lo=lo,
        sampled_hi=hi,
        proven=True,
        tight=pb.converged,
    )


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
