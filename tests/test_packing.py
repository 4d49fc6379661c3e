import numpy as np
import pandas as pd
import pytest

from dem.compute import NotComputedError
from dem.errors import InputError
from dem.geometry import u_particle
from dem.mc import reference as ref
from dem.packing import Packing
from dem.study import pack_study, write_pack


def brute_force_min_distance(seg, D, lx, ly):
    """O(N^2) minimum centre-line distance between distinct particles (NumPy),
    over the 9 lateral periodic images."""
    n, ns = seg.shape[:2]
    best = np.inf
    shifts = [(sx * lx, sy * ly, 0.0) for sx in (-1, 0, 1) for sy in (-1, 0, 1)] if lx else [(0.0, 0.0, 0.0)]
    flat_a = seg.reshape(n * ns, 2, 3)
    owner = np.repeat(np.arange(n), ns)
    for i in range(n):
        for s in range(ns):
            a = seg[i, s]
            for sh in shifts:
                other = owner != i
                b = flat_a[other] + np.array(sh)
                d = ref.segment_distance(np.broadcast_to(a[0], b[:, 0].shape), np.broadcast_to(a[1], b[:, 0].shape),
                                         b[:, 0], b[:, 1])
                best = min(best, d.min())
    return best


def brute_force_entanglements(shape, particles, seg, lx, ly):
    """Directed entanglement pairs from the written files: for every particle i
    and every segment of every other particle (all 9 lateral images), solve
    a + t (b - a) = o + u e1 + v e2 as a batch of 3x3 systems."""
    from dem.mc.reference import quaternion_matrices

    n, ns = seg.shape[:2]
    pos = particles[["x", "y", "z"]].to_numpy()
    R = quaternion_matrices(particles[["qw", "qx", "qy", "qz"]].to_numpy())
    shifts = np.array([[sx * lx, sy * ly, 0.0] for sx in (-1, 0, 1) for sy in (-1, 0, 1)])
    a = (seg[:, :, 0][None] + shifts[:, None, None]).reshape(-1, 3)
    b = (seg[:, :, 1][None] + shifts[:, None, None]).reshape(-1, 3)
    owner = np.tile(np.repeat(np.arange(n), ns), len(shifts))
    pairs = set()
    for i in range(n):
        o = pos[i] + R[i] @ shape.plane[0]
        e1, e2 = R[i] @ shape.plane[1], R[i] @ shape.plane[2]
        M = np.stack([b - a, np.broadcast_to(-e1, a.shape), np.broadcast_to(-e2, a.shape)], axis=-1)
        ok = np.abs(np.linalg.det(M)) > 1e-12
        sol = np.linalg.solve(M[ok], (o - a[ok])[..., None])[..., 0]
        t, u, v = sol.T
        hit = (t > 0) & (t < 1) & (u >= 0) & (u <= 1) & (v >= 0) & (v <= 1)
        for j in np.unique(owner[ok][hit]):
            if j != i:
                pairs.add((i, int(j)))
    return pairs


def test_packing_from_files_has_no_overlap_and_reproduces_phi_and_N(small_packing, tmp_path):
    shape, res = small_packing
    write_pack(tmp_path, res)
    s = res["summary"]
    particles = pd.read_csv(tmp_path / "particles.csv")
    segs = pd.read_csv(tmp_path / "segments.csv")
    n = len(particles)
    assert n == s["n_particles"] > 50
    seg = segs[["x0", "y0", "z0", "x1", "y1", "z1"]].to_numpy().reshape(n, 3, 2, 3)
    # no two particles closer than D, checked independently over all pairs
    assert brute_force_min_distance(seg, 1.0, s["lx"], s["ly"]) >= 1.0 - 1e-9
    # nothing below the floor
    assert seg[..., 2].min() >= 0.5 - 1e-12
    # segments are the rigid body placed at (x, y, z, q)
    from dem.mc.kernels import quat_to_matrix
    for i in (0, n // 2, n - 1):
        R = quat_to_matrix(particles.loc[i, ["qw", "qx", "qy", "qz"]].to_numpy(float))
        want = shape.world_segments(particles.loc[i, ["x", "y", "z"]].to_numpy(float), R)
        assert np.allclose(seg[i], want, atol=1e-9)
    # phi_f recomputed from the files: n v_p / (lx ly 2 <z>)
    h = 2 * particles.z.mean()
    assert s["phi_f"] == pytest.approx(n * shape.volume / (s["lx"] * s["ly"] * h), rel=1e-12)
    # entanglements recomputed from the files by an independent method
    got = set(map(tuple, pd.read_csv(tmp_path / "entanglements.csv")[["i", "j"]].to_numpy()))
    assert got == brute_force_entanglements(shape, particles, seg, s["lx"], s["ly"])
    N = np.bincount([i for i, _ in got], minlength=n)
    assert s["N_mean"] == pytest.approx(N.mean())
    assert sum(s["N_hist"].values()) == n
    sym = {(min(i, j), max(i, j)) for i, j in got}
    assert s["N_sym_mean"] == pytest.approx(2 * len(sym) / n)


def test_bulk_fraction_matches_an_independent_point_sample(small_packing, rng):
    """Random points against a k-d tree of dense centre-line samples (periodic)."""
    from scipy.spatial import cKDTree

    shape, res = small_packing
    p = res["packing"]
    h = p.pile_height
    seg = p.segments.reshape(-1, 2, 3)
    t = np.linspace(0, 1, 400)[None, :, None]
    samples = (seg[:, None, 0] + t * (seg[:, None, 1] - seg[:, None, 0])).reshape(-1, 3)
    samples[:, 0] %= p.lx
    samples[:, 1] %= p.ly
    tree = cKDTree(samples, boxsize=[p.lx, p.ly, 1e6])
    pts = np.column_stack([rng.uniform(0, p.lx, 200_000), rng.uniform(0, p.ly, 200_000),
                           rng.uniform(0.25 * h, 0.75 * h, 200_000)])
    d, _ = tree.query(pts)
    # samples every <= 14/399 D: the distance to the line is overestimated by < 4e-4 D
    phi = np.mean(d < 0.5)
    se = np.sqrt(phi * (1 - phi) / len(pts))
    assert abs(p.phi_bulk - phi) < 4 * se + 0.002


def test_neighbour_list_settings_do_not_change_the_trajectory():
    shape = u_particle(0.5)
    base = dict(lx=40.0, ly=40.0, height=30.0, max_fail=1000, max_sweeps=300)
    a = Packing(shape, skin=0.5, chunk_len=1.0, **base).compute(seed=4)
    b = Packing(shape, skin=2.0, chunk_len=3.0, **base).compute(seed=4)
    assert a.n_particles == b.n_particles
    assert np.array_equal(a.positions, b.positions)
    assert a.accepted_moves == b.accepted_moves


def test_rotation_variant_and_walls_keep_particles_apart_and_inside():
    shape = u_particle(0.3)
    p = Packing(shape, lx=36.0, ly=36.0, height=25.0, periodic=False, rotate=0.05, skin=1.5, max_fail=500,
                max_sweeps=400).compute(seed=1)
    seg = p.segments
    assert brute_force_min_distance(seg, 1.0, 0.0, 0.0) >= 1.0 - 1e-9
    assert seg[..., 0].min() >= 0.5 - 1e-12 and seg[..., 0].max() <= 36.0 - 0.5 + 1e-12
    assert seg[..., 1].min() >= 0.5 - 1e-12 and seg[..., 1].max() <= 36.0 - 0.5 + 1e-12
    q = p.quaternions
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)


def test_saturation_rule_and_particle_cap():
    shape = u_particle(0.34)
    few = Packing(shape, lx=40.0, ly=40.0, height=30.0, max_fail=20, max_sweeps=10).compute(seed=2)
    many = Packing(shape, lx=40.0, ly=40.0, height=30.0, max_fail=2000, max_sweeps=10).compute(seed=2)
    capped = Packing(shape, lx=40.0, ly=40.0, height=30.0, n_cap=25, max_sweeps=10).compute(seed=2)
    assert few.n_particles < many.n_particles
    assert capped.n_particles == 25
    with pytest.raises(NotComputedError):
        Packing(shape).phi_f


def test_settling_lowers_the_pile_and_reaches_the_steady_state(small_packing):
    _, res = small_packing
    p = res["packing"]
    z = p.z_history
    assert p.converged
    assert z[-1] < z[0] - 1.0
    assert res["summary"]["phi_f"] > res["summary"]["phi_insert"]


@pytest.mark.parametrize("kwargs, name", [
    ({"height": 5.0}, "height"), ({"lx": 20.0}, "lx"), ({"ly": -1.0}, "ly"), ({"max_fail": 0}, "max_fail"),
    ({"n_cap": 0}, "particles"), ({"skin": 0.1}, "skin"), ({"tol": 0.0}, "tol"), ({"step": float("nan")}, "step"),
])
def test_bad_packing_parameters_name_the_parameter(kwargs, name):
    with pytest.raises(InputError, match=rf"^{name} "):
        Packing(u_particle(0.34), **kwargs)


def test_same_seed_identical_files(tmp_path):
    shape = u_particle(0.6)
    opts = dict(lx=40.0, ly=40.0, height=30.0, max_fail=500, max_sweeps=200)
    for d in ("a", "b"):
        write_pack(tmp_path / d, pack_study(shape, seed=3, **opts)) if (tmp_path / d).mkdir() is None else None
    for f in ("particles.csv", "segments.csv", "entanglements.csv", "packing.vtu"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
    other = pack_study(shape, seed=4, **opts)["packing"]
    assert not np.array_equal(other.positions, pd.read_csv(tmp_path / "a" / "particles.csv")[["x", "y", "z"]].to_numpy())


#: SHA-256 of the positions and quaternions (float64 bytes, in that order) of a few packings, pinned
#: with the code that made the stored sweeps: a change to a kernel that alters any trajectory (the
#: order of the random draws, an operation's rounding) fails here.  Another NumPy, Numba or platform
#: math library may change the last bits of sin/cos and with them the trajectories: then re-pin, once
#: the physics tests pass.  The only file that pins these hashes.
PINNED_PACKINGS = [
    ("u", {"lw": 0.34}, 1, dict(lx=40.0, ly=40.0, height=40.0, max_fail=2000),
     "98b157ac74a81f6c0dd33073b3eafff8693ab489d45a8d8b35c5b42996ea28c2"),
    ("u", {"lw": 0.0}, 2, dict(lx=40.0, ly=40.0, height=30.0, max_fail=2000),
     "bef0b055680aa796f4863f47a074e2fefb05bbb0efa808a736506938e2aa2789"),
    ("u", {"lw": 1.0}, 3, dict(lx=45.0, ly=45.0, height=40.0, max_fail=1000, periodic=False),
     "e5d2682395e24b73851d3f23fbae43fec93e6f4da4e48c2fb9a8c77922beb8fd"),
    ("u", {"lw": 0.5}, 4, dict(lx=40.0, ly=40.0, height=30.0, max_fail=1000, rotate=0.05),
     "c9cdfda0edc745bf1871e32bfb264c7ca2cb514d55d622c66f87dabd359b3796"),
    ("c", {"lw": 0.34, "arc_angle": 180.0, "arc_segments": 5}, 5, dict(lx=45.0, ly=45.0, height=30.0, max_fail=1000),
     "f0cddd39324d1428fe58af622a1e4efb32701816372c7d36a2d3d213fdce0320"),
    ("z", {"lw": 0.4}, 6, dict(lx=40.0, ly=40.0, height=30.0, max_fail=1000, n_cap=30),
     "a9b36955b7d757fbaba732c18b31322f3b5d24ff6b282e23cfad2a5aa5dbc934"),
]


@pytest.mark.parametrize("family, params, seed, options, digest", PINNED_PACKINGS,
                         ids=["u0.34", "rod", "u1.0-walls", "u0.5-rotate", "c5", "z-capped"])
def test_pinned_packings_are_bit_identical(family, params, seed, options, digest):
    import hashlib

    from dem.geometry import make_shape

    p = Packing(make_shape(family, **params), **options).compute(seed=seed)
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(p.positions, np.float64).tobytes())
    h.update(np.ascontiguousarray(p.quaternions, np.float64).tobytes())
    assert h.hexdigest() == digest
