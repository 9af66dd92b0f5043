"""A trajectory preset planned, optimised, replanned (Ch. 8, Sec. 12.1-12.3).

``plan`` turns a ``TrajectoryScene`` into a ``Plan``: the
sampled feedforward x_T(t), u_T(t) and u_dot_T(t), the path in the plane, the
waypoints with their velocities, and the peak use of every limit. The CLI's
``tsstudio trajectory`` and the studio's Trajectory panel both call it, so the
numbers they show are the same.

Kinds
-----
"ballbot-waypoints"
    Algorithm 8.2.1 on the Ballbot's flat subsystems (12.7)-(12.9) with the
    constraints (12.12) (``waypoints.ballbot_plant``); ``optimise`` runs the
    optimiser of ``tracking.optimise`` within (12.13).
"pendulum-trajectory"
    Sec. 12.1: the linearised pendulum (12.1) with the flat output
    y_f = x - (4/3) a phi = x - 0.25667 phi (12.2), degree-9 rest-to-rest pieces
    through the cart positions, timed by BISECT (8.8) under |u_T| <= rho u_max.
"vtol-evasive"
    Sec. 12.3: one rest-to-rest degree-11 piece of the VTOL's flat output (12.15)
    under (12.17)/(12.18) (``tracking.vtol.evasive_trajectory``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tsstudio.errors import SpecError
from tsstudio.tracking.flatness import poly_derivatives
from tsstudio.tracking.waypoints import (
    BALLBOT_WAYPOINTS,
    FlatPlant,
    TrajectoryResult,
    _ratios,
    _stack,
    algorithm_821,
    ballbot_plant,
    check_waypoints,
    make_plant,
    sample,
    state_at,
)
from tsstudio.tracking.waypoints import (
    replan as replan_821,
)

__all__ = [
    "BALLBOT_WAYPOINTS_SCENE",
    "KINDS",
    "PENDULUM_RHO",
    "PENDULUM_TRAJECTORY",
    "PENDULUM_U_MAX",
    "VTOL_EVASIVE_SCENE",
    "Plan",
    "TrajectoryScene",
    "pendulum_plant",
    "plan",
    "replan",
    "trajectory_plant",
]

Array = np.ndarray

KINDS = ("ballbot-waypoints", "pendulum-trajectory", "vtol-evasive")
PENDULUM_U_MAX = 12.0
"""u_max of the Sec. 12.1 simulation [V]."""
PENDULUM_RHO = 0.7
"""rho of (2.51) in Sec. 12.1: the trajectory may use 0.7 u_max = 8.4 V."""
PENDULUM_THESIS_8S = 8.0
"""Sec. 12.1: the thesis's trajectory moves 0 -> 1 m in 8 s (and back)."""


@dataclass(frozen=True, slots=True)
class TrajectoryScene:
    """A waypoint trajectory of Ch. 8/12, planned by ``plan``: ``kind``
    "ballbot-waypoints" is Algorithm 8.2.1 on the waypoints (12.11) with the
    constraints (12.12) (``ballbot_plant``); "pendulum-trajectory" the cart
    positions of Sec. 12.1 on (12.1) with y_f = x - 0.25667 phi; "vtol-evasive"
    the single degree-11 piece of Sec. 12.3 between the two waypoints,
    (12.17)/(12.18) (``tsstudio.tracking.vtol.evasive_trajectory``). The
    presets (``tsstudio.presets``) add a title and a note."""

    kind: str
    waypoints: tuple[tuple[float, ...], ...] = ()
    """Gamma_0..Gamma_w [m] ([x, y]; the pendulum: [x])."""
    d_rot: float = 0.1
    """Rotational damping [N m s]: 0.1 VCU (C.6), reproduces Table 12.1."""
    tilt_limit_deg: float = 10.0
    """|alpha_T|, |beta_T| (Ballbot) or |phi_T| (pendulum) [deg]."""
    u_limit: float = 8.0
    """The Ballbot's |u_k,T| [V]; the pendulum's u_max [V] (the trajectory keeps
    rho u_max)."""
    rho: float = 1.0
    """Share of ``u_limit`` the pendulum's trajectory may use (2.51)."""
    plant: str = "ballbot"
    name: str = ""
    """The preset's name (the trajectory JSON's ``preset``)."""
    title: str = ""
    note: str = ""


PENDULUM_TRAJECTORY = TrajectoryScene(
    "pendulum-trajectory",
    ((0.0,), (1.0,), (0.0,)),
    tilt_limit_deg=float(np.rad2deg(0.44)),
    u_limit=PENDULUM_U_MAX,
    rho=PENDULUM_RHO,
    plant="pendulum",
    name="pendulum/trajectory",
)
"""Sec. 12.1: 0 -> 1 m -> 0, |u_T| <= 0.7 * 12 V, |phi_T| <= 0.44 rad (7.3)."""
BALLBOT_WAYPOINTS_SCENE = TrajectoryScene(
    "ballbot-waypoints",
    tuple(tuple(float(v) for v in row) for row in BALLBOT_WAYPOINTS),
    name="ballbot/waypoints",
)
"""Sec. 12.2: the waypoints (12.11), constraints (12.12), VCU damping."""
VTOL_EVASIVE_SCENE = TrajectoryScene(
    "vtol-evasive",
    ((100.0, 100.0), (200.0, 100.0)),
    plant="vtol",
    name="vtol/evasive-trajectory",
)
"""Sec. 12.3: [100, 100] -> [200, 100] m, one piece."""


@dataclass(frozen=True)
class Plan:
    """A sampled trajectory with what the studio and the CLI show of it.

    Attributes
    ----------
    kind : one of ``KINDS``.
    method : how it was timed (Algorithm 8.2.1, the optimiser, BISECT).
    t : (K,) times [s].
    x : (n, K) states x_T(t) in ``state_names`` order.
    u : (n_u, K) the limited inputs (the VTOL: the actuator inputs v_T).
    u_dot : (n_u, K) their rates.
    state_names, input_names : names of the rows of ``x`` and ``u``.
    limits : input name -> amplitude limit the trajectory keeps.
    rate_limits : input name -> rate limit it keeps (only limited ones).
    path : (K, 2) the position in the plane (the pendulum: [x, 0]).
    waypoints : (w + 1, d) the waypoints; velocities : (w + 1, d) at them.
    piece_ends : (w,) end time of each piece [s].
    constraint_names, peak : the peak use |.| / limit of every constraint.
    total_time, compute_time : [s].
    replanned_at : the time of the replan start, or None.
    notes : lines to show beside the numbers (thesis-reported values).
    json : the trajectory JSON of ``tsstudio trajectory --out``.
    plant, result : the flat plant and Algorithm 8.2.1's result (None for the VTOL).
    """

    kind: str
    method: str
    t: Array
    x: Array
    u: Array
    u_dot: Array
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    limits: dict[str, float]
    rate_limits: dict[str, float]
    path: Array
    waypoints: Array
    velocities: Array
    piece_ends: Array
    constraint_names: tuple[str, ...]
    peak: Array
    total_time: float
    compute_time: float
    replanned_at: float | None = None
    notes: tuple[str, ...] = ()
    json: dict[str, Any] = field(default_factory=dict, repr=False)
    plant: FlatPlant | None = field(default=None, repr=False)
    result: TrajectoryResult | None = field(default=None, repr=False)

    def at(self, t: float) -> tuple[Array, Array, Array]:
        """(x_T(t), u_T(t), path point) by linear interpolation of the samples."""
        t = float(np.clip(t, self.t[0], self.t[-1]))
        x = np.array([np.interp(t, self.t, row) for row in self.x])
        u = np.array([np.interp(t, self.t, row) for row in self.u])
        p = np.array([np.interp(t, self.t, self.path[:, k]) for k in range(2)])
        return x, u, p


# ----------------------------------------------------------------------------------
# plants


def pendulum_plant(
    u_max: float = PENDULUM_U_MAX,
    rho: float = PENDULUM_RHO,
    phi_limit: float = 0.44,
    rate_limit: float | None = None,
) -> FlatPlant:
    """The pendulum of Sec. 12.1 as one flat subsystem: (12.1), y_f = x - 0.25667 phi.

    Parameters
    ----------
    u_max : the voltage limit [V]; the trajectory keeps |u_T| <= rho u_max (2.51).
    rho : share of the input limit (and of ``rate_limit``) given to the
        trajectory, in (0, 1); ``phi_limit`` is not scaled.
    phi_limit : |phi_T| bound [rad] (the UoD (7.3), 0.44 rad).
    rate_limit : optional |u_dot_T| bound [V/s] (also scaled by rho).
    """
    from tsstudio.plants.pendulum import linearised

    for name, val in (("u_max", u_max), ("phi_limit", phi_limit)):
        if not (np.isfinite(val) and val > 0.0):
            raise SpecError(f"{name}: must be a finite number > 0, got {val}")
    if not (np.isfinite(rho) and 0.0 < rho < 1.0):
        raise SpecError(f"rho: must be in (0, 1) (2.51), got {rho}")
    A, b = linearised()
    rates = None
    if rate_limit is not None:
        if not (np.isfinite(rate_limit) and rate_limit > 0.0):
            raise SpecError(
                f"rate_limit: must be a finite number > 0 V/s, got {rate_limit}"
            )
        rates = {"u": rho * float(rate_limit)}
    return make_plant(
        [(A, np.asarray(b).reshape(-1), 1)],
        np.eye(1),
        ("phi", "x", "x_dot", "phi_dot"),
        ("u",),
        {"phi": float(phi_limit)},
        {"u": rho * float(u_max)},
        rates,
    )


def trajectory_plant(scene: Any) -> FlatPlant:
    """The flat plant of a ``TrajectoryScene`` (not the VTOL: it is nonlinear)."""
    if scene.kind == "ballbot-waypoints":
        return ballbot_plant(
            d_rot=scene.d_rot,
            tilt_limit=float(np.deg2rad(scene.tilt_limit_deg)),
            u_limit=scene.u_limit,
        )
    if scene.kind == "pendulum-trajectory":
        return pendulum_plant(
            u_max=scene.u_limit,
            rho=scene.rho,
            phi_limit=np.deg2rad(scene.tilt_limit_deg),
        )
    raise SpecError(
        f"kind: {scene.kind!r} has no flat plant of linear subsystems; "
        f"known: ballbot-waypoints, pendulum-trajectory"
    )


# ----------------------------------------------------------------------------------
# planning


def _waypoints(scene: Any, waypoints: Any) -> Array:
    W = np.asarray(scene.waypoints if waypoints is None else waypoints, dtype=float)
    if W.ndim == 1:
        W = W[:, None]
    return W


def plan(
    scene: Any,
    waypoints: Any = None,
    optimise: bool = False,
    budget: float = 5.0,
    per_piece: int = 500,
) -> Plan:
    """Plan the scene's trajectory (or through other ``waypoints``).

    Parameters
    ----------
    scene : a ``TrajectoryScene``.
    waypoints : (w + 1, d) waypoints replacing the scene's; d = 2 ([x, y]) for the
        Ballbot and the VTOL, 1 (cart position) for the pendulum.
    optimise : run the optimiser of waypoint velocities and piece times on top of
        Algorithm 8.2.1 (the Ballbot; refused for the single-piece VTOL).
    budget : the optimiser's wall-time budget [s], in (0, 600].
    per_piece : samples per piece.

    Raises
    ------
    SpecError
        Bad waypoints (NaN, two equal in a row, wrong shape), an unreachable
        constraint, or a bad option, each naming the field.
    """
    if scene.kind not in KINDS:
        raise SpecError(f"kind: {scene.kind!r} is not one of {', '.join(KINDS)}")
    if not (np.isfinite(budget) and 0.0 < budget <= 600.0):
        raise SpecError(f"budget: {budget:g} s must be in (0, 600] s")
    if scene.kind == "vtol-evasive":
        if optimise:
            raise SpecError(
                "optimise: a single rest-to-rest piece has no waypoint velocities to "
                "optimise (its BISECT time is already on the limit)"
            )
        return _vtol_plan(scene, waypoints)
    plant = trajectory_plant(scene)
    t_start = time.perf_counter()
    res = algorithm_821(plant, _waypoints(scene, waypoints))
    method = "Algorithm 8.2.1"
    if optimise:
        from tsstudio.tracking.optimise import optimise as run_optimiser

        alg_total = res.total_time
        res, info = run_optimiser(plant, res.waypoints, initial=res, budget=budget)
        method = (
            f"optimiser (Powell within (12.13), from Algorithm 8.2.1's "
            f"{alg_total:.4f} s; {info.evaluations} evaluations, {info.stopped})"
        )
    return _flat_plan(
        scene, plant, res, method, time.perf_counter() - t_start, per_piece
    )


def replan(
    scene: Any, previous: Plan, t: float, remaining: Any = None, per_piece: int = 500
) -> Plan:
    """Replan from the state x_T(t) of ``previous`` through the remaining waypoints.

    The thesis only times replanning (0.76 s, Sec. 12.2); it is Algorithm 8.2.1
    from the current state and input (methods-tracking §3.1, pitfall 6). The
    returned plan keeps ``previous`` up to t and continues with the new pieces;
    ``remaining`` defaults to the waypoints not yet passed at t, and then the
    plan's velocities at them are kept. The first piece's bisection starts at
    the time the plan had left for it, where the plan itself is feasible.
    """
    if previous.plant is None or previous.result is None:
        raise SpecError(
            "replan: the VTOL's single piece has no waypoints left to replan"
        )
    t = float(t)
    if not (np.isfinite(t) and 0.0 < t < previous.total_time):
        raise SpecError(
            f"t: must be inside the trajectory (0, {previous.total_time:.4g}) s, "
            f"got {t}"
        )
    plant, res = previous.plant, previous.result
    x, u = state_at(plant, res, t)
    ends = np.array([p.t0 + p.duration for p in res.pieces])
    passed = 1 + int(np.sum(ends <= t))
    R = res.waypoints[passed:] if remaining is None else np.asarray(remaining, float)
    if R.ndim == 1:
        R = R[:, None]
    kw: dict[str, Any] = {"T0_first": float(ends[passed - 1] - t)}
    if remaining is None and R.shape[0] >= 1:
        # the same waypoints: keep the plan's velocities at them, so the replan
        # can return the rest of the plan (the Hermite piece through the same
        # boundary values over the time left is the plan's own, F-2)
        k = R.shape[0]
        Vk = np.zeros((k + 1, R.shape[1]))
        Vk[1:k] = res.velocities[passed : passed + k - 1]
        kw["velocities"] = Vk
    t_start = time.perf_counter()
    new = replan_821(plant, x[:, 0], u[:, 0], R, **kw)
    elapsed = time.perf_counter() - t_start
    tail = _flat_plan(scene, plant, new, "Algorithm 8.2.1 (replan)", elapsed, per_piece)
    keep = previous.t < t
    peak = np.maximum(_ratios_until(plant, res, t, per_piece), tail.peak)
    t_all = np.r_[previous.t[keep], tail.t + t]
    x_all = np.hstack([previous.x[:, keep], tail.x])
    u_all = np.hstack([previous.u[:, keep], tail.u])
    json = dict(tail.json)
    json.pop("flat_outputs", None)  # the past part's flat outputs are not re-sampled
    json.update(
        {
            "replanned_at": t,
            "t": t_all.tolist(),
            "x_T": x_all.T.tolist(),
            "u_T": u_all.T.tolist(),
            "pieces": [{**pc, "t0": pc["t0"] + t} for pc in tail.json["pieces"]],
            "total_time": t + tail.total_time,
            "peak": peak.tolist(),
        }
    )
    return replace(
        tail,
        t=t_all,
        x=x_all,
        u=u_all,
        u_dot=np.hstack([previous.u_dot[:, keep], tail.u_dot]),
        path=np.vstack([previous.path[keep], tail.path]),
        waypoints=np.vstack([previous.waypoints[:passed], R]),
        velocities=np.vstack([previous.velocities[:passed], new.velocities[1:]]),
        piece_ends=np.r_[ends[ends <= t], tail.piece_ends + t],
        peak=peak,
        total_time=t + tail.total_time,
        replanned_at=t,
        json=json,
    )


def _ratios_until(
    plant: FlatPlant, res: TrajectoryResult, t: float, per_piece: int
) -> Array:
    """Peak use of every constraint on the part of ``res`` before t."""
    best = np.zeros(len(plant.constraints))
    for pc in res.pieces:
        if pc.t0 >= t:
            break
        s = np.linspace(0.0, min(1.0, (t - pc.t0) / pc.duration), per_piece)
        best = np.maximum(
            best, _ratios(plant, _stack(plant, pc.coefficients, pc.duration, s))
        )
    return best


def _flat_plan(
    scene: Any,
    plant: FlatPlant,
    res: TrajectoryResult,
    method: str,
    elapsed: float,
    per_piece: int,
) -> Plan:
    t, x, u = sample(plant, res, per_piece=per_piece)
    s = np.linspace(0.0, 1.0, per_piece)
    # u_dot_T: _stack's rate rows (``order`` 1), (2.65) on the shifted derivatives
    rated = replace(plant, order=1)
    u_dot = np.hstack(
        [
            _stack(rated, pc.coefficients, pc.duration, s)[plant.n_v + plant.n_states :]
            for pc in res.pieces
        ]
    )
    names = plant.state_names
    if scene.kind == "ballbot-waypoints":
        path = np.column_stack([x[names.index("x")], x[names.index("y")]])
    else:
        path = np.column_stack([x[names.index("x")], np.zeros(t.size)])
    limits: dict[str, float] = {}
    rates: dict[str, float] = {}
    for c in plant.constraints:
        base = c.name[:-4] if c.name.endswith("_dot") else c.name
        if base in plant.input_names:
            (rates if c.name.endswith("_dot") else limits)[base] = c.limit
    flat = [
        np.hstack(
            [
                poly_derivatives(pc.coefficients[l], pc.duration, fs.n, s)
                for pc in res.pieces
            ]
        ).tolist()
        for l, fs in enumerate(plant.subsystems)
    ]
    notes = _notes(scene, plant)
    obj = {
        "preset": scene.name,
        "method": method,
        "t": t.tolist(),
        "state_names": list(names),
        "input_names": list(plant.input_names),
        "x_T": x.T.tolist(),
        "u_T": u.T.tolist(),
        "flat_outputs": {
            "names": [f"y_f{l + 1}" for l in range(plant.m)],
            "psi": [fs.psi.tolist() for fs in plant.subsystems],
            "derivatives": flat,
        },
        "pieces": [
            {
                "t0": pc.t0,
                "duration": pc.duration,
                "v_start": pc.v_start.tolist(),
                "v_end": pc.v_end.tolist(),
                "coefficients": [c.tolist() for c in pc.coefficients],
                "peak": pc.peak.tolist(),
            }
            for pc in res.pieces
        ],
        "waypoints": res.waypoints.tolist(),
        "velocities": res.velocities.tolist(),
        "constraint_names": list(res.constraint_names),
        "peak": res.peak.tolist(),
        "total_time": res.total_time,
        "compute_time": elapsed,
        "notes": list(notes),
    }
    return Plan(
        kind=scene.kind,
        method=method,
        t=t,
        x=x,
        u=u,
        u_dot=u_dot,
        state_names=names,
        input_names=plant.input_names,
        limits=limits,
        rate_limits=rates,
        path=path,
        waypoints=res.waypoints,
        velocities=res.velocities,
        piece_ends=np.array([pc.t0 + pc.duration for pc in res.pieces]),
        constraint_names=res.constraint_names,
        peak=res.peak,
        total_time=res.total_time,
        compute_time=elapsed,
        notes=notes,
        json=obj,
        plant=plant,
        result=res,
    )


def _notes(scene: Any, plant: FlatPlant) -> tuple[str, ...]:
    if scene.kind == "ballbot-waypoints":
        from tsstudio.tracking.waypoints import THESIS_FLAT_COEFFICIENT

        return tuple(
            f"flat output {_linear_form(f'y_f{l + 1}', fs.psi, plant, l)}, computed "
            f"by Ex. 2.5.1 (thesis-reported (12.10{'ab'[l]}): "
            f"{_linear_form('', th, plant, l)[3:]})"
            for l, (fs, th) in enumerate(
                zip(
                    plant.subsystems,
                    (
                        np.array([1.0, THESIS_FLAT_COEFFICIENT, 0.0, 0.0]),
                        np.array([1.0, -THESIS_FLAT_COEFFICIENT, 0.0, 0.0]),
                    ),
                    strict=True,
                )
            )
        )
    if scene.kind == "pendulum-trajectory":
        from tsstudio.tracking.waypoints import _piece_coefficients

        fs = plant.subsystems[0]
        co = _piece_coefficients(
            plant, np.zeros(1), np.zeros(1), np.ones(1), np.zeros(1), PENDULUM_THESIS_8S
        )
        peak_u = float(np.max(np.abs(_stack(plant, co, PENDULUM_THESIS_8S, 2000)[4])))
        return (
            f"flat output {_linear_form('y_f', fs.psi, plant, 0)}, computed by Ex. "
            "2.5.1 (thesis (12.2): y_f = x - 0.25667 phi)",
            f"the thesis's 0 -> 1 m in {PENDULUM_THESIS_8S:g} s needs max |u_T| = "
            f"{peak_u:.2f} V, i.e. rho = {peak_u / PENDULUM_U_MAX:.2f} of 12 V "
            f"(thesis-reported rho = {PENDULUM_RHO})",
        )
    return ()


def _linear_form(name: str, psi: Any, plant: FlatPlant, l: int) -> str:
    """'name = x + 0.30184 beta': the lead state first, then the others with
    their signs (coefficients below 1e-4 of the lead left out)."""
    names = plant.state_names
    off = sum(fs.n for fs in plant.subsystems[:l])
    states = names[off : off + plant.subsystems[l].n]
    lead = plant.pos_index[l]
    terms = [states[lead]]
    for k, c in enumerate(np.asarray(psi, dtype=float)):
        if k == lead or abs(c) < 1e-4:
            continue
        terms.append(f"{'-' if c < 0 else '+'} {abs(c):.5g} {states[k]}")
    return f"{name} = " + " ".join(terms)


def _vtol_plan(scene: Any, waypoints: Any) -> Plan:
    from tsstudio.tracking.vtol import LIMIT_NAMES, VtolLimits, evasive_trajectory

    W = check_waypoints(_waypoints(scene, waypoints), 2)
    if W.shape != (2, 2):
        raise SpecError(
            f"waypoints: the evasive manoeuvre is one piece between two [x, y] "
            f"points, shape (2, 2), got {W.shape}"
        )
    r = evasive_trajectory(W[0], W[1])
    lim = VtolLimits()
    obj = r.to_json()
    obj["preset"] = scene.name
    return Plan(
        kind=scene.kind,
        method=obj["method"],
        t=r.t,
        x=r.x_T,
        u=r.v_T,
        u_dot=r.v_T_dot,
        state_names=tuple(r.state_names),
        input_names=("v1", "v2"),
        limits={"v1": lim.v1, "v2": lim.v2},
        rate_limits={"v1": lim.v1_dot, "v2": lim.v2_dot},
        path=np.column_stack([r.x_T[0], r.x_T[2]]),
        waypoints=W,
        velocities=np.zeros_like(W),
        piece_ends=np.array([r.t_e]),
        constraint_names=LIMIT_NAMES,
        peak=r.ratios,
        total_time=r.t_e,
        compute_time=r.compute_time,
        json=obj,
    )
