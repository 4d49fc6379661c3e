"""Numba kernel for entanglement: centre lines crossing internal planes."""
from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import _min_image, _segment_crosses_rectangle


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
    cap = 8 * n + 8
    out = np.empty((cap, 2), np.int64)
    m = 0
    reach2 = reach * reach
    nrm = np.empty(3)
    for i in range(n):
        o = planes[i, 0]
        e1 = planes[i, 1]
        e2 = planes[i, 2]
        nrm[0] = e1[1] * e2[2] - e1[2] * e2[1]
        nrm[1] = e1[2] * e2[0] - e1[0] * e2[2]
        nrm[2] = e1[0] * e2[1] - e1[1] * e2[0]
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
                    if m == cap:
                        cap *= 2
                        grown = np.empty((cap, 2), np.int64)
                        grown[:m] = out[:m]
                        out = grown
                    out[m, 0] = i
                    out[m, 1] = j
                    m += 1
                    break
    return out[:m].copy()
