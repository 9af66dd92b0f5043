"""The car-distance scene (Sec. 7.3): two cars on a road from trimesh primitives,
the distance and the automaton's mode as a label, posed from an ACC trace
(``Trace.x`` columns [x distance m, v_r relative speed m/s], ``Trace.mode``).

The following car stays at the road's origin; the leading car is ``x`` ahead.
The road is drawn to a scale fitted to the run's largest distance (``fit``);
the cars keep a fixed display size (not to scale: at 4 km a car would be a dot).
"""

from __future__ import annotations

import numpy as np
import trimesh
import viser

__all__ = ["ROAD_LENGTH", "CarsView", "car_meshes", "label_text"]

ROOT = "/cars"
OFFSET = (-2.5, -3.2, -0.8)
ROAD_LENGTH = 5.0
"""Road shown, scene units (the run's largest distance fits 90 % of it)."""
CAR_LENGTH = 0.4
"""A car's display length, scene units."""


def car_meshes(length: float = 4.5, width: float = 1.8) -> dict[str, trimesh.Trimesh]:
    """A car (body, cabin, four wheels), its rear axle's centre at x = 0, m.

    The front bumper is at x = length - 0.8."""
    body = trimesh.creation.box(extents=[length, width, 0.7])
    body.apply_translation([length / 2 - 0.8, 0, 0.65])
    cabin = trimesh.creation.box(extents=[0.5 * length, 0.9 * width, 0.6])
    cabin.apply_translation([length / 2 - 1.0, 0, 1.3])
    wheels = []
    for x in (0.0, length - 1.6):
        for y in (-width / 2, width / 2):
            w = trimesh.creation.cylinder(radius=0.33, height=0.25)
            w.apply_transform(
                trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
            )
            w.apply_translation([x, y, 0.33])
            wheels.append(w)
    return {
        "body": trimesh.util.concatenate([body, cabin]),
        "wheels": trimesh.util.concatenate(wheels),
    }


def label_text(distance: float, mode: str) -> str:
    """The label over the cars: distance and the automaton's mode."""
    return f"distance {distance:.1f} m · mode: {mode or '—'}"


class CarsView:
    """Two cars on a road in ``scene`` under /cars (a reconstruction: Sec. 7.3)."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.frame = scene.add_frame(ROOT, position=OFFSET, show_axes=False)
        road = trimesh.creation.box(extents=[ROAD_LENGTH + 0.6, 0.5, 0.01])
        road.apply_translation([ROAD_LENGTH / 2, 0, -0.005])
        scene.add_mesh_simple(
            f"{ROOT}/road", road.vertices, road.faces, color=(90, 90, 95)
        )
        m = car_meshes()
        for mesh in m.values():
            mesh.apply_scale(CAR_LENGTH / 4.5)
        self.cars = {}
        for key, color in (("follower", (40, 110, 220)), ("leader", (220, 60, 50))):
            frame = scene.add_frame(f"{ROOT}/{key}", show_axes=False)
            scene.add_mesh_simple(
                f"{ROOT}/{key}/body", m["body"].vertices, m["body"].faces, color=color
            )
            scene.add_mesh_simple(
                f"{ROOT}/{key}/wheels",
                m["wheels"].vertices,
                m["wheels"].faces,
                color=(25, 25, 25),
            )
            self.cars[key] = frame
        self.label = scene.add_label(
            f"{ROOT}/label", label_text(0.0, ""), position=(0.0, 0.0, 0.2)
        )
        self.distance = 0.0
        self.mode = ""
        self.scale = 0.9 * ROAD_LENGTH / 100.0
        """Scene units per metre of distance (``fit``)."""

    def fit(self, max_distance: float) -> None:
        """Scale the road so that ``max_distance`` (m) takes 90 % of it."""
        self.scale = 0.9 * ROAD_LENGTH / max(float(max_distance), 1.0)

    def show(self, distance: float, mode: str) -> None:
        """Place the leading car ``distance`` m ahead; label distance and mode."""
        self.distance, self.mode = float(distance), mode
        ahead = self.scale * self.distance
        self.cars["leader"].position = (ahead, 0.0, 0.0)
        self.label.position = (0.5 * ahead, 0.0, 0.25)
        self.label.text = label_text(self.distance, mode)

    def remove(self) -> None:
        """Remove the scene's cars and road."""
        self.frame.remove()
