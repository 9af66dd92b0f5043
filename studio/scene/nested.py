"""Nested / switched levels in the DA view: one translucent projection per level.

Each level (a nested DA of Alg. 4.2.1, or a Lyapunov function's set of a
switched design, Thm 4.3.1) is drawn as its own mesh on the DA view's three
coordinates and scale (``DAScene.options.axes``, ``DAScene.scale``), coloured by
its verdict; the active level (the controller in use at the shown frame) is
drawn opaque with a wireframe outline, the others stay translucent. The
projections come from ``tsstudio.ellipsoid.projection_shape``; nothing else is
computed here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from tsstudio.arrays import Array
from tsstudio.ellipsoid import projection_shape
from tsstudio.scene.da import ROOT, DAScene, ellipsoid_mesh, pad_point, pad_shape

__all__ = [
    "ACTIVE_OPACITY",
    "IDLE_OPACITY",
    "LevelShape",
    "NestedScene",
    "VERDICT_COLORS",
]

VERDICT_COLORS = {
    "certified": (40, 170, 80),
    "sample-backed": (230, 180, 20),
    "refuted": (215, 50, 50),
    None: (140, 140, 140),
}
"""Colour of a level by its verdict (None: not verified yet)."""
IDLE_OPACITY = 0.15
ACTIVE_OPACITY = 0.6


@dataclass(frozen=True, slots=True)
class LevelShape:
    """One level as the scene draws it: {x : (x - c)^T P (x - c) <= eta}."""

    P: Array
    eta: float
    name: str
    verdict: str | None
    centre: Array | None = None
    names: tuple[str, ...] = ()
    """The states of P (empty: the DA view's); a level on other states (e.g.
    with an integrator) is projected on the view's axes by name."""


def _as_level(item: Any) -> LevelShape:
    """A LevelShape of a tuple (P, eta, name, verdict[, centre]) or of anything
    with those attributes (``tsstudio.compute.LevelRow``)."""
    if isinstance(item, LevelShape):
        return item
    if hasattr(item, "P") and hasattr(item, "eta"):
        return LevelShape(
            np.asarray(item.P, dtype=float),
            float(item.eta),
            str(item.name),
            item.verdict,
            getattr(item, "centre", None),
            tuple(getattr(item, "state_names", ()) or ()),
        )
    P, eta, name, verdict, *rest = item
    return LevelShape(
        np.asarray(P, dtype=float), float(eta), str(name), verdict, *rest
    )


def _label_point(
    vertices: Array, q: int, count: int, offset: tuple[float, ...]
) -> tuple[float, float, float]:
    """Where level q's label goes: its surface point farthest along a direction
    of its own (spread over the upper half of the x-z plane), so that the
    labels of nested levels do not sit on one another."""
    a = np.pi * (0.2 + 0.6 * q / max(count - 1, 1))
    v = vertices[int(np.argmax(vertices @ np.array([np.cos(a), 0.0, np.sin(a)])))]
    return tuple(float(c + o) for c, o in zip(v, offset, strict=True))  # type: ignore[return-value]


class NestedScene:
    """The levels of a nested or switched design, under /da/levels."""

    def __init__(self, scene: viser.SceneApi, da: DAScene) -> None:
        self.scene = scene
        self.da = da
        self.levels: tuple[LevelShape, ...] = ()
        self.meshes: list[viser.MeshHandle] = []
        self.outlines: list[viser.MeshHandle] = []
        self.labels: list[viser.LabelHandle] = []
        self.active: int = -1
        """Index of the highlighted level (-1: none, e.g. the state is in no set)."""
        self._at: list[tuple[tuple[float, ...], tuple[float, ...]]] = []
        """Per level: its mesh's and its label's position at the origin."""

    def clear(self) -> None:
        """Remove every level's mesh."""
        for h in (*self.meshes, *self.outlines, *self.labels):
            h.remove()
        self.meshes, self.outlines, self.labels = [], [], []
        self._at = []
        self.levels = ()
        self.active = -1

    def draw(self, levels: Sequence[Any]) -> None:
        """Draw ``levels`` (index 0 = innermost) on the DA view's axes and scale.

        The DA view must have drawn its design first (its scale: the outer
        level's half-extent per state). The DA's own projection and section are
        hidden: the levels replace them.
        """
        self.clear()
        scale = self.da.scale
        if scale is None or not levels:
            return
        self.levels = tuple(_as_level(x) for x in levels)
        ax = self.da.axes
        idx = np.asarray(ax)
        D = np.diag(1.0 / scale[idx])
        for key in ("projection", "section"):  # the levels replace the DA's own
            h = self.da.handles.get(key)
            if h is not None:
                h.visible = False
        shown = tuple(self.da.names[i] for i in ax) if self.da.names else ()
        for q, lv in enumerate(self.levels):
            own = ax
            if lv.names and shown and lv.names != self.da.names:
                if not all(n in lv.names for n in shown):
                    raise ValueError(
                        f"level {lv.name}: the view's axes {shown} are not all "
                        f"among its states {lv.names}"
                    )
                own = tuple(lv.names.index(n) for n in shown)
            S = pad_shape(D @ projection_shape(lv.P, lv.eta, own) @ D)
            m = ellipsoid_mesh(S)
            pos = (0.0, 0.0, 0.0)
            if lv.centre is not None:
                pos = tuple(float(v) for v in pad_point(lv.centre[idx] / scale[idx]))
            color = VERDICT_COLORS.get(lv.verdict, VERDICT_COLORS[None])
            self.meshes.append(
                self.scene.add_mesh_simple(
                    f"{ROOT}/levels/L{q}",
                    m.vertices,
                    m.faces,
                    color=color,
                    opacity=IDLE_OPACITY,
                    side="double",
                    position=pos,
                )
            )
            self.outlines.append(
                self.scene.add_mesh_simple(
                    f"{ROOT}/levels/L{q}-outline",
                    m.vertices,
                    m.faces,
                    color=(20, 20, 20),
                    wireframe=True,
                    position=pos,
                    visible=False,
                )
            )
            word = lv.verdict or "not verified"
            at = _label_point(m.vertices, q, len(self.levels), pos)
            self._at.append((pos, at))
            self.labels.append(
                self.scene.add_label(
                    f"{ROOT}/levels/L{q}-label", f"{lv.name}: {word}", position=at
                )
            )

    def move_to(self, x_t: Array) -> None:
        """Move every level to the temporary set point x_t* (the view's states)."""
        if self.da.scale is None or not self.meshes:
            return
        idx = np.asarray(self.da.axes)
        d = pad_point(x_t[idx] / self.da.scale[idx])
        for mesh, line, label, (pos, at) in zip(
            self.meshes, self.outlines, self.labels, self._at, strict=True
        ):
            moved = tuple(float(p + v) for p, v in zip(pos, d, strict=True))
            mesh.position = line.position = moved
            label.position = tuple(float(p + v) for p, v in zip(at, d, strict=True))

    def highlight(self, active: int) -> None:
        """Show level ``active`` opaque and outlined, the others translucent."""
        if active == self.active:
            return
        for q, (mesh, line) in enumerate(zip(self.meshes, self.outlines, strict=True)):
            on = q == active
            mesh.opacity = ACTIVE_OPACITY if on else IDLE_OPACITY
            line.visible = on
        self.active = int(active)
