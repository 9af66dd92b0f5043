"""An optimiser of the waypoint velocities and piece times on top of Algorithm 8.2.1.

Beyond the thesis (issue 13). Table 12.1 improves Algorithm 8.2.1's 44.93 s to
43.25 s by a MATLAB pattern search over the waypoint velocities (279.92 s of
compute), within the bounds (12.13)
``|V_ini| - V_max < |V_i| < |V_ini| + V_max``, V_max = 0.5 m/s per component.

Once the waypoint velocities V_1..V_{w-1} are fixed the pieces are independent:
piece i depends only on (Gamma_{i-1}, V_{i-1}) and (Gamma_i, V_i), and its
shortest feasible duration is a 1-D search. Here that search is a vectorised
bracketing: the peak limit use is evaluated at many durations in one array
operation, the first duration of the feasible tail of a scan is bracketed and
the bracket is narrowed by repeated 8-section to a relative width of about 1e-5
(not stopping at 95 % of the limits as BISECT (8.8) does). The outer problem over
the m (w - 1) velocities is a derivative-free search: a compass (coordinate)
search that only re-times the two pieces a velocity touches, or scipy's Powell
(default) / Nelder-Mead on the sum of the durations; piece times are cached. The box
``V_ini - V_max <= V_i <= V_ini + V_max`` is a subset of (12.13) (triangle
inequality), and the 90 % stationary clamp of Algorithm 8.2.1 is kept as a
constraint (points violating it are rejected). At the end every piece is re-timed
on ``check_grid`` points with a small margin so that every constraint (12.12) is
kept on that grid.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tsstudio.errors import SpecError
from tsstudio.tracking.flatness import _hermite_inverse, derivative_basis
from tsstudio.tracking.waypoints import (
    FlatPlant,
    Piece,
    TrajectoryResult,
    _flat_boundary,
    _piece_coefficients,
    _ratios,
    _stack,
    _stationary_peak,
    algorithm_821,
    check_waypoints,
)

Array = np.ndarray

__all__ = ["OptimiseInfo", "optimise", "piece_time", "velocity_bounds"]

V_MAX = 0.5
"""Gamma_dot_max of (12.13) [m/s] per waypoint component."""


@dataclass(frozen=True)
class OptimiseInfo:
    """What the optimiser did.

    Attributes
    ----------
    initial_total : Algorithm 8.2.1's total [s] it started from.
    total : the optimised total [s] (on ``check_grid``).
    evaluations : objective evaluations of the outer search.
    piece_timings : 1-D piece-time searches run.
    stopped : "converged" (step below tolerance) or "budget".
    compute_time : wall time including Algorithm 8.2.1 [s].
    lower, upper : (w + 1, m) the velocity box used (12.13).
    """

    initial_total: float
    total: float
    evaluations: int
    piece_timings: int
    stopped: str
    compute_time: float
    lower: Array
    upper: Array


class _Timer:
    """Shortest feasible durations of pieces, vectorised over durations.

    The constraint rows are linear in each flat output's derivatives, so
    c . v(s_k) = sum_l sum_{d,j} F_l[c, k, d, j] T^-d p_l,j(T) with the fixed tensor
    F_l = (C M_l)[c, d] s_k-basis[d, k, j] (M_l: derivatives -> stacked v); one
    matrix product per subsystem gives every constraint on the grid for many T.
    """

    def __init__(self, plant: FlatPlant, grid: int) -> None:
        self.plant = plant
        C, self.lim = plant.constraint_matrix()
        self.grid = grid
        n_x = plant.n_states
        self.F: list[Array] = []
        off = 0
        n_v, o = plant.n_v, plant.order
        for l, fs in enumerate(plant.subsystems):
            r = fs.n + 1
            # d [v; v_dot] / d (y, y', ..., y^(n + order)); v_dot uses the shifted ones
            M = np.zeros((C.shape[1], r + o))
            du = np.r_[-fs.a_row, 1.0] / fs.kappa
            for d in range(o + 1):
                M[d * n_v + off : d * n_v + off + fs.n, d : d + fs.n] = fs.Psi_inv
                M[d * n_v + n_x : (d + 1) * n_v, d : d + r] = np.outer(
                    plant.input_map[:, l], du
                )
            D = derivative_basis(2 * r, fs.n + o, np.linspace(0.0, 1.0, grid))
            F = np.einsum("cd,dkj->ckdj", C @ M, D)
            self.F.append(F.reshape(C.shape[0] * grid, (r + o) * 2 * r))
            off += fs.n
        self.count = 0

    def peaks(self, g0: Array, v0: Array, g1: Array, v1: Array, T: Array) -> Array:
        """(len(T),) peak |c . v| / limit of the piece for each duration T."""
        plant = self.plant
        T = np.asarray(T, dtype=float)
        acc = None
        for l, fs in enumerate(plant.subsystems):
            p = plant.pos_index[l]
            y0 = _flat_boundary(fs, p, g0[l], v0[l])
            y1 = _flat_boundary(fs, p, g1[l], v1[l])
            r = fs.n + 1
            pw = T[:, None] ** np.arange(r)
            co = np.concatenate([y0 * pw, y1 * pw], axis=1) @ _hermite_inverse(r).T
            pd = T[:, None] ** np.arange(r + plant.order)
            cs = (co[:, None, :] / pd[:, :, None]).reshape(T.size, -1)  # T^-d p_j
            term = self.F[l] @ cs.T  # (n_c * K, nT)
            acc = term if acc is None else acc + term
        assert acc is not None
        vals = np.abs(acc).reshape(self.lim.size, self.grid, T.size).max(axis=1)
        return (vals / self.lim[:, None]).max(axis=0)

    def shortest(
        self,
        g0: Array,
        v0: Array,
        g1: Array,
        v1: Array,
        hint: float,
        limit: float = 1.0,
        rtol: float = 1e-5,
    ) -> float:
        """The shortest duration of the feasible tail near ``hint`` (peak <= limit).

        Scans 24 durations geometrically in [hint / 4, 2 hint] (the upper end doubled
        until feasible), takes the first scanned duration after which every scanned
        one is feasible, and narrows the bracket below it by 8-sections to ``rtol``.
        Returns inf when nothing up to 2^12 hint is feasible.
        """
        self.count += 1
        # a narrow scan first (the hint is usually within 15 %), then the wide one
        Ts = np.geomspace(0.85 * hint, 1.15 * hint, 8)
        ok = self.peaks(g0, v0, g1, v1, Ts) <= limit
        if ok[-1] and not ok[0]:
            return self._narrow(g0, v0, g1, v1, Ts, ok, limit, rtol)
        lo, hi = hint / 4.0, 2.0 * hint
        for _ in range(12):
            Ts = np.geomspace(lo, hi, 24)
            ok = self.peaks(g0, v0, g1, v1, Ts) <= limit
            if ok[-1]:
                break
            lo, hi = hi, 4.0 * hi
        else:
            return float("inf")
        bad = np.flatnonzero(~ok)
        if bad.size == 0:
            if lo < 1e-6:
                return float(lo)
            # everything scanned is feasible: look further down
            return self.shortest(g0, v0, g1, v1, lo / 2.0, limit, rtol)
        return self._narrow(g0, v0, g1, v1, Ts, ok, limit, rtol)

    def _narrow(
        self,
        g0: Array,
        v0: Array,
        g1: Array,
        v1: Array,
        Ts: Array,
        ok: Array,
        limit: float,
        rtol: float,
    ) -> float:
        """Narrow the bracket after the last violated scanned duration by 8-sections."""
        bad = np.flatnonzero(~ok)
        a, b = float(Ts[bad[-1]]), float(Ts[bad[-1] + 1])  # a violated, b kept
        while b - a > rtol * b:
            Ts = np.linspace(a, b, 9)[1:-1]
            ok = self.peaks(g0, v0, g1, v1, Ts) <= limit
            bad = np.flatnonzero(~ok)
            if bad.size:
                a = float(Ts[bad[-1]])
                if bad[-1] + 1 < Ts.size:
                    b = float(Ts[bad[-1] + 1])
            else:
                b = float(Ts[0])
        return b


def velocity_bounds(
    initial: Array, v_max: float | Array = V_MAX
) -> tuple[Array, Array]:
    """The box V_ini - V_max <= V <= V_ini + V_max, inside (12.13).

    |V| <= |V_ini| + |V - V_ini| and |V| >= |V_ini| - |V - V_ini| (triangle
    inequality), so every point of the box keeps both bounds (12.13). The end
    velocities V_0 = V_w = 0 stay fixed (lower = upper = 0).
    """
    V = np.asarray(initial, dtype=float)
    vm = np.broadcast_to(np.asarray(v_max, dtype=float), V.shape[1:])
    lower, upper = V - vm, V + vm
    lower[0] = upper[0] = V[0]
    lower[-1] = upper[-1] = V[-1]
    return lower, upper


def piece_time(
    plant: FlatPlant,
    g0: Array,
    v0: Array,
    g1: Array,
    v1: Array,
    hint: float = 20.0,
    grid: int = 2000,
    limit: float = 1.0,
) -> float:
    """The shortest duration of one piece with fixed end velocities (a 1-D search)."""
    return _Timer(plant, grid).shortest(
        *(np.asarray(a, dtype=float) for a in (g0, v0, g1, v1)), hint, limit
    )


def optimise(
    plant: FlatPlant,
    waypoints: Array,
    initial: TrajectoryResult | None = None,
    budget: float | None = 1.0,
    method: str = "powell",
    grid: int = 400,
    check_grid: int = 2000,
    v_max: float = V_MAX,
    clamp: float = 0.9,
    seed: int = 0,
    step_tol: float = 1e-3,
    margin: float = 1e-5,
) -> tuple[TrajectoryResult, OptimiseInfo]:
    """Optimise the waypoint velocities and piece times (beyond the thesis, Table 12.1).

    Parameters
    ----------
    plant : the flat subsystems and constraints (12.12).
    waypoints : (w + 1, m) the waypoints, rest at both ends.
    initial : Algorithm 8.2.1's result on them (computed when None; its time is
        counted in ``compute_time``).
    budget : compute-time budget of the outer search [s] (None: until converged).
    method : "powell" (default) or "nelder-mead" (scipy.optimize.minimize with
        the box as bounds), or "compass" (coordinate search that re-times only the
        two pieces a velocity touches; faster, but stalls earlier on the clamp).
    grid : points per piece during the search.
    check_grid : points per piece of the final re-timing (every constraint kept there).
    v_max : Gamma_dot_max of (12.13) [m/s].
    clamp : stationary motion at a waypoint uses at most this share of every limit.
    seed : order of the coordinates in each compass sweep (deterministic for a seed).
    step_tol : the compass search stops when its step is below this [m/s].
    margin : the final pieces keep peak use <= 1 - margin on ``check_grid``.

    Returns
    -------
    (TrajectoryResult with the same Piece structure as Algorithm 8.2.1's, OptimiseInfo)
    """
    t_start = time.perf_counter()
    W = check_waypoints(waypoints, plant.m)
    if method not in ("compass", "powell", "nelder-mead"):
        raise SpecError(
            f"method: must be 'compass', 'powell' or 'nelder-mead', got {method!r}"
        )
    if budget is not None and not (np.isfinite(budget) and budget > 0.0):
        raise SpecError(f"budget: must be a finite number > 0 s or None, got {budget}")
    if not (np.isfinite(v_max) and v_max >= 0.0):
        raise SpecError(f"v_max: must be a finite number >= 0 m/s, got {v_max}")
    for name, val in (("grid", grid), ("check_grid", check_grid)):
        if not (isinstance(val, int) and val >= 10):
            raise SpecError(f"{name}: must be an integer >= 10, got {val}")
    if initial is None:
        initial = algorithm_821(plant, W, grid=grid, clamp=clamp)
    w, m = W.shape[0] - 1, plant.m
    V0 = np.asarray(initial.velocities, dtype=float)
    lower, upper = velocity_bounds(V0, v_max)
    hints = [p.duration for p in initial.pieces]
    timer = _Timer(plant, grid)
    cache: dict[tuple, float] = {}

    def ptime(i: int, va: Array, vb: Array) -> float:
        key = (i, *np.round(va, 12), *np.round(vb, 12))
        if key not in cache:
            cache[key] = timer.shortest(W[i - 1], va, W[i], vb, hints[i - 1])
        return cache[key]

    def admissible(V: Array) -> bool:
        return all(_stationary_peak(plant, V[i]) <= clamp + 1e-9 for i in range(1, w))

    deadline = None if budget is None else time.perf_counter() + budget
    evals = 0
    stopped = "converged"

    def total(V: Array) -> float:
        return sum(ptime(i, V[i - 1], V[i]) for i in range(1, w + 1))

    V = V0.copy()
    best = total(V)
    if w >= 2 and v_max > 0.0:
        if method == "compass":
            rng = np.random.default_rng(seed)
            coords = [(i, l) for i in range(1, w) for l in range(m)]
            step = v_max / 2.0
            while step >= step_tol:
                improved = False
                for k in rng.permutation(len(coords)):
                    i, l = coords[k]
                    for sgn in (1.0, -1.0):
                        if deadline is not None and time.perf_counter() > deadline:
                            stopped = "budget"
                            break
                        Vt = V.copy()
                        Vt[i, l] = np.clip(
                            V[i, l] + sgn * step, lower[i, l], upper[i, l]
                        )
                        if Vt[i, l] == V[i, l] or not admissible(Vt):
                            continue
                        evals += 1
                        old = ptime(i, V[i - 1], V[i]) + ptime(i + 1, V[i], V[i + 1])
                        new = ptime(i, Vt[i - 1], Vt[i]) + ptime(
                            i + 1, Vt[i], Vt[i + 1]
                        )
                        if new < old - 1e-9:
                            V, best, improved = Vt, best - old + new, True
                            break
                    if stopped == "budget":
                        break
                if stopped == "budget":
                    break
                if not improved:
                    step /= 2.0
        else:
            from scipy.optimize import minimize

            class _Budget(Exception):
                pass

            state = {"V": V.copy(), "f": best}

            def f(z: Array) -> float:
                nonlocal evals
                if deadline is not None and time.perf_counter() > deadline:
                    raise _Budget
                Vt = V0.copy()
                Vt[1:w] = np.clip(z.reshape(w - 1, m), lower[1:w], upper[1:w])
                if not admissible(Vt):
                    return 1e6
                evals += 1
                val = total(Vt)
                if val < state["f"]:
                    state["V"], state["f"] = Vt, val
                return val

            bnds = list(zip(lower[1:w].ravel(), upper[1:w].ravel(), strict=True))
            try:
                minimize(
                    f,
                    V0[1:w].ravel(),
                    method="Powell" if method == "powell" else "Nelder-Mead",
                    bounds=bnds,
                    options=(
                        {"xtol": step_tol, "maxfev": 100000}
                        if method == "powell"
                        else {"xatol": step_tol, "fatol": 1e-6, "maxfev": 100000}
                    ),
                )
            except _Budget:
                stopped = "budget"
            V, best = state["V"], state["f"]
    # final re-timing on the check grid, with a margin
    fine = _Timer(plant, check_grid)
    pieces: list[Piece] = []
    t0 = 0.0
    for i in range(1, w + 1):
        T = fine.shortest(
            W[i - 1], V[i - 1], W[i], V[i], ptime(i, V[i - 1], V[i]), limit=1.0 - margin
        )
        if not np.isfinite(T):
            raise SpecError(f"piece {i}: no duration keeps the constraints")
        co = _piece_coefficients(plant, W[i - 1], V[i - 1], W[i], V[i], T)
        r = _ratios(plant, _stack(plant, co, T, check_grid))
        pieces.append(Piece(t0, T, co, V[i - 1].copy(), V[i].copy(), r))
        t0 += T
    peak = np.max(np.vstack([p.peak for p in pieces]), axis=0)
    elapsed = time.perf_counter() - t_start + (initial.compute_time if initial else 0.0)
    result = TrajectoryResult(
        tuple(pieces),
        W,
        V,
        float(t0),
        peak,
        initial.constraint_names,
        elapsed,
        (),
        timer.count + fine.count,
    )
    info = OptimiseInfo(
        float(initial.total_time),
        float(t0),
        evals,
        timer.count + fine.count,
        stopped,
        elapsed,
        lower,
        upper,
    )
    return result, info
