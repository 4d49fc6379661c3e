"""Exact areas and first moments of planar regions bounded by segments and circular arcs.

Two kinds of region: the union of *stadiums* (the rho-neighbourhood of a planar
segment), which is a slice of a tube of rods (:mod:`dem.geometry.volumes`), and
an even-odd polygon minus such a union, which is a particle's internal region
(the centre line closed by the chord between its ends) less the points within
a margin of the centre line (:meth:`dem.geometry.Shape.entangling_area`).

Each boundary piece is cut where it meets any other boundary, each sub-piece is
kept or dropped by testing its midpoint, and the kept pieces are integrated
exactly by Green's theorem.  Lengths in any unit; areas in that unit squared.
"""
from __future__ import annotations

import math

import numpy as np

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


def even_odd_inside(pt, poly) -> bool:
    """Whether the point ``pt`` (x, y) lies inside polygon ``poly`` (m, 2) by the even-odd rule."""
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


def region_moments(segments2d, rho, polygon=None):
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
            elif even_odd_inside(m, poly):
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
            left = even_odd_inside(m + eps * nl, poly)
            right = even_odd_inside(m - eps * nl, poly)
            if left != right:
                total += piece.green(u0, u1) if left else -piece.green(u0, u1)
    return total


