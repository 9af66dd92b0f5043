"""Plant meshes from trimesh primitives, posed from a state (pendulum on cart)."""

from __future__ import annotations

import numpy as np
import trimesh
import viser

from tsstudio.arrays import Array

__all__ = ["PendulumView", "pendulum_meshes", "pendulum_pose"]

ROOT = "/plant"
OFFSET = (0.0, 3.2, -0.8)
SCALE = 2.5
"""Display scale of the plant (its meters are shown 2.5x beside the unit-size DA)."""


def pendulum_meshes(
    rod_length: float = 0.385, rail: float = 2.0
) -> dict[str, trimesh.Trimesh]:
    """Rail, cart and rod (pivot at the rod's lower end, rod along +z)."""
    rod = trimesh.creation.cylinder(radius=0.012, height=rod_length)
    rod.apply_translation([0, 0, rod_length / 2])
    return {
        "rail": trimesh.creation.box(extents=[rail, 0.05, 0.03]),
        "cart": trimesh.creation.box(extents=[0.25, 0.16, 0.10]),
        "rod": rod,
    }


def pendulum_pose(x: Array) -> tuple[tuple[float, float, float], tuple[float, ...]]:
    """Cart position and rod orientation (wxyz about the y axis) of state x.

    x = [phi, x, x_dot, phi_dot, ...]; phi tilts the rod in the x-z plane.
    """
    phi, pos = float(x[0]), float(x[1])
    q = (np.cos(phi / 2), 0.0, np.sin(phi / 2), 0.0)
    return (pos, 0.0, 0.08), tuple(float(v) for v in q)


class PendulumView:
    """The animated pendulum on cart in ``scene`` under /plant."""

    def __init__(self, scene: viser.SceneApi, rod_length: float = 0.385) -> None:
        m = {k: v.copy() for k, v in pendulum_meshes(rod_length).items()}
        for mesh in m.values():
            mesh.apply_scale(SCALE)
        self.frame = scene.add_frame(ROOT, position=OFFSET, show_axes=False)
        scene.add_mesh_simple(
            f"{ROOT}/rail", m["rail"].vertices, m["rail"].faces, color=(170, 170, 175)
        )
        self.cart = scene.add_frame(f"{ROOT}/cart", show_axes=False)
        scene.add_mesh_simple(
            f"{ROOT}/cart/body", m["cart"].vertices, m["cart"].faces, color=(60, 60, 70)
        )
        self.rod = scene.add_frame(
            f"{ROOT}/cart/pivot", position=(0, 0, 0.05), show_axes=False
        )
        scene.add_mesh_simple(
            f"{ROOT}/cart/pivot/rod",
            m["rod"].vertices,
            m["rod"].faces,
            color=(230, 120, 20),
        )

    def show(self, x: Array) -> None:
        """Pose the cart and rod from state ``x``."""
        pos, q = pendulum_pose(x)
        self.cart.position = (SCALE * pos[0], 0.0, 0.0)
        self.rod.wxyz = q
