"""The particle families: centre-line polylines swept by a sphere of diameter D.

A :class:`Shape` is a list of straight centre-line segments in its body frame
(origin at the centre of mass) plus, optionally, the internal plane used for
entanglement (a planar rectangle given by an origin and two edge vectors, or,
for shapes other than the u, a polygon in that plane).  The Monte Carlo
kernels only ever see these arrays.

Families: :func:`u_particle` (the paper's), :func:`z_particle`,
:func:`bent_particle`, :func:`c_particle` and :func:`polyline_particle` (any
planar polyline), all through :func:`make_shape`; their volumes come from
:mod:`dem.geometry.volumes`, their internal regions' areas from
:mod:`dem.geometry.planar_region`.

Lengths are in the same (arbitrary) unit as ``D``; volumes in that unit cubed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import checks
from ..errors import InputError
from .planar_region import even_odd_inside, region_moments
from .volumes import chain_order, chain_tolerance, plane_coordinates, plane_frame, union_volume_and_centroid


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
            cache[margin] = float(region_moments(segs, margin, polygon=poly)[0])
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
            return np.array([even_odd_inside((x, y), self.region) for x, y in zip(a, b)], bool) & (h <= thickness / 2)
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
        frame = plane_frame(v)
        if frame is None:
            o, e1, e2 = _best_plane(v)
            off = np.abs((v - o) @ np.cross(e1, e2))
            k = int(np.argmax(off))
            raise InputError(f"vertices: the polyline is not planar (vertex {k} is {off[k] / D:.3g} D off "
                             "its best plane)")
        v = plane_coordinates(v, frame)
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
    each other: the turning angle is 180 degrees, or the far end of one lies
    within D of the other and at least D back along it from the joint (so it
    runs back inside the other's tube, beyond the overlap every bend has at
    its joint).  A bend whose interior angle is 45 degrees or more never
    folds back (the far end's distance is then at least its reach back
    along the neighbour).  Segments are numbered along the chain (segment k
    joins vertices k and k + 1); ``label`` names a family member instead
    (its own segment order differs).
    """
    from ..mc.kernels import segment_distance

    d = np.diff(chain, axis=0)
    L = np.linalg.norm(d, axis=1)
    for k in np.flatnonzero(L <= 0):
        raise InputError(f"{what}: segment {k} has zero length")
    t = d / L[:, None]
    who = label or "the polyline"
    for k in range(len(L) - 1):
        pair = "two adjacent segments" if label else f"segments {k} and {k + 1}"
        if t[k] @ t[k + 1] <= -1.0 + 1e-12:
            raise InputError(f"{what}: {who} overlaps itself ({pair} fold back onto each other)")
        joint = chain[k + 1]
        for end, seg, far, other in ((chain[k], k, chain[k + 2], k + 1), (chain[k + 2], k + 1, chain[k], k)):
            back = float((end - joint) @ (far - joint)) / L[other]  # how far `end` reaches back along `other`
            dist = _point_segment_distance(end, joint, far)
            if dist < D <= back:
                where = (f"the far end of one lies {dist / D:.3g} D from the other" if label else
                         f"the far end of segment {seg} lies {dist / D:.3g} D from segment {other}")
                raise InputError(f"{what}: {who} overlaps itself ({pair} fold back onto each other: {where}, "
                                 "less than D)")
    p = np.column_stack([chain, np.zeros(len(chain))])
    for i in range(len(L)):
        for j in range(i + 2, len(L)):
            dist = segment_distance(p[i], p[i + 1], p[j], p[j + 1])
            if dist < D:
                dist = 0.0 if dist < 1e-9 * D else dist  # crossing centre lines
                pair = "two non-adjacent segments" if label else f"segments {i} and {j}"
                raise InputError(f"{what}: {who} overlaps itself ({pair} come {dist / D:.3g} D apart, "
                                 "less than D)")


def _point_segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from point x to the segment ab (any dimension)."""
    ab = b - a
    u = min(1.0, max(0.0, float((x - a) @ ab / (ab @ ab))))
    return float(np.linalg.norm(x - (a + u * ab)))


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
        chain = chain_order(segs, chain_tolerance(segs, D))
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
    if len(chain) < 3 or region_moments(np.zeros((0, 2, 2)), 0.0, polygon=region)[0] <= 1e-12 * total**2:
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
