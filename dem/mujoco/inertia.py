"""Exact mass properties of a planar sphere-swept polyline (the toolkit's particles).

The union of the sphero-cylinders about a planar chain splits, where every corner's inner
wedge fits in its two segments, into closed-form pieces: one solid cylinder per segment, a
hemisphere at each end of the chain, and at each corner the outer spherical wedge (the lune)
minus the two inner wedges by which the neighbouring cylinders overlap (the decomposition of
:func:`dem.geometry.union_volume_and_centroid`'s closed form, carried to second moments).  Each
piece's volume, first and second moments are polynomial integrals over a disc, a half disc or
a ball sector, done here in closed form.

Lengths in the shape's unit; the inertia tensor is ``density * (tr(S) 1 - S)`` with
``S = int x x^T dV`` about the centre of mass, in the shape's body frame.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry import Shape

#: Closed-form half-disc integrals over {u > 0, u^2 + z^2 < r^2} are written inline:
#: int u = 2 r^3 / 3, int u^2 = pi r^4 / 8, int u^3 = 4 r^5 / 15, int u z^2 = 2 r^5 / 15.


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of one rigid particle (body frame, origin at its centre of mass).

    ``volume`` in length^3; ``mass`` in kg when ``density`` is in kg per length^3; ``centroid``
    (3,) the centre of mass found by the decomposition (0 for the toolkit's shapes, whose origin
    is their exact centroid); ``inertia`` (3, 3) about the centre of mass, mass x length^2;
    ``principal`` the eigenvalues of ``inertia``, ascending.
    """

    volume: float
    density: float
    centroid: np.ndarray
    inertia: np.ndarray

    @property
    def mass(self) -> float:
        return self.density * self.volume

    @property
    def principal(self) -> np.ndarray:
        return np.linalg.eigvalsh(self.inertia)


class _Moments:
    """Running sums of volume, first moments (3,) and second moments (3, 3) about the origin."""

    def __init__(self):
        self.v = 0.0
        self.m1 = np.zeros(3)
        self.m2 = np.zeros((3, 3))

    def add(self, sign: float, origin, axes, v: float, m1_local, m2_local) -> None:
        """A piece given by its moments in a local frame: ``axes`` rows are the local unit
        vectors, ``origin`` the local origin (body frame)."""
        R = np.asarray(axes, float).T  # local -> body
        o = np.asarray(origin, float)
        m1 = R @ np.asarray(m1_local, float)
        m2 = R @ np.asarray(m2_local, float) @ R.T
        self.v += sign * v
        self.m1 += sign * (v * o + m1)
        self.m2 += sign * (m2 + np.outer(o, m1) + np.outer(m1, o) + v * np.outer(o, o))


def _chain(shape: Shape) -> np.ndarray:
    """The centre line's vertices in chain order (the u's segments are stored backbone first)."""
    segs = shape.segments
    if len(segs) == 1:
        return segs[0].copy()
    pts = [segs[0][0], segs[0][1]]
    left = list(range(1, len(segs)))
    tol = 1e-9 * max(1.0, float(np.abs(segs).max()))
    while left:
        for k in left:
            a, b = segs[k]
            for near, far in ((a, b), (b, a)):
                if np.linalg.norm(near - pts[-1]) <= tol:
                    pts.append(far)
                    break
                if np.linalg.norm(near - pts[0]) <= tol:
                    pts.insert(0, far)
                    break
            else:
                continue
            left.remove(k)
            break
        else:
            raise InputError(f"shape {shape.name!r}: the segments do not form one open chain")
    return np.array(pts)


def mass_properties(shape: Shape, density: float) -> MassProperties:
    """Exact volume, centre of mass and inertia tensor of ``shape`` at ``density``.

    Needs a planar chain (every family of :mod:`dem.geometry` is one, in the body frame's
    z = 0 plane) whose corners' inner wedges fit in their segments (each segment at least
    ``r tan(theta/2)`` long at each bent end, theta the turning angle): a one-line InputError
    otherwise (for the u: l >= D/2).
    """
    chain = _chain(shape)
    if np.abs(chain[:, 2]).max() > 1e-12 * max(1.0, float(np.abs(chain).max())):
        raise InputError(f"shape {shape.name!r}: exact inertia needs a planar centre line in the z = 0 plane")
    r = shape.D / 2
    d = np.diff(chain, axis=0)
    L = np.linalg.norm(d, axis=1)
    t = d / L[:, None]
    ez = np.array([0.0, 0.0, 1.0])
    turn = np.zeros(len(chain))  # turning angle at each vertex
    for k in range(1, len(chain) - 1):
        turn[k] = math.acos(float(np.clip(t[k - 1] @ t[k], -1.0, 1.0)))
    reach = r * np.tan(turn / 2)
    for i in range(len(L)):
        if L[i] < reach[i] + reach[i + 1] - 1e-12 * L[i]:
            raise InputError(f"shape {shape.name!r}: exact inertia needs piece {i} of the centre line (from one end) to be at least "
                             f"{(reach[i] + reach[i + 1]) / shape.D:.3g} D long (its corners' inner wedges), "
                             f"got {L[i] / shape.D:.3g} D (for the u: l >= D/2)")
    acc = _Moments()
    disc, r4 = math.pi * r * r, math.pi * r**4
    for i in range(len(L)):  # solid cylinders, local frame (t, e1, ez) at the segment's start
        e1 = np.cross(ez, t[i])
        acc.add(1.0, chain[i], (t[i], e1, ez), disc * L[i], (disc * L[i] ** 2 / 2, 0, 0),
                np.diag([disc * L[i] ** 3 / 3, r4 * L[i] / 4, r4 * L[i] / 4]))
    hemi, hemi2 = 2 * math.pi * r**3 / 3, 2 * math.pi * r**5 / 15
    for vertex, out in ((chain[0], -t[0]), (chain[-1], t[-1])):  # end caps, local axis outwards
        acc.add(1.0, vertex, (out, np.cross(ez, out), ez), hemi, (math.pi * r**4 / 4, 0, 0), np.diag([hemi2] * 3))
    for k in range(1, len(chain) - 1):
        theta = turn[k]
        if theta < 1e-12:
            continue
        t1, t2, B = t[k - 1], t[k], chain[k]
        c = math.cos(theta)
        n1 = t2 - c * t1
        n1 /= np.linalg.norm(n1)
        n2 = -(t1 - c * t2)
        n2 /= np.linalg.norm(n2)
        T = math.tan(theta / 2)
        # inner wedges {u > 0, u^2 + z^2 < r^2, 0 <= s <= u T}: s into the segment, u inwards
        v_w = 2 * r**3 / 3 * T
        m1_w = (T * T / 2 * math.pi * r**4 / 8, T * math.pi * r**4 / 8, 0.0)
        u3, uz2 = 4 * r**5 / 15, 2 * r**5 / 15
        m2_w = np.array([[T**3 / 3 * u3, T * T / 2 * u3, 0.0],
                         [T * T / 2 * u3, T * u3, 0.0],
                         [0.0, 0.0, T * uz2]])
        acc.add(-1.0, B, (-t1, n1, ez), v_w, m1_w, m2_w)
        acc.add(-1.0, B, (t2, n2, ez), v_w, m1_w, m2_w)
        # outer lune: the ball sector of azimuth |alpha| <= theta/2 about the outward bisector
        out = -(n1 + n2)
        out /= np.linalg.norm(out)
        rho3 = 4 * r**5 / 15  # int rho^3 drho dz over the half disc
        m2_l = np.diag([rho3 * (theta + math.sin(theta)) / 2, rho3 * (theta - math.sin(theta)) / 2,
                        theta * 2 * r**5 / 15])
        acc.add(1.0, B, (out, np.cross(ez, out), ez), 2 * theta * r**3 / 3,
                (math.pi * r**4 * math.sin(theta / 2) / 4, 0, 0), m2_l)
    com = acc.m1 / acc.v
    S = acc.m2 - acc.v * np.outer(com, com)
    inertia = density * (np.trace(S) * np.eye(3) - S)
    return MassProperties(volume=float(acc.v), density=float(density), centroid=com, inertia=0.5 * (inertia + inertia.T))
