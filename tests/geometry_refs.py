"""Brute-force geometry the tests compare the code with (plain NumPy, no kernels of the package
apart from the plain reference segment distance)."""
import math

import numpy as np

from dem.mc.reference import segment_distance


def mc_volume_and_centroid(shape, n, rng):
    """Independent Monte Carlo integration of the union (points in a box): volume, its standard
    error and the centroid, in units of the shape's."""
    pts = shape.segments.reshape(-1, 3)
    lo, hi = pts.min(0) - shape.D / 2, pts.max(0) + shape.D / 2
    x = lo + (hi - lo) * rng.random((n, 3))
    dmin = np.full(n, np.inf)
    for a, b in shape.segments:
        dmin = np.minimum(dmin, segment_distance(np.broadcast_to(a, x.shape), np.broadcast_to(b, x.shape), x, x))
    inside = dmin < shape.D / 2
    box = np.prod(hi - lo)
    p = inside.mean()
    return box * p, box * math.sqrt(p * (1 - p) / n), x[inside].mean(axis=0)


def point_segment_distance(p, a, b) -> float:
    """Distance from the point p to the segment ab."""
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
    return float(np.linalg.norm(p - (a + t * (b - a))))
