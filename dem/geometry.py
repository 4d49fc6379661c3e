"""Particle geometry: centre-line polylines swept by a sphere of diameter D.

A :class:`Shape` is a list of straight centre-line segments in its body frame
(origin at the centre of mass) plus, optionally, the internal plane used for
entanglement (a planar rectangle given by an origin and two edge vectors, or,
for shapes other than the u, a polygon in that plane).  The Monte Carlo
kernels only ever see these arrays.

Shapes: :func:`u_particle` (the paper's), :func:`z_particle`,
:func:`bent_particle`, :func:`c_particle` and :func:`polyline_particle` (any
planar polyline), all through :func:`make_shape`.  Exact volumes:
:func:`union_volume_and_centroid` (closed form with :func:`corner_term`, the
u's inclusion-exclusion for short right-angle arms, exact slices otherwise).

Lengths are in the same (arbitrary) unit as ``D``; volumes in that unit cubed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import checks
from .errors import InputError

#: Allowed range of the arm-to-width ratio l/w of the u-particle.
LW_RANGE = (0.0, 1.3)

#: Smallest l/w other than 0: the resolution of the l/w that names result files (1e-6).  Shorter
#: arms are not a shape but round-off (the chains' end-point tolerance is 1e-9 of the particle).
LW_MIN_NONZERO = 1e-6

#: Allowed range of the rod diameter D (the length unit): the scales at which the particles are
#: built and checked (tests/test_bad_input_bounds.py builds them at both ends).
D_RANGE = (1e-6, 1e3)

#: Largest backbone length W, in units of D (the smallest is 2 D, exclusive).
W_MAX = 1e3

#: Largest |coordinate| of a polyline vertex, in units of D.
VERTEX_MAX = 1e3

#: Largest number of vertices of a polyline (the self-overlap check and the exact volume
#: compare every pair of segments).
MAX_VERTICES = 1001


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
    region : (m, 2) float array or None
        The internal region as a polygon in the plane's coordinates: vertex
        ``(a, b)`` is the point ``origin + a*edge1 + b*edge2`` (``edge1``,
        ``edge2`` then orthonormal), and the region is the polygon's
        even-odd interior.  ``None``: the plane's rectangle (the u).
        Planar shapes other than the u (:func:`make_shape`) have one: the
        polygon closed by the centre line and the chord joining its ends.
    """

    segments: np.ndarray
    D: float
    plane: np.ndarray | None
    name: str = "custom"
    params: dict = field(default_factory=dict)
    region: np.ndarray | None = None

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
        cached = self.__dict__.get("_volume")
        if cached is None:  # computed once (the sliced form takes a fraction of a second)
            cached = union_volume_and_centroid(self.segments, self.D)[0]
            object.__setattr__(self, "_volume", cached)
        return cached

    @property
    def internal_area(self) -> float:
        """Area of the internal (centre-line) region; 0 for a rod.

        The u's rectangle ``l w``; for a polygon, the even-odd area (the z's
        two triangles, ``w l / 2``).
        """
        if self.plane is None:
            return 0.0
        if self.region is None:
            return float(np.linalg.norm(np.cross(self.plane[1], self.plane[2])))
        return self.entangling_area(0.0)

    def internal_corners(self) -> np.ndarray:
        """The four corners (4, 3) of the internal rectangle in the body frame
        (for a polygon region: its vertices, see :meth:`internal_polygon`)."""
        if self.plane is None:
            raise ValueError(f"shape {self.name!r} has no internal plane")
        if self.region is not None:
            return self.internal_polygon()
        o, e1, e2 = self.plane
        return np.array([o, o + e1, o + e1 + e2, o + e2])

    def internal_polygon(self) -> np.ndarray:
        """Vertices (m, 3) of the internal region's polygon in the body frame."""
        if self.plane is None:
            raise ValueError(f"shape {self.name!r} has no internal plane")
        if self.region is None:
            return self.internal_corners()
        o, e1, e2 = self.plane
        return o + self.region[:, :1] * e1 + self.region[:, 1:2] * e2

    def entangling_area(self, margin: float | None = None) -> float:
        """Area of the internal region's points at least ``margin`` from the centre line.

        ``margin`` defaults to D: a crossing centre line must stay D away from
        this particle's centre line, so these are the points where another
        particle can cross.  For the u (l >= D, w >= 2D) this is the paper's
        ``(l - D)(w - 2D)``; ``margin = D/2`` gives ``(l - D/2)(w - D)`` and
        ``margin = 0`` the centre-line area :attr:`internal_area`.  Exact
        (Green's theorem on the boundary arcs and segments).
        """
        margin = self.D if margin is None else float(margin)
        if self.plane is None:
            return 0.0
        cache = self.__dict__.setdefault("_areas", {})
        if margin not in cache:
            o, e1, e2 = self.plane
            u1, u2 = e1 / np.linalg.norm(e1), e2 / np.linalg.norm(e2)
            poly = (self.internal_polygon() - o) @ np.stack([u1, u2], axis=1)
            segs = (self.segments - o) @ np.stack([u1, u2], axis=1)
            cache[margin] = float(_region_moments(segs, margin, polygon=poly)[0])
        return cache[margin]

    def in_internal_region(self, points: np.ndarray, thickness: float = 0.0) -> np.ndarray:
        """Whether body-frame ``points`` (m, 3) lie in the internal region.

        The internal (convex) region is the rectangle spanned by the backbone
        and the arms (or the polygon :attr:`region`, even-odd), thickened to
        ``|offset| <= thickness/2`` normal to it.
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
        if self.region is not None:
            return np.array([_even_odd_inside((x, y), self.region) for x, y in zip(a, b)], bool) & (h <= thickness / 2)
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
    lw, D, W = _family_lengths(lw, D, W)
    l = lw * W
    a, b = np.array([-W / 2, 0.0, 0.0]), np.array([W / 2, 0.0, 0.0])
    if l == 0.0:
        segs = np.array([[a, b]])
        plane = None
    else:
        up = np.array([0.0, l, 0.0])
        segs = np.array([[a, b], [a, a + up], [b, b + up]])
        plane = np.array([a, b - a, up])
    V, com = union_volume_and_centroid(segs, D)
    _check_volume(V, "lw")
    segs = segs - com
    if plane is not None:
        plane = plane.copy()
        plane[0] -= com
    return Shape(segs, D, plane, name="u", params={"lw": lw, "W": W, "l": l})


#: The named shape families (``make_shape``; ``--shape`` on the command line).
SHAPES = ("u", "z", "bent", "c", "polyline")

#: Default number of straight segments of the ``c`` (arc) family.
ARC_SEGMENTS = 8

#: Allowed range of the number of segments of the ``c`` family (at the top, building one
#: takes about a minute: every pair of segments is compared).
ARC_SEGMENTS_RANGE = (2, 1000)


def _diameter(D) -> float:
    return checks.in_range("D", D, *D_RANGE)


def _check_volume(V: float, what: str) -> None:
    """Refuse a derived volume that is not a finite number > 0 (the inputs' bounds should prevent it)."""
    if not (math.isfinite(V) and V > 0):
        raise InputError(f"{what}: the particle's volume must be a finite number > 0, got {V!r} "
                         f"(D must be in [{D_RANGE[0]:g}, {D_RANGE[1]:g}], lengths within {W_MAX:g} D)")


def _family_lengths(lw, D, W):
    """Validate (lw, D, W) for every family with an l/w (the u's included); returns floats."""
    lw = checks.finite("lw", lw)
    D = _diameter(D)
    W = checks.in_range("W", W, 2.0, W_MAX, lo_open=True, unit="D", scale=D)
    if not lw_allowed(lw):
        raise InputError(f"lw must be {LW_RANGE[0]:g} or in [{LW_MIN_NONZERO:g}, {LW_RANGE[1]:g}], got {lw:g}")
    return lw, D, W


def lw_allowed(lw: float) -> bool:
    """Whether ``lw`` is an allowed l/w: 0 (a rod), or in [LW_MIN_NONZERO, LW_RANGE[1]]."""
    return math.isfinite(lw) and (lw == LW_RANGE[0] or LW_MIN_NONZERO <= lw <= LW_RANGE[1])


def _angle(name, value, lo, hi):
    value = checks.finite(name, value)
    if not lo < value < hi:
        raise InputError(f"{name} must be in ({lo:g}, {hi:g}) degrees, got {value:g}")
    return value


def z_particle(lw: float, D: float = 1.0, W: float = 14.0) -> Shape:
    """A z: the u's backbone and arms, the arms leaving the backbone's two
    ends on opposite sides (point-symmetric about the backbone's middle).

    Segment order as the u's: 0 the backbone, 1 the arm from its first end
    (towards +y), 2 the arm from its second end (towards -y).  The internal
    region (centre line closed by the chord between the tips) is two
    triangles, of total centre-line area ``w l / 2``.
    """
    lw, D, W = _family_lengths(lw, D, W)
    l = lw * W
    a, b = np.array([-W / 2, 0.0]), np.array([W / 2, 0.0])
    if l == 0.0:
        return _planar_shape(np.array([[a, b]]), D, "z", {"lw": lw, "W": W, "l": l}, "lw")
    up = np.array([0.0, l])
    segs = np.array([[a, b], [a, a + up], [b, b - up]])
    return _planar_shape(segs, D, "z", {"lw": lw, "W": W, "l": l}, "lw")


def bent_particle(lw: float, angle: float, D: float = 1.0, W: float = 14.0) -> Shape:
    """A u whose arms make the (interior) angle ``angle`` (degrees) with the backbone.

    ``angle = 90`` is the u; below, the arms lean towards each other, above,
    they splay out (mirror-symmetric).  Segment order as the u's.  The
    corners' turning angle is ``180 - angle``.
    """
    lw, D, W = _family_lengths(lw, D, W)
    angle = _angle("angle", angle, 0.0, 180.0)
    l = lw * W
    params = {"lw": lw, "W": W, "l": l, "angle": angle}
    a, b = np.array([-W / 2, 0.0]), np.array([W / 2, 0.0])
    if l == 0.0:
        return _planar_shape(np.array([[a, b]]), D, "bent", params, "angle")
    th = math.radians(angle)
    arm1 = l * np.array([math.cos(th), math.sin(th)])
    arm2 = l * np.array([-math.cos(th), math.sin(th)])
    segs = np.array([[a, b], [a, a + arm1], [b, b + arm2]])
    return _planar_shape(segs, D, "bent", params, "angle")


def c_particle(lw: float, arc_angle: float, arc_segments: int = ARC_SEGMENTS, D: float = 1.0,
               W: float = 14.0) -> Shape:
    """A c: ``arc_segments`` equal straight segments inscribed in a circular arc.

    ``arc_angle`` (degrees, in (0, 360)) is the angle the arc subtends at its
    centre (the opening angle: 180 is a half circle).  The total centre-line
    length is the u's at the same l/w, ``W (1 + 2 lw)``, so that a c and a u
    of the same l/w are made of the same length of rod.  The arc opens
    towards +y; each of its inner vertices turns by ``arc_angle /
    arc_segments``.
    """
    lw, D, W = _family_lengths(lw, D, W)
    arc_angle = _angle("arc_angle", arc_angle, 0.0, 360.0)
    lo, hi = ARC_SEGMENTS_RANGE
    if (isinstance(arc_segments, bool) or not isinstance(arc_segments, (int, np.integer))
            or not lo <= arc_segments <= hi):
        raise InputError(f"arc_segments must be an integer in [{lo}, {hi}], got {arc_segments!r}")
    k = int(arc_segments)
    length = W * (1.0 + 2.0 * lw)
    step = math.radians(arc_angle) / k
    radius = length / k / (2.0 * math.sin(step / 2))
    phi = -math.radians(arc_angle) / 2 + step * np.arange(k + 1)
    pts = np.column_stack([radius * np.sin(phi), -radius * np.cos(phi)])
    params = {"lw": lw, "W": W, "arc_angle": arc_angle, "arc_segments": k, "length": length, "radius": radius}
    return _planar_shape(np.stack([pts[:-1], pts[1:]], axis=1), D, "c", params, "arc_angle")


def parse_vertices(text: str) -> np.ndarray:
    """``"x,y;x,y;..."`` (or ``x,y,z`` triples) into an (m, 2 or 3) array."""
    if not isinstance(text, str):
        raise InputError(f"vertices must be a string 'x,y;x,y;...', got {text!r}")
    rows = []
    for part in text.split(";"):
        if not part.strip():
            continue
        try:
            rows.append([float(v) for v in part.split(",")])
        except ValueError:
            raise InputError(f"vertices must be numbers 'x,y;x,y;...' (units of D), got {part.strip()!r}") from None
    if len(rows) < 2:
        raise InputError(f"vertices: a polyline needs at least 2 vertices, got {len(rows)} in {text!r}")
    dims = {len(r) for r in rows}
    if len(dims) != 1 or dims.pop() not in (2, 3):
        raise InputError(f"vertices must all be x,y pairs (or all x,y,z triples), got {text!r}")
    arr = np.array(rows, float)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"vertices must be finite numbers, got {text!r}")
    return arr


def polyline_particle(vertices, D: float = 1.0) -> Shape:
    """Any planar polyline, ``vertices`` (m, 2) or (m, 3) in units of D.

    3D vertices must lie in one plane; they are expressed in that plane's
    coordinates (first segment along x).  2D vertices are translated so
    that their bounding box is centred in x and starts at y = 0, which puts
    a u given as ``0,l;0,0;w,0;w,l`` exactly where :func:`u_particle` puts
    it (the same floating-point numbers, hence the same v_p).  Segments are
    numbered along the chain.
    """
    D = _diameter(D)
    if isinstance(vertices, str):
        vertices = parse_vertices(vertices)
    v = np.array(vertices, float)
    if v.ndim != 2 or v.shape[1] not in (2, 3):
        raise InputError("vertices must be an (m, 2) or (m, 3) array")
    if len(v) < 2:
        raise InputError(f"vertices: a polyline needs at least 2 vertices, got {len(v)}")
    if len(v) > MAX_VERTICES:
        raise InputError(f"vertices: a polyline has 2 to {MAX_VERTICES} vertices, got {len(v)}")
    if not np.all(np.isfinite(v)):
        raise InputError("vertices must be finite numbers")
    if np.abs(v).max() > VERTEX_MAX:
        k, i = np.unravel_index(int(np.argmax(np.abs(v))), v.shape)
        raise InputError(f"vertices must have coordinates in [{-VERTEX_MAX:g}, {VERTEX_MAX:g}] (units of D), "
                         f"got {v[k, i]:g} (vertex {k})")
    given = v.tolist()
    v = v * D
    for k in range(len(v) - 1):
        if np.all(v[k] == v[k + 1]):
            raise InputError(f"vertices: segment {k} has zero length (vertices {k} and {k + 1} coincide)")
    if v.shape[1] == 3:
        frame = _plane_frame(v)
        if frame is None:
            o, e1, e2 = _best_plane(v)
            off = np.abs((v - o) @ np.cross(e1, e2))
            k = int(np.argmax(off))
            raise InputError(f"vertices: the polyline is not planar (vertex {k} is {off[k] / D:.3g} D off "
                             "its best plane)")
        v = _chain_2d(v, frame)
    else:
        v = v - [0.5 * (v[:, 0].min() + v[:, 0].max()), v[:, 1].min()]
    segs = np.stack([v[:-1], v[1:]], axis=1)
    return _planar_shape(segs, D, "polyline", {"vertices": given}, "vertices", chain2d=v)


def _best_plane(v):
    c = v.mean(axis=0)
    _, _, vt = np.linalg.svd(v - c)
    return c, vt[0], vt[1]


def _check_polyline(chain: np.ndarray, D: float, what: str, label: str | None = None) -> None:
    """Reject chains that overlap themselves (an InputError naming ``what``).

    A chain overlaps itself when two non-adjacent segments come closer than
    D (their tubes intersect), or when two adjacent segments fold back onto
    each other (turning angle 180 degrees).  Segments are numbered along the
    chain (segment k joins vertices k and k + 1); ``label`` names a family
    member instead (its own segment order differs).
    """
    from .mc.kernels import segment_distance

    d = np.diff(chain, axis=0)
    L = np.linalg.norm(d, axis=1)
    for k in np.flatnonzero(L <= 0):
        raise InputError(f"{what}: segment {k} has zero length")
    t = d / L[:, None]
    who = label or "the polyline"
    for k in range(len(L) - 1):
        if t[k] @ t[k + 1] <= -1.0 + 1e-12:
            pair = "two adjacent segments" if label else f"segments {k} and {k + 1}"
            raise InputError(f"{what}: {who} overlaps itself ({pair} fold back onto each other)")
    p = np.column_stack([chain, np.zeros(len(chain))])
    for i in range(len(L)):
        for j in range(i + 2, len(L)):
            dist = segment_distance(p[i], p[i + 1], p[j], p[j + 1])
            if dist < D:
                dist = 0.0 if dist < 1e-9 * D else dist  # crossing centre lines
                pair = "two non-adjacent segments" if label else f"segments {i} and {j}"
                raise InputError(f"{what}: {who} overlaps itself ({pair} come {dist / D:.3g} D apart, "
                                 "less than D)")


def _planar_shape(segs2d: np.ndarray, D: float, name: str, params: dict, what: str,
                  chain2d: np.ndarray | None = None) -> Shape:
    """A Shape from planar segments (n, 2, 2) that form one chain.

    Checks self-overlap, puts the centre of mass at the origin (the exact
    centroid of the union), and closes the centre line by the chord joining
    its ends to make the internal region (even-odd polygon; none when the
    centre line is straight).  ``chain2d``: the vertices in chain order, when
    known (a polyline's), else found from the segments.
    """
    segs2d = np.asarray(segs2d, float)
    segs = np.concatenate([segs2d, np.zeros(segs2d.shape[:2] + (1,))], axis=2)
    label = None if name == "polyline" else f"the {name} particle with " + ", ".join(
        f"{k} = {v:g}" for k, v in params.items() if k in ("lw", "angle", "arc_angle", "arc_segments"))
    if chain2d is not None:
        chain = np.column_stack([chain2d, np.zeros(len(chain2d))])
        _check_polyline(chain[:, :2], D, what, label)
    elif len(segs) == 1:
        chain = segs[0]
    else:
        chain = _chain_order(segs, _chain_tolerance(segs, D))
        if chain is None:
            raise InputError(f"{what}: the segments do not form one open chain")
    if chain2d is None:
        _check_polyline(chain[:, :2], D, what, label)
    V, com = union_volume_and_centroid(segs, D)
    _check_volume(V, what)
    com = np.array(com, float)
    com[2] = 0.0  # a planar tube is symmetric about its plane
    segs = segs - com
    chain = chain - com
    region = chain[:, :2].copy()
    plane = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    total = float(np.linalg.norm(np.diff(chain, axis=0), axis=1).sum())
    if len(chain) < 3 or _region_moments(np.zeros((0, 2, 2)), 0.0, polygon=region)[0] <= 1e-12 * total**2:
        plane, region = None, None  # straight: nothing to cross
    return Shape(segs, D, plane, name=name, params=params, region=region)


def make_shape(shape: str = "u", lw: float | None = None, D: float = 1.0, W: float = 14.0,
               angle: float | None = None, arc_angle: float | None = None, arc_segments: int | None = None,
               vertices=None) -> Shape:
    """Any named shape (:data:`SHAPES`); parameters that do not apply are an error.

    * ``u``: :func:`u_particle` (lw); ``z``: :func:`z_particle` (lw);
    * ``bent``: :func:`bent_particle` (lw, angle);
    * ``c``: :func:`c_particle` (lw, arc_angle, arc_segments = 8);
    * ``polyline``: :func:`polyline_particle` (vertices; W and lw unused).
    """
    if shape not in SHAPES:
        raise InputError(f"shape must be one of {', '.join(SHAPES)}, got {shape!r}")
    given = {"angle": angle, "arc_angle": arc_angle, "arc_segments": arc_segments, "vertices": vertices}
    uses = {"u": (), "z": (), "bent": ("angle",), "c": ("arc_angle", "arc_segments"), "polyline": ("vertices",)}
    for key, value in given.items():
        if value is not None and key not in uses[shape]:
            raise InputError(f"{key} does not apply to shape {shape!r}")
    lw = family_lw(shape, lw)
    if shape == "polyline":
        if vertices is None:
            raise InputError("vertices are required for shape 'polyline'")
        return polyline_particle(vertices, D)
    if shape == "u":
        return u_particle(lw, D, W)
    if shape == "z":
        return z_particle(lw, D, W)
    if shape == "bent":
        if angle is None:
            raise InputError("angle is required for shape 'bent' (degrees between arm and backbone; 90 is the u)")
        return bent_particle(lw, angle, D, W)
    if arc_angle is None:
        raise InputError("arc_angle is required for shape 'c' (degrees subtended by the arc)")
    return c_particle(lw, arc_angle, ARC_SEGMENTS if arc_segments is None else arc_segments, D, W)


def family_lw(shape: str, lw):
    """The l/w that names a member of family ``shape``: a polyline has none (its vertices fix it;
    the run records give it l/w 0), every other family needs one."""
    if shape == "polyline":
        if lw is not None:
            raise InputError("lw does not apply to shape 'polyline' (its vertices fix it)")
        return 0.0
    if lw is None:
        raise InputError(f"lw is required for shape {shape!r}")
    return lw


def shape_spec(shape: str = "u", angle=None, arc_angle=None, arc_segments=None, vertices=None) -> dict:
    """The JSON-ready description of a shape family for sweeps: ``{}`` for the u.

    ``family_shape(lw, D, W, spec)`` rebuilds the shape at any l/w.
    """
    if shape == "u" and angle is None and arc_angle is None and arc_segments is None and vertices is None:
        return {}
    spec = {"shape": shape}
    for key, value in (("angle", angle), ("arc_angle", arc_angle), ("arc_segments", arc_segments),
                       ("vertices", vertices)):
        if value is not None:
            spec[key] = value
    return spec


def family_shape(lw: float, D: float = 1.0, W: float = 14.0, spec: dict | None = None) -> Shape:
    """The shape of family ``spec`` (see :func:`shape_spec`) at l/w; the u when empty."""
    if not spec:
        return u_particle(lw, D, W)
    spec = dict(spec)
    return make_shape(spec.pop("shape", "u"), lw=lw, D=D, W=W, **spec)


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


def _chain_tolerance(segments: np.ndarray, D: float) -> float:
    """How close two segment ends must be to be joined: 1e-9 of the particle's size (its largest
    coordinate, or D), so that the tolerance scales with D."""
    return 1e-9 * max(D, float(np.abs(segments).max()))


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
    chain = _chain_order(segments, _chain_tolerance(segments, D))
    if chain is None:
        raise NotImplementedError("exact volume: the segments must form one open chain")
    if _closed_form_valid(chain, r):
        return _chain_closed_form(chain, r)
    frame = _plane_frame(chain)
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


def _plane_frame(chain: np.ndarray, tol: float = 1e-9):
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


# ------------------------------------------- exact areas of planar regions
# Regions bounded by line segments and circular arcs: unions of stadiums (the
# rho-neighbourhood of a planar segment) and an even-odd polygon minus such a
# union.  Each boundary piece is cut where it meets any other boundary, each
# sub-piece is kept or dropped by testing its midpoint, and the kept pieces
# are integrated exactly by Green's theorem (area and first moments).
#: Two cuts closer than this (relative to the radius) are one tangent cut: the
#: sliver between them has an area of order (_TANGENT rho)^3 / rho.
_TANGENT = 1e-7


class _Line:
    __slots__ = ("p0", "p1", "owner")

    def __init__(self, p0, p1, owner):
        self.p0, self.p1, self.owner = np.asarray(p0, float), np.asarray(p1, float), owner

    def point(self, u):
        return self.p0 + u * (self.p1 - self.p0)

    def cuts_line(self, q0, q1):
        d, e = self.p1 - self.p0, q1 - q0
        den = d[0] * e[1] - d[1] * e[0]
        w = q0 - self.p0
        if abs(den) <= 1e-14 * math.hypot(*d) * math.hypot(*e):
            dd = d @ d
            if abs(w[0] * d[1] - w[1] * d[0]) <= 1e-12 * dd:  # collinear: cut at its ends
                return [(w @ d) / dd, ((q1 - self.p0) @ d) / dd]
            return []
        return [(w[0] * e[1] - w[1] * e[0]) / den]

    def cuts_circle(self, c, rho):
        d = self.p1 - self.p0
        w = self.p0 - c
        a = d @ d
        b = 2.0 * (d @ w)
        cc = w @ w - rho * rho
        disc = b * b - 4.0 * a * cc
        if disc < 0.0:
            return []
        sq = math.sqrt(disc)
        if sq / (2.0 * math.sqrt(a)) <= _TANGENT * max(rho, 1e-300):  # tangent: one cut
            return [-b / (2.0 * a)]
        return [(-b - sq) / (2.0 * a), (-b + sq) / (2.0 * a)]

    def green(self, u0, u1):
        (x0, y0), (x1, y1) = self.point(u0), self.point(u1)
        dx, dy = x1 - x0, y1 - y0
        return np.array([
            0.5 * (x0 * y1 - x1 * y0),
            0.5 * dy * (x0 * x0 + x0 * dx + dx * dx / 3.0),
            -0.5 * dx * (y0 * y0 + y0 * dy + dy * dy / 3.0),
        ])

    def left_normal(self, u):
        d = self.p1 - self.p0
        return np.array([-d[1], d[0]]) / math.hypot(*d)


class _Arc:
    """Counter-clockwise arc of the circle (c, rho) from angle a0 to a1 > a0."""

    __slots__ = ("c", "rho", "a0", "a1", "owner")

    def __init__(self, c, rho, a0, a1, owner):
        self.c, self.rho, self.a0, self.a1, self.owner = np.asarray(c, float), rho, a0, a1, owner

    def _angle(self, u):
        return self.a0 + u * (self.a1 - self.a0)

    def point(self, u):
        a = self._angle(u)
        return self.c + self.rho * np.array([math.cos(a), math.sin(a)])

    def _params(self, points):
        out = []
        for q in points:
            phi = math.atan2(q[1] - self.c[1], q[0] - self.c[0])
            phi = self.a0 + (phi - self.a0) % (2.0 * math.pi)
            out.append((phi - self.a0) / (self.a1 - self.a0))
        return out

    def cuts_line(self, q0, q1):
        e = q1 - q0
        w = q0 - self.c
        a = e @ e
        b = 2.0 * (e @ w)
        cc = w @ w - self.rho * self.rho
        disc = b * b - 4.0 * a * cc
        if disc < 0.0:
            return []
        sq = math.sqrt(disc)
        if sq / (2.0 * math.sqrt(a)) <= _TANGENT * self.rho:  # tangent: one cut
            return self._params([q0 - e * b / (2.0 * a)])
        return self._params([q0 + e * (-b - sq) / (2.0 * a), q0 + e * (-b + sq) / (2.0 * a)])

    def cuts_circle(self, c, rho):
        d = c - self.c
        dist = math.hypot(*d)
        if dist <= 1e-12 * max(1.0, rho) or dist > self.rho + rho or dist < abs(self.rho - rho):
            return []
        a = (self.rho * self.rho - rho * rho + dist * dist) / (2.0 * dist)
        h = math.sqrt(max(self.rho * self.rho - a * a, 0.0))
        e = d / dist
        m = self.c + a * e
        if h <= _TANGENT * self.rho:  # tangent circles: one cut
            return self._params([m])
        perp = np.array([-e[1], e[0]])
        return self._params([m + h * perp, m - h * perp])

    def green(self, u0, u1):
        a0, a1 = self._angle(u0), self._angle(u1)
        cx, cy = self.c
        rho = self.rho
        s0, s1, c0, c1 = math.sin(a0), math.sin(a1), math.cos(a0), math.cos(a1)
        area = 0.5 * (rho * rho * (a1 - a0) + rho * cx * (s1 - s0) - rho * cy * (c1 - c0))
        icos2 = 0.5 * (a1 - a0) + 0.25 * (math.sin(2 * a1) - math.sin(2 * a0))
        isin2 = 0.5 * (a1 - a0) - 0.25 * (math.sin(2 * a1) - math.sin(2 * a0))
        icos3 = (s1 - s1**3 / 3.0) - (s0 - s0**3 / 3.0)
        isin3 = (-c1 + c1**3 / 3.0) - (-c0 + c0**3 / 3.0)
        mx = 0.5 * rho * (cx * cx * (s1 - s0) + 2.0 * cx * rho * icos2 + rho * rho * icos3)
        my = 0.5 * rho * (cy * cy * (-(c1 - c0)) + 2.0 * cy * rho * isin2 + rho * rho * isin3)
        return np.array([area, mx, my])


def _stadium_pieces(P, Q, rho, owner):
    """Counter-clockwise boundary of the stadium of radius rho about PQ."""
    d = Q - P
    t = d / math.hypot(*d)
    n = np.array([-t[1], t[0]])
    an = math.atan2(n[1], n[0])
    amn = math.atan2(-n[1], -n[0])
    return [
        _Line(P - rho * n, Q - rho * n, owner),
        _Arc(Q, rho, amn, amn + math.pi, owner),
        _Line(Q + rho * n, P + rho * n, owner),
        _Arc(P, rho, an, an + math.pi, owner),
    ]


def _stadium_covers(m, piece, j, P, Q, rho):
    """Whether stadium j (about PQ) covers point m of a boundary piece.

    Strictly inside counts.  An arc centred on one of j's end points lies on
    j's own end circle where m projects beyond that end: a tie, given to the
    lower index so that a shared circle is counted once.
    """
    d = Q - P
    w = m - P
    tau = (w @ d) / (d @ d)
    if isinstance(piece, _Arc) and piece.owner != j:
        if piece.c[0] == P[0] and piece.c[1] == P[1]:
            return tau > 0.0 or j < piece.owner
        if piece.c[0] == Q[0] and piece.c[1] == Q[1]:
            return tau < 1.0 or j < piece.owner
    tau = min(1.0, max(0.0, tau))
    e = w - tau * d
    return e @ e < rho * rho


def _even_odd_inside(pt, poly):
    x, y = pt
    inside = False
    m = len(poly)
    for i in range(m):
        x1, y1 = poly[i]
        x2, y2 = poly[i - 1]
        if (y1 > y) != (y2 > y):
            if x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
                inside = not inside
    return inside


def _is_end(c, seg) -> bool:
    """Whether point c is (exactly) an end point of seg = (P, Q) (None: no)."""
    if seg is None:
        return False
    P, Q = seg
    return (c[0] == P[0] and c[1] == P[1]) or (c[0] == Q[0] and c[1] == Q[1])


def _cut_params(piece, others, segs):
    """Sorted cut parameters of ``piece`` by the pieces (and circles) in ``others``.

    A stadium's side line is tangent, at its end, to the circle about each
    end of its own segment; where that circle belongs to a neighbour sharing
    the vertex, the tangency is structural, and it is cut at the line's end
    instead of solving a degenerate quadratic.
    """
    own = segs[piece.owner] if piece.owner >= 0 else None
    us = [0.0, 1.0]
    for o in others:
        other = segs[o.owner] if o.owner >= 0 else None
        if isinstance(o, _Line):
            if isinstance(piece, _Arc) and _is_end(piece.c, other):
                near = o.p0 if np.sum((o.p0 - piece.c) ** 2) < np.sum((o.p1 - piece.c) ** 2) else o.p1
                us += piece._params([near])
            else:
                us += piece.cuts_line(o.p0, o.p1)
        else:
            if isinstance(piece, _Line) and _is_end(o.c, own):
                continue  # tangent at this line's own end (u = 0 or 1)
            if isinstance(piece, _Arc) and o.c[0] == piece.c[0] and o.c[1] == piece.c[1]:
                us += piece._params([o.point(0.0), o.point(1.0)])  # a shared circle
            else:
                us += piece.cuts_circle(o.c, o.rho)
    return sorted(u for u in us if 0.0 <= u <= 1.0)


def _box(piece):
    if isinstance(piece, _Line):
        return (min(piece.p0[0], piece.p1[0]), min(piece.p0[1], piece.p1[1]),
                max(piece.p0[0], piece.p1[0]), max(piece.p0[1], piece.p1[1]))
    c, rho = piece.c, piece.rho
    return (c[0] - rho, c[1] - rho, c[0] + rho, c[1] + rho)


def _boxes_meet(a, b, pad):
    return a[0] <= b[2] + pad and b[0] <= a[2] + pad and a[1] <= b[3] + pad and b[1] <= a[3] + pad


def _region_moments(segments2d, rho, polygon=None):
    """Exact (area, x-moment, y-moment) of a planar region.

    Without ``polygon``: the union of the stadiums of radius ``rho`` about
    ``segments2d`` (k, 2, 2).  With ``polygon`` (m, 2): the polygon's
    even-odd interior minus that union (``rho`` may then be 0).  Pieces and
    stadiums whose bounding boxes are apart are not compared (exactly).
    """
    segs = [(np.asarray(a, float), np.asarray(b, float)) for a, b in segments2d]
    stad = []
    if rho > 0.0:
        for j, (a, b) in enumerate(segs):
            stad += _stadium_pieces(a, b, rho, j)
    edges = []
    scale = 1.0
    if polygon is not None:
        poly = np.asarray(polygon, float)
        for i in range(len(poly)):
            a, b = poly[i], poly[(i + 1) % len(poly)]
            if np.any(a != b):
                edges.append(_Line(a, b, -1))
        scale = max(1.0, float(np.abs(poly).max()))
    if segs:
        scale = max(scale, float(np.abs(np.asarray(segments2d, float)).max()))
    eps = 1e-9 * scale
    pad = 1e-9 * scale
    boxes = {id(q): _box(q) for q in stad + edges}
    sbox = [(min(a[0], b[0]) - rho, min(a[1], b[1]) - rho, max(a[0], b[0]) + rho, max(a[1], b[1]) + rho)
            for a, b in segs]

    def covered(m, piece, skip_own):
        for j, (a, b) in enumerate(segs):
            if skip_own and j == piece.owner:
                continue
            bx = sbox[j]
            if bx[0] - pad <= m[0] <= bx[2] + pad and bx[1] - pad <= m[1] <= bx[3] + pad:
                if _stadium_covers(m, piece, j, a, b, rho):
                    return True
        return False

    total = np.zeros(3)
    for piece in stad:
        bp = boxes[id(piece)]
        others = [o for o in stad if o.owner != piece.owner and _boxes_meet(bp, boxes[id(o)], pad)]
        others += [e for e in edges if _boxes_meet(bp, boxes[id(e)], pad)]
        us = _cut_params(piece, others, segs)
        for u0, u1 in zip(us[:-1], us[1:]):
            if u1 - u0 <= 1e-15:
                continue
            m = piece.point(0.5 * (u0 + u1))
            if covered(m, piece, True):
                continue
            if polygon is None:
                total += piece.green(u0, u1)
            elif _even_odd_inside(m, poly):
                total -= piece.green(u0, u1)  # the hole's boundary, clockwise
    for piece in edges:
        bp = boxes[id(piece)]
        others = [o for o in stad + edges if o is not piece and _boxes_meet(bp, boxes[id(o)], pad)]
        us = _cut_params(piece, others, segs)
        for u0, u1 in zip(us[:-1], us[1:]):
            if u1 - u0 <= 1e-15:
                continue
            m = piece.point(0.5 * (u0 + u1))
            if rho > 0.0 and covered(m, piece, False):
                continue
            nl = piece.left_normal(0.5)
            left = _even_odd_inside(m + eps * nl, poly)
            right = _even_odd_inside(m - eps * nl, poly)
            if left != right:
                total += piece.green(u0, u1) if left else -piece.green(u0, u1)
    return total


def _chain_2d(chain: np.ndarray, frame) -> np.ndarray:
    o, e1, e2 = frame
    rel = np.asarray(chain, float) - o
    return np.column_stack([rel @ e1, rel @ e2])


def _sliced_union_volume(chain: np.ndarray, r: float, frame) -> tuple[float, np.ndarray]:
    """Union of the tubes of a planar chain, sliced parallel to its plane.

    The slice at height z is the union of planar stadiums of radius
    ``rho = sqrt(r^2 - z^2)`` about the (2D) centre line, whose area and
    first moments are exact (:func:`_region_moments`); the volume is
    ``2 int_0^{pi/2} A(r sin psi) r sin psi dpsi`` by adaptive quadrature,
    split where a corner's wedge reaches a segment end (the slice's
    boundary changes topology there).  Any planar chain, short segments and
    sharp bends included.
    """
    from scipy.integrate import quad_vec

    pts = _chain_2d(chain, frame)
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
        return 2.0 * rho * _region_moments(segs, rho)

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
