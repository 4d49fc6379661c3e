"""STL meshes for the vibrating plate and the container tube (written with meshio)."""
from __future__ import annotations

import numpy as np

from .. import io


def plate_triangles(half_width: float, z: float = 0.0) -> np.ndarray:
    """A square plate of side 2 half_width at height z (two triangles, normal +z)."""
    h = half_width
    p = np.array([[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]])
    return np.array([[p[0], p[1], p[2]], [p[0], p[2], p[3]]])


def tube_triangles(radius: float, height: float, segments: int = 64, z0: float = 0.0) -> np.ndarray:
    """An open cylinder of the given radius from z0 to z0 + height."""
    a = np.linspace(0, 2 * np.pi, segments + 1)
    ring = np.column_stack([radius * np.cos(a), radius * np.sin(a)])
    tris = []
    for k in range(segments):
        p0 = np.array([*ring[k], z0])
        p1 = np.array([*ring[k + 1], z0])
        q0 = np.array([*ring[k], z0 + height])
        q1 = np.array([*ring[k + 1], z0 + height])
        tris += [[p0, p1, q1], [p0, q1, q0]]
    return np.array(tris)


def write_stl(path, triangles: np.ndarray, name: str = "mesh") -> None:
    """ASCII STL (LIGGGHTS reads ASCII) of the triangles (n, 3, 3), atomically."""
    import meshio

    tri = np.asarray(triangles, float)
    points = tri.reshape(-1, 3)
    cells = np.arange(len(points)).reshape(-1, 3)
    mesh = meshio.Mesh(points, [("triangle", cells)])
    io.write_with(path, lambda tmp: meshio.write(tmp, mesh, file_format="stl", binary=False))
