"""Particle geometry: centre-line polylines swept by a sphere of diameter D.

A :class:`Shape` is a list of straight centre-line segments in its body frame
(origin at the centre of mass) plus, optionally, the internal plane used for
entanglement (a planar rectangle given by an origin and two edge vectors).
The Monte Carlo kernels only ever see these arrays, so new shapes (Z-, S- or
bent staples) need a new constructor here and nothing else.

Lengths are in the same (arbitrary) unit as ``D``; volumes in that unit cubed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError

#: Allowed range of the arm-to-width ratio l/w of the u-particle.
LW_RANGE = (0.0, 1.3)


def _check_finite(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    return value


@dataclass(frozen=True)
class Shape:
    """A rigid particle: centre-line segments swept by a sphere of diameter ``D``.

    Attributes
    ----------
    segments : (n, 2, 3) float array
        Segment end points in the body frame, whose origin is the centre of mass.
    D : float
        Diameter of the sweeping sphere (rod thickness).
    plane : (3, 3) float array or None
        Internal plane as rows ``origin, edge1, edge2`` (body frame): the
        rectangle ``origin + a*edge1 + b*edge2`` for ``0 <= a, b <= 1``.
        ``None`` when the shape has no concave region (a straight rod).
    name, params
        Human-readable description; ``params`` is JSON-serialisable.
    """

    segments: np.ndarray
    D: float
    plane: np.ndarray | None
    name: str = "custom"
    params: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ sizes
    @property
    def n_segments(self) -> int:
        return int(self.segments.shape[0])

    @property
    def segment_lengths(self) -> np.ndarray:
        """Centre-line length of each segment."""
        return np.linalg.norm(self.segments[:, 1] - self.segments[:, 0], axis=1)

    @property
    def bounding_centre(self) -> np.ndarray:
        """Centre of the axis-aligned box of the centre line (body frame)."""
        pts = self.segments.reshape(-1, 3)
        return 0.5 * (pts.min(axis=0) + pts.max(axis=0))

    @property
    def bounding_radius(self) -> float:
        """Radius about :attr:`bounding_centre` enclosing the whole centre line.

        The swept particle lies within ``bounding_radius + D/2`` of the centre.
        """
        pts = self.segments.reshape(-1, 3)
        return float(np.max(np.linalg.norm(pts - self.bounding_centre, axis=1)))

    @property
    def contact_range(self) -> float:
        """Largest centre distance at which two such particles can overlap."""
        return 2.0 * self.bounding_radius + self.D

    # ----------------------------------------------------------- volume / COM
    @property
    def volume(self) -> float:
        """Exact volume of the union of the sphero-cylinders (units of D^3)."""
        return union_volume_and_centroid(self.segments, self.D)[0]

    @property
    def internal_area(self) -> float:
        """Area of the internal (centre-line) rectangle; 0 for a rod."""
        if self.plane is None:
            return 0.0
        return float(np.linalg.norm(np.cross(self.plane[1], self.plane[2])))

    def internal_corners(self) -> np.ndarray:
        """The four corners (4, 3) of the internal rectangle in the body frame."""
        if self.plane is None:
            raise ValueError(f"shape {self.name!r} has no internal plane")
        o, e1, e2 = self.plane
        return np.array([o, o + e1, o + e1 + e2, o + e2])

    def in_internal_region(self, points: np.ndarray, thickness: float = 0.0) -> np.ndarray:
        """Whether body-frame ``points`` (m, 3) lie in the internal region.

        The internal (convex) region is the rectangle spanned by the backbone
        and the arms, thickened to ``|offset| <= thickness/2`` normal to it.
        """
        if self.plane is None:
            return np.zeros(len(points), dtype=bool)
        o, e1, e2 = self.plane
        rel = np.asarray(points, float) - o
        n = np.cross(e1, e2)
        n /= np.linalg.norm(n)
        a = rel @ e1 / (e1 @ e1)
        b = rel @ e2 / (e2 @ e2)
        h = np.abs(rel @ n)
        return (a >= 0) & (a <= 1) & (b >= 0) & (b <= 1) & (h <= thickness / 2)

    def world_segments(self, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """Segments (n, 2, 3) placed at COM ``position`` with rotation matrix."""
        return self.segments @ np.asarray(rotation).T + np.asarray(position)

    def describe(self) -> dict:
        """JSON-friendly summary of the shape."""
        return {
            "name": self.name,
            **self.params,
            "D": self.D,
            "v_p": self.volume,
            "bounding_radius": self.bounding_radius,
            "internal_area": self.internal_area,
        }


# --------------------------------------------------------------------- shapes
def u_particle(lw: float, D: float = 1.0, W: float = 14.0) -> Shape:
    """The paper's u-particle.

    A backbone of centre-line length ``W`` (the distance between the arm centre
    lines, the paper's w) and two parallel arms of centre-line length
    ``l = lw * W`` at right angles on the same side, all of diameter ``D``.
    ``lw = 0`` gives a single sphero-cylinder of cylinder length ``W``.

    Segment order (a contract of the output files): 0 is the backbone from its
    first end to its second, 1 the arm from the first end to its tip, 2 the arm
    from the second end to its tip.
    """
    lw = _check_finite("lw", lw)
    D = _check_finite("D", D)
    W = _check_finite("W", W)
    if D <= 0:
        raise InputError(f"D must be > 0, got {D:g}")
    if W <= 2 * D:
        raise InputError(f"W must be > 2*D = {2 * D:g}, got {W:g}")
    lo, hi = LW_RANGE
    if not lo <= lw <= hi:
        raise InputError(f"lw must be in [{lo:g}, {hi:g}], got {lw:g}")
    l = lw * W
    a, b = np.array([-W / 2, 0.0, 0.0]), np.array([W / 2, 0.0, 0.0])
    if l == 0.0:
        segs = np.array([[a, b]])
        plane = None
    else:
        up = np.array([0.0, l, 0.0])
        segs = np.array([[a, b], [a, a + up], [b, b + up]])
        plane = np.array([a, b - a, up])
    com = union_volume_and_centroid(segs, D)[1]
    segs = segs - com
    if plane is not None:
        plane = plane.copy()
        plane[0] -= com
    return Shape(segs, D, plane, name="u", params={"lw": lw, "W": W, "l": l})


# ------------------------------------------------------- exact union volume
def spherocylinder_volume(L: float, D: float) -> float:
    """Closed form: cylinder of length L and diameter D with hemispherical caps."""
    r = D / 2
    return math.pi * r * r * L + 4.0 / 3.0 * math.pi * r**3


def paper_volume_formula(lw: float, D: float = 1.0, W: float = 14.0) -> float:
    """The paper's v_p, with its dimensional typo repaired.

    The paper prints pi (D/2)^2 (2L + w + 4/3 (D/2)^2); the last term must be
    4/3 (D/2) to be a length (one sphere's worth of end caps).  The formula
    ignores the corners, so it differs slightly from :func:`union_volume_and_centroid`.
    """
    r = D / 2
    return math.pi * r * r * (2 * lw * W + W + 4.0 / 3.0 * r)


def _chain_order(segments: np.ndarray, tol: float):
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

        V = pi r^2 sum(L_i) + 4/3 pi r^3 + sum_corners r^3 [2/3 theta - 4/3 tan(theta/2)]

    (the outer spherical lune minus the two inner wedges cut by the bisector
    plane); the centroid is assembled from the same pieces.  Other
    chains with right-angle corners (for example u-arms shorter than D/2)
    use inclusion-exclusion with exact slice integrals of each corner's
    intersection (:func:`_right_angle_inclusion_exclusion`).
    """
    segments = np.asarray(segments, float)
    r = D / 2
    if len(segments) == 1:  # a sphero-cylinder (or a sphere when L = 0)
        L = float(np.linalg.norm(segments[0, 1] - segments[0, 0]))
        return spherocylinder_volume(L, D), segments[0].mean(axis=0)
    chain = _chain_order(segments, 1e-9 * max(1.0, np.abs(segments).max()))
    if chain is None:
        raise NotImplementedError("exact volume: the segments must form one open chain")
    if _closed_form_valid(chain, r):
        return _chain_closed_form(chain, r)
    return _right_angle_inclusion_exclusion(chain, r)


def _closed_form_valid(chain: np.ndarray, r: float) -> bool:
    d = np.diff(chain, axis=0)
    L = np.linalg.norm(d, axis=1)
    if np.any(L <= 0):
        return False
    t = d / L[:, None]
    reach = np.zeros(len(chain))  # axial reach of the inner wedge at each vertex
    for k in range(1, len(chain) - 1):
        theta = math.acos(float(np.clip(t[k - 1] @ t[k], -1.0, 1.0)))
        if theta > math.pi / 2 + 1e-12:
            return False  # sharper than a right angle: corners are not local
        reach[k] = r * math.tan(theta / 2)
    for i in range(len(L)):
        if L[i] < reach[i] + reach[i + 1] - 1e-12:
            return False
    # non-adjacent segments must not come within D of each other
    from .mc.kernels import segment_distance  # local import: avoids a cycle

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
    from .mc.kernels import segment_distance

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
