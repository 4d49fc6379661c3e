"""Excluded volume v_e of two randomly oriented particles, by Monte Carlo.

As in the paper: the probability ``p`` that two particles, one at the centre
of a fixed sphere of volume ``V`` and one placed uniformly in it, both with
random orientation, overlap (minimum centre-line distance < D); then
``v_e = p V`` with standard error ``V sqrt(p (1 - p) / n)``.  The sphere has
radius ``2 R_b + D`` about the reference points (``R_b``: bounding radius of
the centre line), so it contains every overlapping configuration.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .compute import Compute, result
from .errors import InputError
from .geometry import Shape
from .mc.excluded import _overlap_hits
from .mc.kernels import seed_state


def onsager_spherocylinder(L: float, D: float) -> float:
    """Isotropic excluded volume of two sphero-cylinders (Onsager 1949)."""
    return 4.0 / 3.0 * math.pi * D**3 + 2.0 * math.pi * D**2 * L + 0.5 * math.pi * D * L**2


class ExcludedVolume(Compute):
    """Monte Carlo excluded volume of a shape with itself.

    >>> ev = ExcludedVolume(u_particle(0.34)).compute(samples=10**6, seed=1)
    >>> ev.v_e, ev.v_e_stderr
    """

    def __init__(self, shape: Shape):
        self.shape = shape

    def compute(self, samples: int = 2_000_000, seed: int = 0, key: tuple[int, ...] = (),
                radius: float | None = None) -> "ExcludedVolume":
        """Draw ``samples`` random pairs with the stream (seed, key).

        ``radius`` of the sampling sphere defaults to the contact range
        ``2 R_b + D``, the smallest that holds every overlap (a larger one
        gives the same v_e with a larger error).
        """
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
            raise InputError(f"samples must be an integer >= 1, got {samples!r}")
        shape = self.shape
        seg = shape.segments - shape.bounding_centre
        if radius is None:
            radius = shape.contact_range
        elif not (np.isfinite(radius) and radius >= shape.contact_range):
            raise InputError(f"radius must be >= the contact range {shape.contact_range:.4g}, got {radius!r}")
        state = seed_state(seed, *key)
        t0 = time.perf_counter()
        hits = int(_overlap_hits(seg, seg, shape.D, radius, int(samples), state))
        seconds = time.perf_counter() - t0
        V = 4.0 / 3.0 * math.pi * radius**3
        p = hits / samples
        self._results = {
            "v_e": p * V,
            "v_e_stderr": V * math.sqrt(p * (1.0 - p) / samples),
            "hits": hits,
            "samples": int(samples),
            "seconds": seconds,
        }
        return self

    v_e = result("v_e", "Excluded volume (units of D^3).")
    v_e_stderr = result("v_e_stderr", "Standard error of v_e (binomial).")
    hits = result("hits", "Number of overlapping samples.")
    samples = result("samples", "Number of pairs tested.")
    seconds = result("seconds", "Wall time of the kernel (compilation excluded once cached).")


def warm_up() -> float:
    """Compile (or load from cache) the kernel; returns the seconds it took."""
    t0 = time.perf_counter()
    seg = np.array([[[0.0, 0, 0], [1.0, 0, 0]]])
    _overlap_hits(seg, seg, 1.0, 3.0, 1, seed_state(0))
    return time.perf_counter() - t0
