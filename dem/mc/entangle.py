"""Numba kernels for entanglement: centre lines crossing internal regions.

``_entangled_pairs`` is the u's (a rectangle); ``_entangled_pairs_polygon``
serves every other shape (an even-odd polygon in the particle's plane).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import _min_image, _segment_crosses_polygon, _segment_crosses_rectangle


@njit(inline="always")
def _plane_normal(e1, e2, nrm):
    """nrm = e1 x e2 (in place)."""
    nrm[0] = e1[1] * e2[2] - e1[2] * e2[1]
    nrm[1] = e1[2] * e2[0] - e1[0] * e2[2]
    nrm[2] = e1[0] * e2[1] - e1[1] * e2[0]


@njit(inline="always")
def _push_pair(out, m, i, j):
    """Append (i, j) at row m of ``out``, doubling it when full; returns the array."""
    if m == out.shape[0]:
        grown = np.empty((2 * out.shape[0], 2), np.int64)
        grown[:m] = out[:m]
        out = grown
    out[m, 0] = i
    out[m, 1] = j
    return out


@njit(cache=True)
def _entangled_pairs(seg, planes, centres, reach, Lx, Ly):
    """Ordered pairs (i, j), i != j, where a centre-line segment of j crosses
    i's internal rectangle, using the minimum image of j relative to i.

    ``planes[N, 3, 3]`` holds each particle's (origin, edge1, edge2) in world
    coordinates; ``centres[N, 3]`` the bounding-sphere centres and ``reach``
    the sum of two bounding radii (pairs further apart cannot cross).  Each
    pair appears once, however many of j's segments cross.
    """
    n = seg.shape[0]
    ns = seg.shape[1]
    out = np.empty((8 * n + 8, 2), np.int64)
    m = 0
    reach2 = reach * reach
    nrm = np.empty(3)
    for i in range(n):
        o = planes[i, 0]
        e1 = planes[i, 1]
        e2 = planes[i, 2]
        _plane_normal(e1, e2, nrm)
        for j in range(n):
            if j == i:
                continue
            cx = centres[j, 0] - centres[i, 0]
            cy = centres[j, 1] - centres[i, 1]
            cz = centres[j, 2] - centres[i, 2]
            ox = _min_image(cx, Lx) - cx
            oy = _min_image(cy, Ly) - cy
            cx += ox
            cy += oy
            if cx * cx + cy * cy + cz * cz >= reach2:
                continue
            for t in range(ns):
                if _segment_crosses_rectangle(
                    seg[j, t, 0, 0] + ox, seg[j, t, 0, 1] + oy, seg[j, t, 0, 2],
                    seg[j, t, 1, 0] + ox, seg[j, t, 1, 1] + oy, seg[j, t, 1, 2],
                    o, e1, e2, nrm,
                ):
                    out = _push_pair(out, m, i, j)
                    m += 1
                    break
    return out[:m].copy()


@njit(cache=True)
def _entangled_pairs_polygon(seg, planes, poly, centres, reach, Lx, Ly):
    """As :func:`_entangled_pairs`, for an internal region that is a polygon.

    ``planes[N, 3, 3]``: each particle's (origin, e1, e2) in world
    coordinates, ``e1``, ``e2`` orthonormal; ``poly[m, 2]``: the polygon
    (the same for every particle) in those coordinates, even-odd interior.
    Every lateral periodic image of j within ``reach`` is tested (not only
    the nearest), so the box need not exceed twice the reach (long z's).
    """
    n = seg.shape[0]
    ns = seg.shape[1]
    out = np.empty((8 * n + 8, 2), np.int64)
    m = 0
    reach2 = reach * reach
    nrm = np.empty(3)
    kx = 1 if Lx > 0.0 else 0
    ky = 1 if Ly > 0.0 else 0
    for i in range(n):
        o = planes[i, 0]
        e1 = planes[i, 1]
        e2 = planes[i, 2]
        _plane_normal(e1, e2, nrm)
        for j in range(n):
            if j == i:
                continue
            dx = centres[j, 0] - centres[i, 0]
            dy = centres[j, 1] - centres[i, 1]
            dz = centres[j, 2] - centres[i, 2]
            base_x = _min_image(dx, Lx) - dx
            base_y = _min_image(dy, Ly) - dy
            found = False
            for sx in range(-kx, kx + 1):
                for sy in range(-ky, ky + 1):
                    ox = base_x + sx * Lx
                    oy = base_y + sy * Ly
                    cx = dx + ox
                    cy = dy + oy
                    if cx * cx + cy * cy + dz * dz >= reach2:
                        continue
                    for t in range(ns):
                        if _segment_crosses_polygon(
                            seg[j, t, 0, 0] + ox, seg[j, t, 0, 1] + oy, seg[j, t, 0, 2],
                            seg[j, t, 1, 0] + ox, seg[j, t, 1, 1] + oy, seg[j, t, 1, 2],
                            o, e1, e2, nrm, poly,
                        ):
                            found = True
                            break
                    if found:
                        break
                if found:
                    break
            if found:
                out = _push_pair(out, m, i, j)
                m += 1
    return out[:m].copy()
