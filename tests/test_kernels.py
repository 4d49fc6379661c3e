import numpy as np
import pytest

from dem.mc import reference as ref
from dem.mc.kernels import (
    quat_to_matrix,
    seed_state,
    segment_crosses_rectangle,
    segment_distance,
    uniform_array,
)


def brute_force_distance(p, q, u, v, n=1501):
    """Minimum over dense point samples of both segments."""
    t = np.linspace(0, 1, n)[:, None]
    a = p + t * (q - p)
    b = u + t * (v - u)
    d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
    return np.sqrt(d2.min())


def test_segment_distance_against_point_sampling(rng):
    for _ in range(40):
        p, q, u, v = rng.normal(scale=3.0, size=(4, 3))
        exact = segment_distance(p, q, u, v)
        brute = brute_force_distance(p, q, u, v)
        # sampling can only overestimate, by at most half the sample spacing
        spacing = max(np.linalg.norm(q - p), np.linalg.norm(v - u)) / 1500
        assert exact <= brute + 1e-12
        assert brute - exact <= spacing
        assert exact == pytest.approx(ref.segment_distance(p, q, u, v), abs=1e-12)


def test_segment_distance_degenerate_cases():
    o = np.zeros(3)
    x = np.array([1.0, 0, 0])
    # parallel, overlapping in projection
    assert segment_distance(o, 2 * x, np.array([0.5, 1, 0]), np.array([3.0, 1, 0])) == pytest.approx(1.0)
    # parallel, disjoint in projection
    assert segment_distance(o, x, np.array([3.0, 1, 0]), np.array([4.0, 1, 0])) == pytest.approx(np.sqrt(5.0))
    # a point and a segment
    assert segment_distance(np.array([0.5, 2, 0]), np.array([0.5, 2, 0]), o, x) == pytest.approx(2.0)
    # two points
    assert segment_distance(o, o, x, x) == pytest.approx(1.0)
    # crossing segments
    assert segment_distance(-x, x, np.array([0, -1.0, 0]), np.array([0, 1.0, 0])) == pytest.approx(0.0)


def test_crossing_against_direct_construction(rng):
    o, e1, e2 = np.zeros(3), np.array([14.0, 0, 0]), np.array([0, 5.0, 0])
    # constructed cases: through the middle, beside it, stopping short, in-plane
    assert segment_crosses_rectangle(np.array([7.0, 2, -1]), np.array([7.0, 2, 1]), o, e1, e2)
    assert not segment_crosses_rectangle(np.array([7.0, 6, -1]), np.array([7.0, 6, 1]), o, e1, e2)
    assert not segment_crosses_rectangle(np.array([7.0, 2, 0.5]), np.array([7.0, 2, 1]), o, e1, e2)
    assert not segment_crosses_rectangle(np.array([1.0, 1, 0]), np.array([3.0, 1, 0]), o, e1, e2)
    # random cases against solving the 3x3 system
    for _ in range(3000):
        a, b = rng.uniform(-4, 18, size=(2, 3))
        a[2], b[2] = rng.uniform(-3, 3, 2)
        O = rng.normal(size=3)
        q = rng.normal(size=4)
        R = quat_to_matrix(q / np.linalg.norm(q))
        got = segment_crosses_rectangle(R @ a + O, R @ b + O, O + R @ o, R @ e1, R @ e2)
        assert got == ref.segment_crosses_rectangle(R @ a + O, R @ b + O, O + R @ o, R @ e1, R @ e2)


def test_rotation_matrices_are_orthonormal_and_match_reference(rng):
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    mats = ref.quaternion_matrices(q)
    for qi, M in zip(q, mats):
        R = quat_to_matrix(qi)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose(R, M, atol=1e-12)


def test_generator_is_reproducible_and_uniform():
    a = uniform_array(seed_state(5), 200_000)
    b = uniform_array(seed_state(5), 200_000)
    c = uniform_array(seed_state(5, 1), 200_000)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.min() >= 0 and a.max() < 1
    assert abs(a.mean() - 0.5) < 5 * np.sqrt(1 / 12 / len(a))
    counts = np.histogram(a, bins=20, range=(0, 1))[0]
    expected = len(a) / 20
    chi2 = ((counts - expected) ** 2 / expected).sum()
    assert chi2 < 45  # 19 dof: p ~ 1e-3


def test_overlap_kernel_matches_numpy_reference(rng):
    from dem.geometry import u_particle
    from dem.mc.excluded import _overlap_flags

    for lw in (0.0, 0.34, 1.2):
        s = u_particle(lw)
        seg = s.segments - s.bounding_centre
        pts, q = ref.random_configurations(20_000, s.contact_range, rng)
        got = _overlap_flags(seg, seg, 1.0, pts, q)
        want = ref.overlap_flags(seg, seg, 1.0, pts, q)
        assert got.sum() > 100
        assert np.array_equal(got, want)
