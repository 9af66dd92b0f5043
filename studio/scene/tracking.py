"""The tracking scene (Ch. 10-12, Framework 11.2.1): the trajectory's path, the
plant mesh following the ACTUAL state x(t) of a LISA-GINA run, the reference
x_T(t), GINA's displayed set point x_T - e_t*(t) (12.4) and the error DA
E(P, eta0(t)) "breathing" around it.

The trajectory scene (``tsstudio.scene.trajectory.TrajectoryView``) is reused
as it is: its planes, its meshes and poses (the pendulum cart, the Ballbot, the
VTOL) and its reference marker. It is loaded with a plan-like record whose
samples are the run's: ``x`` the plant's state x(t) (the mesh), ``path`` the
reference's position x_T(t) (the path and the reference marker). On top of it:

- the displayed set point x_T - e_t* (a teal marker);
- the DA's shadow on the position plane: E(P, eta) = {e : (e - e_t*)^T P
  (e - e_t*) <= eta} in the position errors of span(N) (GINA's axes). A state x
  has its error in it iff x - x_set = -(e - e_t*) lies in the shadow, which is
  symmetric, so the shadow is drawn around the displayed set point. The shadow
  of E(P, eta) is sqrt(eta) times that of E(P, 1)
  (``tsstudio.ellipsoid.projection_shape``): the outline is drawn once and
  scaled with sqrt(eta0(t)) per frame. The pendulum's position plane is the
  rail (one axis): its shadow is an interval, drawn as a bar with end ticks.

Everything here is geometry (numpy); the numbers come from the engine.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from tsstudio.arrays import Array
from tsstudio.ellipsoid import projection_shape
from tsstudio.scene.trajectory import (
    VTOL_LIFT,
    TrajectoryView,
    camera_view,
    to_world,
)

__all__ = [
    "E0_MAX",
    "ROOT",
    "TRAJECTORY_KIND",
    "TrackingView",
    "alpha_series",
    "da_outline",
    "initial_error",
    "input_series",
    "is_thesis_run",
    "limits",
    "peak_rows",
    "plan_like",
    "plane_positions",
    "plant_names",
    "position_axes",
    "position_settling",
    "preview_like",
    "run_key",
    "trajectory_of",
    "tracking_camera",
]

TRAJECTORY_KIND = {
    "pendulum": "pendulum-trajectory",
    "ballbot": "ballbot-waypoints",
    "vtol": "vtol-evasive",
}
"""The trajectory scene's kind (its plane and mesh) of each tracking kind."""
ROOT = "/tracking"
"""The tracking scene's node (the trajectory scene's plane offset, its own root)."""
E0_MAX = 1e4
"""The largest |e0_i| (SI units: m, m/s, rad, rad/s, N) a run accepts: beyond
it the error is no tracking problem but a different trajectory."""
SET_POINT_COLOR = (20, 170, 170)
DA_COLOR = (230, 60, 120)


def trajectory_of(kind: str) -> Any:
    """The ``TrajectoryScene`` a tracking kind follows (``tsstudio.tracking.plan``,
    as the scenarios of ``tsstudio.tracking.lisa_gina`` plan it)."""
    from tsstudio.tracking.plan import (
        BALLBOT_WAYPOINTS_SCENE,
        PENDULUM_TRAJECTORY,
        VTOL_EVASIVE_SCENE,
    )

    return {
        "pendulum": PENDULUM_TRAJECTORY,
        "ballbot": BALLBOT_WAYPOINTS_SCENE,
        "vtol": VTOL_EVASIVE_SCENE,
    }[kind]


def position_axes(N: Array) -> tuple[int, ...]:
    """The error states GINA shifts (the columns of span(N), each a unit
    vector): the cart position, the planar positions (x, y)."""
    N = np.atleast_2d(np.asarray(N, dtype=float))
    return tuple(int(np.flatnonzero(N[:, k])[0]) for k in range(N.shape[1]))


def plant_names(state_names: tuple[str, ...]) -> tuple[str, ...]:
    """The plant's state names from the run's (the VTOL names its states by
    their errors, ``e_x`` ...; the state itself is x, the error x_T - x)."""
    return tuple(n.removeprefix("e_") for n in state_names)


def plane_positions(X: Array, state_names: tuple[str, ...]) -> Array:
    """(k, 2) positions in the trajectory's plane [m] of (k, n) states:
    (x, y) of the Ballbot and the VTOL, (x, 0) of the pendulum's cart."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    names = list(plant_names(state_names))
    x = X[:, names.index("x")]
    y = X[:, names.index("y")] if "y" in names else np.zeros_like(x)
    return np.column_stack([x, y])


def da_outline(P: Array, axes: tuple[int, ...], count: int = 96) -> Array:
    """(count + 1, 2) closed outline of the shadow of E(P, 1) on the position
    errors ``axes`` (plane coordinates [m]); one axis (the pendulum): the two
    ends (-r, 0), (r, 0) of the interval."""
    S = projection_shape(np.asarray(P, dtype=float), 1.0, tuple(axes))
    if len(axes) == 1:
        r = float(np.sqrt(S[0, 0]))
        return np.array([[-r, 0.0], [r, 0.0]])
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    phi = np.linspace(0.0, 2.0 * np.pi, count + 1)
    circle = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    return circle @ (V * np.sqrt(np.maximum(w, 0.0))).T


def position_settling(trace: Any, axes: tuple[int, ...]) -> tuple[float, float]:
    """(settling time [s], tolerance [m]) of the position error |e[axes]|: the
    first time after which it stays within 1 % of its start (1 mm from no
    error), ``lisa_gina.settling_time``, as ``tsstudio simulate`` reports it."""
    from tsstudio.tracking.lisa_gina import settling_time

    err = np.linalg.norm(np.asarray(trace.e)[:, list(axes)], axis=1)
    tol = 0.01 * float(err[0]) if err[0] > 0 else 1e-3
    return settling_time(trace.t, err, tol), tol


def initial_error(trace: Any) -> tuple[float, ...]:
    """The run's initial error e(0) = x_T(0) - x(0)."""
    return tuple(float(v) for v in np.asarray(trace.e[0], dtype=float))


def is_thesis_start(scenario: Any, trace: Any, e0_thesis: tuple[float, ...]) -> bool:
    """True iff ``trace`` starts as the thesis's VTOL runs do: the ``vtol/evasive``
    scenario with the printed gain (12.21) (``gain_times is None``) from e0 =
    ``e0_thesis`` (with or without GINA, any allocation)."""
    e0 = np.asarray(trace.e[0], dtype=float)
    return (
        scenario.name == "vtol/evasive"
        and scenario.gain_times is None
        and e0.shape == (len(e0_thesis),)
        and bool(np.allclose(e0, e0_thesis))
    )


def is_thesis_run(scenario: Any, trace: Any, e0_thesis: tuple[float, ...]) -> bool:
    """True iff ``trace`` is the run Table 12.3 and the reported c = 1 time
    describe: ``is_thesis_start`` with LISA's allocation and GINA on."""
    return (
        is_thesis_start(scenario, trace, e0_thesis)
        and str(trace.allocation).startswith("lisa")
        and bool(trace.governor)
    )


def peak_rows(trace: Any) -> tuple[tuple[str, tuple[float, ...]], ...]:
    """(name, per-input peaks) of ``trace.peaks``, in its order."""
    return tuple(
        (str(k), tuple(float(x) for x in np.atleast_1d(np.asarray(v, dtype=float))))
        for k, v in trace.peaks.items()
    )


def limits(scenario: Any) -> tuple[float, ...]:
    """The scenario's input limits u_max, one per input."""
    return tuple(float(x) for x in np.atleast_1d(np.asarray(scenario.u_max)))


def run_key(scenario: Any, trace: Any) -> dict[str, Any]:
    """The key numbers of a run (to compare it with the next one): allocation,
    GINA, the c = 1 time (nan: never / GINA off), the settling time of the
    position error (nan: not settled by the end), the final position error
    [m], the end time [s]."""
    axes = position_axes(scenario.N)
    settle, tol = position_settling(trace, axes)
    err = np.linalg.norm(np.asarray(trace.e)[-1, list(axes)])
    return {
        "allocation": str(trace.allocation),
        "governor": bool(trace.governor),
        "c_one": float(trace.c_one_time()) if trace.governor else float("nan"),
        "settling": float(settle),
        "tolerance": float(tol),
        "final_error": float(err),
        "t_end": float(np.asarray(trace.t)[-1]),
    }


def input_series(scenario: Any, trace: Any, i: int) -> tuple[Array, ...]:
    """The plot of input ``i``: (t, applied u, feedforward u_T, the allocation's
    band u_T + lo and u_T + hi, +u_max, -u_max, the unsaturated demand
    u_T + F (e - e_t*))."""
    t = np.asarray(trace.t, dtype=float)
    one = np.ones(t.size)
    umax = limits(scenario)[i]
    u_T = np.asarray(trace.u_T, dtype=float)[:, i]
    return (
        t,
        np.asarray(trace.u, dtype=float)[:, i],
        u_T,
        u_T + np.asarray(trace.lo, dtype=float)[:, i],
        u_T + np.asarray(trace.hi, dtype=float)[:, i],
        umax * one,
        -umax * one,
        u_T + np.asarray(trace.u_e_demand, dtype=float)[:, i],
    )


def alpha_series(scenario: Any) -> tuple[Array, ...]:
    """(t, alpha(t) of the level law, alpha_L, the DA's alpha) on the
    trajectory's samples."""
    ta = np.asarray(scenario.t, dtype=float)
    one = np.ones(ta.size)
    return (
        ta,
        np.asarray(scenario.alpha_t, dtype=float),
        scenario.alpha_L * one,
        scenario.da.alpha * one,
    )


def preview_like(scenario: Any, plan: Any) -> Any:
    """The record ``TrajectoryView.load`` draws before a run: the reference
    x_T(t) as the path, the plant posed on it (at x_T(0) when shown at 0)."""
    from types import SimpleNamespace

    names = plant_names(tuple(scenario.state_names))
    x_T = np.asarray(scenario.x_T, dtype=float)
    return SimpleNamespace(
        t=np.asarray(scenario.t, dtype=float),
        x=x_T.T,
        state_names=names,
        path=plane_positions(x_T, names),
        waypoints=plan.waypoints,
        velocities=plan.velocities,
    )


def plan_like(trace: Any, plan: Any) -> Any:
    """The record ``TrajectoryView.load`` draws, from a run: its times, the
    plant's state x(t) (the mesh), the reference's position x_T(t) (the path
    and the reference marker), the plan's waypoints and velocities (markers
    and arrows)."""
    from types import SimpleNamespace

    names = plant_names(tuple(trace.state_names))
    return SimpleNamespace(
        t=np.asarray(trace.t, dtype=float),
        x=np.asarray(trace.x, dtype=float).T,
        state_names=names,
        path=plane_positions(trace.x_T, names),
        waypoints=plan.waypoints,
        velocities=plan.velocities,
    )


def tracking_camera(kind: str, points: Array) -> tuple[tuple, tuple]:
    """Camera (position, look-at) over the trajectory plane ``points``."""
    return camera_view(TRAJECTORY_KIND[kind], points)


@dataclass
class _Frame:
    set_point: Array
    """(k, 3) world positions (under ``ROOT``) of the displayed set point."""
    scale: Array
    """(k,) sqrt(eta0(t)): the DA outline's scale."""


class TrackingView:
    """The trajectory scene of a tracking ``kind`` ("pendulum", "ballbot",
    "vtol") with the set point and the breathing DA; ``load`` a run, ``show``
    its frame k."""

    def __init__(self, scene: viser.SceneApi, kind: str, plan: Any) -> None:
        self.scene = scene
        self.kind = kind
        self.tkind = TRAJECTORY_KIND[kind]
        self.plan = plan
        W = np.asarray(plan.waypoints, dtype=float)
        W = np.column_stack([W, np.zeros(len(W))]) if W.shape[1] == 1 else W
        self.view = TrajectoryView(
            scene, self.tkind, np.vstack([W, plan.path]), root=ROOT
        )
        self.view.set_waypoints(W)
        self.points = np.vstack([W, plan.path])
        self.set_point = scene.add_icosphere(
            f"{ROOT}/set-point",
            radius=self.view._size(0.05),
            color=SET_POINT_COLOR,
            visible=False,
        )
        self.da: Any = None
        self.run: Any = None
        self.frames: _Frame | None = None
        self.sample = -1
        self.previewed = False

    @property
    def plant(self) -> dict[str, Any]:
        """The plant's nodes ("aircraft"; "cart", "rod"; "ball", "body")."""
        return self.view.parts

    def _lift(self) -> float:
        return VTOL_LIFT if self.kind == "vtol" else self.view._size(0.06)

    def load(self, trace: Any, P: Array, axes: tuple[int, ...]) -> None:
        """Draw run ``trace`` (a ``TrackingTrace``) with the DA E(P, eta0(t)) on
        the position errors ``axes``, posed at t = 0."""
        rec = plan_like(trace, self.plan)
        self.view.fit(np.vstack([self.points, rec.path]))
        self.view.load(rec)
        self.run = rec
        names = plant_names(tuple(trace.state_names))
        set_pts = to_world(self.tkind, plane_positions(trace.x_set, names), 0.0)
        lift = self._lift()
        if self.kind == "vtol":
            set_pts[:, 1] -= lift
        else:
            set_pts[:, 2] += lift
        self.frames = _Frame(
            set_point=set_pts,
            scale=np.sqrt(np.maximum(np.asarray(trace.eta, dtype=float), 0.0)),
        )
        if self.da is not None:
            self.da.remove()
        outline = to_world(self.tkind, da_outline(P, axes), 0.0)
        if len(axes) == 1:  # a bar with end ticks across the rail
            a, b = outline
            tick = np.array([0.0, 0.0, 0.08])
            segs = np.array([[a, b], [a - tick, a + tick], [b - tick, b + tick]])
        else:
            segs = np.stack([outline[:-1], outline[1:]], axis=1)
        self.da = self.scene.add_line_segments(
            f"{ROOT}/da",
            segs,
            colors=DA_COLOR,
            thickness=3.0,
            thickness_units="screen",
        )
        self.set_point.visible = True
        self.show(0)

    def preview(self, scenario: Any) -> None:
        """Before a run: the reference's path and the plant at x_T(0) (no set
        point, no DA); a ``load`` replaces it."""
        rec = preview_like(scenario, self.plan)
        self.view.fit(np.vstack([self.points, rec.path]))
        self.view.load(rec)
        self.view.show(0)
        self.previewed = True

    def show(self, k: int) -> None:
        """Frame ``k`` of the run: the plant at x(t), the reference at x_T(t),
        the set point and the DA scaled with sqrt(eta0(t)) around it."""
        if self.run is None or self.frames is None:
            return
        k = int(np.clip(k, 0, self.run.t.size - 1))
        self.view.show(k)
        pos = tuple(float(v) for v in self.frames.set_point[k])
        self.set_point.position = pos
        if self.da is not None:
            self.da.position = pos
            self.da.scale = float(self.frames.scale[k])
        self.sample = k

    def remove(self) -> None:
        """Remove the scene (everything is under the trajectory scene's frame)."""
        self.view.remove()
