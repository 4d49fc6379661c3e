"""Numba kernels for the Monte Carlo excluded volume of two rigid particles."""
from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import _point_seg_dist2, _quat_to_matrix, _random_quaternion, _seg_dist2, _uniform, _uniform_pair


@njit(cache=True)
def _midpoints_halves(seg):
    """Midpoints (n, 3) and half lengths (n,) of segments (n, 2, 3)."""
    n = seg.shape[0]
    mid = np.empty((n, 3))
    half = np.empty(n)
    for i in range(n):
        for k in range(3):
            mid[i, k] = 0.5 * (seg[i, 0, k] + seg[i, 1, k])
        dx = seg[i, 1, 0] - seg[i, 0, 0]
        dy = seg[i, 1, 1] - seg[i, 0, 1]
        dz = seg[i, 1, 2] - seg[i, 0, 2]
        half[i] = 0.5 * np.sqrt(dx * dx + dy * dy + dz * dz)
    return mid, half


@njit(inline="always")
def _place_rotated(seg_b, R, x, y, z, wb):
    for j in range(seg_b.shape[0]):
        for e in range(2):
            px, py, pz = seg_b[j, e, 0], seg_b[j, e, 1], seg_b[j, e, 2]
            wb[j, e, 0] = R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz + x
            wb[j, e, 1] = R[1, 0] * px + R[1, 1] * py + R[1, 2] * pz + y
            wb[j, e, 2] = R[2, 0] * px + R[2, 1] * py + R[2, 2] * pz + z


@njit(inline="always")
def _overlaps(seg_a, ma, ha, wb, hb, D):
    """Whether placed particle ``wb`` overlaps particle ``seg_a`` (distance < D).

    A segment pair is skipped when its midpoints are further apart than the
    two half lengths plus D (it cannot come closer than D).
    """
    D2 = D * D
    for j in range(wb.shape[0]):
        mx = 0.5 * (wb[j, 0, 0] + wb[j, 1, 0])
        my = 0.5 * (wb[j, 0, 1] + wb[j, 1, 1])
        mz = 0.5 * (wb[j, 0, 2] + wb[j, 1, 2])
        for i in range(seg_a.shape[0]):
            dx, dy, dz = mx - ma[i, 0], my - ma[i, 1], mz - ma[i, 2]
            reach = ha[i] + hb[j] + D
            if dx * dx + dy * dy + dz * dz >= reach * reach:
                continue
            d2 = _seg_dist2(
                seg_a[i, 0, 0], seg_a[i, 0, 1], seg_a[i, 0, 2],
                seg_a[i, 1, 0], seg_a[i, 1, 1], seg_a[i, 1, 2],
                wb[j, 0, 0], wb[j, 0, 1], wb[j, 0, 2],
                wb[j, 1, 0], wb[j, 1, 1], wb[j, 1, 2],
            )
            if d2 < D2:
                return True
    return False


@njit(cache=True)
def _overlap_hits(seg_a, seg_b, D, radius, n_samples, state):
    """Count overlaps of particle b placed at random against a fixed particle a.

    ``seg_a``, ``seg_b``: (n, 2, 3) centre lines relative to each particle's
    reference point.  Particle b gets a uniformly random orientation and its
    reference point a uniform position in the ball of ``radius`` about a's.
    Returns the number of overlapping samples.

    Exact shortcut: when b's reference point is further than ``R_b + D``
    from a's centre line (``R_b``: b's largest end-point distance from its
    reference point), no orientation of b can overlap, so the sample is a
    miss without drawing the orientation.
    """
    ma, ha = _midpoints_halves(seg_a)
    _, hb = _midpoints_halves(seg_b)
    rb = 0.0
    for j in range(seg_b.shape[0]):
        for e in range(2):
            rb = max(rb, np.sqrt(seg_b[j, e, 0] ** 2 + seg_b[j, e, 1] ** 2 + seg_b[j, e, 2] ** 2))
    far2 = (rb + D) ** 2
    R = np.empty((3, 3))
    wb = np.empty((seg_b.shape[0], 2, 3))
    hits = 0
    for _ in range(n_samples):
        while True:  # uniform point in the unit ball, by rejection from the cube (32-bit coordinates)
            u, v = _uniform_pair(state)
            x = 2.0 * u - 1.0
            y = 2.0 * v - 1.0
            if x * x + y * y > 1.0:
                continue
            z = 2.0 * _uniform(state) - 1.0
            if x * x + y * y + z * z <= 1.0:
                break
        x *= radius
        y *= radius
        z *= radius
        near = False
        for i in range(seg_a.shape[0]):
            if _point_seg_dist2(x, y, z, seg_a[i, 0, 0], seg_a[i, 0, 1], seg_a[i, 0, 2],
                                seg_a[i, 1, 0], seg_a[i, 1, 1], seg_a[i, 1, 2]) < far2:
                near = True
                break
        if not near:
            continue
        qw, qx, qy, qz = _random_quaternion(state)
        _quat_to_matrix(qw, qx, qy, qz, R)
        _place_rotated(seg_b, R, x, y, z, wb)
        if _overlaps(seg_a, ma, ha, wb, hb, D):
            hits += 1
    return hits
