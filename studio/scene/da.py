"""The DA on three chosen coordinates: projection (shadow) and section (slice),
the UoD box, the input-saturation slabs |f x| <= u_max, Monte-Carlo paths and
the current state. Coordinates are shown scaled by the DA's half-extent per
state (so a DA is about a unit ball whatever the units); each axis has ticks at
±1 and a label with the state, its unit and that half-extent ("φ [deg] ±25.2").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
import viser

from tsstudio.arrays import Array
from tsstudio.ellipsoid import projection_shape, section_shape
from tsstudio.panels.units import display_name, display_unit, to_display
from tsstudio.session import MCPaths
from tsstudio.synthesis.design import Design

__all__ = [
    "DAScene",
    "ViewOptions",
    "axis_label",
    "ellipsoid_mesh",
    "pad_point",
    "pad_shape",
    "view_axes",
]

ROOT = "/da"

FLAT = 1e-12
"""Shape entry of a view axis without a state (a design of fewer than three
states): the mesh is flat along it (a 2-D view in the 3-D scene)."""


def view_axes(axes: tuple[int, ...], n: int) -> tuple[int, ...]:
    """The state indices a view of ``axes`` shows for an n-state design.

    Axes beyond the design's states are replaced by its unused states in order;
    with fewer than three states the view has n axes (the others stay flat,
    ``pad_shape`` / ``pad_point``).
    """
    shown = [i for i in dict.fromkeys(int(a) for a in axes) if 0 <= i < n]
    spare = [i for i in range(n) if i not in shown]
    while len(shown) < min(3, n) and spare:
        shown.append(spare.pop(0))
    return tuple(shown[:3])


def pad_shape(S: Array) -> Array:
    """A k x k shape matrix (k <= 3) in the 3-D view: FLAT along the missing axes."""
    out = FLAT * np.eye(3)
    k = S.shape[0]
    out[:k, :k] = S
    return out


def pad_point(y: Array) -> Array:
    """A point of k <= 3 view coordinates in the 3-D view (0 on the missing axes)."""
    out = np.zeros(3)
    out[: len(y)] = y
    return out


def ellipsoid_mesh(S: Array, subdivisions: int = 3) -> trimesh.Trimesh:
    """Mesh of {y : y^T S^-1 y <= 1} (3x3 S) from an icosphere."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    L = np.linalg.cholesky(0.5 * (S + S.T))
    return trimesh.Trimesh(sphere.vertices @ L.T, sphere.faces, process=False)


def _box_segments(half: Array) -> Array:
    corners = (
        np.array(
            [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)],
            dtype=float,
        )
        * half
    )
    edges = [
        (a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1
    ]
    return np.array([[corners[a], corners[b]] for a, b in edges])


def axis_label(name: str, unit: str, half_extent: float) -> str:
    """The label of a DA view axis: state, display unit, the range of the ticks.

    ``half_extent`` is in SI units; e.g. ("phi", "rad", 0.44) -> "φ [deg] ±25.2".
    """
    u = display_unit(unit)
    v = to_display(half_extent, unit)
    return f"{display_name(name)}{f' [{u}]' if u else ''} ±{v:.3g}"


def _axes_segments() -> tuple[Array, Array]:
    """Three axes through the origin, +-1.5, with ticks at +-1 (x red, y green,
    z blue): segments (S, 2, 3) and their colours (S, 2, 3) uint8."""
    segs, cols = [], []
    palette = ((220, 60, 60), (60, 180, 60), (60, 60, 220))
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        o = np.zeros(3)
        o[(k + 1) % 3] = 0.05  # tick direction
        segs.append([-1.5 * e, 1.5 * e])
        segs += [[sgn * e - o, sgn * e + o] for sgn in (-1.0, 1.0)]
        cols += [[palette[k]] * 2] * 3
    return np.array(segs, dtype=float), np.array(cols, dtype=np.uint8)


@dataclass
class ViewOptions:
    """What the DA view shows: its three state indices and layers."""

    axes: tuple[int, int, int] = (0, 1, 2)
    projection: bool = True
    section: bool = True
    uod: bool = True
    slabs: bool = True
    paths: bool = True


class DAScene:
    """Draws one design into ``scene`` under /da."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.options = ViewOptions()
        self.units: tuple[str, ...] = ()
        """SI unit of each state (for the axis labels); "" where unknown."""
        self.scale: Array | None = None
        self.names: tuple[str, ...] = ()
        """The drawn design's state names (the scale's order)."""
        self.handles: dict[str, object] = {}
        self.marker = None
        self.meshes_drawn = 0

    def _drop(self, key: str) -> None:
        """Remove the node of ``key`` (before a node of the same name is added)."""
        old = self.handles.pop(key, None)
        if old is not None:
            old.remove()

    def clear(self) -> None:
        """Remove everything drawn."""
        for h in self.handles.values():
            h.remove()
        self.handles.clear()

    @property
    def axes(self) -> tuple[int, ...]:
        """The state indices shown (``view_axes`` of the options' axes for the
        drawn design: fewer than three for a design of fewer states)."""
        if self.scale is None:
            return tuple(self.options.axes)
        return view_axes(self.options.axes, len(self.scale))

    def draw(self, design: Design, paths: MCPaths | None, stale: bool = False) -> None:
        """(Re)draw the DA, UoD box, slabs and paths of ``design``.

        A design of fewer than three states (no actuator, e.g. Example 2.2.3)
        is shown on its own states, flat along the missing axis.
        """
        opt = self.options
        ax = view_axes(opt.axes, design.P.shape[0])
        idx = np.asarray(ax)
        Q = design.Q
        s = np.sqrt(np.diag(Q))  # display scale: DA half-extent per state
        self.scale = s
        D = np.diag(1.0 / s[idx])
        names = design.state_names
        self.names = tuple(names)
        self.clear()
        color = (150, 150, 150) if stale else (80, 170, 255)
        if opt.projection:
            S = pad_shape(D @ projection_shape(design.P, design.eta, ax) @ D)
            m = ellipsoid_mesh(S)
            self._drop("projection")
            self.handles["projection"] = self.scene.add_mesh_simple(
                f"{ROOT}/projection",
                m.vertices,
                m.faces,
                color=color,
                opacity=0.25,
                side="double",
            )
        if opt.section:
            S = pad_shape(D @ section_shape(design.P, design.eta, ax) @ D)
            m = ellipsoid_mesh(S)
            self._drop("section")
            self.handles["section"] = self.scene.add_mesh_simple(
                f"{ROOT}/section", m.vertices, m.faces, color=(30, 90, 200)
            )
        uod = design.model.premise_state_bounds() if design.model is not None else {}
        for name, b in design.spec.x_max.items():
            i = names.index(name)
            uod[i] = min(uod.get(i, np.inf), float(b))
        if opt.uod:
            half = pad_point(
                np.array([uod[i] / s[i] if i in uod else 1.5 for i in ax])
            )
            self._drop("uod")
            self.handles["uod"] = self.scene.add_line_segments(
                f"{ROOT}/uod",
                _box_segments(half),
                colors=(240, 150, 30),
                thickness=2,
                thickness_units="screen",
            )
        if opt.slabs and design.model is not None:
            self._slabs(design, ax, s)
        if opt.paths and paths is not None:
            self._paths(paths, idx, s)
        units = self.units if len(self.units) == len(names) else ("",) * len(names)
        for k, i in enumerate(ax):
            pos = np.zeros(3)
            pos[k] = 1.75
            self._drop(f"label{k}")
            self.handles[f"label{k}"] = self.scene.add_label(
                f"{ROOT}/axis{k}",
                axis_label(names[i], units[i], float(s[i])),
                position=tuple(pos),
            )
        self._drop("axes")
        self.handles["axes"] = self.scene.add_line_segments(
            f"{ROOT}/axes", *_axes_segments(), thickness=3, thickness_units="screen"
        )
        self.meshes_drawn += 1

    def _slabs(self, design: Design, ax: tuple[int, ...], s: Array) -> None:
        """Planes f_S . y = +-u_max of the gain at the origin (other states 0)."""
        n = design.P.shape[0]
        x0 = np.zeros((1, n))
        G = design.gains[None, :, 0, :]  # (1, r, n): channel 1
        f = (
            design.model.blend_at(x0, G)[0]
            if design.model.plant is not None
            and design.model.plant.has_state_premises_only
            else design.gains[:, 0, :].mean(axis=0)
        )
        a = pad_point(f[list(ax)] * s[list(ax)])
        norm = np.linalg.norm(a)
        if norm < 1e-9:
            return
        nrm = a / norm
        u_max = float(design.spec.u_max[0])
        # a square of side 3 spanned by two vectors orthogonal to the normal
        t1 = np.cross(nrm, [1.0, 0, 0] if abs(nrm[0]) < 0.9 else [0, 1.0, 0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(nrm, t1)
        for sign, key in ((1, "slab+"), (-1, "slab-")):
            c = sign * u_max / norm * nrm
            if np.linalg.norm(c) > 3:
                continue
            quad = np.array(
                [
                    c + 1.5 * (p * t1 + q * t2)
                    for p, q in ((-1, -1), (1, -1), (1, 1), (-1, 1))
                ]
            )
            faces = np.array([[0, 1, 2], [0, 2, 3]])
            self._drop(key)
            self.handles[key] = self.scene.add_mesh_simple(
                f"{ROOT}/{key}",
                quad,
                faces,
                color=(230, 80, 80),
                opacity=0.2,
                side="double",
            )

    def _paths(self, paths: MCPaths, idx: Array, s: Array) -> None:
        X = paths.x[:, :, idx] / s[idx]  # (K, N, <= 3)
        if X.shape[2] < 3:  # a design of fewer states: flat along the rest
            X = np.concatenate([X, np.zeros((*X.shape[:2], 3 - X.shape[2]))], axis=2)
        seg = np.stack([X[:-1], X[1:]], axis=2).transpose(1, 0, 2, 3).reshape(-1, 2, 3)
        ok = np.repeat(paths.ok, X.shape[0] - 1)
        col = np.where(
            ok[:, None, None], np.array([[40, 180, 60]]), np.array([[220, 40, 40]])
        ).astype(np.uint8)
        col = np.broadcast_to(col, (len(seg), 2, 3))
        self._drop("paths")
        self.handles["paths"] = self.scene.add_line_segments(
            f"{ROOT}/paths",
            seg.astype(np.float32),
            colors=col,
            thickness=1.5,
            thickness_units="screen",
        )

    def overlay(
        self, slot: str, P: Array | list | None, eta: float, label: str
    ) -> None:
        """A stored design's projection (slot "A" or "B") on the same axes and scale.

        ``P`` as an (n, n) array or nested list (a stored design's JSON); None
        removes the overlay.
        """
        key = f"overlay{slot}"
        self._drop(key)
        self._drop(f"{key}-label")
        P = None if P is None else np.asarray(P, dtype=float)
        if P is None or self.scale is None or P.shape[0] != len(self.scale):
            return
        ax = self.axes
        D = np.diag(1.0 / self.scale[np.asarray(ax)])
        m = ellipsoid_mesh(pad_shape(D @ projection_shape(P, eta, ax) @ D))
        color = (150, 60, 220) if slot == "A" else (255, 140, 0)
        self.handles[key] = self.scene.add_mesh_simple(
            f"{ROOT}/{key}",
            m.vertices,
            m.faces,
            color=color,
            opacity=0.3,
            side="double",
        )
        top = float(np.max(m.vertices[:, 2]))
        self.handles[f"{key}-label"] = self.scene.add_label(
            f"{ROOT}/{key}-label", f"{slot}: {label}", position=(0.0, 0.0, top)
        )

    def _scaled(self, x: Array) -> tuple[float, float, float]:
        idx = np.asarray(self.axes)
        return tuple(float(v) for v in pad_point(x[idx] / self.scale[idx]))

    def move_to(self, x_t: Array) -> None:
        """Move the DA (projection and section) to the temporary set point x_t*."""
        if self.scale is None:
            return
        pos = self._scaled(x_t)
        for key in ("projection", "section"):
            h = self.handles.get(key)
            if h is not None:
                h.position = pos

    def set_points(self, x_r: Array, x_d: Array) -> None:
        """Markers of the reference x_r* and the desired x_d* (GINA, Ch. 6)."""
        if self.scale is None:
            return
        for key, x, col in (("x_r", x_r, (150, 60, 200)), ("x_d", x_d, (220, 30, 30))):
            self._drop(key)
            self.handles[key] = self.scene.add_icosphere(
                f"{ROOT}/{key}", radius=0.06, color=col, position=self._scaled(x)
            )
            self._drop(f"{key}-label")
            self.handles[f"{key}-label"] = self.scene.add_label(
                f"{ROOT}/{key}-label", f"{key}*", position=self._scaled(x)
            )

    def show_state(self, x: Array) -> None:
        """Move the current-state marker to x (plant units)."""
        if self.scale is None:
            return
        pos = self._scaled(x)
        if self.marker is None:
            self.marker = self.scene.add_icosphere(
                f"{ROOT}/state", radius=0.05, color=(250, 200, 0)
            )
        self.marker.position = tuple(float(p) for p in pos)
