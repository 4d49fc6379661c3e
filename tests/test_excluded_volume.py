import math

import numpy as np
import pytest

from dem.compute import NotComputedError
from dem.errors import InputError
from dem.excluded_volume import ExcludedVolume, onsager_spherocylinder
from dem.geometry import Shape, u_particle
from dem.mc import reference as ref


def test_rod_matches_onsager_within_three_standard_errors():
    ev = ExcludedVolume(u_particle(0.0)).compute(samples=4_000_000, seed=11)
    assert abs(ev.v_e - onsager_spherocylinder(14.0, 1.0)) < 3 * ev.v_e_stderr
    assert ev.v_e_stderr / ev.v_e < 0.005


@pytest.mark.parametrize("L", [0.0, 3.0])
def test_other_aspect_ratios_match_onsager(L):
    shape = Shape(np.array([[[-L / 2, 0, 0], [L / 2, 0, 0]]]), 1.0, None)
    # a sampling sphere larger than needed must give the same v_e
    ev = ExcludedVolume(shape).compute(samples=2_000_000, seed=3, radius=1.5 * shape.contact_range)
    assert abs(ev.v_e - onsager_spherocylinder(L, 1.0)) < 3 * ev.v_e_stderr


def test_spheres_have_eight_particle_volumes():
    sphere = Shape(np.zeros((1, 2, 3)), 2.0, None)
    ev = ExcludedVolume(sphere).compute(samples=1_000_000, seed=5, radius=2.0 * sphere.contact_range)
    v_p = math.pi / 6 * 2.0**3
    assert abs(ev.v_e - 8 * v_p) < 3 * ev.v_e_stderr


@pytest.mark.parametrize("lw", [0.0, 0.34, 1.2])
def test_u_particle_agrees_with_the_numpy_estimate(lw, rng):
    """The Numba kernel's v_e against the plain-NumPy reference (no shared code)."""
    s = u_particle(lw)
    ev = ExcludedVolume(s).compute(samples=1_000_000, seed=9)
    v, se = ref.excluded_volume(s.segments - s.bounding_centre, 1.0, s.contact_range, 300_000, rng)
    assert abs(ev.v_e - v) < 3 * math.hypot(se, ev.v_e_stderr)


def test_same_seed_same_estimate_and_results_guarded():
    s = u_particle(0.5)
    a = ExcludedVolume(s).compute(samples=50_000, seed=2)
    b = ExcludedVolume(s).compute(samples=50_000, seed=2)
    assert a.hits == b.hits
    assert ExcludedVolume(s).compute(samples=50_000, seed=3).hits != a.hits
    with pytest.raises(NotComputedError):
        ExcludedVolume(s).v_e
    with pytest.raises(InputError, match="^samples"):
        ExcludedVolume(s).compute(samples=0)
