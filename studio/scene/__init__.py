"""3D scene of the studio: DA views and plant meshes (viser)."""
