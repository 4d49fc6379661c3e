import math

import numpy as np
import pytest

from dem.errors import InputError
from dem.geometry import Shape, spherocylinder_volume, u_particle, union_volume_and_centroid
from dem.geometry.volumes import _chain_closed_form, _right_angle_inclusion_exclusion

from geometry_refs import mc_volume_and_centroid


def papers_v_p(lw: float, D: float = 1.0, W: float = 14.0) -> float:
    """The paper's printed v_p, pi (D/2)^2 (2L + w + 4/3 (D/2)^2), with its dimensional typo
    repaired (the last term must be 4/3 (D/2), one sphere's worth of end caps): it ignores the
    corners, so it is not the exact volume."""
    r = D / 2
    return math.pi * r * r * (2 * lw * W + W + 4.0 / 3.0 * r)


def test_rod_volume_is_the_spherocylinder_closed_form():
    assert u_particle(0.0).volume == pytest.approx(spherocylinder_volume(14.0, 1.0), rel=1e-14)
    assert u_particle(0.0, D=2.0, W=30.0).volume == pytest.approx(spherocylinder_volume(30.0, 2.0), rel=1e-14)


@pytest.mark.slow
@pytest.mark.parametrize("lw", [0.02, 0.34, 1.0])
def test_u_volume_and_centroid_against_monte_carlo(lw, rng):
    shape = u_particle(lw)
    v, se, com = mc_volume_and_centroid(shape, 2_000_000, rng)
    assert abs(shape.volume - v) < 4 * se
    # the body frame origin is the centre of mass
    assert np.allclose(com, 0.0, atol=0.03)


def test_closed_form_equals_slice_inclusion_exclusion_where_both_apply():
    # two independent derivations of the same union: the nearest-point
    # partition and inclusion-exclusion with exact corner slices
    chains = [
        np.array([[-7, 5, 0], [-7, 0, 0], [7, 0, 0], [7, 5, 0]], float) + [1.0, 2.0, 3.0],  # u, off-centre
        np.array([[0, 0, 0], [3, 0, 0], [3, 0.9, 0]], float),  # L with a short, asymmetric arm
        np.array([[0, 0, 0], [0, 0, 4], [2, 0, 4], [2, 3, 4]], float),  # non-planar chain
    ]
    for c in chains:
        v1, c1 = _chain_closed_form(c, 0.5)
        v2, c2 = _right_angle_inclusion_exclusion(c, 0.5)
        assert v1 == pytest.approx(v2, rel=1e-12)
        assert np.allclose(c1, c2, atol=1e-10)


def test_right_angle_corner_matches_inclusion_exclusion():
    # two perpendicular sphero-cylinders sharing an end: their intersection is
    # the ball's 3/4 plus a Steinmetz-solid quadrant, pi r^3 + 4 r^3 / 3
    r, L1, L2 = 0.5, 3.0, 2.0
    segs = np.array([[[-L1, 0, 0], [0, 0, 0]], [[0, 0, 0], [0, L2, 0]]], float)
    expected = spherocylinder_volume(L1, 2 * r) + spherocylinder_volume(L2, 2 * r) - (math.pi * r**3 + 4 * r**3 / 3)
    assert union_volume_and_centroid(segs, 2 * r)[0] == pytest.approx(expected, rel=1e-13)


def test_short_arms_use_inclusion_exclusion_and_agree_with_monte_carlo(rng):
    shape = u_particle(0.02)  # l = 0.28 D < D/2: corners are not local
    v, se, com = mc_volume_and_centroid(shape, 2_000_000, rng)
    assert abs(shape.volume - v) < 4 * se
    assert np.allclose(com, 0.0, atol=0.03)
    assert spherocylinder_volume(14.0, 1.0) < shape.volume < papers_v_p(0.02)


def test_the_papers_v_p_differs_from_the_exact_volume_by_the_corner_terms_only():
    lw = 0.34
    corner = 2 * (0.5**3) * (2 / 3 * math.pi / 2 - 4 / 3)
    assert u_particle(lw).volume == pytest.approx(papers_v_p(lw) + corner, rel=1e-13)


def test_segment_order_and_internal_plane():
    shape = u_particle(0.5)
    s = shape.segments
    assert np.allclose(s[1, 0], s[0, 0]) and np.allclose(s[2, 0], s[0, 1])
    assert np.allclose(np.linalg.norm(s[0, 1] - s[0, 0]), 14.0)
    assert np.allclose(np.linalg.norm(s[1, 1] - s[1, 0]), 7.0)
    assert shape.internal_area == pytest.approx(14.0 * 7.0)
    corners = shape.internal_corners()
    assert np.allclose(corners[0], s[0, 0]) and np.allclose(corners[2], s[2, 1])
    inside = shape.in_internal_region(np.array([s[0, 0] + [7.0, 3.5, 0.0], s[0, 0] + [7.0, 8.0, 0.0]]), thickness=0.1)
    assert inside.tolist() == [True, False]
    assert u_particle(0.0).plane is None


@pytest.mark.parametrize("kwargs, name", [
    ({"lw": -0.1}, "lw"), ({"lw": float("nan")}, "lw"), ({"lw": 1.5}, "lw"), ({"lw": "x"}, "lw"),
    ({"lw": 0.3, "D": 0}, "D"), ({"lw": 0.3, "D": -1}, "D"), ({"lw": 0.3, "W": 2.0}, "W"),
])
def test_bad_shape_parameters_name_the_parameter(kwargs, name):
    with pytest.raises(InputError, match=rf"^{name} "):
        u_particle(**kwargs)


def test_custom_shape_volume_general_chain(rng):
    # a Z-shaped (S-like) planar chain: the general code path, no u-specific logic
    segs = np.array([[[0, 0, 0], [4, 0, 0]], [[4, 0, 0], [4, 3, 0]], [[4, 3, 0], [8, 3, 0]]], float)
    v, c = union_volume_and_centroid(segs, 1.0)
    shape = Shape(segs - c, 1.0, None)
    mc, se, com = mc_volume_and_centroid(shape, 1_000_000, rng)
    assert abs(v - mc) < 4 * se
    assert np.allclose(com, 0.0, atol=0.03)
