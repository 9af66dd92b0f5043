"""The nonlinear closed loop: plant, actuator (3.10), saturations (2.21), controller.

The controller is the T-S state feedback v = sum_j h_j(z_c) F_j x (2.16), (3.13),
optionally about a set point: v = u_t + sum_j h_j F_j (x - x_t) (Sec. 6.1).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tsstudio.arrays import Array
from tsstudio.plants.base import Plant

__all__ = ["ClosedLoop", "group_weights", "random_weights", "saturate"]


WeightsFn = Callable[[Array], Array]


def saturate(v: Array, limit: Array) -> Array:
    """sigma(v)_i = sign(v_i) min(|v_i|, limit_i), (2.21)."""
    return np.clip(v, -limit, limit)


@dataclass(frozen=True, slots=True)
class ClosedLoop:
    """The nonlinear closed loop of a design.

    Attributes
    ----------
    n : int
        Plant states; the loop state is [x; u] (n + m) when ``tau`` is set.
    m : int
    gains : (r, m, n_hat) float
        F_j of the controller.
    controller_weights : callable (N, n_hat) -> (N, r), or None
        Controller blending h_j(z_c); None means the per-sample weights ``w``
        passed to ``rhs`` (a vertex plant without membership functions).
    controller_blend : callable (x_hat (N, n_hat), G (N, r, m)) -> (N, m), optional
        The same blending applied directly, sum_j h_j G_j (faster for SE-NL).
    plant_field : callable (x (N, n), u (N, m), w) -> (N, n)
        The plant's own vector field (the original nonlinear system).
    u_max, tau, udot_max : (m,) float
        Amplitude limit, actuator inverse time constants and rate limit;
        ``tau`` None means no actuator model (amplitude saturation only).
    groups : tuple of vertex tuples, or None
        For a vertex plant: the vertex sets that can be active together
        (``TSModel.groups``); ``sample_weights`` then only draws blends of one
        group. None: any convex combination.
    """

    n: int
    m: int
    gains: Array
    controller_weights: WeightsFn | None
    plant_field: Callable[[Array, Array, Array | None], Array]
    u_max: Array
    tau: Array | None = None
    udot_max: Array | None = None
    controller_blend: Callable[[Array, Array], Array] | None = None
    groups: tuple[tuple[int, ...], ...] | None = None
    _gain_matrix: Array = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        # e @ M with M = [F_1; ...; F_r]^T (n_hat, r m), contiguous, built once: a
        # transposed view in the per-step matmul is slow and multi-threaded in BLAS
        r, m, nh = np.shape(self.gains)
        M = np.ascontiguousarray(np.reshape(self.gains, (r * m, nh)).T, dtype=float)
        object.__setattr__(self, "_gain_matrix", M)

    @property
    def n_hat(self) -> int:
        return self.n + (self.m if self.tau is not None else 0)

    @classmethod
    def for_plant(
        cls,
        plant: Plant,
        gains: Array,
        controller_weights: WeightsFn,
        u_max: Array,
        tau: Array | None = None,
        udot_max: Array | None = None,
        controller_blend: Callable[[Array, Array], Array] | None = None,
    ) -> ClosedLoop:
        """Closed loop of a Plant's own nonlinear vector field."""
        return cls(
            controller_blend=controller_blend,
            n=plant.n,
            m=plant.m,
            gains=np.asarray(gains, dtype=float),
            controller_weights=controller_weights,
            plant_field=lambda x, u, w: plant.vector_field(x, u),
            u_max=np.asarray(u_max, dtype=float),
            tau=None if tau is None else np.asarray(tau, dtype=float),
            udot_max=None if udot_max is None else np.asarray(udot_max, dtype=float),
        )

    @classmethod
    def for_vertices(
        cls,
        A: Array,
        B: Array,
        gains: Array,
        u_max: Array,
        tau: Array | None = None,
        udot_max: Array | None = None,
        groups: tuple[tuple[int, ...], ...] | None = None,
    ) -> ClosedLoop:
        """Loop of a vertex plant x' = sum_i w_i (A_i x + B_i u), w per sample.

        ``groups``: the vertex sets that can be active together (None: any).
        """
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float)
        r, n, m = B.shape
        # [A_i B_i] flattened: one GEMM blends them, then a batched mat-vec (a
        # 3-operand einsum is a naive loop: 5 ms per step at r = 360)
        AB = np.ascontiguousarray(np.concatenate([A, B], axis=2).reshape(r, -1))

        def field(x: Array, u: Array, w: Array | None) -> Array:
            if w is None and r == 1:
                w = np.ones((x.shape[0], 1))  # a linear plant
            if w is None:
                raise ValueError("a vertex plant needs per-sample weights w")
            M = (w @ AB).reshape(-1, n, n + m)
            xu = np.concatenate([x, u], axis=1)
            return np.matmul(M, xu[:, :, None])[:, :, 0]

        return cls(
            n=A.shape[1],
            m=B.shape[2],
            gains=np.asarray(gains, dtype=float),
            controller_weights=None,
            plant_field=field,
            u_max=np.asarray(u_max, dtype=float),
            tau=None if tau is None else np.asarray(tau, dtype=float),
            udot_max=None if udot_max is None else np.asarray(udot_max, dtype=float),
            groups=groups,
        )

    def weights(self, xh: Array, w: Array | None = None) -> Array:
        if self.controller_weights is None:
            if w is None and self.gains.shape[0] == 1:
                return np.ones((xh.shape[0], 1))  # linear feedback
            if w is None:
                raise ValueError("controller weights w are required for this loop")
            return w
        return self.controller_weights(xh)

    def command(
        self,
        xh: Array,
        w: Array | None = None,
        x_t: Array | None = None,
        u_t: Array | None = None,
    ) -> Array:
        """Controller output v = u_t + sum_j h_j F_j (x_hat - x_t), (2.16)/(3.13)."""
        e = xh if x_t is None else xh - x_t
        r, m, _ = self.gains.shape
        g = (e @ self._gain_matrix).reshape(-1, r, m)
        if self.controller_blend is not None and w is None:
            v = self.controller_blend(xh, g)
        elif r >= 64:
            # many vertices (a yaw grid): batched BLAS, 6x the 2-operand einsum
            v = np.matmul(self.weights(xh, w)[:, None, :], g)[:, 0, :]
        else:
            v = np.einsum("nr,nrm->nm", self.weights(xh, w), g)
        return v if u_t is None else v + u_t

    def rhs(
        self,
        xh: Array,
        w: Array | None = None,
        x_t: Array | None = None,
        u_t: Array | None = None,
    ) -> Array:
        """Time derivative of the loop state, batched: (N, n_hat) -> (N, n_hat)."""
        v = self.command(xh, w, x_t, u_t)
        if self.tau is None:
            return self.plant_field(xh, saturate(v, self.u_max), w)
        x, u = xh[:, : self.n], xh[:, self.n :]
        udot = self.tau * (saturate(v, self.u_max) - u)
        if self.udot_max is not None:
            udot = saturate(udot, self.udot_max)
        return np.concatenate([self.plant_field(x, u, w), udot], axis=1)

    def input_of(self, xh: Array, w: Array | None = None) -> Array:
        """The plant input: the actuator state, or the saturated command."""
        if self.tau is not None:
            return xh[:, self.n :]
        return saturate(self.command(xh, w), self.u_max)

    def sample_weights(self, count: int, rng: np.random.Generator) -> Array | None:
        """Plant weights for ``count`` samples of a vertex plant, else None.

        A plant given only by its vertices has no membership functions: its
        samples and runs blend the vertices with random convex weights
        (``random_weights``), supported on one random group of ``groups``
        when set (``group_weights``). A plant with memberships needs none.
        """
        if self.controller_weights is not None:
            return None
        if self.groups is not None:
            return group_weights(self.gains.shape[0], self.groups, count, rng)
        return random_weights(self.gains.shape[0], count, rng)

    def reachable(self, xh: Array) -> Array:
        """Mask of loop states whose actuator state can be reached, |u| <= u_max.

        The actuator (3.10) integrates a saturated command, so |u| > u_max is
        never reached from rest; without an actuator state every x is kept.
        """
        xh = np.atleast_2d(xh)
        if self.tau is None:
            return np.ones(xh.shape[0], dtype=bool)
        return np.all(np.abs(xh[:, self.n :]) <= self.u_max, axis=1)


def random_weights(r: int, count: int, rng: np.random.Generator) -> Array:
    """Convex weights for a vertex plant: half at vertices, half Dirichlet(1)."""
    w = rng.dirichlet(np.ones(r), size=count)
    corners = rng.integers(0, r, size=count // 2)
    w[: count // 2] = np.eye(r)[corners]
    return w


def group_weights(
    r: int,
    groups: tuple[tuple[int, ...], ...],
    count: int,
    rng: np.random.Generator,
) -> Array:
    """Convex weights supported on one random group each (vertex groups).

    Half the samples at a vertex of their group, half Dirichlet(1) on the
    group's simplex: only blends that the membership functions can produce
    (e.g. neighbouring cores of triangular LO memberships).
    """
    w = np.zeros((count, r))
    if count == 0:
        return w
    sizes = np.array([len(g) for g in groups])
    which = rng.integers(0, len(groups), size=count)
    corner = np.arange(count) < count // 2
    for size in np.unique(sizes):
        ids = np.flatnonzero(sizes == size)
        table = np.array([groups[k] for k in ids], dtype=int)  # (groups, size)
        local = np.full(len(groups), -1)
        local[ids] = np.arange(ids.size)
        rows = np.flatnonzero(sizes[which] == size)
        members = table[local[which[rows]]]  # (rows, size)
        c = corner[rows]
        if np.any(c):
            pick = rng.integers(0, size, size=int(c.sum()))
            w[rows[c], members[c, pick]] = 1.0
        if np.any(~c):
            d = rng.dirichlet(np.ones(size), size=int((~c).sum()))
            w[rows[~c][:, None], members[~c]] = d
    return w
