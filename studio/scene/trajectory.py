"""The trajectory scene (Ch. 8, Sec. 12.1-12.3): a planned path with its
waypoints, the velocity arrows at them, the moving reference and the plant
mesh following it (the Ballbot, the pendulum cart, the VTOL).

Planes. Each kind draws its plan's ``path`` (``tsstudio.tracking.plan.Plan``)
in a plane of the world, under ``ROOT`` shifted by ``OFFSET``:

- "ballbot-waypoints": the floor, world (x, y, 0) in metres (z up); the robot
  from ``tsstudio.scene.ballbot`` (its meshes and ``ballbot_poses``; the yaw
  is not planned and drawn as 0).
- "pendulum-trajectory": the rail along the world's x axis, world
  (2.5 x, 0, 0) (the pendulum's display scale ``tsstudio.scene.plant.SCALE``);
  the cart and rod of ``tsstudio.scene.plant`` posed from (phi, x).
- "vtol-evasive": the VTOL flies in a vertical plane. Its x (horizontal) and
  y (up, against gravity, (12.14)) are drawn as world (s x, 0, s y) with
  s = ``VTOL_SCALE`` = 0.1 (10 m of flight per world unit): the plane's y
  becomes the world's z, the flight plane is the world's x-z plane at y = 0,
  seen from -y with x to the right. The roll theta > 0 turns the thrust
  (body up axis) towards -x ((12.14): x'' = -u1 sin theta), i.e. a rotation
  by -theta about the world's +y axis. The aircraft is drawn 2 units wide
  (20 m at that scale: enlarged, the thesis gives no size, so that it is seen on
  a 100 m path) and ``VTOL_LIFT`` in front of its plane, on the camera's side.

Everything here is geometry (numpy, trimesh); the numbers of the plan come
from the engine.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import trimesh
import viser

from tsstudio.arrays import Array
from tsstudio.scene.ballbot import ballbot_meshes, ballbot_poses
from tsstudio.scene.plant import SCALE as PENDULUM_SCALE
from tsstudio.scene.plant import pendulum_meshes, pendulum_pose

__all__ = [
    "OFFSET",
    "ROOT",
    "STRIP_Z",
    "VTOL_SCALE",
    "TrajectoryView",
    "arrow_segments",
    "ballbot_states",
    "camera_view",
    "extent",
    "from_world",
    "input_series",
    "limit_line",
    "passed_count",
    "path_series",
    "peak_table",
    "plane_point",
    "plane_points",
    "remaining_waypoints",
    "same_waypoints",
    "to_world",
    "use_series",
    "vtol_meshes",
    "vtol_pose",
    "waypoint_array",
    "waypoint_rows",
]

ROOT = "/trajectory"
OFFSET = (0.0, -13.0, 0.0)
"""Where the plane's origin is in the world (the DA view stays at the origin)."""
VTOL_SCALE = 0.1
"""World units per metre of the VTOL's flight (a 100 m manoeuvre spans 10)."""
MARKER_SCALE = {"ballbot-waypoints": 2.0, "vtol-evasive": 3.0}
"""Marker sizes relative to the pendulum's (the Ballbot's floor is 16 m wide,
the VTOL's plane 10 units)."""
VTOL_LIFT = 0.3
"""The aircraft is drawn this far in front of its flight plane (towards the
camera at -y), so that the reference marker in the plane does not hide it."""
STRIP_Z = -0.13
"""Height of the pendulum's strip (below the cart's box, drawn 0.25 high)."""
ARROW_SHARE = 0.12
"""The longest velocity arrow as a share of the path's extent."""


# -- planes ------------------------------------------------------------------------
def _scale(kind: str) -> float:
    if kind == "vtol-evasive":
        return VTOL_SCALE
    if kind == "pendulum-trajectory":
        return PENDULUM_SCALE
    return 1.0


def to_world(kind: str, p: Array, lift: float = 0.0) -> Array:
    """(K, 2) plane points [m] -> (K, 3) points under ``ROOT`` (module docstring);
    ``lift`` [world units] off the plane (towards the viewer for the VTOL)."""
    p = np.atleast_2d(np.asarray(p, dtype=float))
    s = _scale(kind)
    out = np.zeros((p.shape[0], 3))
    if kind == "vtol-evasive":
        out[:, 0], out[:, 1], out[:, 2] = s * p[:, 0], -lift, s * p[:, 1]
    elif kind == "pendulum-trajectory":
        out[:, 0], out[:, 2] = s * p[:, 0], lift
    else:
        out[:, 0], out[:, 1], out[:, 2] = p[:, 0], p[:, 1], lift
    return out


def from_world(kind: str, q: Array) -> Array:
    """(K, 3) points under ``ROOT`` -> (K, 2) plane points [m] (inverse of
    ``to_world`` on the plane)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    s = _scale(kind)
    if kind == "vtol-evasive":
        return np.column_stack([q[:, 0] / s, q[:, 2] / s])
    if kind == "pendulum-trajectory":
        return np.column_stack([q[:, 0] / s, np.zeros(q.shape[0])])
    return q[:, :2].copy()


def plane_point(
    kind: str,
    origin: Sequence[float],
    direction: Sequence[float],
    offset: Sequence[float] = OFFSET,
) -> tuple[float, float] | None:
    """Where a ray (world frame) meets the kind's plane, in plane coordinates
    [m] (the pendulum: (x, 0)), or None if parallel to it or pointing away."""
    o = np.asarray(origin, dtype=float) - np.asarray(offset, dtype=float)
    if kind == "pendulum-trajectory":
        o[2] -= STRIP_Z  # the click lands on the strip below the cart
    d = np.asarray(direction, dtype=float)
    axis = 1 if kind == "vtol-evasive" else 2  # the plane's normal
    if abs(d[axis]) < 1e-9:
        return None
    s = -o[axis] / d[axis]
    if s < 0:
        return None
    p = from_world(kind, o + s * d)[0]
    return float(p[0]), float(p[1])


def extent(points: Array, margin: float = 0.15) -> tuple[Array, Array]:
    """(lo, hi) of (K, 2) plane points, widened by ``margin`` of the span
    (at least 1 m, so that a single point or a straight path has a plane)."""
    p = np.atleast_2d(np.asarray(points, dtype=float))
    lo, hi = p.min(axis=0), p.max(axis=0)
    pad = np.maximum(margin * np.max(hi - lo), 1.0)
    return lo - pad, hi + pad


def arrow_segments(kind: str, waypoints: Array, velocities: Array) -> Array:
    """(N, 2, 3) line segments: one arrow (shaft and two barbs) per waypoint
    with a non-zero velocity, in world units under ``ROOT``; the longest is
    ``ARROW_SHARE`` of the path's extent, the others to scale."""
    W = np.atleast_2d(np.asarray(waypoints, dtype=float))
    V = np.atleast_2d(np.asarray(velocities, dtype=float))
    if W.shape[1] == 1:
        W, V = np.column_stack([W, 0 * W]), np.column_stack([V, 0 * V])
    speed = np.hypot(V[:, 0], V[:, 1])
    if W.shape[0] == 0 or not np.any(speed > 1e-12):
        return np.zeros((0, 2, 3))
    span = max(float(np.max(W.max(axis=0) - W.min(axis=0))), 1.0)
    length = ARROW_SHARE * span
    segs = []
    for w, v, sp in zip(W, V, speed, strict=True):
        if sp <= 1e-12:
            continue
        tip = w + v * (length / float(np.max(speed)))
        d = (tip - w) / np.linalg.norm(tip - w)
        n = np.array([-d[1], d[0]])
        barb = 0.3 * np.linalg.norm(tip - w)
        a, b, c, e = to_world(
            kind,
            np.array([w, tip, tip - barb * (d - 0.5 * n), tip - barb * (d + 0.5 * n)]),
        )
        segs += [(a, b), (b, c), (b, e)]
    return np.asarray(segs, dtype=float)


def camera_view(
    kind: str, points: Array
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Camera (position, look-at) in the world over plane ``points`` (K, 2):
    oblique on the Ballbot's floor, from the side on the pendulum's rail, from
    -y onto the VTOL's vertical flight plane."""
    lo, hi = extent(points, 0.1)
    c = to_world(kind, 0.5 * (lo + hi)[None, :])[0] + np.asarray(OFFSET)
    span = float(np.max(to_world(kind, hi[None, :]) - to_world(kind, lo[None, :])))
    span = max(span, 2.0)
    if kind == "vtol-evasive":
        pos = c + np.array([0.0, -1.3 * span, 0.15 * span])
    elif kind == "pendulum-trajectory":
        pos = c + np.array([0.0, -1.2 * span - 1.0, 0.5 * span + 0.5])
        c = c + np.array([0.0, 0.0, 0.4])
    else:
        pos = c + np.array([0.0, -0.9 * span, 0.7 * span])
    return tuple(float(v) for v in pos), tuple(float(v) for v in c)


def passed_count(plan: Any, t: float) -> int:
    """Waypoints passed at time t of ``plan`` (the start counts): 1 + the
    pieces that end at or before t (as ``tracking.plan.replan`` counts them)."""
    return 1 + int(np.sum(np.asarray(plan.piece_ends) <= float(t)))


# -- the plants' poses ---------------------------------------------------------------
def ballbot_states(plan: Any) -> Array:
    """(K, 11) Ballbot states (7.11) of a ``ballbot-waypoints`` plan: x, y,
    alpha, beta and their rates from x_T; the yaw and the ball's spin 0."""
    from tsstudio.plants.ballbot import STATE_NAMES

    names = list(plan.state_names)
    out = np.zeros((plan.t.size, len(STATE_NAMES)))
    for j, n in enumerate(STATE_NAMES):
        if n in names:
            out[:, j] = plan.x[names.index(n)]
    return out


def vtol_pose(x: float, y: float, theta: float) -> tuple[Array, Array]:
    """(position (3,), wxyz (4,)) of the VTOL at plane point (x, y) [m] with roll
    theta [rad] (module docstring: -theta about the world's +y axis)."""
    pos = to_world("vtol-evasive", np.array([[x, y]]))[0]
    h = -0.5 * float(theta)
    return pos, np.array([np.cos(h), 0.0, np.sin(h), 0.0])


def vtol_meshes(span: float = 2.0) -> dict[str, trimesh.Trimesh]:
    """A small aircraft seen from the front (body frame: x along the wings,
    z up, y along the fuselage), ``span`` world units wide: "body" (fuselage
    and fin), "wings", "thrusters" (two nacelles at the wing tips, thrust
    along +z)."""
    fus = trimesh.creation.cylinder(radius=0.07 * span, height=0.8 * span)
    fus.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    fin = trimesh.creation.box(extents=[0.02 * span, 0.15 * span, 0.18 * span])
    fin.apply_translation([0.0, 0.32 * span, 0.13 * span])
    wings = trimesh.creation.box(extents=[span, 0.18 * span, 0.025 * span])
    nacelles = []
    for sx in (-1.0, 1.0):
        n = trimesh.creation.cylinder(radius=0.06 * span, height=0.22 * span)
        n.apply_translation([sx * 0.5 * span, 0.0, 0.05 * span])
        nacelles.append(n)
    return {
        "body": trimesh.util.concatenate([fus, fin]),
        "wings": wings,
        "thrusters": trimesh.util.concatenate(nacelles),
    }


# -- the numbers the panel shows -----------------------------------------------------
def waypoint_array(waypoints: Any) -> Array:
    """(w + 1, d) float array of waypoints [m] (a 1-D sequence: d = 1)."""
    W = np.asarray(waypoints, dtype=float)
    return W[:, None] if W.ndim == 1 else W


def same_waypoints(a: Any, b: Any) -> bool:
    """Whether two waypoint sequences are the same (shape and values)."""
    A, B = waypoint_array(a), waypoint_array(b)
    return A.shape == B.shape and bool(np.allclose(A, B))


def plane_points(waypoints: Any, path: Array | None = None) -> Array:
    """(K, 2) plane points [m] of the waypoints (the pendulum's cart positions
    get y = 0) and, if given, the (K', 2) ``path`` below them."""
    W = waypoint_array(waypoints)
    if W.shape[1] == 1:
        W = np.column_stack([W[:, 0], np.zeros(len(W))])
    return W if path is None else np.vstack([W, np.asarray(path, dtype=float)])


def waypoint_rows(
    waypoints: Any, plan: Any = None
) -> list[tuple[tuple[float, ...], tuple[float, ...] | None, float | None]]:
    """Per waypoint (its coordinates [m], the plan's velocity there [m/s], the
    time the plan reaches it [s]); the last two None unless ``plan`` went
    through these waypoints."""
    W = waypoint_array(waypoints)
    through = plan is not None and same_waypoints(plan.waypoints, W)
    V = np.asarray(plan.velocities, dtype=float) if through else None
    rows: list[tuple[tuple[float, ...], tuple[float, ...] | None, float | None]] = []
    for k, w in enumerate(W):
        pt = tuple(float(c) for c in w)
        if V is None:
            rows.append((pt, None, None))
            continue
        v = tuple(float(c) for c in np.atleast_1d(V[k]))
        t = 0.0 if k == 0 else float(plan.piece_ends[k - 1])
        rows.append((pt, v, t))
    return rows


def remaining_waypoints(waypoints: Any, plan: Any, t: float) -> Array | None:
    """The waypoints a replan at time t goes through: None (those of ``plan``
    not yet passed) if they are the plan's, else the edited ``waypoints`` from
    the first one not yet passed at t."""
    W = waypoint_array(waypoints)
    if same_waypoints(W, plan.waypoints):
        return None
    return W[min(passed_count(plan, t), len(W)) :]


def path_series(kind: str, plan: Any) -> tuple[tuple[str, Array], ...]:
    """(label, series) of the reference position plotted: x and y [m]; the
    pendulum's cart position x only (its path's y is 0)."""
    path = np.asarray(plan.path, dtype=float)
    if kind == "pendulum-trajectory":
        return (("x [m]", path[:, 0]),)
    return (("x [m]", path[:, 0]), ("y [m]", path[:, 1]))


def limit_line(plan: Any) -> Array:
    """The constant line 1 (a use |.| / limit at the limit) over ``plan.t``."""
    return np.ones(np.asarray(plan.t).size)


def input_series(plan: Any) -> dict[str, tuple[Array, ...]]:
    """Per limited input its series for a plot: "input:<name>" -> (u, +limit,
    -limit) and, where a rate limit exists, "rate:<name>" -> (u_dot, +rate,
    -rate) (constant lines of the limits the trajectory keeps)."""
    out: dict[str, tuple[Array, ...]] = {}
    one = np.ones(plan.t.size)
    for i, name in enumerate(plan.input_names):
        lim = plan.limits.get(name)
        if lim is not None:
            out[f"input:{name}"] = (plan.u[i], lim * one, -lim * one)
        rate = plan.rate_limits.get(name)
        if rate is not None:
            out[f"rate:{name}"] = (plan.u_dot[i], rate * one, -rate * one)
    return out


def use_series(plan: Any) -> dict[str, Array]:
    """Per constraint its use |.| / limit over time (the peak of each is
    ``plan.peak``): inputs and rates by name from ``plan.limits`` /
    ``plan.rate_limits``; the others (tilts) from the flat plant's
    |weights . [x_T; u_T]| / limit (8.6). A constraint on rates of states
    (no samples of x_dot_T in the plan) is left out."""
    out: dict[str, Array] = {}
    names = list(plan.input_names)
    V = np.vstack([plan.x, plan.u])
    cons = {c.name: c for c in getattr(plan.plant, "constraints", ()) or ()}
    for name in plan.constraint_names:
        base = name[:-4] if name.endswith("_dot") else name
        if base in names and name.endswith("_dot") and base in plan.rate_limits:
            out[name] = np.abs(plan.u_dot[names.index(base)]) / plan.rate_limits[base]
        elif name in names and name in plan.limits:
            out[name] = np.abs(plan.u[names.index(name)]) / plan.limits[name]
        elif name in cons:
            w = np.asarray(cons[name].weights, dtype=float)
            if w.size >= V.shape[0] and not np.any(w[V.shape[0] :]):
                out[name] = np.abs(w[: V.shape[0]] @ V) / cons[name].limit
    return out


def peak_table(plan: Any) -> list[tuple[str, float, float | None]]:
    """(constraint name, peak use |.| / limit, limit in SI units or None) of
    every constraint of ``plan`` (the limit of a tilt from the flat plant)."""
    lim = {**plan.limits, **{f"{k}_dot": v for k, v in plan.rate_limits.items()}}
    for c in getattr(plan.plant, "constraints", ()) or ():
        lim.setdefault(c.name, float(c.limit))
    return [
        (str(n), float(r), lim.get(str(n)))
        for n, r in zip(plan.constraint_names, plan.peak, strict=True)
    ]


# -- the scene -----------------------------------------------------------------------
class TrajectoryView:
    """The plane, waypoints, path, velocity arrows, reference and plant of a
    trajectory ``kind`` in ``scene`` under ``root`` (default ``ROOT``);
    ``on_click(x, y)`` gets the plane point [m] of a click on the plane
    (viser's per-node ``on_click``)."""

    def __init__(
        self,
        scene: viser.SceneApi,
        kind: str,
        points: Array,
        on_click: Callable[[float, float], None] | None = None,
        root: str = ROOT,
    ) -> None:
        self.scene = scene
        self.root = root
        """The scene node everything is under (``ROOT``; the tracking scene
        uses its own)."""
        self.kind = kind
        self.on_click = on_click
        self.frame = scene.add_frame(self.root, position=OFFSET, show_axes=False)
        self.plane: Any = None
        self.markers: list[Any] = []
        self.path: Any = None
        self.arrows: Any = None
        self.plan: Any = None
        self.sample = -1
        self.fit(points)
        self.reference = scene.add_icosphere(
            f"{self.root}/reference", radius=self._size(0.06), color=(150, 60, 200)
        )
        self.reference.visible = False
        self.plant = scene.add_frame(f"{self.root}/plant", show_axes=False)
        self._add_plant()

    def _size(self, base: float) -> float:
        """A marker size in world units (larger on the wide planes)."""
        return base * MARKER_SCALE.get(self.kind, 1.0)

    def fit(self, points: Array) -> None:
        """(Re)draw the clickable plane (floor, rail strip, flight wall) over
        plane ``points`` (K, 2) [m]."""
        lo, hi = extent(points)
        if self.plane is not None:
            self.plane.remove()
        a, b = to_world(self.kind, np.array([lo, hi]))
        size = np.abs(b - a)
        centre = 0.5 * (a + b)
        if self.kind == "vtol-evasive":
            box = trimesh.creation.box(extents=[size[0], 0.01, size[2]])
            box.apply_translation([centre[0], 0.006, centre[2]])
            color = (225, 232, 240)
        elif self.kind == "pendulum-trajectory":
            box = trimesh.creation.box(extents=[size[0], 1.2, 0.01])
            box.apply_translation([centre[0], 0.0, STRIP_Z - 0.005])
            color = (215, 215, 205)
        else:
            box = trimesh.creation.box(extents=[size[0], size[1], 0.01])
            box.apply_translation([centre[0], centre[1], -0.006])
            color = (215, 215, 205)
        self.plane = self.scene.add_mesh_simple(
            f"{self.root}/plane", box.vertices, box.faces, color=color
        )

        @self.plane.on_click
        def _(event: viser.SceneNodePointerEvent) -> None:
            self.click(event.ray_origin, event.ray_direction)

    def click(self, origin: Sequence[float], direction: Sequence[float]) -> None:
        """A click's ray (world frame): its plane point goes to ``on_click``."""
        p = plane_point(self.kind, origin, direction)
        if p is not None and self.on_click is not None:
            self.on_click(*p)

    def _add_plant(self) -> None:
        sc, root = self.scene, f"{self.root}/plant"
        self.parts: dict[str, Any] = {}
        if self.kind == "ballbot-waypoints":
            colors = {
                "ball_a": (220, 60, 40),
                "ball_b": (240, 240, 240),
                "band": (30, 30, 30),
                "frame": (90, 110, 140),
                "wheels": (40, 40, 40),
            }
            self.parts["ball"] = sc.add_frame(f"{root}/ball", show_axes=False)
            self.parts["body"] = sc.add_frame(f"{root}/body", show_axes=False)
            for key, mesh in ballbot_meshes().items():
                parent = "ball" if key.startswith("ball") or key == "band" else "body"
                sc.add_mesh_simple(
                    f"{root}/{parent}/{key}",
                    mesh.vertices,
                    mesh.faces,
                    color=colors[key],
                )
        elif self.kind == "pendulum-trajectory":
            m = {k: v.copy() for k, v in pendulum_meshes().items()}
            for mesh in m.values():
                mesh.apply_scale(PENDULUM_SCALE)
            self.parts["cart"] = sc.add_frame(f"{root}/cart", show_axes=False)
            sc.add_mesh_simple(
                f"{root}/cart/body", m["cart"].vertices, m["cart"].faces,
                color=(60, 60, 70),
            )  # fmt: skip
            self.parts["rod"] = sc.add_frame(
                f"{root}/cart/pivot", position=(0, 0, 0.05), show_axes=False
            )
            sc.add_mesh_simple(
                f"{root}/cart/pivot/rod", m["rod"].vertices, m["rod"].faces,
                color=(230, 120, 20),
            )  # fmt: skip
        else:
            colors = {
                "body": (70, 80, 100),
                "wings": (200, 205, 215),
                "thrusters": (220, 90, 30),
            }
            self.parts["aircraft"] = sc.add_frame(f"{root}/aircraft", show_axes=False)
            for key, mesh in vtol_meshes().items():
                sc.add_mesh_simple(
                    f"{root}/aircraft/{key}", mesh.vertices, mesh.faces,
                    color=colors[key],
                )  # fmt: skip

    def set_waypoints(self, waypoints: Array, selected: int = -1) -> None:
        """Markers and labels 1..w+1 at the waypoints [m] (``selected`` red)."""
        for h in self.markers:
            h.remove()
        self.markers = []
        W = np.atleast_2d(np.asarray(waypoints, dtype=float))
        if W.shape[1] == 1:
            W = np.column_stack([W[:, 0], np.zeros(W.shape[0])])
        lift = self._size(0.07)
        for k, q in enumerate(to_world(self.kind, W, lift)):
            col = (220, 30, 30) if k == selected else (240, 150, 30)
            self.markers.append(
                self.scene.add_icosphere(
                    f"{self.root}/wp{k}",
                    radius=self._size(0.07),
                    color=col,
                    position=tuple(float(v) for v in q),
                )  # fmt: skip
            )
        labels: dict[tuple[float, float], list[str]] = {}
        for k, w in enumerate(W):
            labels.setdefault(
                (round(float(w[0]), 2), round(float(w[1]), 2)), []
            ).append(str(k + 1))
        for g, (w, ks) in enumerate(labels.items()):
            q = to_world(self.kind, np.array([w]), 3 * lift)[0]
            if self.kind == "vtol-evasive":
                q[2] += 3 * lift
            self.markers.append(
                self.scene.add_label(
                    f"{self.root}/wp-label{g}",
                    ", ".join(ks),
                    position=tuple(float(v) for v in q),
                )  # fmt: skip
            )

    def load(self, plan: Any) -> None:
        """Draw ``plan``'s path, its velocity arrows, and pose the plant at t = 0."""
        self.plan = plan
        if self.path is not None:
            self.path.remove()
            self.path = None
        if self.arrows is not None:
            self.arrows.remove()
            self.arrows = None
        pts = to_world(self.kind, plan.path, self._size(0.005))
        step = max(1, pts.shape[0] // 800)
        pts = np.vstack([pts[::step], pts[-1:]])
        if pts.shape[0] >= 2:
            self.path = self.scene.add_line_segments(
                f"{self.root}/path",
                np.stack([pts[:-1], pts[1:]], axis=1),
                colors=(20, 120, 220),
                thickness=3.0,
                thickness_units="screen",
            )
        segs = arrow_segments(self.kind, plan.waypoints, plan.velocities)
        if len(segs):
            segs[:, :, 1 if self.kind == "vtol-evasive" else 2] += (
                -self._size(0.01) if self.kind == "vtol-evasive" else 0.01
            )
            self.arrows = self.scene.add_line_segments(
                f"{self.root}/arrows",
                segs,
                colors=(20, 150, 60),
                thickness=2.5,
                thickness_units="screen",
            )
        self._poses = self._plant_poses(plan)
        self.reference.visible = True
        self.show(0)

    def _plant_poses(self, plan: Any) -> dict[str, tuple[Array, Array]]:
        if self.kind == "ballbot-waypoints":
            return ballbot_poses(ballbot_states(plan))
        if self.kind == "pendulum-trajectory":
            names = list(plan.state_names)
            phi, x = plan.x[names.index("phi")], plan.x[names.index("x")]
            pos = np.column_stack([PENDULUM_SCALE * x, 0 * x, 0 * x])
            wxyz = np.array(
                [
                    pendulum_pose(np.array([p, q]))[1]
                    for p, q in zip(phi, x, strict=True)
                ]
            )
            return {
                "cart": (np.tile([1.0, 0, 0, 0], (x.size, 1)), pos),
                "rod": (wxyz, None),
            }
        names = list(plan.state_names)
        x, y, th = (plan.x[names.index(n)] for n in ("x", "y", "theta"))
        pos = to_world(self.kind, np.column_stack([x, y]), VTOL_LIFT)
        h = -0.5 * th
        wxyz = np.column_stack([np.cos(h), 0 * h, np.sin(h), 0 * h])
        return {"aircraft": (wxyz, pos)}

    def show(self, k: int) -> None:
        """Show sample ``k`` of the loaded plan: the plant and the reference."""
        if self.plan is None:
            return
        k = int(np.clip(k, 0, self.plan.t.size - 1))
        for key, (wxyz, pos) in self._poses.items():
            node = self.parts[key]
            node.wxyz = tuple(float(v) for v in wxyz[k])
            if pos is not None:
                node.position = tuple(float(v) for v in pos[k])
        ref = to_world(self.kind, self.plan.path[k : k + 1], self._size(0.06))[0]
        if self.kind == "ballbot-waypoints":
            ref[2] = 0.06
        self.reference.position = tuple(float(v) for v in ref)
        self.sample = k

    def remove(self) -> None:
        """Remove the scene (everything is under its frame)."""
        self.frame.remove()
