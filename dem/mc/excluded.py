"""Numba kernel for the Monte Carlo excluded volume of two rigid particles."""
from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import _quat_to_matrix, _random_quaternion, _seg_dist2, _uniform


@njit(cache=True)
def _overlap_hits(seg_a, seg_b, D, radius, n_samples, state):
    """Count overlaps of particle b placed at random against a fixed particle a.

    ``seg_a``, ``seg_b``: (n, 2, 3) centre lines relative to each particle's
    reference point.  Particle b gets a uniformly random orientation and its
    reference point a uniform position in the ball of ``radius`` about a's.
    Overlap: some segment pair closer than ``D``.  Returns the hit count.
    """
    na = seg_a.shape[0]
    nb = seg_b.shape[0]
    D2 = D * D
    # particle a: midpoints and half lengths, for a cheap sphere pre-test
    ma = np.empty((na, 3))
    ha = np.empty(na)
    for i in range(na):
        for k in range(3):
            ma[i, k] = 0.5 * (seg_a[i, 0, k] + seg_a[i, 1, k])
        dx = seg_a[i, 1, 0] - seg_a[i, 0, 0]
        dy = seg_a[i, 1, 1] - seg_a[i, 0, 1]
        dz = seg_a[i, 1, 2] - seg_a[i, 0, 2]
        ha[i] = 0.5 * np.sqrt(dx * dx + dy * dy + dz * dz)
    hb = np.empty(nb)
    for j in range(nb):
        dx = seg_b[j, 1, 0] - seg_b[j, 0, 0]
        dy = seg_b[j, 1, 1] - seg_b[j, 0, 1]
        dz = seg_b[j, 1, 2] - seg_b[j, 0, 2]
        hb[j] = 0.5 * np.sqrt(dx * dx + dy * dy + dz * dz)
    R = np.empty((3, 3))
    wb = np.empty((nb, 2, 3))
    hits = 0
    for _ in range(n_samples):
        # uniform point in the ball by rejection from the cube
        while True:
            x = 2.0 * _uniform(state) - 1.0
            y = 2.0 * _uniform(state) - 1.0
            z = 2.0 * _uniform(state) - 1.0
            if x * x + y * y + z * z <= 1.0:
                break
        x *= radius
        y *= radius
        z *= radius
        qw, qx, qy, qz = _random_quaternion(state)
        _quat_to_matrix(qw, qx, qy, qz, R)
        for j in range(nb):
            for e in range(2):
                px, py, pz = seg_b[j, e, 0], seg_b[j, e, 1], seg_b[j, e, 2]
                wb[j, e, 0] = R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz + x
                wb[j, e, 1] = R[1, 0] * px + R[1, 1] * py + R[1, 2] * pz + y
                wb[j, e, 2] = R[2, 0] * px + R[2, 1] * py + R[2, 2] * pz + z
        hit = False
        for j in range(nb):
            mx = 0.5 * (wb[j, 0, 0] + wb[j, 1, 0])
            my = 0.5 * (wb[j, 0, 1] + wb[j, 1, 1])
            mz = 0.5 * (wb[j, 0, 2] + wb[j, 1, 2])
            for i in range(na):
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
                    hit = True
                    break
            if hit:
                break
        if hit:
            hits += 1
    return hits
