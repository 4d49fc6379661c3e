"""ASCII STL meshes for the vibrating plate and the container tube."""
from __future__ import annotations

import numpy as np

from .. import io


def _stl(triangles: np.ndarray, name: str) -> str:
    out = [f"solid {name}"]
    for a, b, c in triangles:
        n = np.cross(b - a, c - a)
        n /= np.linalg.norm(n)
        out.append(f" facet normal {n[0]:.9e} {n[1]:.9e} {n[2]:.9e}")
        out.append("  outer loop")
        for v in (a, b, c):
            out.append(f"   vertex {v[0]:.9e} {v[1]:.9e} {v[2]:.9e}")
        out.append("  endloop")
        out.append(" endfacet")
    out.append(f"endsolid {name}")
    return "\n".join(out) + "\n"


def plate_triangles(half_width: float, z: float = 0.0) -> np.ndarray:
    """A square plate of side 2 half_width at height z (two triangles)."""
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
    io.write_text(path, _stl(np.asarray(triangles, float), name))
