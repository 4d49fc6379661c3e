"""Shared Numba kernels: random numbers, rotations, segment geometry.

Private kernels take arrays and an explicit random state (a ``uint64[4]``
xoshiro256** state); they never touch a global generator, so a seed fully
determines every result.  Input validation lives in the public API modules.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .. import checks

_U11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0  # 2**-53


# ---------------------------------------------------------------- generator
def seed_state(seed: int, *key: int) -> np.ndarray:
    """A fresh xoshiro256** state from ``seed`` and an optional spawn ``key``.

    Uses NumPy's SeedSequence, so distinct keys give independent streams.
    """
    ss = np.random.SeedSequence(checks.seed(seed), spawn_key=tuple(int(k) for k in key))
    state = ss.generate_state(4, dtype=np.uint64)
    if not state.any():  # the all-zero state is the one forbidden state
        state[0] = np.uint64(0x9E3779B97F4A7C15)
    return state


@njit(inline="always")
def _rotl(x, k):
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@njit(inline="always")
def _next_u64(s):
    s0, s1, s2, s3 = s[0], s[1], s[2], s[3]
    result = _rotl(s1 * np.uint64(5), 7) * np.uint64(9)
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    s[0], s[1], s[2], s[3] = s0, s1, s2, s3
    return result


@njit(inline="always")
def _uniform(s):
    """Uniform double in [0, 1)."""
    return float(_next_u64(s) >> _U11) * _INV53


_U32 = np.uint64(32)
_MASK32 = np.uint64(0xFFFFFFFF)
_INV32 = 1.0 / 4294967296.0  # 2**-32


@njit(inline="always")
def _uniform_pair(s):
    """Two uniforms in [0, 1) with 32-bit resolution from one 64-bit draw."""
    x = _next_u64(s)
    return float(x >> _U32) * _INV32, float(x & _MASK32) * _INV32


# ---------------------------------------------------------------- rotations
@njit(inline="always")
def _random_quaternion(s):
    """Uniformly random unit quaternion (w, x, y, z) (Marsaglia 1972: two
    points in the unit disc, no trigonometry)."""
    while True:
        u, v = _uniform_pair(s)
        x1, y1 = 2.0 * u - 1.0, 2.0 * v - 1.0
        s1 = x1 * x1 + y1 * y1
        if s1 < 1.0:
            break
    while True:
        u, v = _uniform_pair(s)
        x2, y2 = 2.0 * u - 1.0, 2.0 * v - 1.0
        s2 = x2 * x2 + y2 * y2
        if 0.0 < s2 < 1.0:
            break
    f = np.sqrt((1.0 - s1) / s2)
    return x1, y1, x2 * f, y2 * f


@njit(inline="always")
def _quat_to_matrix(w, x, y, z, R):
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True)
def quat_to_matrix(q):
    """Rotation matrix of a unit quaternion ``q = (w, x, y, z)``."""
    R = np.empty((3, 3))
    _quat_to_matrix(q[0], q[1], q[2], q[3], R)
    return R


# --------------------------------------------------------- segment geometry
@njit(inline="always")
def _clamp01(x):
    if x < 0.0:
        return 0.0
    if x > 1.0:
        return 1.0
    return x


@njit(inline="always")
def _seg_dist2(px, py, pz, qx, qy, qz, ux, uy, uz, vx, vy, vz):
    """Squared minimum distance between segments PQ and UV (Ericson 2005, 5.1.9)."""
    d1x, d1y, d1z = qx - px, qy - py, qz - pz
    d2x, d2y, d2z = vx - ux, vy - uy, vz - uz
    rx, ry, rz = px - ux, py - uy, pz - uz
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-300
    if a <= eps and e <= eps:
        s = 0.0
        t = 0.0
    elif a <= eps:
        s = 0.0
        t = _clamp01(f / e)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= eps:
            t = 0.0
            s = _clamp01(-c / a)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            if denom > 1e-14 * a * e:
                s = _clamp01((b * f - c * e) / denom)
            else:
                s = 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = _clamp01(-c / a)
            elif t > 1.0:
                t = 1.0
                s = _clamp01((b - c) / a)
    dx = rx + d1x * s - d2x * t
    dy = ry + d1y * s - d2y * t
    dz = rz + d1z * s - d2z * t
    return dx * dx + dy * dy + dz * dz


@njit(cache=True)
def segment_distance(p, q, u, v):
    """Minimum distance between segments ``pq`` and ``uv`` (3-vectors)."""
    return np.sqrt(_seg_dist2(p[0], p[1], p[2], q[0], q[1], q[2], u[0], u[1], u[2], v[0], v[1], v[2]))


@njit(inline="always")
def _point_seg_dist2(x, y, z, px, py, pz, qx, qy, qz):
    dx, dy, dz = qx - px, qy - py, qz - pz
    wx, wy, wz = x - px, y - py, z - pz
    L2 = dx * dx + dy * dy + dz * dz
    t = 0.0
    if L2 > 0.0:
        t = _clamp01((wx * dx + wy * dy + wz * dz) / L2)
    ex, ey, ez = wx - t * dx, wy - t * dy, wz - t * dz
    return ex * ex + ey * ey + ez * ez


@njit(inline="always")
def _segment_crosses_rectangle(ax, ay, az, bx, by, bz, o, e1, e2, n):
    """Whether segment AB passes through the rectangle o + [0,1] e1 + [0,1] e2.

    ``n`` is the (unnormalised) normal e1 x e2.  A segment touching the plane
    at an end point or lying in it does not count as crossing (measure zero).
    """
    sa = (ax - o[0]) * n[0] + (ay - o[1]) * n[1] + (az - o[2]) * n[2]
    sb = (bx - o[0]) * n[0] + (by - o[1]) * n[1] + (bz - o[2]) * n[2]
    if sa * sb >= 0.0:
        return False
    t = sa / (sa - sb)
    px = ax + t * (bx - ax) - o[0]
    py = ay + t * (by - ay) - o[1]
    pz = az + t * (bz - az) - o[2]
    u = (px * e1[0] + py * e1[1] + pz * e1[2]) / (e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2])
    if u < 0.0 or u > 1.0:
        return False
    v = (px * e2[0] + py * e2[1] + pz * e2[2]) / (e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2])
    return 0.0 <= v <= 1.0


@njit(cache=True)
def segment_crosses_rectangle(a, b, o, e1, e2):
    """Public wrapper of the crossing test (for tests and analysis)."""
    n = np.cross(e1, e2)
    return _segment_crosses_rectangle(a[0], a[1], a[2], b[0], b[1], b[2], o, e1, e2, n)


@njit(inline="always")
def _min_image(d, L):
    """Minimum-image component for period L (L <= 0 means not periodic).

    Subtracts whole periods with comparisons rather than a division: the
    arguments are differences of nearby, wrapped coordinates (|d| < 2L).
    """
    if L > 0.0:
        h = 0.5 * L
        while d > h:
            d -= L
        while d < -h:
            d += L
    return d


@njit(inline="always")
def _point_in_polygon(x, y, poly):
    """Even-odd rule for the polygon ``poly`` (m, 2): crossings of the ray from (x, y) towards +x."""
    inside = False
    m = poly.shape[0]
    j = m - 1
    for i in range(m):
        yi = poly[i, 1]
        yj = poly[j, 1]
        if (yi > y) != (yj > y):
            xc = poly[i, 0] + (y - yi) * (poly[j, 0] - poly[i, 0]) / (yj - yi)
            if x < xc:
                inside = not inside
        j = i
    return inside


@njit(inline="always")
def _segment_crosses_polygon(ax, ay, az, bx, by, bz, o, e1, e2, n, poly):
    """Whether segment AB passes through a planar polygon (even-odd interior).

    Polygon vertex ``(p, q)`` is the point ``o + p e1 + q e2`` with ``e1``,
    ``e2`` orthonormal and ``n = e1 x e2``.  As for the rectangle, a segment
    touching the plane at an end point or lying in it does not cross.
    """
    sa = (ax - o[0]) * n[0] + (ay - o[1]) * n[1] + (az - o[2]) * n[2]
    sb = (bx - o[0]) * n[0] + (by - o[1]) * n[1] + (bz - o[2]) * n[2]
    if sa * sb >= 0.0:
        return False
    t = sa / (sa - sb)
    px = ax + t * (bx - ax) - o[0]
    py = ay + t * (by - ay) - o[1]
    pz = az + t * (bz - az) - o[2]
    u = px * e1[0] + py * e1[1] + pz * e1[2]
    v = px * e2[0] + py * e2[1] + pz * e2[2]
    return _point_in_polygon(u, v, poly)


@njit(cache=True)
def segment_crosses_polygon(a, b, o, e1, e2, poly):
    """Public wrapper of the polygon crossing test (for tests and analysis)."""
    n = np.cross(e1, e2)
    return _segment_crosses_polygon(a[0], a[1], a[2], b[0], b[1], b[2], o, e1, e2, n, poly)
