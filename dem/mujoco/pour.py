"""Loose random stacks of staples in a tube, to be dropped (random sequential addition).

Each staple gets a uniformly random orientation and a random centre in a cylinder above the
plate; a candidate whose centre line comes within ``D (1 + gap)`` of an accepted staple's (or
whose capsules would cross the tube's wall or the plate) is redrawn.  SI units.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..geometry import Shape
from ..mc.reference import segment_distance
from .model import Poses


def _rotation(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def loose_stack(shape: Shape, n: int, tube_radius: float, seed: int, phi: float = 0.05, gap: float = 0.1,
                z0: float = 0.0, max_tries: int = 200_000) -> Poses:
    """``n`` non-overlapping staples in a cylinder of radius ``tube_radius`` (m) above ``z0``, tall
    enough for a packing fraction ``phi``; the same ``seed``, the same poses."""
    if not (isinstance(n, int) and n >= 1):
        raise InputError(f"n must be an integer >= 1, got {n!r}")
    rng = np.random.default_rng(seed)
    D = shape.D
    reach = float(np.max(np.linalg.norm(shape.segments.reshape(-1, 3), axis=1))) + D / 2
    if tube_radius <= reach:
        raise InputError(f"tube radius must exceed the staple's reach {reach:.4g} m, got {tube_radius:g}")
    height = n * shape.volume / (phi * math.pi * tube_radius**2) + 2 * reach
    placed: list[np.ndarray] = []  # world segments (k, 2, 3) of each accepted staple
    pos, quat = [], []
    tries = 0
    while len(pos) < n:
        tries += 1
        if tries > max_tries:
            raise InputError(f"loose_stack: could not place {n} staples at phi = {phi:g} in {max_tries} tries")
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        rad, ang = (tube_radius - reach) * math.sqrt(rng.random()), 2 * math.pi * rng.random()
        c = np.array([rad * math.cos(ang), rad * math.sin(ang), z0 + reach + (height - 2 * reach) * rng.random()])
        segs = shape.segments @ _rotation(q).T + c
        if segs[..., 2].min() - D / 2 < z0 + gap * D:
            continue
        if placed:
            others = np.array(placed)  # (m, k, 2, 3)
            near = np.linalg.norm(others.mean(axis=(1, 2)) - c, axis=1) < 2 * reach + D
            if near.any():
                o = others[near]
                a = np.broadcast_to(segs[None, :, None, 0], (len(o), len(segs), o.shape[1], 3))
                b = np.broadcast_to(segs[None, :, None, 1], a.shape)
                u = np.broadcast_to(o[:, None, :, 0], a.shape)
                v = np.broadcast_to(o[:, None, :, 1], a.shape)
                if segment_distance(a, b, u, v).min() < D * (1 + gap):
                    continue
        placed.append(segs)
        pos.append(c)
        quat.append(q)
    return Poses(np.array(pos), np.array(quat))
