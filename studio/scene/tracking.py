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
    "ROOT",
    "TRAJECTORY_KIND",
    "TrackingView",
    "da_outline",
    "plan_like",
    "plane_positions",
    "plant_names",
    "position_axes",
    "position_settling",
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
