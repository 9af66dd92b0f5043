"""Takagi-Sugeno models: sector nonlinearity (SE-NL) and local (LO), Ch. 2.1.

SE-NL construction (2.5)-(2.14): bounds of every nonlinearity on the UoD box
(2.10), memberships (2.11), blending functions as products (2.12), vertices by
substituting the extreme values. LO construction (2.15): Jacobian
linearisation at operating points with triangular or trapezoid memberships.
Actuator augmentation (3.10)-(3.12). PDC blending of controllers (2.16)-(2.20).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

from plants.base import Nonlinearity, Plant
from studio.errors import SpecError

__all__ = [
    "Actuator",
    "GridBlending",
    "SectorBlending",
    "SectorBound",
    "TSModel",
    "augment",
    "blend",
    "local_model",
    "sector_bounds",
    "sector_model",
    "vertex_model",
]

Array = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class SectorBound:
    """Extreme values of one nonlinearity on the UoD box, (2.10)."""

    name: str
    lo: float
    hi: float
    argmin: tuple[float, ...]
    argmax: tuple[float, ...]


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


@dataclass(frozen=True, slots=True)
class SectorBlending:
    """Blending functions (2.11)-(2.12) of an SE-NL model.

    Vertex i uses, for nonlinearity k, bit k of i (first nonlinearity fastest):
    bit 0 -> theta_max (mu_k1) for ``order="max-first"`` or theta_min for
    ``"min-first"``. Premises are clipped to ``box`` so h_i stays in [0, 1]
    outside the UoD (methods-setpoint.md §2.6).
    """

    plant: Plant
    bounds: tuple[SectorBound, ...]
    box: Array
    order: str = "max-first"

    @property
    def r(self) -> int:
        return 2 ** len(self.bounds)

    def memberships(self, z: Array) -> Array:
        """mu_{k,1} (weight of the first vertex value), (2.11): (N, p)."""
        zc = np.clip(np.atleast_2d(z), self.box[:, 0], self.box[:, 1])
        th = self.plant.theta(zc)
        lo = np.array([b.lo for b in self.bounds])
        hi = np.array([b.hi for b in self.bounds])
        flat = hi <= lo  # a constant nonlinearity: all weight on the first value
        inv = np.where(flat, 0.0, 1.0 / np.where(flat, 1.0, hi - lo))
        mu_max = np.clip((th - lo) * inv + flat, 0.0, 1.0)
        return mu_max if self.order == "max-first" else 1.0 - mu_max

    def blend(self, z: Array, G: Array) -> Array:
        """sum_i h_i(z) G_i without forming h: (N, r, ...) -> (N, ...).

        h is multilinear in the memberships (2.12), so the sum contracts one
        nonlinearity at a time (r + r/2 + ... terms instead of r p products).
        """
        mu1 = self.memberships(z)
        N = G.shape[0]
        tail = G.shape[2:]
        extra = (1,) * len(tail)
        for k in range(mu1.shape[1]):
            G = G.reshape(N, -1, 2, *tail)
            a = mu1[:, k].reshape(N, 1, *extra)
            G = G[:, :, 1] + a * (G[:, :, 0] - G[:, :, 1])
        return G.reshape(N, *tail)

    def weights(self, z: Array) -> Array:
        """h_i(z), (2.12): (N, r), rows on the unit simplex."""
        mu1 = self.memberships(z)
        p = mu1.shape[1]
        bits = (np.arange(self.r)[:, None] >> np.arange(p)[None, :]) & 1  # (r, p)
        fac = np.where(bits[None, :, :] == 0, mu1[:, None, :], 1.0 - mu1[:, None, :])
        return np.prod(fac, axis=-1)


@dataclass(frozen=True, slots=True)
class GridBlending:
    """Memberships of an LO model on one premise axis (2.15).

    Triangular functions with cores at ``cores`` (sorted), or trapezoids whose
    flat top covers ``plateau`` (fraction in [0, 1)) of each inter-core gap.
    Outside the outer cores the first or last function is 1.
    """

    premise: int
    cores: Array
    shape: str = "triangular"
    plateau: float = 0.0

    @property
    def r(self) -> int:
        return len(self.cores)

    def weights(self, z: Array) -> Array:
        zz = np.clip(np.atleast_2d(z)[:, self.premise], self.cores[0], self.cores[-1])
        c = self.cores
        k = np.clip(np.searchsorted(c, zz, side="right") - 1, 0, len(c) - 2)
        t = (zz - c[k]) / (c[k + 1] - c[k])
        if self.shape == "trapezoid" and self.plateau > 0:
            h = self.plateau / 2
            t = np.clip((t - h) / (1 - 2 * h), 0.0, 1.0)
        w = np.zeros((zz.shape[0], len(c)))
        rows = np.arange(zz.shape[0])
        w[rows, k] = 1.0 - t
        w[rows, k + 1] += t
        return w


@dataclass(frozen=True, slots=True)
class Actuator:
    """Actuator (3.10) u' = sat_rate(T (sat_amp(v) - u)); augmentation (3.11)-(3.12)."""

    tau: Array
    """Inverse time constants (m,) [1/s]."""
    n_plant: int
    """States of the plant before augmentation."""

    @property
    def K(self) -> Array:
        """K = [0, -T] (m, n + m), (3.12)."""
        m = len(self.tau)
        return np.hstack([np.zeros((m, self.n_plant)), -np.diag(self.tau)])


@dataclass(frozen=True, slots=True)
class TSModel:
    """A T-S model x' = sum_i h_i(z) (A_i x + B_i u + a_i), (2.5)/(2.15).

    Attributes
    ----------
    A : (r, n, n) float
    B : (r, n, m) float
    a : (r, n) float
        Affine terms (zero for SE-NL and for LO at equilibria).
    blending : SectorBlending or GridBlending
    uod : dict premise name -> (lo, hi)
    actuator : Actuator or None
        Set for the augmented model (3.11): states [x; u], input v.
    """

    A: Array
    B: Array
    a: Array
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    plant: Plant | None
    blending: SectorBlending | GridBlending | None
    uod: dict[str, tuple[float, float]]
    kind: str = "se-nl"
    actuator: Actuator | None = None
    bounds: tuple[SectorBound, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        r, n, n2 = self.A.shape
        if n != n2 or self.B.shape[:2] != (r, n) or self.a.shape != (r, n):
            raise ValueError(
                f"TSModel shapes: A {self.A.shape}, B {self.B.shape}, a {self.a.shape}"
            )

    @property
    def r(self) -> int:
        return self.A.shape[0]

    @property
    def n(self) -> int:
        return self.A.shape[1]

    @property
    def m(self) -> int:
        return self.B.shape[2]

    @property
    def common_B(self) -> bool:
        return bool(np.allclose(self.B, self.B[:1], rtol=0, atol=1e-14))

    def weights(self, x: Array) -> Array:
        """Blending h_i at states x (N, n) of this model -> (N, r)."""
        if self.plant is None or self.blending is None:
            raise ValueError("a vertex model has no membership functions")
        x = np.atleast_2d(x)
        return self.blending.weights(self.plant.premises_of(x[:, : self.plant.n]))

    def blend_at(self, x: Array, G: Array) -> Array:
        """sum_i h_i(z(x)) G_i for states x (N, n), G (N, r, ...) -> (N, ...)."""
        if self.plant is None or self.blending is None:
            raise ValueError("a vertex model has no membership functions")
        z = self.plant.premises_of(np.atleast_2d(x)[:, : self.plant.n])
        if isinstance(self.blending, SectorBlending):
            return self.blending.blend(z, G)
        return np.einsum("nr,nr...->n...", self.blending.weights(z), G)

    def premise_state_bounds(self) -> dict[int, float]:
        """Symmetric UoD bound per premise state index, x_i,max of (3.2)."""
        out: dict[int, float] = {}
        for name, (lo, hi) in self.uod.items():
            if name in self.state_names:
                out[self.state_names.index(name)] = min(-lo, hi)
        return out


def vertex_model(
    A: Array, B: Array, state_names: tuple[str, ...], input_names: tuple[str, ...]
) -> TSModel:
    """A T-S model given directly by its vertices (no membership functions)."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    return TSModel(
        A=A,
        B=B,
        a=np.zeros(A.shape[:2]),
        state_names=state_names,
        input_names=input_names,
        plant=None,
        blending=None,
        uod={},
        kind="vertices",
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


def augment(model: TSModel, tau: Array) -> TSModel:
    """Augment with the actuator (3.10): x_hat = [x; u], (3.11)-(3.12).

    A_hat_i = [[A_i, B_i], [0, 0]], B_hat = [0; I] (common to all vertices).
    """
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    r, n, m = model.B.shape
    n_plant = n
    if tau.shape != (m,) or np.any(~np.isfinite(tau)) or np.any(tau <= 0):
        raise SpecError(f"tau = {tau.tolist()}: need {m} finite values > 0 [1/s]")
    Ah = np.zeros((r, n + m, n + m))
    Ah[:, :n, :n] = model.A
    Ah[:, :n, n:] = model.B
    Bh = np.zeros((r, n + m, m))
    Bh[:, n:, :] = np.eye(m)
    ah = np.concatenate([model.a, np.zeros((r, m))], axis=1)
    return TSModel(
        A=Ah,
        B=Bh,
        a=ah,
        state_names=model.state_names + model.input_names,
        input_names=tuple(f"v_{u}" if m > 1 else "v" for u in model.input_names),
        plant=model.plant,
        blending=model.blending,
        uod=model.uod,
        kind=model.kind,
        actuator=Actuator(tau, n_plant),
        bounds=model.bounds,
    )


def blend(h: Array, mats: Array) -> Array:
    """sum_i h_i M_i for a batch: h (N, r), mats (r, ...) -> (N, ...), (2.16)."""
    return np.tensordot(h, mats, axes=(1, 0))
