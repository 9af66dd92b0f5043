"""The Ballbot scene (Sec. 7.2.1, App. C.2): the robot from trimesh primitives on
a floor, posed from a trace of the 11 states (7.11), with the set points, the
x-y path and GINA's temporary set point.

The robot: the ball (radius r_B = 0.125 m, two coloured hemispheres and a
band, so that rolling is seen), a cuboid frame 0.6 m high above the ball (four
posts and three plates; overall height 0.85 m) and three omniwheels 120 deg
apart touching the ball at the work angle eta_w = pi/4 from the vertical, wheel
1 in +x at gamma = 0 (``tsstudio.plants.ballbot.wheel_angles``).

Poses (``ballbot_poses``, pure numpy): the ball's centre at (x, y, r_B); the
ball rolls without slipping, so each step's displacement d turns it about the
horizontal axis z x d by |d| / r_B (the positions of the trace are used, which
integrates x_dot, y_dot exactly as drawn); the body turns about the ball's
centre by R = R_x(alpha) R_y(beta) R_z(gamma): yaw about its own vertical
axis, then the tilts about the world's x and y axes (right-hand rule: beta > 0
leans the top towards +x, alpha > 0 towards -y; the planar models of (C.4) and
(C.6) are in the world's x-z and y-z planes). The spin psi_dot of the ball
about the vertical is not drawn.

The floor is the world's x-y plane in metres, shifted by ``OFFSET`` (beside the
DA view at the origin); it spans |x|, |y| <= ``FLOOR_HALF``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import trimesh
import viser

from tsstudio.arrays import Array

__all__ = [
    "BODY_HEIGHT",
    "FLOOR_HALF",
    "OFFSET",
    "R_BALL",
    "UNIT_NAMES",
    "WHEEL_AZIMUTHS",
    "BallbotView",
    "RunSummary",
    "ballbot_meshes",
    "ballbot_poses",
    "body_rotation",
    "camera_targets",
    "floor_point",
    "level_ratio",
    "plot_series",
    "point_labels",
    "quat_multiply",
    "rolling_quaternions",
    "run_summary",
    "unit_columns",
    "wheel_contacts",
]

ROOT = "/ballbot"
OFFSET = (0.0, -13.0, 0.0)
"""Where the floor's origin is in the world (the DA view stays at the origin)."""
R_BALL = 0.125
"""Ball radius r_B [m] (Table C.2)."""
BODY_HEIGHT = 0.6
"""Height of the body frame above the ball [m] (Sec. 7.2.1)."""
BODY_WIDTH = 0.36
"""Side of the body frame's square plates [m] (not given; drawn)."""
WORK_ANGLE = np.pi / 4
"""Omniwheel work angle eta_w: the contact point's angle from the vertical."""
WHEEL_RADIUS = 0.05
"""Omniwheel radius drawn [m]."""
WHEEL_AZIMUTHS = np.array([0.0, 2.0, 4.0]) * np.pi / 3.0
"""Azimuth of each wheel's contact point in the body frame [rad] (wheel 1: +x)."""
FLOOR_HALF = 10.0
"""The floor spans |x|, |y| <= 10 m (a 20 m floor)."""


# -- pure geometry ---------------------------------------------------------------
def quat_multiply(a: Array, b: Array) -> Array:
    """Hamilton product a b of quaternions (..., 4) in wxyz order."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _axis_angle(axis: Array, angle: Array) -> Array:
    """Quaternions (N, 4) of rotations by ``angle`` (N,) about unit ``axis`` (N, 3)."""
    h = 0.5 * np.asarray(angle, dtype=float)
    return np.concatenate([np.cos(h)[:, None], np.sin(h)[:, None] * axis], axis=1)


def rolling_quaternions(xy: Array, r_ball: float = R_BALL) -> Array:
    """The ball's orientation along a path of its centre, rolling without slip.

    Each step d = p_k - p_(k-1) turns the ball about the horizontal axis
    z x d by |d| / r_B (world frame); the orientations are the running product,
    computed by a parallel prefix scan (log2 N vectorised products).

    Parameters
    ----------
    xy : (N, 2) float
        The ball centre's floor position [m].
    r_ball : float
        Ball radius [m].

    Returns
    -------
    wxyz : (N, 4) float
        Unit quaternions, the first the identity.
    """
    p = np.asarray(xy, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"xy: must be (N, 2) float, got shape {p.shape}")
    n = p.shape[0]
    q = np.zeros((n, 4))
    q[:, 0] = 1.0
    if n < 2:
        return q
    d = np.diff(p, axis=0)
    dist = np.hypot(d[:, 0], d[:, 1])
    axis = np.zeros((n - 1, 3))
    moved = dist > 0
    axis[moved, 0] = -d[moved, 1] / dist[moved]
    axis[moved, 1] = d[moved, 0] / dist[moved]
    q[1:] = _axis_angle(axis, dist / r_ball)
    k = 1
    while k < n:  # Hillis-Steele scan: Q_i = dq_i ... dq_1 (later on the left)
        q[k:] = quat_multiply(q[k:], q[:-k].copy())
        k *= 2
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def body_rotation(alpha: Array, beta: Array, gamma: Array) -> Array:
    """The body's orientation R = R_x(alpha) R_y(beta) R_z(gamma), as wxyz (N, 4).

    Yaw about the body's vertical axis first, then the tilts about the world's
    x and y axes (module docstring)."""
    a, b, g = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (alpha, beta, gamma))
    n = a.shape[0]
    ex = np.tile([1.0, 0.0, 0.0], (n, 1))
    ey = np.tile([0.0, 1.0, 0.0], (n, 1))
    ez = np.tile([0.0, 0.0, 1.0], (n, 1))
    qa, qb, qg = _axis_angle(ex, a), _axis_angle(ey, b), _axis_angle(ez, g)
    return quat_multiply(qa, quat_multiply(qb, qg))


def ballbot_poses(
    trace_x: Array, r_ball: float = R_BALL
) -> dict[str, tuple[Array, Array]]:
    """Poses of the ball and the body along a trace (floor coordinates).

    Parameters
    ----------
    trace_x : (N, 11) float
        States in the order (7.11) (``tsstudio.plants.ballbot.STATE_NAMES``).
    r_ball : float
        Ball radius [m].

    Returns
    -------
    dict
        "ball" and "body", each (wxyz (N, 4), position (N, 3)): both centred on
        the ball's centre (x, y, r_B); the body's mesh is built about that point.
    """
    x = np.asarray(trace_x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 11:
        raise ValueError(f"trace_x: must be (N, 11) float (7.11), got {x.shape}")
    pos = np.column_stack([x[:, 0], x[:, 1], np.full(x.shape[0], r_ball)])
    return {
        "ball": (rolling_quaternions(x[:, :2], r_ball), pos),
        "body": (body_rotation(x[:, 2], x[:, 3], x[:, 4]), pos.copy()),
    }


def wheel_contacts(r_ball: float = R_BALL) -> Array:
    """(3, 3) the wheels' contact points on the ball in the body frame (about
    the ball's centre): azimuth ``WHEEL_AZIMUTHS``, eta_w = pi/4 from the top."""
    az = WHEEL_AZIMUTHS
    s, c = np.sin(WORK_ANGLE), np.cos(WORK_ANGLE)
    return r_ball * np.column_stack([np.cos(az) * s, np.sin(az) * s, np.full(3, c)])


def floor_point(
    origin: Sequence[float],
    direction: Sequence[float],
    offset: Sequence[float] = OFFSET,
) -> tuple[float, float] | None:
    """Where a ray (world frame) meets the floor, in floor coordinates [m], or
    None if it runs parallel to the floor or away from it."""
    o = np.asarray(origin, dtype=float) - np.asarray(offset, dtype=float)
    d = np.asarray(direction, dtype=float)
    if abs(d[2]) < 1e-9:
        return None
    s = -o[2] / d[2]
    if s < 0:
        return None
    p = o + s * d
    return float(p[0]), float(p[1])


def _rot(axis: Sequence[float], angle: float) -> Array:
    return trimesh.transformations.rotation_matrix(angle, axis)


def ballbot_meshes(r_ball: float = R_BALL) -> dict[str, trimesh.Trimesh]:
    """The robot's meshes about the ball's centre, body frame [m].

    "ball_a", "ball_b": the ball's hemispheres (z > 0, z < 0 in the ball's own
    frame), "band": a ring about the ball's x axis; "frame": posts and plates
    from the ball's top to 0.6 m above it; "wheels": three omniwheels."""
    ball = trimesh.creation.icosphere(subdivisions=3, radius=r_ball)
    up = ball.triangles_center[:, 2] >= 0
    halves = {}
    for key, keep in (("ball_a", up), ("ball_b", ~up)):
        m = ball.copy()
        m.update_faces(keep)
        m.remove_unreferenced_vertices()
        halves[key] = m
    band = trimesh.creation.annulus(
        r_min=0.97 * r_ball, r_max=1.02 * r_ball, height=0.025
    )
    band.apply_transform(_rot([0, 1, 0], np.pi / 2))  # a ring about the x axis
    z0, z1 = r_ball + 0.02, r_ball + BODY_HEIGHT
    w = BODY_WIDTH
    parts = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            post = trimesh.creation.box(extents=[0.02, 0.02, z1 - z0])
            post.apply_translation([sx * w / 2, sy * w / 2, (z0 + z1) / 2])
            parts.append(post)
    for z in (z0, z0 + 0.45 * (z1 - z0), z1):
        plate = trimesh.creation.box(extents=[w + 0.02, w + 0.02, 0.015])
        plate.apply_translation([0, 0, z])
        parts.append(plate)
    wheels = []
    for az, p in zip(WHEEL_AZIMUTHS, wheel_contacts(r_ball), strict=True):
        u = p / np.linalg.norm(p)  # outward normal at the contact
        axle = np.array(
            [
                -np.cos(az) * np.cos(WORK_ANGLE),
                -np.sin(az) * np.cos(WORK_ANGLE),
                np.sin(WORK_ANGLE),
            ]
        )  # in the meridian plane, perpendicular to u: the wheel rolls azimuthally
        wheel = trimesh.creation.cylinder(radius=WHEEL_RADIUS, height=0.03)
        align = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], axle)
        wheel.apply_transform(align)
        wheel.apply_translation(p + WHEEL_RADIUS * u)
        motor = trimesh.creation.box(extents=[0.05, 0.05, 0.05])
        motor.apply_translation(p + WHEEL_RADIUS * u + 0.04 * axle)
        wheels += [wheel, motor]
    return {
        **halves,
        "band": band,
        "frame": trimesh.util.concatenate(parts),
        "wheels": trimesh.util.concatenate(wheels),
    }


# -- the scene ---------------------------------------------------------------------
class BallbotView:
    """The Ballbot, the floor, set points, path and temporary set point in
    ``scene`` under /ballbot (floor coordinates: metres, shifted by OFFSET).

    ``on_floor_click(x, y)`` is called with the floor point of a click on the
    floor (viser's per-node ``on_click`` of the floor mesh)."""

    def __init__(
        self,
        scene: viser.SceneApi,
        on_floor_click: Callable[[float, float], None] | None = None,
    ) -> None:
        self.scene = scene
        self.on_floor_click = on_floor_click
        self.frame = scene.add_frame(ROOT, position=OFFSET, show_axes=False)
        h = FLOOR_HALF
        floor = trimesh.creation.box(extents=[2 * h, 2 * h, 0.01])
        floor.apply_translation([0, 0, -0.006])
        self.floor = scene.add_mesh_simple(
            f"{ROOT}/floor", floor.vertices, floor.faces, color=(215, 215, 205)
        )
        scene.add_grid(
            f"{ROOT}/grid",
            width=2 * h,
            height=2 * h,
            cell_size=1.0,
            section_size=5.0,
            position=(0.0, 0.0, 0.001),
        )
        # the floor's scale: the 5 m section lines labelled along the edges
        self.scale_labels: list[viser.LabelHandle] = []
        for k, v in enumerate(range(-int(h), int(h) + 1, 5)):
            self.scale_labels += [
                scene.add_label(
                    f"{ROOT}/scale-x{k}", f"x = {v} m", position=(v, -h - 0.4, 0.02)
                ),
                scene.add_label(
                    f"{ROOT}/scale-y{k}", f"y = {v} m", position=(-h - 0.8, v, 0.02)
                ),
            ]

        @self.floor.on_click
        def _(event: viser.SceneNodePointerEvent) -> None:
            self.click(event.ray_origin, event.ray_direction)

        m = ballbot_meshes()
        self.ball = scene.add_frame(f"{ROOT}/ball", show_axes=False)
        self.body = scene.add_frame(f"{ROOT}/body", show_axes=False)
        colors = {
            "ball_a": (220, 60, 40),
            "ball_b": (240, 240, 240),
            "band": (30, 30, 30),
            "frame": (90, 110, 140),
            "wheels": (40, 40, 40),
        }
        for key, mesh in m.items():
            parent = "ball" if key.startswith("ball") or key == "band" else "body"
            scene.add_mesh_simple(
                f"{ROOT}/{parent}/{key}", mesh.vertices, mesh.faces, color=colors[key]
            )
        self.target = scene.add_icosphere(
            f"{ROOT}/x_t", radius=0.06, color=(150, 60, 200), position=(0, 0, 0.06)
        )
        self.target_label = scene.add_label(
            f"{ROOT}/x_t/label", "x_t*", position=(0.0, 0.0, 0.12)
        )
        self.points: list[object] = []
        self.path = None
        self.poses: dict[str, tuple[Array, Array]] | None = None
        self.sample = -1
        """The sample shown (-1: the start pose)."""
        self.show_pose(np.zeros(11))

    def click(self, origin: Sequence[float], direction: Sequence[float]) -> None:
        """A click's ray (world frame): its floor point goes to ``on_floor_click``."""
        p = floor_point(origin, direction)
        if p is not None and self.on_floor_click is not None:
            self.on_floor_click(*p)

    def set_points(
        self, points: Sequence[tuple[float, float]], active: int = -1
    ) -> None:
        """Markers with labels 1..k at the set points' (x, y) [m]; ``active`` red."""
        for h in self.points:
            h.remove()
        self.points = []
        for k, (x, y) in enumerate(points):
            col = (220, 30, 30) if k == active else (240, 150, 30)
            node = f"{ROOT}/sp{k}"
            self.points.append(
                self.scene.add_icosphere(
                    node, radius=0.07, color=col, position=(x, y, 0.07)
                )
            )
        for g, (x, y, text) in enumerate(point_labels(points)):
            self.points.append(
                self.scene.add_label(f"{ROOT}/sp-label{g}", text, position=(x, y, 0.2))
            )

    def load(self, x: Array, step: int = 1) -> None:
        """Poses of a trace (N, 11) and its x-y path as a line on the floor."""
        self.poses = ballbot_poses(x)
        xy = np.asarray(x, dtype=float)[:: max(1, step), :2]
        if self.path is not None:
            self.path.remove()
            self.path = None
        if xy.shape[0] >= 2:
            pts = np.column_stack([xy, np.full(len(xy), 0.005)])
            segs = np.stack([pts[:-1], pts[1:]], axis=1)
            self.path = self.scene.add_line_segments(
                f"{ROOT}/path",
                segs,
                colors=(20, 120, 220),
                thickness=3.0,
                thickness_units="screen",
            )
        self.sample = -1

    def show(self, k: int, x_t: Array | None = None) -> None:
        """Show sample ``k`` of the loaded trace; ``x_t`` (11,) GINA's temporary
        set point (its (x, y) marks the floor)."""
        if self.poses is None:
            return
        for key, node in (("ball", self.ball), ("body", self.body)):
            wxyz, pos = self.poses[key]
            node.wxyz = tuple(float(v) for v in wxyz[k])
            node.position = tuple(float(v) for v in pos[k])
        self.sample = int(k)
        if x_t is not None:
            self.target.position = (float(x_t[0]), float(x_t[1]), 0.06)

    def show_pose(self, x: Array) -> None:
        """Pose the robot at one state (11,) (no rolling history)."""
        p = ballbot_poses(np.asarray(x, dtype=float)[None, :])
        for key, node in (("ball", self.ball), ("body", self.body)):
            wxyz, pos = p[key]
            node.wxyz = tuple(float(v) for v in wxyz[0])
            node.position = tuple(float(v) for v in pos[0])

    def remove(self) -> None:
        """Remove the scene (everything is under its frame)."""
        self.frame.remove()


def point_labels(
    points: Sequence[tuple[float, float]], tol: float = 0.05
) -> list[tuple[float, float, str]]:
    """One label per place: set points closer than ``tol`` [m] to an earlier
    one share its label ("2, 3, 4"), so that labels at one place do not
    overlap."""
    out: list[list] = []
    for k, (x, y) in enumerate(points):
        for g in out:
            if math.hypot(g[0] - x, g[1] - y) < tol:
                g[2].append(str(k + 1))
                break
        else:
            out.append([float(x), float(y), [str(k + 1)]])
    return [(x, y, ", ".join(ks)) for x, y, ks in out]


def camera_targets(
    points: Sequence[tuple[float, float]],
    robot: tuple[float, float] | None = None,
) -> dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """Camera (position, look-at) in the world for the views "Ballbot" (oblique,
    close on the robot at floor point ``robot``, so that its 0.85 m fill the
    view; over the set points' centre when no robot is given), "Top" (looking
    down on the set points and the robot) and "DA" (the DA view at the
    origin)."""
    extra = [] if robot is None else [tuple(robot)]
    xy = np.array([(0.0, 0.0), *points, *extra], dtype=float)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    cx, cy = 0.5 * (lo + hi) + np.asarray(OFFSET[:2])
    span = float(max(np.max(hi - lo), 2.0))
    if robot is None:
        bb = ((cx, cy - 0.9 * span - 1.5, 0.5 * span + 1.2), (cx, cy, 0.3))
    else:
        rx, ry = float(robot[0]) + OFFSET[0], float(robot[1]) + OFFSET[1]
        bb = ((rx, ry - 3.0, OFFSET[2] + 1.6), (rx, ry, OFFSET[2] + 0.4))
    return {
        "Ballbot": bb,
        "Top": ((cx, cy - 0.01, 1.2 * span + 2.0), (cx, cy, 0.0)),
        "DA": ((3.0, -3.0, 2.0), (0.0, 0.0, 0.0)),
    }


# -- the numbers the Ballbot panels show (the panels do no numpy) ----------------------
UNIT_NAMES = ("VCU", "braking", "PCU")
"""The active unit codes 0, 1, 2 (``tsstudio.setpoint.ballbot.UNITS``)."""


@dataclass(frozen=True, slots=True)
class RunSummary:
    """What the Run panel says of a finished Ballbot run."""

    t_end: float
    """Simulated time [s]."""
    u_peak: float
    """max |u_i| over the run [V]."""
    worst_ratio: float
    """max V / eta of the active unit (nan: no level)."""
    in_da: bool
    """The state stayed in the active unit's DA (``BallbotTrace.in_da``)."""
    reached: tuple[float, ...]
    """Reaching time of each set point [s] (nan: never)."""
    units: tuple[str, ...]
    """The units active at some sample (``UNIT_NAMES``), sorted."""
    u_demand_peak: float = float("nan")
    """max |u_demand,i| over the run: the voltages asked for before the motors'
    12 V clip [V] (``u_peak`` where the trace has no demand)."""

    @property
    def n_reached(self) -> int:
        """How many set points were reached."""
        return sum(1 for r in self.reached if np.isfinite(r))


def run_summary(trace: object) -> RunSummary:
    """The figures of a ``BallbotTrace`` for the Run panel."""
    tr = trace
    ratio = level_ratio(tr)
    finite = np.isfinite(ratio)
    return RunSummary(
        t_end=float(tr.t[-1]) if len(tr.t) else 0.0,
        u_peak=float(np.max(np.abs(tr.u))) if len(tr.t) else 0.0,
        worst_ratio=float(np.max(ratio[finite])) if np.any(finite) else float("nan"),
        in_da=bool(np.all(tr.in_da)),
        reached=tuple(float(r) for r in np.asarray(tr.reached, dtype=float)),
        units=tuple(sorted({UNIT_NAMES[int(u)] for u in np.unique(tr.unit)})),
        u_demand_peak=float(
            np.max(np.abs(getattr(tr, "u_demand", tr.u))) if len(tr.t) else 0.0
        ),
    )


def level_ratio(trace: object) -> Array:
    """(N,) V / eta of the active unit along a ``BallbotTrace`` (nan: eta <= 0)."""
    V = np.asarray(trace.V, dtype=float)
    eta = np.asarray(trace.eta, dtype=float)
    out = np.full(V.shape, np.nan)
    ok = eta > 0
    out[ok] = V[ok] / eta[ok]
    return out


def plot_series(trace: object, u_max: float = 12.0) -> dict[str, tuple[Array, ...]]:
    """The time series of a ``BallbotTrace`` for the plots, display units.

    Returns
    -------
    dict
        "t" (t,); "states" (x [m], y [m]); "rate" (gamma [deg],: the yaw on its
        own axis); "input" (u1, u2, u3, +u_max, -u_max, max_i |u_demand,i|) [V]
        (the demand before the motors' clip; |u| where the trace has none);
        "level" (V / eta,); "mode" (unit code, set point number 1..k); "c"
        (GINA's c,).
    """
    t = np.asarray(trace.t, dtype=float)
    x = np.asarray(trace.x, dtype=float)
    u = np.asarray(trace.u, dtype=float)
    demand = getattr(trace, "u_demand", None)
    ud = u if demand is None else np.asarray(demand, dtype=float)
    return {
        "t": (t,),
        "states": (x[:, 0], x[:, 1]),
        "rate": (np.degrees(x[:, 4]),),
        "input": (
            u[:, 0],
            u[:, 1],
            u[:, 2],
            np.full_like(t, u_max),
            np.full_like(t, -u_max),
            np.max(np.abs(ud), axis=1) if len(t) else np.zeros(0),
        ),
        "level": (level_ratio(trace),),
        "mode": (
            np.asarray(trace.unit, dtype=float),
            np.asarray(trace.target, dtype=float) + 1.0,
        ),
        "c": (np.asarray(trace.c, dtype=float),),
    }


def unit_columns(
    state_names: Sequence[str], axes: Sequence[str]
) -> tuple[Array, tuple[int, ...]]:
    """A unit design's state columns in the 11-state trace (7.11), and the
    indices of the named view ``axes`` among its states."""
    from tsstudio.plants.ballbot import STATE_NAMES

    names = tuple(state_names)
    cols = np.array([STATE_NAMES.index(n) for n in names], dtype=int)
    return cols, tuple(names.index(n) for n in axes if n in names)
