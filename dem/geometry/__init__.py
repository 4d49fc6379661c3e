"""Particle geometry: centre-line polylines swept by a sphere of diameter D.

* :mod:`dem.geometry.shapes`: :class:`Shape` and the particle families
  (:func:`u_particle`, :func:`z_particle`, :func:`bent_particle`,
  :func:`c_particle`, :func:`polyline_particle`, all through :func:`make_shape`);
* :mod:`dem.geometry.volumes`: the exact volume and centroid of the union of
  sphero-cylinders (:func:`union_volume_and_centroid`, :func:`corner_term`);
* :mod:`dem.geometry.planar_region`: exact areas of planar regions bounded by
  segments and arcs (a tube's slices, a particle's internal region).

The names below are the public API (``from dem.geometry import make_shape``).
Lengths are in the same (arbitrary) unit as ``D``; volumes in that unit cubed.
"""
from .shapes import (
    ARC_SEGMENTS,
    ARC_SEGMENTS_RANGE,
    D_RANGE,
    LW_MIN_NONZERO,
    LW_RANGE,
    MAX_VERTICES,
    SHAPES,
    VERTEX_MAX,
    W_MAX,
    Shape,
    bent_particle,
    c_particle,
    family_lw,
    family_shape,
    lw_allowed,
    make_shape,
    parse_vertices,
    polyline_particle,
    shape_spec,
    u_particle,
    z_particle,
)
from .volumes import corner_term, spherocylinder_volume, union_volume_and_centroid

__all__ = [
    "ARC_SEGMENTS", "ARC_SEGMENTS_RANGE", "D_RANGE", "LW_MIN_NONZERO", "LW_RANGE", "MAX_VERTICES", "SHAPES",
    "VERTEX_MAX", "W_MAX", "Shape", "bent_particle", "c_particle", "corner_term", "family_lw", "family_shape",
    "lw_allowed", "make_shape", "parse_vertices", "polyline_particle", "shape_spec", "spherocylinder_volume",
    "u_particle", "union_volume_and_centroid", "z_particle",
]
