"""Algorithm 8.2.1: a piecewise flat trajectory through waypoints (thesis Sec. 8.2).

The plant is a set of m decoupled linear SISO flat subsystems (one per waypoint
component Gamma_l, each with a pure-integrator position state) whose virtual
inputs u~ = (u~_1, ..., u~_m) reach the real inputs through u = G u~ (for the
Ballbot G = T2^-1 restricted to u~_3 = 0, (12.7)-(12.9)). Constraints are bounds
|c^T v| <= limit on the stacked vector v = [x_1; ...; x_m; u], so coupled input
limits are handled jointly.

The cleaned algorithm (methods-tracking §3.1, docs/decisions.md §11):

* V_0 = V_w = 0; for i = 1..w-1 the auxiliary piece Gamma_{i-1} (velocity
  V_{i-1}) -> Gamma_{i+1} (rest) (8.7) is timed by BISECT (8.8), and for every
  component that is monotone through Gamma_i the waypoint velocity V_{i,l} is the
  velocity of the *state* x_l on that piece when it crosses Gamma_{i,l} (8.9);
  other components get V_{i,l} = 0;
* V_i is scaled down so that its stationary motion uses at most 90 % of every
  limit (the printed algorithm can otherwise produce infeasible waypoints);
* piece i (Gamma_{i-1}, V_{i-1}) -> (Gamma_i, V_i) is timed by BISECT; the final
  piece i = w, which the printed algorithm omits, is timed too.

BISECT (8.8): t(0) = 0, t(1) = T0, doubled while violated; then
t(k+1) = t(k) +- |t(k) - t(k-1)| / 2 (up if violated, down if kept) until the peak
use of the limits lies in [0.95, 1] or k = chi; the shortest kept t is returned.
Constraints are checked on ``grid`` equidistant points per piece, vectorised.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tsstudio.errors import SpecError
from tsstudio.tracking.flatness import (
    FlatSystem,
    boundary_flat,
    flat_system,
    hermite_coefficients,
    poly_derivatives,
    states_inputs,
)

Array = np.ndarray

__all__ = [
    "BALLBOT_T2",
    "BALLBOT_WAYPOINTS",
    "TABLE_12_1",
    "THESIS_FLAT_COEFFICIENT",
    "Constraint",
    "FlatPlant",
    "Piece",
    "TrajectoryResult",
    "algorithm_821",
    "ballbot_plant",
    "bisect_time",
    "check_waypoints",
    "replan",
    "sample",
    "split_limits",
    "state_at",
]

BALLBOT_T2 = np.array([[0.0, 1.0, -1.0], [2.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
"""The Ballbot's input map u~ = T2 u (12.9)."""

BALLBOT_WAYPOINTS = np.array(
    [[-2.0, 0.0], [0.0, 4.0], [5.0, 10.0], [10.0, 5.0], [12.0, 0.0]]
)
"""Waypoints (12.11) Gamma_i = [x, y] in m (gamma = 0 throughout, u~_3 = 0)."""

THESIS_FLAT_COEFFICIENT = 0.35
"""Thesis-reported (12.10): y_f1 = x + 0.35 beta, y_f2 = y - 0.35 alpha. Never used:
Ex. 2.5.1 on the matrices gives 0.30184 (O18), shown beside it."""

TABLE_12_1 = {
    "algorithm_821": {"transition_time": 44.93, "computation_time": 0.76},
    "pattern_search": {"transition_time": 43.25, "computation_time": 279.92},
}
"""Thesis-reported Table 12.1 [s] (Intel Core i5-3230M, MATLAB)."""


@dataclass(frozen=True)
class Constraint:
    """|weights . v| <= limit on the stacked v = [x_1; ...; x_m; u] (8.6), or on
    [v; v_dot] when the plant has rate limits (``FlatPlant.order`` = 1)."""

    name: str
    weights: Array
    limit: float


@dataclass(frozen=True)
class FlatPlant:
    """Decoupled SISO flat subsystems sharing coupled constraints.

    Attributes
    ----------
    subsystems : one FlatSystem per waypoint component.
    pos_index : the position state of each subsystem (a pure integrator: its
        column of A is zero), lead of its flat output.
    state_names : names of the stacked states.
    input_map : (n_u, m) G with u = G u~.
    input_names : names of the real inputs.
    constraints : the limits ĉ(x_T, u_T) <= 0 as bounds.
    order : 0 when the constraints act on v = [x; u]; 1 when they act on
        [v; v_dot] (rate limits such as |u_dot_T| <= u_dot_T,max (12.18)); u_dot
        needs y_f^(n+1), which the degree-(2n+1) pieces have. The pieces fix
        y_f^(0..n) at their ends only, so u_dot_T may jump at a joint (C^1
        only, where the rate law (10.15) asks C^2, Assumption 10.2.3; on the
        presets the jumps are about 1e-3 V/s).
    """

    subsystems: tuple[FlatSystem, ...]
    pos_index: tuple[int, ...]
    state_names: tuple[str, ...]
    input_map: Array
    input_names: tuple[str, ...]
    constraints: tuple[Constraint, ...]
    order: int = 0

    @property
    def m(self) -> int:
        """Number of flat outputs (waypoint components)."""
        return len(self.subsystems)

    @property
    def n_states(self) -> int:
        """Number of stacked states."""
        return sum(fs.n for fs in self.subsystems)

    @property
    def n_v(self) -> int:
        """Length of v = [x; u]."""
        return self.n_states + len(self.input_names)

    def constraint_matrix(self) -> tuple[Array, Array]:
        """(C, limits): stacked constraint rows (over v, or [v; v_dot]) and limits."""
        C = np.vstack([c.weights for c in self.constraints])
        return C, np.array([c.limit for c in self.constraints])

    def with_constraints(self, constraints: tuple[Constraint, ...]) -> FlatPlant:
        """The same subsystems with other constraints (same ``order``)."""
        return FlatPlant(
            self.subsystems,
            self.pos_index,
            self.state_names,
            self.input_map,
            self.input_names,
            tuple(constraints),
            self.order,
        )


@dataclass(frozen=True)
class Piece:
    """One polynomial piece: flat outputs p_l(s), s = (t - t0)/duration (2.56)."""

    t0: float
    duration: float
    coefficients: tuple[Array, ...]
    v_start: Array
    v_end: Array
    peak: Array


@dataclass(frozen=True)
class TrajectoryResult:
    """Output of Algorithm 8.2.1.

    Attributes
    ----------
    pieces : the w pieces with their start times, durations and coefficients.
    waypoints : (w + 1, m) the waypoints.
    velocities : (w + 1, m) the waypoint velocities Gamma_dot_i*.
    total_time : sum of the durations [s].
    peak : (n_c,) the largest |c . v| / limit over all pieces (grid of the run).
    constraint_names : names matching ``peak``.
    compute_time : wall time of the run [s].
    clamped : indices of waypoints whose velocity the 90 % clamp scaled down.
    bisections : number of constraint evaluations.
    """

    pieces: tuple[Piece, ...]
    waypoints: Array
    velocities: Array
    total_time: float
    peak: Array
    constraint_names: tuple[str, ...]
    compute_time: float
    clamped: tuple[int, ...] = field(default=())
    bisections: int = 0


# ----------------------------------------------------------------------------------
# plant construction


def make_plant(
    subsystems: list[tuple[Array, Array, int]],
    input_map: Array,
    state_names: tuple[str, ...],
    input_names: tuple[str, ...],
    state_limits: dict[str, float],
    input_limits: dict[str, float],
    rate_limits: dict[str, float] | None = None,
) -> FlatPlant:
    """A FlatPlant from (A_l, b_l, position index) triples and bound dictionaries.

    ``rate_limits`` bounds |d/dt| of inputs (or states) by name; the constraint is
    named ``<name>_dot`` and the plant gets ``order`` 1.
    """
    flats: list[FlatSystem] = []
    pos: list[int] = []
    for l, (A, b, p) in enumerate(subsystems):
        fs = flat_system(A, b, lead=p, field=f"subsystems[{l}]")
        if np.any(np.abs(fs.A[:, p]) > 0.0):
            raise SpecError(
                f"subsystems[{l}]: state {p} must be a pure integrator (its column of "
                "A must be zero) to be a waypoint position"
            )
        flats.append(fs)
        pos.append(int(p))
    n_x = sum(fs.n for fs in flats)
    G = np.asarray(input_map, dtype=float)
    if G.shape != (len(input_names), len(flats)):
        raise SpecError(
            f"input_map: shape must be ({len(input_names)}, {len(flats)}), "
            f"got {G.shape}"
        )
    if len(state_names) != n_x:
        raise SpecError(f"state_names: {n_x} names needed, got {len(state_names)}")
    rates = dict(rate_limits or {})
    order = 1 if rates else 0
    n_v = n_x + len(input_names)
    names = (*state_names, *input_names)
    cons: list[Constraint] = []
    for kind, limits, deriv in (
        ("state", state_limits, 0),
        ("input", input_limits, 0),
        ("rate", rates, 1),
    ):
        for name, lim in limits.items():
            pool = state_names if kind == "state" else input_names
            if kind == "rate":
                pool = names
            if name not in pool:
                raise SpecError(f"constraints[{name!r}]: no such {kind} in {pool}")
            w = np.zeros((order + 1) * n_v)
            w[deriv * n_v + names.index(name)] = 1.0
            label = f"{name}_dot" if deriv else name
            cons.append(Constraint(label, w, float(lim)))
    for c in cons:
        if not (np.isfinite(c.limit) and c.limit > 0.0):
            raise SpecError(
                f"constraints[{c.name!r}]: limit must be a finite number > 0, "
                f"got {c.limit}"
            )
    return FlatPlant(
        tuple(flats),
        tuple(pos),
        tuple(state_names),
        G,
        tuple(input_names),
        tuple(cons),
        order,
    )


def split_limits(plant: FlatPlant, rho: float) -> tuple[FlatPlant, dict[str, float]]:
    """The 2-DOF split (2.50)/(2.51) of every limit with rho (Assumption 2.4.1).

    The trajectory gets varpi_T,max = rho varpi_max, the error loop
    varpi_e,max = varpi_max - varpi_T,max.

    Returns
    -------
    (plant with the trajectory's limits, {constraint name: error limit})
    """
    if not (np.isfinite(rho) and 0.0 < rho < 1.0):
        raise SpecError(f"rho: must be in (0, 1) (2.51), got {rho}")
    cons = tuple(
        Constraint(c.name, c.weights, rho * c.limit) for c in plant.constraints
    )
    err = {c.name: c.limit - rho * c.limit for c in plant.constraints}
    return plant.with_constraints(cons), err


def ballbot_subsystems(d_rot: float) -> tuple[tuple[Array, Array], tuple[Array, Array]]:
    """The decoupled subsystems (12.7)-(12.9) from ``planar_matrices(d_rot)``.

    x1 = [x, beta, x_dot, beta_dot] driven by u~1, x2 = [y, alpha, y_dot, alpha_dot]
    driven by u~2, with u = T2^-1 u~ and u~3 = 0 (gamma_T = 0).

    Returns
    -------
    ((A1, b1), (A2, b2))
    """
    from tsstudio.plants.ballbot import planar_matrices

    A, B = planar_matrices(d_rot)  # PCU order [x, y, alpha, beta, x_dot, y_dot, ...]
    G = np.linalg.inv(BALLBOT_T2)[:, :2]
    Bt = B @ G
    out = []
    for idx, k in (([0, 3, 4, 7], 0), ([1, 2, 5, 6], 1)):
        Ak = A[np.ix_(idx, idx)]
        off = np.delete(A[np.ix_(idx, range(8))], idx, axis=1)
        if (
            np.max(np.abs(off)) > 1e-12
            or np.max(np.abs(np.delete(Bt[idx], k, 1))) > 1e-9
        ):
            raise SpecError(
                f"d_rot: the planar model does not decouple (subsystem {k + 1})"
            )
        out.append((Ak, Bt[idx, k]))
    return out[0], out[1]


def ballbot_plant(
    d_rot: float = 0.1, tilt_limit: float = np.deg2rad(10.0), u_limit: float = 8.0
) -> FlatPlant:
    """The Ballbot for Ch. 12: subsystems (12.7)-(12.9), constraints (12.12).

    Parameters
    ----------
    d_rot : rotational damping [N m s]; 0.1 (VCU, (C.6)) reproduces Table 12.1,
        0.8 (PCU, (C.4)) is what the text cites (docs/decisions.md §11).
    tilt_limit : |alpha_T|, |beta_T| <= 10 deg.
    u_limit : |u_k,T| <= 8 V = (2/3) u_max.
    """
    if not (np.isfinite(d_rot) and d_rot >= 0.0):
        raise SpecError(f"d_rot: must be a finite number >= 0 N m s, got {d_rot}")
    (A1, b1), (A2, b2) = ballbot_subsystems(d_rot)
    return make_plant(
        [(A1, b1, 0), (A2, b2, 0)],
        np.linalg.inv(BALLBOT_T2)[:, :2],
        ("x", "beta", "x_dot", "beta_dot", "y", "alpha", "y_dot", "alpha_dot"),
        ("u1", "u2", "u3"),
        {"alpha": tilt_limit, "beta": tilt_limit},
        {"u1": u_limit, "u2": u_limit, "u3": u_limit},
    )


# ----------------------------------------------------------------------------------
# pieces


def _flat_boundary(fs: FlatSystem, pos: int, gamma: float, v: float) -> Array:
    """(y_f, ..., y_f^(n)) of the stationary motion through position gamma at speed v.

    x(t) = Psi^-1 [y, v, 0, ..., 0]^T with Psi^-1 e_1 = e_pos (the position is a
    pure integrator), so the position state is y + (Psi^-1)[pos, 1] v.
    """
    y = np.zeros(fs.n + 1)
    y[0] = gamma - fs.Psi_inv[pos, 1] * v
    if fs.n > 1:
        y[1] = v
    return y


def _piece_coefficients(
    plant: FlatPlant,
    g0: Array,
    v0: Array,
    g1: Array,
    v1: Array,
    T: float,
    start: tuple[Array, ...] | None = None,
) -> tuple[Array, ...]:
    out = []
    for l, fs in enumerate(plant.subsystems):
        p = plant.pos_index[l]
        y0 = start[l] if start is not None else _flat_boundary(fs, p, g0[l], v0[l])
        y1 = _flat_boundary(fs, p, g1[l], v1[l])
        out.append(hermite_coefficients(y0, y1, T))
    return tuple(out)


def _stack(
    plant: FlatPlant, coeffs: tuple[Array, ...], T: float, s: Array | int
) -> Array:
    """Stacked v = [x_1; ...; x_m; u] (N_v, K) of a piece on the grid s, followed
    by v_dot when the plant has rate limits (``order`` 1): states_inputs is linear,
    so v_dot is the same map applied to the derivatives shifted by one."""
    rows: list[list[Array]] = [[] for _ in range(2 * (plant.order + 1))]
    for fs, p in zip(plant.subsystems, coeffs, strict=True):
        Y = poly_derivatives(p, T, fs.n + plant.order, s)
        for d in range(plant.order + 1):
            x, u = states_inputs(fs, Y[d:])
            rows[2 * d].append(x)
            rows[2 * d + 1].append(u)
    out = []
    for d in range(plant.order + 1):
        out += [*rows[2 * d], plant.input_map @ np.vstack(rows[2 * d + 1])]
    return np.vstack(out)


def _ratios(plant: FlatPlant, v: Array) -> Array:
    C, lim = plant.constraint_matrix()
    return np.max(np.abs(C @ v), axis=1) / lim


def bisect_time(
    ratio_of: Callable[[float], Array],
    names: tuple[str, ...],
    T0: float = 20.0,
    chi: int = 30,
    band: tuple[float, float] = (0.95, 1.0),
    max_doublings: int = 12,
    what: str = "piece",
    fallback: bool = False,
) -> tuple[float, Array, int]:
    """BISECT (8.8): the shortest duration whose peak limit use is <= 1.

    Parameters
    ----------
    ratio_of : duration -> (n_c,) peak |c . v| / limit on the piece.
    names : constraint names for the error message.
    T0 : t(1) (Ballbot: 20 s); doubled while violated (halved instead when the
        first doubling makes the violation worse, which only a piece that starts
        in motion shows).
    chi : iteration cap.
    band : stop when the peak use lies in this band.
    max_doublings : give up after T0 * 2^max_doublings.
    fallback : when no duration keeps the constraints, return the tried duration
        with the smallest peak use instead of raising (used for the auxiliary
        piece of a replan, which only provides waypoint velocities).

    Returns
    -------
    (duration, ratios at it, number of evaluations)

    Raises
    ------
    SpecError
        When no duration up to T0 * 2^max_doublings keeps the constraints
        (an unreachable constraint); names the worst constraint.
    """
    t_prev, t = 0.0, float(T0)
    r0 = r = ratio_of(t)
    evals = 1
    d = 0
    factor = 2.0
    turned = False
    tried = [(float(_worst(r)), t, r)]
    while _worst(r) > band[1]:
        if d >= max_doublings:
            if not turned:
                # the first direction never got feasible: search the other one
                # (a piece between moving waypoints can get worse before better)
                turned, factor, t, r, d = True, 1.0 / factor, float(T0), r0, 0
                continue
            if fallback:
                _, tb, rb = min(tried, key=lambda e: e[0])
                return tb, rb, evals
            k = int(np.argmax(r))
            raise SpecError(
                f"constraints[{names[k]!r}]: unreachable on the {what}: no duration "
                f"between {T0 / 2**max_doublings:g} s and {T0 * 2**max_doublings:g} s "
                f"keeps it (the least use of a limit is "
                f"{min(e[0] for e in tried):.3g} times, at "
                f"{min(tried, key=lambda e: e[0])[1]:g} s)"
            )
        r_next = ratio_of(t * factor)
        evals += 1
        if d == 0 and not turned and _worst(r_next) > _worst(r):
            # a piece that starts moving (replanning) gets worse when longer: its
            # fixed start derivatives scale with T^k; search shorter durations
            # first (the other direction follows if this one fails)
            factor = 0.5
            r_next = ratio_of(t * factor)
            evals += 1
        t *= factor
        r = r_next
        d += 1
        tried.append((float(_worst(r)), t, r))
    best, best_r = t, r
    for k in range(1, chi + 1):
        if k > 1:
            r = ratio_of(t)
            evals += 1
        peak = float(_worst(r))
        kept = peak <= band[1]
        if kept and t <= best:
            best, best_r = t, r
        if (kept and peak >= band[0]) or k == chi:
            break
        step = 0.5 * abs(t - t_prev)
        t_prev, t = t, (t + step if not kept else t - step)
    return best, best_r, evals


# ----------------------------------------------------------------------------------
# Algorithm 8.2.1


WAYPOINT_MAX = 1e5
"""|waypoint coordinate| bound [m] (100 km: beyond every plant's workspace here, and
far below where the polynomial pieces' arithmetic overflows)."""


def _worst(r: Array) -> float:
    """The largest limit use, inf where any is NaN (an overflowed piece is not
    feasible: ``NaN > 1`` is False)."""
    r = np.asarray(r, dtype=float)
    return float(np.inf) if np.isnan(r).any() else float(np.max(r))


def check_waypoints(waypoints: Array, m: int) -> Array:
    """(w + 1, m) finite waypoints within ``WAYPOINT_MAX``, no two equal in a row,
    else a SpecError naming ``waypoints[i][j]`` or ``waypoints[i]``."""
    W = np.asarray(waypoints, dtype=float)
    if W.ndim != 2 or W.shape[1] != m or W.shape[0] < 2:
        raise SpecError(
            f"waypoints: need at least 2 waypoints of {m} coordinates, got "
            f"{W.shape[0] if W.ndim == 2 else 'none'}"
            + ("" if W.ndim == 2 and W.shape[1] == m else f" of shape {W.shape}")
        )
    bad = np.argwhere(~np.isfinite(W))
    if bad.size:
        i, j = bad[0]
        raise SpecError(f"waypoints[{i}][{j}]: must be a finite number, got {W[i, j]}")
    far = np.argwhere(np.abs(W) > WAYPOINT_MAX)
    if far.size:
        i, j = far[0]
        raise SpecError(
            f"waypoints[{i}][{j}] = {W[i, j]:g}: must lie in "
            f"[-{WAYPOINT_MAX:g}, {WAYPOINT_MAX:g}]"
        )
    for i in range(1, W.shape[0]):
        if np.all(W[i] == W[i - 1]):
            raise SpecError(
                f"waypoints[{i}]: equal to waypoints[{i - 1}] ({W[i].tolist()}); two "
                "equal waypoints in a row give no piece"
            )
    return W


def _stationary_peak(plant: FlatPlant, V: Array) -> float:
    """Peak limit use of the stationary motion with velocity V (position 0)."""
    xs, ut = [], []
    for l, fs in enumerate(plant.subsystems):
        y = _flat_boundary(fs, plant.pos_index[l], 0.0, V[l])
        x, u = states_inputs(fs, y[:, None])
        xs.append(x)
        ut.append(u)
    v = np.vstack([*xs, plant.input_map @ np.vstack(ut)])
    if plant.order:  # a stationary motion has constant states and inputs
        v = np.vstack([v, np.zeros_like(v)])
    return float(np.max(_ratios(plant, v)))


def algorithm_821(
    plant: FlatPlant,
    waypoints: Array,
    T0: float = 20.0,
    chi: int = 30,
    grid: int = 400,
    clamp: float = 0.9,
    band: tuple[float, float] = (0.95, 1.0),
    start: tuple[Array, Array] | None = None,
    auxiliary: str = "joint",
    velocities: Array | None = None,
    T0_first: float | None = None,
) -> TrajectoryResult:
    """Algorithm 8.2.1 with BISECT (8.8), the 90 % clamp and the final piece.

    Parameters
    ----------
    plant : the flat subsystems and constraints.
    waypoints : (w + 1, m) Gamma_0..Gamma_w; rest at both ends.
    T0 : t(1) of the bisection (Ballbot: 20 s, Sec. 12.2).
    chi : iteration cap of the bisection.
    grid : points per piece on which the constraints are checked.
    clamp : stationary motion at a waypoint uses at most this share of every limit.
    band : the bisection's stop band for the peak limit use.
    start : optional (x0, u0), the stacked state and real input at waypoints[0]
        (replanning from the current state, Sec. 8.2 pitfall 6); the first piece
        and the first auxiliary piece start there instead of at rest. Its
        position components must equal waypoints[0] (see ``replan``).
    auxiliary : "joint" (one auxiliary piece (8.7) for all components, all
        constraints together) or "per-component" (one per monotone component,
        the others at rest at Gamma_{i-1}; the literal reading of line 3; with a
        replan start it is not used for the first waypoint's components).
    velocities : optional (w + 1, m) waypoint velocities to keep (a replan through
        the same waypoints keeps the plan's); rows 1..w-1 replace lines 2-9 of
        the algorithm, rows 0 and w are ignored (the start's, and rest).
    T0_first : t(1) of the first piece's bisection (a replan: the time the plan
        had left for that piece), default ``T0``.

    When a piece is infeasible for every duration with the waypoint velocity
    the algorithm chose at its end (the auxiliary piece of line 5 does not see
    the next piece; pitfall 2), that velocity is halved until it is feasible,
    down to rest (always feasible from rest or a clamped stationary motion);
    ``TrajectoryResult.clamped`` lists those waypoints too.

    Returns
    -------
    TrajectoryResult

    Raises
    ------
    SpecError
        NaN or repeated waypoints (naming the waypoint), or an unreachable
        constraint (naming the constraint).
    """
    t_start = time.perf_counter()
    W = check_waypoints(waypoints, plant.m)
    if not (isinstance(grid, int) and grid >= 10):
        raise SpecError(f"grid: must be an integer >= 10, got {grid}")
    if not 0.0 < clamp < 1.0:
        raise SpecError(f"clamp: must be in (0, 1), got {clamp}")
    if not (np.isfinite(T0) and T0 > 0.0):
        raise SpecError(f"T0: must be a finite number > 0 s, got {T0}")
    if auxiliary not in ("joint", "per-component"):
        raise SpecError(
            f"auxiliary: must be 'joint' or 'per-component', got {auxiliary!r}"
        )
    names = tuple(c.name for c in plant.constraints)
    w = W.shape[0] - 1
    m = plant.m
    V = np.zeros((w + 1, m))
    fixed = velocities is not None
    if fixed:
        Vg = np.asarray(velocities, dtype=float)
        if Vg.shape != (w + 1, m) or not np.all(np.isfinite(Vg)):
            raise SpecError(
                f"velocities: need ({w + 1}, {m}) finite numbers, got {Vg.shape}"
            )
        V[1:w] = Vg[1:w]
    if T0_first is not None and not (np.isfinite(T0_first) and T0_first > 0.0):
        raise SpecError(f"T0_first: must be a finite number > 0 s, got {T0_first}")
    y_start = None
    if start is not None:
        y_start, V[0] = _start_flat(plant, W[0], *start)
    evals = 0
    clamped: list[int] = []

    def timer(
        g0: Array,
        v0: Array,
        g1: Array,
        v1: Array,
        what: str,
        y0: tuple | None,
        fallback: bool = False,
        t1: float = T0,
    ) -> tuple[float, Array]:
        nonlocal evals

        def ratio_of(T: float) -> Array:
            co = _piece_coefficients(plant, g0, v0, g1, v1, T, y0)
            return _ratios(plant, _stack(plant, co, T, grid))

        T, r, k = bisect_time(
            ratio_of, names, T0=t1, chi=chi, band=band, what=what, fallback=fallback
        )
        evals += k
        return T, r

    pieces: list[Piece] = []
    t0 = 0.0
    for i in range(1, w + 1):
        if i < w and not fixed:
            mono = [
                (W[i - 1, l] < W[i, l] < W[i + 1, l])
                or (W[i - 1, l] > W[i, l] > W[i + 1, l])
                for l in range(m)
            ]
            if any(mono):
                zero = np.zeros(m)
                y0 = y_start if i == 1 else None
                if auxiliary == "joint":
                    jobs = [(mono, W[i - 1], V[i - 1], W[i + 1])]
                else:  # one auxiliary piece per monotone component, others at rest
                    jobs = []
                    for l in range(m):
                        if mono[l]:
                            g0, g1 = W[i - 1].copy(), W[i - 1].copy()
                            v0 = np.zeros(m)
                            g1[l], v0[l] = W[i + 1, l], V[i - 1, l]
                            jobs.append(([k == l for k in range(m)], g0, v0, g1))
                    y0 = None
                for sel, g0, v0, g1 in jobs:
                    Ta, _ = timer(
                        g0,
                        v0,
                        g1,
                        zero,
                        f"auxiliary piece {i}",
                        y0,
                        fallback=y0 is not None,
                    )
                    co = _piece_coefficients(plant, g0, v0, g1, zero, Ta, y0)
                    K = max(4 * grid, 1000)
                    v = _stack(plant, co, Ta, K)
                    off = 0
                    for l, fs in enumerate(plant.subsystems):
                        if sel[l]:
                            pos = v[off + plant.pos_index[l]]
                            vel = np.gradient(pos, Ta / (K - 1))
                            d = pos - W[i, l]
                            j = int(
                                np.argmax(d * np.sign(W[i + 1, l] - W[i - 1, l]) >= 0.0)
                            )
                            j = max(j, 1)
                            a = (
                                d[j - 1] / (d[j - 1] - d[j])
                                if d[j - 1] != d[j]
                                else 0.0
                            )
                            V[i, l] = vel[j - 1] + a * (vel[j] - vel[j - 1])  # (8.9)
                        off += fs.n
            peak = _stationary_peak(plant, V[i])
            if peak > clamp:
                V[i] *= clamp / peak
                clamped.append(i)
        y0 = y_start if i == 1 else None
        t1 = T0_first if (i == 1 and T0_first is not None) else T0
        for attempt in range(8):
            try:
                T, r = timer(W[i - 1], V[i - 1], W[i], V[i], f"piece {i}", y0, t1=t1)
                break
            except SpecError:
                # the chosen end velocity makes the piece infeasible for every
                # duration: halve it (rest after 7 halvings), then give up
                if i == w or attempt == 7 or not np.any(V[i]):
                    raise
                V[i] = 0.0 if attempt == 6 else 0.5 * V[i]
                if i not in clamped:
                    clamped.append(i)
        co = _piece_coefficients(plant, W[i - 1], V[i - 1], W[i], V[i], T, y0)
        pieces.append(Piece(t0, T, co, V[i - 1].copy(), V[i].copy(), r))
        t0 += T
    peak = np.max(np.vstack([p.peak for p in pieces]), axis=0)
    return TrajectoryResult(
        tuple(pieces),
        W,
        V,
        float(t0),
        peak,
        names,
        time.perf_counter() - t_start,
        tuple(clamped),
        evals,
    )


def _start_flat(
    plant: FlatPlant, g0: Array, x0: Array, u0: Array
) -> tuple[tuple[Array, ...], Array]:
    """Flat boundary values of the current state and input; its position velocity."""
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    u0 = np.asarray(u0, dtype=float).reshape(-1)
    if x0.shape != (plant.n_states,) or not np.all(np.isfinite(x0)):
        raise SpecError(
            f"start.x: must be {plant.n_states} finite numbers "
            f"{plant.state_names}, got {x0.tolist()}"
        )
    if u0.shape != (len(plant.input_names),) or not np.all(np.isfinite(u0)):
        raise SpecError(
            f"start.u: must be {len(plant.input_names)} finite numbers "
            f"{plant.input_names}, got {u0.tolist()}"
        )
    ut, *_ = np.linalg.lstsq(plant.input_map, u0, rcond=None)
    out, vel, off = [], np.zeros(plant.m), 0
    for l, fs in enumerate(plant.subsystems):
        xl = x0[off : off + fs.n]
        p = plant.pos_index[l]
        if abs(xl[p] - g0[l]) > 1e-9 * max(1.0, abs(g0[l])):
            raise SpecError(
                f"start.x: position {plant.state_names[off + p]} = {xl[p]} must equal "
                f"waypoints[0][{l}] = {g0[l]}"
            )
        out.append(boundary_flat(fs, xl, ut[l]))
        vel[l] = float((fs.A @ xl + fs.b * ut[l])[p])  # the position's velocity
        off += fs.n
    return tuple(out), vel


def replan(
    plant: FlatPlant, x: Array, u: Array, remaining: Array, **kw: object
) -> TrajectoryResult:
    """Algorithm 8.2.1 from the current state (x, u) through the remaining waypoints.

    The thesis only times this (0.76 s, Sec. 12.2): replanning is re-running the
    algorithm with the current position as waypoint 0 and the current state and
    input as its boundary values (methods-tracking §3.1, pitfall 6).
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    R = np.asarray(remaining, dtype=float)
    if x.shape != (plant.n_states,):
        raise SpecError(
            f"start.x: must be {plant.n_states} numbers {plant.state_names}, "
            f"got shape {x.shape}"
        )
    off, g0 = 0, []
    for l, fs in enumerate(plant.subsystems):
        g0.append(x[off + plant.pos_index[l]])
        off += fs.n
    if R.ndim != 2:
        raise SpecError(
            f"remaining: must be a (k >= 1, {plant.m}) array, got {R.shape}"
        )
    W = np.vstack([np.asarray(g0)[None, :], R])
    return algorithm_821(plant, W, start=(x, u), **kw)  # type: ignore[arg-type]


def state_at(
    plant: FlatPlant, result: TrajectoryResult, t: float | Array
) -> tuple[Array, Array]:
    """x_T(t) (n_x, K) and u_T(t) (n_u, K) at given times (clipped to the run)."""
    t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, result.total_time)
    starts = np.array([p.t0 for p in result.pieces])
    k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
    n_x = plant.n_states
    out = np.zeros((plant.n_v, t.size))
    for j in np.unique(k):
        p = result.pieces[j]
        sel = k == j
        s = np.clip((t[sel] - p.t0) / p.duration, 0.0, 1.0)
        out[:, sel] = _stack(plant, p.coefficients, p.duration, s)[: plant.n_v]
    return out[:n_x], out[n_x:]


def sample(
    plant: FlatPlant, result: TrajectoryResult, per_piece: int = 2000
) -> tuple[Array, Array, Array]:
    """x_T(t), u_T(t) of a result on a dense grid (2.55).

    Returns
    -------
    t : (K,) times; x : (n_x, K) stacked states; u : (n_u, K) real inputs.
    """
    ts, xs, us = [], [], []
    n_x = plant.n_states
    s = np.linspace(0.0, 1.0, per_piece)
    for p in result.pieces:
        v = _stack(plant, p.coefficients, p.duration, s)
        ts.append(p.t0 + s * p.duration)
        xs.append(v[:n_x])
        us.append(v[n_x : plant.n_v])
    return np.concatenate(ts), np.hstack(xs), np.hstack(us)
