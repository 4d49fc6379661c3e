"""Exact volume and centroid of a particle: the union of sphero-cylinders about its centre line.

:func:`union_volume_and_centroid` picks, for an open chain of segments, the
closed form (:func:`corner_term`) when every corner is local, inclusion-exclusion
with exact corner slices for right-angle chains with short segments, and exact
planar slices (:mod:`dem.geometry.planar_region`) for any other planar chain.

Lengths are in the unit of ``D``; volumes in that unit cubed.
"""
from __future__ import annotations

import math

import numpy as np

from .planar_region import region_moments


def spherocylinder_volume(L: float, D: float) -> float:
    """Closed form: cylinder of length L and diameter D with hemispherical caps."""
    r = D / 2
    return math.pi * r * r * L + 4.0 / 3.0 * math.pi * r**3


def chain_tolerance(segments: np.ndarray, D: float) -> float:
    """How close two segment ends must be to be joined: 1e-9 of the particle's size (its largest
    coordinate, or D), so that the tolerance scales with D."""
    return 1e-9 * max(D, float(np.abs(segments).max()))


def chain_order(segments: np.ndarray, tol: float):
    """Order the segments into one open chain of points, or return None."""
    n = len(segments)
    if n == 1:
        return segments[0].copy()
    ends = segments.reshape(-1, 3)
    # degree of each end point (how many segment ends coincide with it)
    same = np.linalg.norm(ends[:, None] - ends[None, :], axis=2) < tol
    degree = same.sum(axis=1)
    if np.any(degree > 2):
        return None
    free = np.flatnonzero(degree == 1)
    if len(free) != 2:
        return None
    used = np.zeros(n, bool)
    start = free[0]
    seg, side = divmod(start, 2)
    pts = [ends[start]]
    for _ in range(n):
        used[seg] = True
        other = segments[seg, 1 - side]
        pts.append(other)
        nxt = [k for k in range(2 * n) if not used[k // 2] and np.linalg.norm(ends[k] - other) < tol]
        if not nxt:
            break
        seg, side = divmod(nxt[0], 2)
    if not used.all():
        return None
    return np.array(pts)


def union_volume_and_centroid(segments: np.ndarray, D: float) -> tuple[float, np.ndarray]:
    """Exact volume and centroid of the union of sphero-cylinders.

    For an open chain whose segments are long enough that each corner is
    local (segment length >= the corner's reach ``r tan(theta/2)`` at each
    jointed end, and non-adjacent segments at least ``D`` apart), the volume
    follows from the nearest-point partition of the tube::

        V = pi r^2 sum(L_i) + 4/3 pi r^3 + sum_corners c(theta),
        c(theta) = r^3 [2/3 theta - 4/3 tan(theta/2)]

    (the outer spherical lune minus the two inner wedges cut by the bisector
    plane; derivation in :func:`corner_term`); the centroid is assembled from
    the same pieces.  This holds for any turning angle ``0 <= theta < pi``.
    Other chains with right-angle corners (for example u-arms shorter than
    D/2) use inclusion-exclusion with exact slice integrals of each corner's
    intersection (:func:`_right_angle_inclusion_exclusion`), as before; any
    other planar chain (short segments at other angles) is sliced parallel to
    its plane and each slice's area is exact (:func:`_sliced_union_volume`).
    """
    segments = np.asarray(segments, float)
    r = D / 2
    if len(segments) == 1:  # a sphero-cylinder (or a sphere when L = 0)
        L = float(np.linalg.norm(segments[0, 1] - segments[0, 0]))
        return spherocylinder_volume(L, D), segments[0].mean(axis=0)
    chain = chain_order(segments, chain_tolerance(segments, D))
    if chain is None:
        raise NotImplementedError("exact volume: the segments must form one open chain")
    if _closed_form_valid(chain, r):
        return _chain_closed_form(chain, r)
    frame = plane_frame(chain)
    if _all_right_angles(chain):
        try:
            return _right_angle_inclusion_exclusion(chain, r)
        except NotImplementedError:
            if frame is None:
                raise
    if frame is None:
        raise NotImplementedError("exact volume: a non-planar chain whose corners are not local")
    return _sliced_union_volume(chain, r, frame)


def corner_term(theta: float, r: float) -> float:
    """Volume added by one bend of turning angle ``theta`` to a chain of tubes.

    ``V = pi r^2 sum(L_i) + 4/3 pi r^3 + sum c(theta_k)`` with
    ``c(theta) = r^3 [2/3 theta - 4/3 tan(theta/2)]``; ``theta`` is the angle
    between consecutive segment directions (0: straight, pi/2: the u's
    corners, theta = pi - the interior angle of the bend).

    Derivation.  Let the segments AB and BC (directions t1, t2,
    ``cos theta = t1.t2``) be swept by a ball of radius r, and split their
    union by the nearest point of the centre line.

    * Points nearest the interior of AB fill AB's cylinder minus an *inner
      wedge*: for x behind B (``(x-B).t1 < 0 < (x-B).t2``) the distances to
      the two lines compare as ``((x-B).t2)^2 > ((x-B).t1)^2``, that is
      ``(x-B).(t1 + t2) > 0``: the bisector plane.  With s the distance back
      from B, u the offset towards the inside of the bend and v the offset
      normal to the bend's plane, the wedge is ``0 <= s < u tan(theta/2)``
      over the half disc ``u > 0, u^2 + v^2 <= r^2``: its volume is
      ``tan(theta/2) * int u dA = 2/3 r^3 tan(theta/2)`` (centroid at
      ``s = 3 pi r tan(theta/2) / 32``, ``u = 3 pi r / 16``).  Likewise for BC.
    * Points nearest B itself satisfy ``(x-B).t1 >= 0 >= (x-B).t2``: a
      spherical lune of dihedral angle theta, volume
      ``(theta / 2 pi) 4/3 pi r^3 = 2/3 theta r^3`` (centroid
      ``3 pi r sin(theta/2) / (8 theta)`` out along the outer bisector).
    * Points nearest A or C: the two hemispherical end caps.

    So ``V(AB u BC) = pi r^2 (|AB| + |BC|) + 4/3 pi r^3 + c(theta)``, and the
    two sphero-cylinders intersect in ``r^3 [4/3 pi - 2/3 theta + 4/3
    tan(theta/2)]``: the shared ball at theta = 0, the ball's 3/4 plus a
    Steinmetz quadrant (``pi r^3 + 4/3 r^3``) at a right angle.

    Validity.  The wedge must fit on both segments, ``|AB|, |BC| >= r
    tan(theta/2)`` (a segment bent at both ends needs the sum of its two
    reaches); the largest projection of the wedge on t2 is also ``r
    tan(theta/2)``, so it then lies within BC's cylinder.  The same bound
    keeps A's end cap out of BC's reach: for a point of the cap at
    ``(sigma, rho)`` behind A, ``dist(x, BC) - |x - A|`` is concave and its
    minimum over the half disc, at ``sigma = 0, rho = r``, is
    ``|AB| sin(theta) - r (1 - cos theta) >= 0`` exactly when
    ``|AB| >= r tan(theta/2)``.  Non-adjacent segments must be at least D
    apart, so that no point is near three pieces.  Under these conditions
    the formula holds for every ``0 <= theta < pi``, sharp bends included.
    """
    return r**3 * (2.0 / 3.0 * theta - 4.0 / 3.0 * math.tan(theta / 2))


def _all_right_angles(chain: np.ndarray) -> bool:
    d = np.diff(chain, axis=0)
    L = np.linalg.norm(d, axis=1)
    if np.any(L <= 0):
        return False
    t = d / L[:, None]
    return bool(np.all(np.abs(np.sum(t[:-1] * t[1:], axis=1)) <= 1e-9))


def plane_frame(chain: np.ndarray, tol: float = 1e-9):
    """(origin, e1, e2) of an orthonormal frame in the chain's plane, or None.

    ``e1`` is the first segment's direction; ``e2`` the in-plane normal
    towards the first vertex off that line.  A collinear chain gets any
    perpendicular ``e2``.  None when the chain is not planar.
    """
    chain = np.asarray(chain, float)
    o = chain[0]
    rel = chain - o
    scale = max(1.0, float(np.abs(rel).max()))
    e1 = rel[1] / np.linalg.norm(rel[1])
    perp = rel - np.outer(rel @ e1, e1)
    norms = np.linalg.norm(perp, axis=1)
    k = int(np.argmax(norms))
    if norms[k] <= tol * scale:  # collinear
        helper = np.array([0.0, 0.0, 1.0]) if abs(e1[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        e2 = np.cross(helper, e1)
        return o, e1, e2 / np.linalg.norm(e2)
    e2 = perp[k] / norms[k]
    normal = np.cross(e1, e2)
    if np.max(np.abs(rel @ normal)) > tol * scale:
        return None
    return o, e1, e2


def plane_coordinates(chain: np.ndarray, frame) -> np.ndarray:
    """Points ``chain`` (m, 3) in the coordinates (m, 2) of ``frame`` = (origin, e1, e2) (orthonormal)."""
    o, e1, e2 = frame
    rel = np.asarray(chain, float) - o
    return np.column_stack([rel @ e1, rel @ e2])


def _sliced_union_volume(chain: np.ndarray, r: float, frame) -> tuple[float, np.ndarray]:
    """Union of the tubes of a planar chain, sliced parallel to its plane.

    The slice at height z is the union of planar stadiums of radius
    ``rho = sqrt(r^2 - z^2)`` about the (2D) centre line, whose area and
    first moments are exact (:func:`region_moments`); the volume is
    ``2 int_0^{pi/2} A(r sin psi) r sin psi dpsi`` by adaptive quadrature,
    split where a corner's wedge reaches a segment end (the slice's
    boundary changes topology there).  Any planar chain, short segments and
    sharp bends included.
    """
    from scipy.integrate import quad_vec

    pts = plane_coordinates(chain, frame)
    shift = pts.mean(axis=0)
    pts = pts - shift
    segs = np.stack([pts[:-1], pts[1:]], axis=1)
    d = np.diff(pts, axis=0)
    L = np.linalg.norm(d, axis=1)
    t = d / L[:, None]
    rho_breaks = set()
    for k in range(1, len(pts) - 1):
        theta = math.acos(float(np.clip(t[k - 1] @ t[k], -1.0, 1.0)))
        if theta > 1e-12:
            for Lk in (L[k - 1], L[k]):
                rho_breaks.add(Lk / math.tan(theta / 2))
    for Lk in L:
        rho_breaks.update((Lk, Lk / 2))
    breaks = sorted(math.asin(b / r) for b in rho_breaks if 0.0 < b < r)

    def f(psi):
        rho = r * math.sin(psi)
        if rho <= 0.0:
            return np.zeros(3)
        return 2.0 * rho * region_moments(segs, rho)

    res, _ = quad_vec(f, 0.0, math.pi / 2, epsabs=1e-15, epsrel=1e-13, points=breaks or None, limit=4000)
    V = float(res[0])
    cx, cy = res[1] / V + shift[0], res[2] / V + shift[1]
    o, e1, e2 = frame
    return V, o + cx * e1 + cy * e2


def _closed_form_valid(chain: np.ndarray, r: float) -> bool:
    d = np.diff(chain, axis=0)
    L = np.linalg.norm(d, axis=1)
    if np.any(L <= 0):
        return False
    t = d / L[:, None]
    reach = np.zeros(len(chain))  # axial reach of the inner wedge at each vertex
    for k in range(1, len(chain) - 1):
        theta = math.acos(float(np.clip(t[k - 1] @ t[k], -1.0, 1.0)))
        if theta > math.pi - 1e-9:
            return False  # folded back onto itself
        # sharper bends are local too, as long as both segments hold the
        # wedge (see corner_term): the reach grows as tan(theta/2)
        reach[k] = r * math.tan(theta / 2)
    for i in range(len(L)):
        if L[i] < reach[i] + reach[i + 1] - 1e-12:
            return False
    # non-adjacent segments must not come within D of each other
    from ..mc.kernels import segment_distance  # imported here: keeps Numba out of the import of the geometry

    for i in range(len(L)):
        for j in range(i + 2, len(L)):
            if segment_distance(chain[i], chain[i + 1], chain[j], chain[j + 1]) < 2 * r:
                return False
    return True


def _chain_closed_form(chain: np.ndarray, r: float) -> tuple[float, np.ndarray]:
    pieces_v: list[float] = []
    pieces_c: list[np.ndarray] = []
    d = np.diff(chain, axis=0)
    L = np.linalg.norm(d, axis=1)
    t = d / L[:, None]
    for i in range(len(L)):  # cylinders
        pieces_v.append(math.pi * r * r * L[i])
        pieces_c.append(0.5 * (chain[i] + chain[i + 1]))
    hemi = 2.0 / 3.0 * math.pi * r**3  # end caps
    pieces_v += [hemi, hemi]
    pieces_c += [chain[0] - 3 * r / 8 * t[0], chain[-1] + 3 * r / 8 * t[-1]]
    for k in range(1, len(chain) - 1):  # corners
        t1, t2, B = t[k - 1], t[k], chain[k]
        cos_t = float(np.clip(t1 @ t2, -1.0, 1.0))
        theta = math.acos(cos_t)
        if theta < 1e-12:
            continue
        # inner normals of each segment (towards the inside of the bend)
        n1 = t2 - cos_t * t1
        n1 /= np.linalg.norm(n1)
        n2 = -(t1 - cos_t * t2)
        n2 /= np.linalg.norm(n2)
        tan_h = math.tan(theta / 2)
        v_wedge = 2.0 / 3.0 * r**3 * tan_h
        s_bar = 3 * math.pi / 32 * r * tan_h
        u_bar = 3 * math.pi / 16 * r
        pieces_v += [-v_wedge, -v_wedge]
        pieces_c += [B - s_bar * t1 + u_bar * n1, B + s_bar * t2 + u_bar * n2]
        # outer lune, centred on the outward bisector
        out = -(n1 + n2)
        out /= np.linalg.norm(out)
        pieces_v.append(2.0 / 3.0 * theta * r**3)
        pieces_c.append(B + 3 * math.pi * r * math.sin(theta / 2) / (8 * theta) * out)
    v = np.array(pieces_v)
    c = np.array(pieces_c)
    V = float(v.sum())
    return V, (v[:, None] * c).sum(axis=0) / V


def _corner_intersection_slices(l: float, r: float):
    """Volume and first moments of SC_arm ∩ SC_other at a right-angle corner.

    Local frame: the corner at the origin, the arm from (0, 0, 0) to (0, l, 0),
    the other segment along -x (at least r long).  Slicing perpendicular to y,
    the arm's section is a disk of radius rho_a(y) about the y axis and the
    other's a stadium of half width rho_b(y) = sqrt(r^2 - y^2) ending in a
    half-disk at x = 0; their overlap has a closed-form area and x-moment, and
    one adaptive quadrature in y gives (volume, x-moment, y-moment).
    """
    import warnings

    from scipy import integrate

    def radii(y):
        rb = math.sqrt(max(r * r - y * y, 0.0))
        if y < 0:
            ra = rb
        elif y <= l:
            ra = r
        else:
            ra = math.sqrt(max(r * r - (y - l) ** 2, 0.0))
        return ra, rb

    def area_and_xmoment(y):
        ra, rb = radii(y)
        m = min(ra, rb)
        area = 0.5 * math.pi * m * m  # x > 0: the two discs
        mx = 2.0 / 3.0 * m**3
        if rb >= ra:  # x < 0: the arm's half-disc inside the strip |z| < rb
            area += 0.5 * math.pi * ra * ra
            mx -= 2.0 / 3.0 * ra**3
        else:
            area += rb * math.sqrt(ra * ra - rb * rb) + ra * ra * math.asin(rb / ra)
            mx -= ra * ra * rb - rb**3 / 3.0
        return area, mx

    breaks = sorted({-r, 0.0, min(l, r), r})
    out = np.zeros(3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        for a, b in zip(breaks[:-1], breaks[1:]):
            if b <= a:
                continue
            opts = {"epsabs": 1e-14, "epsrel": 1e-12, "limit": 200}
            out[0] += integrate.quad(lambda y: area_and_xmoment(y)[0], a, b, **opts)[0]
            out[1] += integrate.quad(lambda y: area_and_xmoment(y)[1], a, b, **opts)[0]
            out[2] += integrate.quad(lambda y: y * area_and_xmoment(y)[0], a, b, **opts)[0]
    return out


def _right_angle_inclusion_exclusion(chain: np.ndarray, r: float) -> tuple[float, np.ndarray]:
    """Union of a chain with right-angle corners by inclusion-exclusion.

    Valid when non-adjacent sphero-cylinders are disjoint (so only adjacent
    pairs intersect, and no three do); each pairwise intersection comes from
    :func:`_corner_intersection_slices`, so segments may be shorter than r.
    """
    from ..mc.kernels import segment_distance

    d = np.diff(chain, axis=0)
    L = np.linalg.norm(d, axis=1)
    t = d / L[:, None]
    n = len(L)
    for i in range(n):
        for j in range(i + 2, n):
            if segment_distance(chain[i], chain[i + 1], chain[j], chain[j + 1]) < 2 * r:
                raise NotImplementedError("exact volume: non-adjacent segments closer than D")
    V = 0.0
    M = np.zeros(3)
    for i in range(n):
        v = spherocylinder_volume(L[i], 2 * r)
        V += v
        M += v * 0.5 * (chain[i] + chain[i + 1])
    for k in range(1, n):
        t_in, t_out, B = t[k - 1], t[k], chain[k]
        if abs(t_in @ t_out) > 1e-9:
            raise NotImplementedError("exact volume: only right-angle corners are supported for short segments")
        # the shorter of the two segments plays the arm; the other must reach r
        if L[k] <= L[k - 1]:
            arm_len, arm_dir, other_dir, other_len = L[k], t_out, -t_in, L[k - 1]
        else:
            arm_len, arm_dir, other_dir, other_len = L[k - 1], -t_in, t_out, L[k]
        if other_len < r:
            raise NotImplementedError("exact volume: two adjacent segments both shorter than D/2")
        v, mx, my = _corner_intersection_slices(arm_len, r)
        V -= v
        # local x runs along -other_dir (the other segment lies along -x)
        M -= v * B + mx * (-other_dir) + my * arm_dir
    return V, M / V
