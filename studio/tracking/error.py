"""Error dynamics in T-S form (thesis Ch. 9) and the Ch. 12 error models.

The tracking error e = x_T - x of a trajectory (x_T, u_T) obeys the LTV
dynamics (9.1) e' = A(t) e + B(t) (u_T - u), with A, B the Jacobians of the
plant along the trajectory. The studio's convention is u = u_T + u_e
(docs/decisions.md §1, the sign under which (10.1) holds), so the error input
matrix is ``B = -B_plant``: e' = A(t) e + B u_e with B = -df/du. Every
``ErrorModel`` stores the plant's Jacobian ``B_plant`` and exposes ``B``; a gain
designed on (A, B) is used as u = u_T + F e.

- Thm 9.2.1 (``lo_error_model``): r equidistant samples t_i in [t0, te],
  (A_i, B_i) = (A(t_i), B(t_i)), premise z = t, triangular memberships in t
  (Def. 2.1.2): e' = sum_i h_i(t) (A_i e + B_i u_e) (9.6). Exact at the r
  samples only; between them the blend is a chord of A(t), B(t).
- Thm 9.2.2 (``senl_bounds``, ``senl_error_model``): every entry theta_k(t) of
  A(t), B(t) that varies is a nonlinearity with the bounds (9.7) over the
  trajectory; r = 2^#theta vertices, exact for the whole trajectory (any
  premise path inside the bounds).
- ``design_error``: a DA design on an error model through the set-point
  pipeline (a "ts-vertices" DesignSpec), with what its verdict covers
  (architecture.md §6a) and, for an LO model, the Lyapunov margin between the
  samples on the true A(t), B(t) (a sample check, as the Ballbot's
  ``rotated_plant_margin``).
- ``vtol_error_model`` (12.19)/(12.20), ``VTOL_F_12_21`` (12.21) and
  ``vtol_command``; ``pendulum_error_model`` (12.1).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.model.tsmodel import GridBlending, actuator_gain
from tsstudio.synthesis.design import Design, DesignSpec

__all__ = [
    "ErrorDesign",
    "ErrorModel",
    "SenlBounds",
    "VTOL_F_12_21",
    "between_margin",
    "design_error",
    "ex_9_2_1_spec",
    "lo_error_model",
    "pendulum_error_model",
    "project_gain",
    "senl_bounds",
    "senl_error_model",
    "senl_from_path",
    "vtol_command",
    "vtol_error_model",
    "vtol_jacobians",
]

MatrixPath = Callable[[float], Array] | Array
"""A(t) / B(t): a callable t -> (n, n) / (n, m), or samples (K, n, n) / (K, n, m)."""

VTOL_F_12_21 = np.array(
    [
        [0.74, 1.72, 10.76, 28.27, -26.42, -5.81, 16.31, -0.36],
        [-14.66, -48.63, -3.76, -12.19, 569.09, 237.60, -0.356, 42.83],
    ]
)
"""The VTOL gain (12.21) as printed, (2, 8) on e_hat = [e (12.20); u_T - u].

Read with the thesis's u_e = u_T - u (9.2) it stabilises only as v_e = -F e_hat
(methods-tracking §2.4, C12-4), i.e. v = v_T + F (x_hat_T - x_hat): see
``vtol_command``; in the studio's convention (u = u_T + u_e) it is
``project_gain(VTOL_F_12_21)`` (docs/decisions.md §11.e).
"""


@dataclass(frozen=True, slots=True)
class ErrorModel:
    """A T-S model of the error dynamics, e' = sum_i h_i (A_i e + B_i u_e).

    Attributes
    ----------
    A : (r, n, n) float
        Vertex matrices of the error (= plant) Jacobian df/dx.
    B_plant : (r, n, m) float
        The plant's df/du at the vertices; the error input matrix is ``B``.
    state_names, input_names : tuple of str
        Error states (e.g. ``e_x`` for x_T - x) and error inputs.
    kind : "lo-time" (Thm 9.2.1), "se-nl" (Thm 9.2.2) or "lti" (one model).
    t : (r,) float or None
        The sample times (the cores of the triangular memberships in t), LO only.
    tau : (m,) float or None
        Actuator (3.10) inverse time constants: the model is augmented (3.11)
        with the error of the actuator state, e_hat = [e; u_e], input v_e.
    theta_names, theta_lo, theta_hi : SE-NL only, the bounds (9.7).
    covers : str
        What the model is exact for (the verdict's scope, architecture.md §6a).
    source : str
        Thesis equations.
    """

    A: Array
    B_plant: Array
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    kind: str
    covers: str
    source: str
    t: Array | None = None
    tau: Array | None = None
    theta_names: tuple[str, ...] = ()
    theta_lo: Array | None = None
    theta_hi: Array | None = None
    _blend: GridBlending | None = field(
        init=False, repr=False, compare=False, default=None
    )

    def __post_init__(self) -> None:
        A = np.asarray(self.A, dtype=float)
        B = np.asarray(self.B_plant, dtype=float)
        if (
            A.ndim != 3
            or A.shape[1] != A.shape[2]
            or B.ndim != 3
            or B.shape[:2] != A.shape[:2]
        ):
            raise SpecError(
                f"ErrorModel: shapes A {A.shape}, B {B.shape}: "
                "need (r, n, n), (r, n, m)"
            )
        if self.t is not None:
            object.__setattr__(
                self, "_blend", GridBlending(0, np.asarray(self.t, dtype=float))
            )

    @property
    def r(self) -> int:
        return int(np.shape(self.A)[0])

    @property
    def n(self) -> int:
        """Error states without the actuator."""
        return int(np.shape(self.A)[1])

    @property
    def m(self) -> int:
        return int(np.shape(self.B_plant)[2])

    @property
    def B(self) -> Array:
        """Error input matrices -df/du: e' = A e + B u_e with u = u_T + u_e (§1)."""
        return -np.asarray(self.B_plant, dtype=float)

    @property
    def n_hat(self) -> int:
        """States of the model: n, or n + m with the actuator."""
        return self.n + (0 if self.tau is None else self.m)

    @property
    def hat_names(self) -> tuple[str, ...]:
        """State names of the (augmented) model."""
        if self.tau is None:
            return self.state_names
        return self.state_names + tuple(f"{u}" for u in self.input_names)

    @property
    def A_hat(self) -> Array:
        """A_hat_i = [[A_i, B_i], [0, 0]] (3.11), or A_i without an actuator."""
        if self.tau is None:
            return np.asarray(self.A, dtype=float)
        r, n, m = self.r, self.n, self.m
        out = np.zeros((r, n + m, n + m))
        out[:, :n, :n] = self.A
        out[:, :n, n:] = self.B
        return out

    @property
    def B_hat(self) -> Array:
        """B_hat = [0; I] (3.11) (r, n + m, m), or B_i without an actuator."""
        if self.tau is None:
            return self.B
        out = np.zeros((self.r, self.n + self.m, self.m))
        out[:, self.n :, :] = np.eye(self.m)
        return out

    @property
    def K(self) -> Array | None:
        """K = [0, -T] (3.12), None without an actuator."""
        return None if self.tau is None else actuator_gain(self.n, self.tau)

    @property
    def groups(self) -> tuple[tuple[int, ...], ...] | None:
        """Vertices active together: neighbouring samples (LO), None (SE-NL: any)."""
        if self._blend is None:
            return None
        return self._blend.groups()

    def weights(self, t: Array) -> Array:
        """Triangular memberships h_i(t) of the LO model (Def. 2.1.2): (N, r)."""
        if self._blend is None:
            raise SpecError(
                f"ErrorModel.weights: a {self.kind} model has no memberships in t"
            )
        return self._blend.weights(np.asarray(t, dtype=float).reshape(-1, 1))

    def closed_loop(self, F: Array) -> Array:
        """A_hat_i + B_hat_i (K + T F) (actuator) or A_i + B_i F: (r, n_hat, n_hat).

        ``F`` (m, n_hat) in the studio's convention (u_e = F e, v_e = F e_hat).
        """
        F = np.asarray(F, dtype=float)
        if F.shape != (self.m, self.n_hat):
            raise SpecError(
                f"F: shape {list(F.shape)}, need [{self.m}, {self.n_hat}] "
                "(inputs x states)"
            )
        if self.tau is None:
            return self.A_hat + self.B_hat @ F
        T = np.diag(np.asarray(self.tau, dtype=float))
        return self.A_hat + self.B_hat @ (self.K + T @ F)

    def abscissae(self, F: Array) -> Array:
        """Spectral abscissa max Re lambda of every vertex's closed loop: (r,)."""
        return np.max(np.linalg.eigvals(self.closed_loop(F)).real, axis=1)

    def spec(
        self,
        u_max: Array,
        udot_max: Array | None = None,
        alpha: float = 0.0,
        **changes: object,
    ) -> DesignSpec:
        """A "ts-vertices" DesignSpec of this model (the set-point pipeline).

        ``u_max`` / ``udot_max``: the error's share of the input limits (the
        2-DOF split (2.50)/(2.51), Assumption 2.4.1). With an actuator (``tau``)
        a rate limit is required (the pipeline augments (3.11) itself).
        Remaining keywords go to the DesignSpec (e.g. gains, mc_runs, samples).
        """
        u_max = _limits("u_max", u_max, self.m)
        if udot_max is not None:
            udot_max = _limits("udot_max", udot_max, self.m)
        if self.tau is not None and udot_max is None:
            raise SpecError(
                "udot_max: the model has an actuator (tau); give the error's share "
                f"of the {self.m} rate limits"
            )
        kw: dict[str, object] = dict(
            plant="ts-vertices",
            uod={},
            u_max=u_max,
            udot_max=udot_max,
            tau=None
            if udot_max is None
            else (
                np.full(self.m, 1000.0)
                if self.tau is None
                else np.asarray(self.tau, dtype=float)
            ),
            alpha=float(alpha),
            vertices_A=np.asarray(self.A, dtype=float),
            vertices_B=self.B,
            vertex_groups=self.groups,
            state_names=self.state_names,
            title=f"error dynamics ({self.kind}), {self.source}",
            note=f"The verdict covers the T-S error model: {self.covers}",
            mc_runs=100,
            samples=20_000,
        )
        kw.update(changes)
        return DesignSpec(**kw)


def _limits(name: str, v: Array, m: int) -> Array:
    a = np.atleast_1d(np.asarray(v, dtype=float))
    if a.shape != (m,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise SpecError(f"{name}: got {a.tolist()}, need {m} finite values > 0")
    return a


def _check_interval(t0: float, te: float, r: int) -> None:
    if not (np.isfinite(t0) and np.isfinite(te) and te > t0):
        raise SpecError(f"te: got t0 = {t0!r}, te = {te!r}; need finite te > t0 [s]")
    if int(r) != r or r < 2:
        raise SpecError(f"r: got {r!r}, need an integer >= 2 samples (Thm 9.2.1)")


def _sample_path(
    name: str, path: MatrixPath, times: Array, t_grid: Array | None
) -> Array:
    """(r, ...) samples of a matrix path at ``times``."""
    if callable(path):
        out = np.stack([np.asarray(path(float(t)), dtype=float) for t in times])
    else:
        arr = np.asarray(path, dtype=float)
        if arr.ndim != 3:
            raise SpecError(
                f"{name}: shape {list(arr.shape)}, need (K, rows, cols) samples"
            )
        if t_grid is None:
            if arr.shape[0] != len(times):
                raise SpecError(
                    f"{name}: {arr.shape[0]} samples without t_grid; give the r = "
                    f"{len(times)} samples at the equidistant times, or t_grid"
                )
            out = arr
        else:
            tg = np.asarray(t_grid, dtype=float)
            if tg.shape != (arr.shape[0],) or np.any(np.diff(tg) <= 0):
                raise SpecError(
                    f"t_grid: need {arr.shape[0]} increasing times "
                    f"(one per sample of {name})"
                )
            if times[0] < tg[0] - 1e-12 or times[-1] > tg[-1] + 1e-12:
                raise SpecError(
                    f"t_grid: covers [{tg[0]:g}, {tg[-1]:g}] s, the samples need "
                    f"[{times[0]:g}, {times[-1]:g}] s"
                )
            flat = arr.reshape(arr.shape[0], -1)
            out = np.stack(
                [np.interp(times, tg, flat[:, k]) for k in range(flat.shape[1])], axis=1
            ).reshape(len(times), *arr.shape[1:])
    if not np.all(np.isfinite(out)):
        raise SpecError(f"{name}: non-finite entries along the trajectory")
    return out


def lo_error_model(
    A_of_t: MatrixPath,
    B_of_t: MatrixPath,
    t0: float,
    te: float,
    r: int,
    *,
    t_grid: Array | None = None,
    state_names: tuple[str, ...] | None = None,
    input_names: tuple[str, ...] | None = None,
    tau: Array | None = None,
    source: str = "Thm 9.2.1, (9.6)",
) -> ErrorModel:
    """Thm 9.2.1: the LO T-S error model over time, premise z = t.

    Parameters
    ----------
    A_of_t, B_of_t : callable or array
        The plant's Jacobians df/dx, df/du along the trajectory (9.1): a
        callable t -> (n, n) / (n, m), or samples (K, n, n) / (K, n, m) on
        ``t_grid`` (linearly interpolated) or exactly at the r sample times.
    t0, te : float
        The trajectory's interval [s].
    r : int
        Number of equidistant samples t_i = t0 + (i - 1)(te - t0)/(r - 1).
    state_names, input_names : optional
        Default ``e1..en`` and ``u_e1..u_em``.
    tau : (m,) or None
        Append the actuator (3.10): e_hat = [e; u_e] (12.19).

    Returns
    -------
    ErrorModel
        kind "lo-time": exact at the r samples only (triangular memberships in
        t blend neighbours; between samples the model is a chord of A(t)).
    """
    _check_interval(float(t0), float(te), r)
    times = np.linspace(float(t0), float(te), int(r))
    A = _sample_path("A_of_t", A_of_t, times, t_grid)
    B = _sample_path("B_of_t", B_of_t, times, t_grid)
    n = A.shape[1]
    if A.shape[1:] != (n, n) or B.shape[1] != n:
        raise SpecError(
            f"A_of_t / B_of_t: shapes {list(A.shape[1:])} / {list(B.shape[1:])}, "
            "need (n, n) and (n, m)"
        )
    m = B.shape[2]
    names = state_names or tuple(f"e{k + 1}" for k in range(n))
    inputs = input_names or tuple(f"u_e{k + 1}" for k in range(m))
    if len(names) != n or len(inputs) != m:
        raise SpecError(
            f"state_names / input_names: {len(names)} / {len(inputs)} names "
            f"for n = {n}, m = {m}"
        )
    if tau is not None:
        tau = _limits("tau", tau, m)
    return ErrorModel(
        A=A,
        B_plant=B,
        state_names=tuple(names),
        input_names=tuple(inputs),
        kind="lo-time",
        covers=(
            f"the LO model (9.6) over t in [{t0:g}, {te:g}] s is exact at its r = {r} "
            "samples t_i only; between them the triangular blend of two neighbours "
            "is a chord of A(t), B(t) (see ErrorDesign.between_margin, a sample "
            "check, no proof)"
        ),
        source=source,
        t=times,
        tau=tau,
    )


@dataclass(frozen=True, slots=True)
class SenlBounds:
    """The bounds (9.7) of the time-varying entries theta_k(t) of A(t), B(t)."""

    names: tuple[str, ...]
    lo: Array
    hi: Array
    t_min: Array
    """(p,) time of each minimum [s]."""
    t_max: Array
    """(p,) time of each maximum [s]."""

    @property
    def r(self) -> int:
        """Number of vertex systems, 2^#theta (Thm 9.2.2)."""
        return 2 ** len(self.names)


def senl_bounds(
    theta_of_t: Callable[[Array], Array] | Array,
    t: Array,
    names: tuple[str, ...] | None = None,
) -> SenlBounds:
    """Thm 9.2.2, (9.7): max and min of each theta_k(t) over the trajectory.

    Parameters
    ----------
    theta_of_t : callable or array
        theta(t) (K,) -> (K, p), or its samples (K, p) on ``t``.
    t : (K,) float
        The trajectory's time grid [s] (the bounds are the grid's extremes: a
        dense grid, as the trajectory itself is sampled).
    names : optional
        Default ``theta1..thetap``.
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    if tt.size < 2 or not np.all(np.isfinite(tt)):
        raise SpecError(f"t: got {tt.size} times; need >= 2 finite times [s]")
    th = np.asarray(theta_of_t(tt) if callable(theta_of_t) else theta_of_t, dtype=float)
    if th.ndim == 1:
        th = th[:, None]
    if th.shape[0] != tt.size:
        raise SpecError(
            f"theta_of_t: {th.shape[0]} rows for {tt.size} times; need (K, p)"
        )
    if not np.all(np.isfinite(th)):
        raise SpecError("theta_of_t: non-finite values along the trajectory")
    p = th.shape[1]
    nm = names or tuple(f"theta{k + 1}" for k in range(p))
    if len(nm) != p:
        raise SpecError(f"names: {len(nm)} names for {p} nonlinearities")
    i_lo, i_hi = np.argmin(th, axis=0), np.argmax(th, axis=0)
    return SenlBounds(
        names=tuple(nm),
        lo=th[i_lo, np.arange(p)],
        hi=th[i_hi, np.arange(p)],
        t_min=tt[i_lo],
        t_max=tt[i_hi],
    )


def senl_error_model(
    A_of_theta: Callable[[Array], Array],
    B_of_theta: Callable[[Array], Array],
    bounds: SenlBounds,
    state_names: tuple[str, ...],
    input_names: tuple[str, ...],
    order: str = "min-first",
    tau: Array | None = None,
    source: str = "Thm 9.2.2, (9.7)",
) -> ErrorModel:
    """Thm 9.2.2: the 2^p vertex systems of A(theta), B(theta) on the bounds (9.7).

    ``A_of_theta`` / ``B_of_theta``: theta (N, p) -> (N, n, n) / (N, n, m), the
    plant's Jacobians with the varying entries as theta (e.g. a Plant's A_of /
    B_of, Ex. 9.2.1). Vertex i takes, for theta_k, bit k of i (first theta
    fastest): 0 -> min for ``order="min-first"`` (max for "max-first"), as
    ``tsstudio.model.sector``.
    """
    if order not in ("min-first", "max-first"):
        raise SpecError(f"order: got {order!r}, use 'min-first' or 'max-first'")
    p = len(bounds.names)
    r = 2**p
    bits = (np.arange(r)[:, None] >> np.arange(p)[None, :]) & 1
    first, second = (
        (bounds.lo, bounds.hi) if order == "min-first" else (bounds.hi, bounds.lo)
    )
    theta_v = np.where(bits == 0, first[None, :], second[None, :])
    A = np.asarray(A_of_theta(theta_v), dtype=float)
    B = np.asarray(B_of_theta(theta_v), dtype=float)
    rng = ", ".join(
        f"{k} in [{lo:.4g}, {hi:.4g}]"
        for k, lo, hi in zip(bounds.names, bounds.lo, bounds.hi, strict=True)
    )
    return ErrorModel(
        A=A,
        B_plant=B,
        state_names=tuple(state_names),
        input_names=tuple(input_names),
        kind="se-nl",
        covers=(
            f"exact for every error e along any premise path with {rng} "
            "(Thm 9.2.2: the trajectory's bounds (9.7))"
        ),
        source=source,
        tau=None if tau is None else _limits("tau", tau, B.shape[2]),
        theta_names=bounds.names,
        theta_lo=np.asarray(bounds.lo, dtype=float),
        theta_hi=np.asarray(bounds.hi, dtype=float),
    )


def senl_from_path(
    A_of_t: MatrixPath,
    B_of_t: MatrixPath,
    t: Array,
    *,
    tol: float = 1e-9,
    state_names: tuple[str, ...] | None = None,
    input_names: tuple[str, ...] | None = None,
    tau: Array | None = None,
    source: str = "Thm 9.2.2, (9.7)",
) -> ErrorModel:
    """Thm 9.2.2 on a sampled path: every varying entry of A(t), B(t) is a theta_k.

    Parameters
    ----------
    A_of_t, B_of_t : callable or array
        The plant's Jacobians along the trajectory, a callable t -> matrix or
        samples (K, ., .) on ``t``.
    t : (K,) float
        The trajectory's time grid [s]; the bounds (9.7) are the extremes on it.
    tol : float
        An entry whose range over the grid is <= tol (absolute) is constant (its
        mean is used) and is no nonlinearity.

    Returns
    -------
    ErrorModel
        kind "se-nl", r = 2^p vertices (p varying entries, min-first, first
        entry fastest; names ``A[i,j]`` / ``B[i,j]``, 0-based), exact for the
        whole path (every value lies inside the bounds).
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    if tt.size < 2 or not np.all(np.isfinite(tt)) or np.any(np.diff(tt) <= 0):
        raise SpecError(f"t: got {tt.size} times; need >= 2 finite increasing times")
    A = _sample_path("A_of_t", A_of_t, tt, None)
    B = _sample_path("B_of_t", B_of_t, tt, None)
    n = A.shape[1]
    if A.shape[1:] != (n, n) or B.shape[1] != n:
        raise SpecError(
            f"A_of_t / B_of_t: shapes {list(A.shape[1:])} / {list(B.shape[1:])}, "
            "need (n, n) and (n, m)"
        )
    m = B.shape[2]
    flat = np.concatenate([A.reshape(len(tt), -1), B.reshape(len(tt), -1)], axis=1)
    span = flat.max(axis=0) - flat.min(axis=0)
    vary = np.flatnonzero(span > tol)
    if vary.size > 12:
        raise SpecError(
            f"A_of_t / B_of_t: {vary.size} entries vary, r = 2^{vary.size} vertices; "
            "at most 12 (use lo_error_model, Thm 9.2.1)"
        )
    names = tuple(
        f"A[{k // n},{k % n}]"
        if k < n * n
        else f"B[{(k - n * n) // m},{(k - n * n) % m}]"
        for k in vary
    )
    bounds = senl_bounds(flat[:, vary], tt, names)
    base = flat.mean(axis=0)

    def build(th: Array) -> Array:
        out = np.repeat(base[None], th.shape[0], axis=0)
        out[:, vary] = th
        return out

    def A_of(th: Array) -> Array:
        return build(th)[:, : n * n].reshape(-1, n, n)

    def B_of(th: Array) -> Array:
        return build(th)[:, n * n :].reshape(-1, n, m)

    sn = state_names or tuple(f"e{k + 1}" for k in range(n))
    un = input_names or tuple(f"u_e{k + 1}" for k in range(m))
    return senl_error_model(A_of, B_of, bounds, sn, un, tau=tau, source=source)


def ex_9_2_1_spec(
    u_max: float = 1.0, alpha: float = 0.0, **changes: object
) -> DesignSpec:
    """Ex. 9.2.1 as a DesignSpec that synthesises: x1T in [0, 1], x2T in [1, 2].

    theta1 = x1T^2 + 1 in [1, 2], theta2 = x1T + x2T in [1, 3], r = 4
    (methods-tracking O9). The premises are the reference's states
    (exogenous): the verification samples premise values inside the bounds,
    not the error state (docs/decisions.md §11.e).
    """
    from tsstudio.synthesis.design import DesignSpec

    kw: dict[str, object] = dict(
        plant="textbook/ex-9.2.1",
        uod={"x1T": (0.0, 1.0), "x2T": (1.0, 2.0)},
        u_max=[float(u_max)],
        alpha=float(alpha),
        title="Example 9.2.1: SE-NL error dynamics over the trajectory's bounds",
        mc_runs=100,
        samples=20_000,
    )
    kw.update(changes)
    return DesignSpec(**kw)


# -- designs ----------------------------------------------------------------------


@dataclass(frozen=True)
class ErrorDesign:
    """A DA design on an error model, and what its verdict covers.

    ``design.verification`` is the pipeline's verdict on the T-S error model
    (its vertices and blends); ``covers`` says what that model is exact for.
    For an LO model ``between_margin`` is the smallest spare decay rate
    -lambda_max(Q^-1/2 (X Q + Q X^T + alpha Q) Q^-1/2) [1/s] of the blended
    controller on the true A(t), B(t) at ``between_samples`` times in [t0, te]
    (unsaturated loop; a sample check, not a proof between the samples), None
    when no A(t), B(t) was given.
    """

    model: ErrorModel
    design: Design
    covers: str
    between_margin: float | None = None
    between_samples: int = 0

    @property
    def verdict(self) -> str:
        """The pipeline's verdict on the T-S error model ("unverified": none)."""
        ver = getattr(self.design, "verification", None)
        return "unverified" if ver is None else ver.verdict

    @property
    def between_decay(self) -> float | None:
        """alpha + between_margin: the decay rate of V the sampled A(t) keep [1/s]."""
        if self.between_margin is None:
            return None
        return float(self.design.alpha) + self.between_margin

    def reasons(self) -> tuple[str, ...]:
        """The verdict's reasons, what it covers, and the check between samples."""
        ver = getattr(self.design, "verification", None)
        out = list(ver.reasons) if ver is not None else []
        out.append(f"covers: {self.covers}")
        if self.between_margin is not None:
            held = "keeps" if self.between_margin > 0 else "does NOT keep"
            out.append(
                f"between samples: the blended controller on A(t), B(t) {held} "
                f"the decay alpha = {float(self.design.alpha):.4g} at "
                f"{self.between_samples} times (spare {self.between_margin:.3g} 1/s, "
                f"V' <= {-self.between_decay:.3g} V; unsaturated, sampled, no proof)"
            )
        return tuple(out)


def design_error(
    model: ErrorModel,
    u_max: Array,
    udot_max: Array | None = None,
    alpha: float = 0.0,
    *,
    A_of_t: Callable[[float], Array] | None = None,
    B_of_t: Callable[[float], Array] | None = None,
    between_samples: int = 201,
    feedforward_max: Array | None = None,
    feedforward_rate_max: Array | None = None,
    **changes: object,
) -> ErrorDesign:
    """Synthesise and verify a DA design on ``model`` (``ErrorModel.spec``).

    ``u_max`` / ``udot_max`` are the error's share of the limits; or, with
    ``feedforward_max`` / ``feedforward_rate_max`` (the feedforward's limits,
    e.g. (12.17)/(12.18)), the whole limits, split statically by (2.50):
    u_e,max = u_max - u_T,max (Assumption 2.4.1). For an LO model give
    ``A_of_t`` / ``B_of_t`` (the plant's Jacobians) to get the margin between
    the samples.
    """
    from tsstudio.synthesis.pipeline import synthesize

    if feedforward_max is not None:
        u_max = _split("u_max", u_max, "feedforward_max", feedforward_max, model.m)
    if feedforward_rate_max is not None:
        if udot_max is None:
            raise SpecError(
                "feedforward_rate_max: needs udot_max (the whole rate limits)"
            )
        udot_max = _split(
            "udot_max", udot_max, "feedforward_rate_max", feedforward_rate_max, model.m
        )
    spec = model.spec(u_max, udot_max, alpha, **changes)
    design = synthesize(spec)
    margin = None
    if model.kind == "lo-time" and A_of_t is not None and B_of_t is not None:
        margin = between_margin(model, design, A_of_t, B_of_t, between_samples)
    return ErrorDesign(
        model=model,
        design=design,
        covers=model.covers,
        between_margin=margin,
        between_samples=between_samples if margin is not None else 0,
    )


def _split(name: str, total: Array, ff_name: str, ff: Array, m: int) -> Array:
    """(2.50): the error's share total - feedforward, > 0 (Assumption 2.4.1)."""
    tot = _limits(name, total, m)
    f = np.atleast_1d(np.asarray(ff, dtype=float))
    if f.shape != (m,) or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise SpecError(f"{ff_name}: got {f.tolist()}, need {m} finite values >= 0")
    share = tot - f
    if np.any(share <= 0):
        k = int(np.argmax(share <= 0))
        raise SpecError(
            f"{ff_name}[{k}] = {f[k]:g}: leaves no share of {name}[{k}] = {tot[k]:g} "
            "for the error (Assumption 2.4.1 needs feedforward < limit)"
        )
    return share


def between_margin(
    model: ErrorModel,
    design: Design,
    A_of_t: Callable[[float], Array],
    B_of_t: Callable[[float], Array],
    samples: int = 201,
) -> float:
    """Smallest spare decay rate of the blended controller on the true A(t), B(t).

    At ``samples`` times in [t0, te]: X(t) = A_hat(t) + B_hat (K + T F(t))
    (or A(t) + B(t) F(t)), F(t) = sum_i h_i(t) F_i, margin -lambda_max of
    Q^-1/2 (X Q + Q X^T + alpha Q) Q^-1/2 with Q = eta0 P^-1 [1/s]. Positive:
    the LMI's decay claim holds for the linearisation at every sampled t (the
    unsaturated loop); a sample check, not a proof between the samples.
    """
    if model.t is None:
        raise SpecError("between_margin: needs an LO model over time (lo_error_model)")
    ts = np.linspace(float(model.t[0]), float(model.t[-1]), int(samples))
    h = model.weights(ts)
    F = np.einsum("kr,rmn->kmn", h, np.asarray(design.gains, dtype=float))
    Q = design.level.eta0 * np.linalg.inv(design.P)
    w, U = np.linalg.eigh(0.5 * (Q + Q.T))
    Si, S = (U / np.sqrt(w)) @ U.T, (U * np.sqrt(w)) @ U.T
    alpha = float(design.alpha)
    worst = np.inf
    for k, t in enumerate(ts):
        one = ErrorModel(
            A=np.asarray(A_of_t(float(t)), dtype=float)[None],
            B_plant=np.asarray(B_of_t(float(t)), dtype=float)[None],
            state_names=model.state_names,
            input_names=model.input_names,
            kind="lti",
            covers="",
            source="",
            tau=model.tau,
        )
        X = Si @ one.closed_loop(F[k])[0] @ S
        M = X + X.T + alpha * np.eye(X.shape[0])
        worst = min(worst, float(-np.linalg.eigvalsh(M)[-1]))
    return worst


# -- Ch. 12 error models -------------------------------------------------------------


def vtol_jacobians(x: Array, u: Array, eps: float = 0.5) -> tuple[Array, Array]:
    """df/dx (6, 6) and df/du (6, 2) of (12.14) at a state x (12.20 order) and u."""
    x = np.asarray(x, dtype=float)
    th = float(x[4])
    s, c = np.sin(th), np.cos(th)
    u1, u2 = float(u[0]), float(u[1])
    A = np.zeros((6, 6))
    A[0, 1] = A[2, 3] = A[4, 5] = 1.0
    A[1, 4] = -u1 * c - eps * u2 * s
    A[3, 4] = -u1 * s + eps * u2 * c
    B = np.zeros((6, 2))
    B[1] = (-s, eps * c)
    B[3] = (c, eps * s)
    B[5] = (0.0, 1.0)
    return A, B


VTOL_ERROR_NAMES = ("e_x", "e_x_dot", "e_y", "e_y_dot", "e_theta", "e_theta_dot")
"""(12.20): e = [x_T - x, xd_T - xd, y_T - y, yd_T - yd, th_T - th, thd_T - thd]."""


def vtol_error_model(
    traj: object, r: int = 11, params: object | None = None
) -> ErrorModel:
    """(12.19)/(12.20): the VTOL's LO error model along a trajectory, with the actuator.

    Parameters
    ----------
    traj : VtolTrajectory
        ``tsstudio.tracking.vtol.evasive_trajectory()`` (t_e = 10 s): its
        coefficients are evaluated exactly at the r sample times.
    r : int
        Equidistant time samples (Thm 9.2.1), 11 in Sec. 12.3.
    params : VtolParams, optional
        Table 12.2 (default).

    Returns
    -------
    ErrorModel
        8 states e_hat = [e (12.20); u_e] with u_e = u - u_T (the studio's
        convention, §1), input v_e = v - v_T, tau = 10 1/s.
    """
    from tsstudio.plants.vtol import VtolParams
    from tsstudio.tracking.vtol import evaluate

    p = params if params is not None else VtolParams()
    t_e = float(getattr(traj, "t_e", np.nan))
    _check_interval(0.0, t_e, r)
    times = np.linspace(0.0, t_e, int(r))
    out = evaluate(traj.coefficients, t_e, times, p)
    A = np.zeros((int(r), 6, 6))
    B = np.zeros((int(r), 6, 2))
    for k in range(int(r)):
        A[k], B[k] = vtol_jacobians(out["x"][:, k], out["u"][:, k], p.eps)
    return ErrorModel(
        A=A,
        B_plant=B,
        state_names=VTOL_ERROR_NAMES,
        input_names=("u_e1", "u_e2"),
        kind="lo-time",
        covers=(
            f"the LO model (12.19) over t in [0, {t_e:g}] s is exact at its r = {r} "
            "samples only (the linearisation (9.1) of (12.14) along the trajectory)"
        ),
        source="Sec. 12.3, (12.19)/(12.20), Thm 9.2.1",
        t=times,
        tau=np.full(2, float(p.tau)),
    )


def project_gain(F_thesis: Array, n: int = 6) -> Array:
    """A gain on [e; u_T - u] (thesis) as v_e = -F e_hat -> the studio's F_p.

    The thesis's v_e = v_T - v = -F [e; u_T - u] is v = v_T + F (x_hat_T -
    x_hat); in the studio's coordinates e_hat = [e; u - u_T], v_e = v - v_T it
    is v_e = F_p e_hat with F_p = F diag(I_n, -I_m). ``ErrorModel.closed_loop``
    takes F_p.
    """
    F = np.asarray(F_thesis, dtype=float)
    if F.ndim != 2 or F.shape[1] <= n:
        raise SpecError(
            f"F_thesis: shape {list(F.shape)}, need (m, n + m) with n = {n}"
        )
    D = np.ones(F.shape[1])
    D[n:] = -1.0
    return F * D[None, :]


def vtol_command(
    x_hat: Array, x_hat_T: Array, v_T: Array, F: Array = VTOL_F_12_21
) -> Array:
    """v = v_T + F (x_hat_T - x_hat): the gain (12.21) with the sign of C12-4.

    ``x_hat`` / ``x_hat_T``: (..., 8) the aircraft's and the reference's
    [x (12.20 order); u]; ``v_T`` (..., 2). The actuator inputs v, unsaturated
    (the loop's saturations (3.10) come after).
    """
    xh = np.asarray(x_hat, dtype=float)
    xt = np.asarray(x_hat_T, dtype=float)
    F = np.asarray(F, dtype=float)
    if xh.shape[-1] != F.shape[1] or xt.shape[-1] != F.shape[1]:
        raise SpecError(
            f"x_hat / x_hat_T: last axis {xh.shape[-1]} / {xt.shape[-1]}, "
            f"need {F.shape[1]}"
        )
    return np.asarray(v_T, dtype=float) + (xt - xh) @ F.T


def pendulum_error_model(params: object | None = None) -> ErrorModel:
    """(12.1): the pendulum's LTI error model, e' = A e + B u_e (one vertex).

    A, b: the linearisation at the upright position (``plants.pendulum.linearised``,
    O11), states [phi, x, x_dot, phi_dot]. ``B_plant`` is b; the error input
    matrix in the studio's convention (u = u_T + u_e) is ``B = -b``. A gain
    f designed on (A, b) for the thesis's u_e = u_T - u is -f here.
    """
    from tsstudio.plants.pendulum import linearised

    A, b = linearised(params)
    return ErrorModel(
        A=np.asarray(A, dtype=float)[None],
        B_plant=np.asarray(b, dtype=float)[None],
        state_names=("e_phi", "e_x", "e_x_dot", "e_phi_dot"),
        input_names=("u_e",),
        kind="lti",
        covers=(
            "the linearisation (12.1) at the upright position: exact for the "
            "linear model; the nonlinear pendulum only near it"
        ),
        source="Sec. 12.1, (12.1)",
    )
