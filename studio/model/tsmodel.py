"""Takagi-Sugeno models and their blending functions, Sec. 2.1.

``TSModel`` x' = sum_i h_i(z) (A_i x + B_i u + a_i), (2.5)/(2.15); SE-NL blending
(2.11)-(2.12) and LO memberships (2.15); PDC blending of controllers (2.16)-(2.20).
Builders: ``sector.py`` (SE-NL), ``local.py`` (LO), ``actuator.py`` (3.10)-(3.12).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tsstudio.arrays import Array
from tsstudio.plants.base import Plant

__all__ = [
    "Actuator",
    "GridBlending",
    "SectorBlending",
    "SectorBound",
    "TSModel",
    "actuator_gain",
    "blend",
    "vertex_model",
]




@dataclass(frozen=True, slots=True)
class SectorBound:
    """Extreme values of one nonlinearity on the UoD box, (2.10).

    ``lo``/``hi`` are the values the vertices use and enclose theta_k on the box:
    the proven enclosure when ``proven`` (interval arithmetic,
    ``tsstudio.model.bounds``), else the sampled extremes (a nonlinearity with
    numpy code only: no proof, and sampling may miss an extreme).
    """

    name: str
    lo: float
    hi: float
    argmin: tuple[float, ...]
    argmax: tuple[float, ...]
    sampled_lo: float | None = None
    """Least value found by sampling (grid and local search); None: ``lo``."""
    sampled_hi: float | None = None
    """Greatest value found by sampling; None: ``hi``."""
    proven: bool = False
    """theta_k provably lies in [lo, hi] on the box (interval arithmetic)."""
    tight: bool = False
    """The proof reached its tolerance: [lo, hi] hugs the sampled extremes."""

    @property
    def sampled(self) -> tuple[float, float]:
        """(min, max) found by sampling: values theta_k takes (inner bounds)."""
        lo = self.lo if self.sampled_lo is None else self.sampled_lo
        hi = self.hi if self.sampled_hi is None else self.sampled_hi
        return lo, hi

    @property
    def enclosure(self) -> tuple[float, float] | None:
        """The proven (lo, hi), None when the bounds are only sampled."""
        return (self.lo, self.hi) if self.proven else None

    @property
    def gap(self) -> float:
        """Largest distance between the vertex values and the sampled extremes."""
        s_lo, s_hi = self.sampled
        return max(s_lo - self.lo, self.hi - s_hi, 0.0)


@dataclass(frozen=True, slots=True)
class SectorBlending:
    """Blending functions (2.11)-(2.12) of an SE-NL model.

    Vertex i uses, for nonlinearity k, bit k of i (first nonlinearity fastest):
    bit 0 -> theta_max (mu_k1) for ``order="max-first"`` or theta_min for
    ``"min-first"``. Premises are clipped to ``box`` so h_i stays in [0, 1]
    outside the UoD (docs/decisions.md §2.2).
    """

    plant: Plant
    bounds: tuple[SectorBound, ...]
    box: Array
    order: str = "max-first"
    _consts: tuple[Array, ...] = field(
        init=False, repr=False, compare=False, default=()
    )

    def __post_init__(self) -> None:
        # per-call constants of ``memberships``, computed once (the hot path)
        lo = np.array([b.lo for b in self.bounds])
        hi = np.array([b.hi for b in self.bounds])
        flat = hi <= lo  # a constant nonlinearity: all weight on the first value
        inv = np.where(flat, 0.0, 1.0 / np.where(flat, 1.0, hi - lo))
        box = np.asarray(self.box)
        object.__setattr__(
            self, "_consts", (lo, inv, flat, box[:, 0].copy(), box[:, 1].copy())
        )

    @property
    def r(self) -> int:
        return 2 ** len(self.bounds)

    def memberships(self, z: Array) -> Array:
        """mu_{k,1} (weight of the first vertex value), (2.11): (N, p)."""
        lo, inv, flat, zlo, zhi = self._consts
        z = np.asarray(z)
        z = z if z.ndim == 2 else np.atleast_2d(z)
        # np.clip's definition column by column into a (q, N) array (a (q,)
        # row broadcast over C-order (N, q) rows is ~3x slower), passed on as
        # its (N, q) transpose
        zc = np.empty((z.shape[1], z.shape[0]))
        for j in range(z.shape[1]):
            np.maximum(z[:, j], zlo[j], out=zc[j])
            np.minimum(zc[j], zhi[j], out=zc[j])
        mu = self.plant.theta(zc.T)  # a fresh array: (th - lo) inv + flat in place
        mu -= lo
        mu *= inv
        mu += flat
        np.maximum(mu, 0.0, out=mu)
        np.minimum(mu, 1.0, out=mu)
        return mu if self.order == "max-first" else 1.0 - mu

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
            lo = G[:, :, 1]
            d = np.subtract(G[:, :, 0], lo)  # lo + a (G_0 - lo), one temporary
            d *= mu1[:, k].reshape(N, 1, *extra)
            d += lo
            G = d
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

    With ``period`` (a periodic premise, e.g. 2 pi for the Ballbot's yaw angle,
    Sec. 7.2.3 (7.27)-(7.30)) the premise is wrapped into [cores[0], cores[0] +
    period) and the last core blends with the first across the gap
    (cores[-1], cores[0] + period).
    """

    premise: int
    cores: Array
    shape: str = "triangular"
    plateau: float = 0.0
    period: float | None = None

    def __post_init__(self) -> None:
        if self.period is not None:
            c = np.asarray(self.cores, dtype=float)
            span = float(c[-1] - c[0]) if c.size else 0.0
            if not (np.isfinite(self.period) and self.period > span):
                raise ValueError(
                    f"GridBlending.period = {self.period}: must be finite and > "
                    f"cores[-1] - cores[0] = {span:g}"
                )

    @property
    def r(self) -> int:
        return len(self.cores)

    def groups(self) -> tuple[tuple[int, ...], ...]:
        """Vertex sets that can be active together: neighbouring cores.

        (k, k + 1) for each gap, with a period also (r - 1, 0); one vertex
        alone is ((0,),).
        """
        r = self.r
        if r == 1:
            return ((0,),)
        out = [(k, k + 1) for k in range(r - 1)]
        if self.period is not None and r > 2:
            out.append((r - 1, 0))
        return tuple(out)

    def weights(self, z: Array) -> Array:
        c = np.asarray(self.cores, dtype=float)
        r = len(c)
        zz = np.atleast_2d(z)[:, self.premise]
        if self.period is None:
            zz = np.clip(zz, c[0], c[-1])
            ext = c
        else:
            zz = c[0] + np.mod(zz - c[0], self.period)
            ext = np.append(c, c[0] + self.period)
        if r == 1:
            return np.ones((zz.shape[0], 1))
        k = np.clip(np.searchsorted(ext, zz, side="right") - 1, 0, len(ext) - 2)
        t = np.clip((zz - ext[k]) / (ext[k + 1] - ext[k]), 0.0, 1.0)
        if self.shape == "trapezoid" and self.plateau > 0:
            h = self.plateau / 2
            t = np.clip((t - h) / (1 - 2 * h), 0.0, 1.0)
        w = np.zeros((zz.shape[0], r))
        rows = np.arange(zz.shape[0])
        w[rows, k] = 1.0 - t
        w[rows, (k + 1) % r] += t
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
        return actuator_gain(self.n_plant, self.tau)


def actuator_gain(n_plant: int, tau: Array) -> Array:
    """K = [0, -T] of the augmented loop's input u' = K x_hat + T v, (3.12).

    Parameters
    ----------
    n_plant : int
        States of the plant before augmentation.
    tau : (m,) float
        Inverse time constants of the actuator (3.10) [1/s].

    Returns
    -------
    K : (m, n_plant + m) float
    """
    tau = np.asarray(tau, dtype=float)
    return np.hstack([np.zeros((tau.size, n_plant)), -np.diag(tau)])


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
    vertex_groups : tuple of vertex tuples, or None
        The vertex sets that can be active together, given for a vertex model
        (``DesignSpec.vertex_groups``); see ``groups``.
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
    vertex_groups: tuple[tuple[int, ...], ...] | None = None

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
    def groups(self) -> tuple[tuple[int, ...], ...] | None:
        """Vertex sets that can be active together, or None (any combination).

        ``vertex_groups`` when given (a "ts-vertices" model), else those of a
        GridBlending (LO memberships, neighbours only), None for SE-NL models
        (every vertex is active in the interior of the UoD).
        """
        if self.vertex_groups is not None:
            return self.vertex_groups
        if isinstance(self.blending, GridBlending):
            return self.blending.groups()
        return None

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
        x = np.asarray(x)
        x = x if x.ndim == 2 else np.atleast_2d(x)
        z = self.plant.premises_of(x[:, : self.plant.n])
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
    A: Array,
    B: Array,
    state_names: tuple[str, ...],
    input_names: tuple[str, ...],
    groups: tuple[tuple[int, ...], ...] | None = None,
) -> TSModel:
    """A T-S model given directly by its vertices (no membership functions).

    ``groups``: the vertex sets that can be active together (None: any).
    """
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
        vertex_groups=groups,
    )


def blend(h: Array, mats: Array) -> Array:
    """sum_i h_i M_i for a batch: h (N, r), mats (r, ...) -> (N, ...), (2.16)."""
    return np.tensordot(h, mats, axes=(1, 0))
