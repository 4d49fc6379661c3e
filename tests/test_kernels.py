import numpy as np
import pytest

from dem.mc import reference as ref
from dem.mc.kernels import (
    quat_to_matrix,
    seed_state,
    segment_crosses_rectangle,
    segment_distance,
)
from dem.mc.kernels import _uniform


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


def xoshiro256starstar_uniforms(state, n):
    """Plain-Python xoshiro256** (Blackman & Vigna): n doubles in [0, 1) from the top 53 bits."""
    mask = (1 << 64) - 1
    s0, s1, s2, s3 = (int(x) for x in state)

    def rotl(x, k):
        return ((x << k) | (x >> (64 - k))) & mask

    out = []
    for _ in range(n):
        result = rotl((s1 * 5) & mask, 7) * 9 & mask
        t = (s1 << 17) & mask
        s2 ^= s0
        s3 ^= s1
        s1 ^= s2
        s0 ^= s3
        s2 ^= t
        s3 = rotl(s3, 45)
        out.append((result >> 11) * 2.0**-53)
    return np.array(out)


def test_generator_is_xoshiro256starstar_reproducible_and_uniform():
    """The kernels' generator (``_uniform``, called here from Python) against an independent
    implementation, draw by draw; the same seed gives the same stream, another key another."""
    n = 20_000
    state = seed_state(5)
    want = xoshiro256starstar_uniforms(state, n)
    a = np.array([_uniform(state) for _ in range(n)])
    assert np.array_equal(a, want)
    state = seed_state(5)
    assert np.array_equal([_uniform(state) for _ in range(n)], a)
    other = seed_state(5, 1)
    assert not np.array_equal([_uniform(other) for _ in range(n)], a)
    assert a.min() >= 0 and a.max() < 1
    assert abs(a.mean() - 0.5) < 5 * np.sqrt(1 / 12 / len(a))
    counts = np.histogram(a, bins=20, range=(0, 1))[0]
    expected = len(a) / 20
    chi2 = ((counts - expected) ** 2 / expected).sum()
    assert chi2 < 45  # 19 dof: p ~ 1e-3
