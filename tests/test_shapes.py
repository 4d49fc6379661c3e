"""Shapes beyond the u: planar polylines (z, bent, c, any polyline) in the Monte Carlo.

Exact volumes against Monte Carlo integration and against each other, the u
given as a polyline against ``u_particle``, the polygon entanglement kernel
against a NumPy reference and hand-built z pairs, non-overlap of z and bent
packings, entangling areas, and bad input.
"""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from dem import theory
from dem.entanglement import Entanglement
from dem.errors import InputError
from dem.geometry import (
    bent_particle,
    c_particle,
    corner_term,
    family_shape,
    make_shape,
    parse_vertices,
    polyline_particle,
    shape_spec,
    spherocylinder_volume,
    u_particle,
    union_volume_and_centroid,
    z_particle,
)
from dem.geometry.volumes import (
    _chain_closed_form,
    _closed_form_valid,
    _right_angle_inclusion_exclusion,
    _sliced_union_volume,
    chain_order,
    plane_frame,
)
from dem.mc import reference as ref
from dem.mc.kernels import quat_to_matrix, segment_crosses_polygon
from dem.study import pack_study

from geometry_refs import mc_volume_and_centroid


def random_polyline(rng, n_vertices):
    """A random planar polyline that does not overlap itself: segment lengths
    0.2-0.6 D (short) or 1-6 D, turning angles up to 160 degrees."""
    while True:
        pts = [np.zeros(2)]
        heading = rng.uniform(0, 2 * np.pi)
        for k in range(n_vertices - 1):
            L = rng.uniform(0.2, 0.6) if rng.random() < 0.3 else rng.uniform(1.0, 6.0)
            if k:
                heading += rng.uniform(-2.8, 2.8)
            pts.append(pts[-1] + L * np.array([np.cos(heading), np.sin(heading)]))
        try:
            return polyline_particle(np.array(pts))
        except InputError:
            continue


def chain_of(shape):
    return chain_order(shape.segments, 1e-9)


def path_of(shape):
    """Which exact derivation union_volume_and_centroid uses for this shape."""
    chain = chain_of(shape)
    if _closed_form_valid(chain, shape.D / 2):
        return "closed"
    d = np.diff(chain, axis=0)
    t = d / np.linalg.norm(d, axis=1)[:, None]
    if np.all(np.abs(np.sum(t[:-1] * t[1:], axis=1)) <= 1e-9):
        return "right-angle"
    return "sliced"


def rotation_quaternion(R):
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


# ------------------------------------------------------------------ volumes
def test_corner_term_at_a_right_angle_is_the_u_corner():
    r = 0.5
    assert corner_term(math.pi / 2, r) == pytest.approx(r**3 * (math.pi / 3 - 4 / 3), rel=1e-15)
    assert corner_term(0.0, r) == 0.0
    # the two sphero-cylinders' intersection, 4/3 pi r^3 - c: the ball's 3/4 plus a Steinmetz quadrant
    assert 4 / 3 * math.pi * r**3 - corner_term(math.pi / 2, r) == pytest.approx(math.pi * r**3 + 4 * r**3 / 3)


@pytest.mark.parametrize("theta_deg", [10, 60, 90, 120, 150, 170])
def test_closed_form_equals_the_sliced_union_for_any_angle(theta_deg):
    # two segments long enough for the corner to be local: the closed form
    # (nearest-point partition) and the exact slices agree, sharp bends included
    th = math.radians(theta_deg)
    reach = 0.5 * math.tan(th / 2)
    L1, L2 = 2.0 + 1.5 * reach, 3.0 + reach
    chain = np.array([[-L1, 0, 0], [0, 0, 0], [L2 * math.cos(th), L2 * math.sin(th), 0]]) + [0.3, -1.1, 0]
    assert _closed_form_valid(chain, 0.5)
    v1, c1 = _chain_closed_form(chain, 0.5)
    v2, c2 = _sliced_union_volume(chain, 0.5, plane_frame(chain))
    assert v1 == pytest.approx(v2, rel=1e-12)
    assert np.allclose(c1, c2, atol=1e-11)
    expected = math.pi * 0.25 * (L1 + L2) + 4 / 3 * math.pi * 0.125 + corner_term(th, 0.5)
    assert v1 == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize("lw", [0.01, 0.02, 0.03, 0.0357])
def test_sliced_union_equals_the_right_angle_inclusion_exclusion(lw):
    # u-arms shorter than D/2: the u's own derivation and the slices agree
    chain = chain_of(u_particle(lw))
    v1, c1 = _right_angle_inclusion_exclusion(chain, 0.5)
    v2, c2 = _sliced_union_volume(chain, 0.5, plane_frame(chain))
    assert v1 == pytest.approx(v2, rel=1e-12)
    assert np.allclose(c1, c2, atol=1e-11)


def test_exact_volume_against_monte_carlo_for_random_polylines(rng):
    shapes = [random_polyline(rng, n) for n in (3, 4, 5, 6, 4, 5)]
    shapes += [
        polyline_particle([[0, 0], [6, 0], [1, 3]]),  # a sharp bend (149 deg), closed form
        polyline_particle([[0, 0], [6, 0], [5.7, 0.4]]),  # short and sharp: sliced
        bent_particle(0.03, 45),  # short arms at 135 deg: sliced
    ]
    paths = [path_of(s) for s in shapes]
    assert {"closed", "sliced"} <= set(paths)
    for s in shapes:
        v, se, com = mc_volume_and_centroid(s, 300_000, rng)
        assert abs(s.volume - v) < 4 * se, (s.params, s.volume, v, se)
        assert np.allclose(com, 0.0, atol=0.05)  # the body frame's origin is the centre of mass


@pytest.mark.slow
def test_exact_volume_against_monte_carlo_many_polylines(rng):
    for n in (3, 4, 5, 6, 7) * 4:
        s = random_polyline(rng, n)
        v, se, com = mc_volume_and_centroid(s, 2_000_000, rng)
        assert abs(s.volume - v) < 4 * se
        assert np.allclose(com, 0.0, atol=0.02)


# ------------------------------------------------------ the u as a polyline
def u_polyline(lw, W=14.0):
    l = lw * W
    return polyline_particle([[0, l], [0, 0], [W, 0], [W, l]])


@pytest.mark.parametrize("lw", [0.02, 0.0357, 0.1, 0.34, 1.0, 1.3])
def test_u_as_a_polyline_has_exactly_the_u_volume(lw):
    u, p = u_particle(lw), u_polyline(lw)
    assert p.volume == u.volume  # the same floating-point number, not merely close
    # the same body-frame points (in chain order instead of the u's order)
    assert np.array_equal(np.unique(u.segments.reshape(-1, 3), axis=0), np.unique(p.segments.reshape(-1, 3), axis=0))
    assert p.internal_area == pytest.approx(u.internal_area, rel=1e-12)
    assert p.entangling_area() == pytest.approx(theory.convex_area(lw * 14, 14), rel=1e-12, abs=1e-12)


def test_u_from_the_command_line_vertices_matches_to_1e_12():
    p = make_shape("polyline", vertices="0,4.76;0,0;14,0;14,4.76")
    assert p.volume == pytest.approx(u_particle(0.34).volume, rel=1e-12)
    assert bent_particle(0.34, 90).volume == pytest.approx(u_particle(0.34).volume, rel=1e-12)


@pytest.mark.parametrize("lw", [0.02, 0.34, 1.2])
def test_u_as_a_polyline_has_the_same_excluded_volume_hits(lw):
    from dem.excluded_volume import ExcludedVolume

    u, p = u_particle(lw), u_polyline(lw)
    a = ExcludedVolume(u).compute(samples=200_000, seed=3)
    b = ExcludedVolume(p).compute(samples=200_000, seed=3)
    assert a.hits == b.hits and a.v_e == b.v_e


def test_u_as_a_polyline_entangles_config_by_config(small_packing):
    shape, res = small_packing
    pk = res["packing"]
    poly = u_polyline(0.34)
    assert poly.region is not None and shape.region is None  # polygon kernel against the u's rectangle kernel
    seg_p = np.array([poly.world_segments(x, quat_to_matrix(q)) for x, q in zip(pk.positions, pk.quaternions)])
    a = Entanglement(shape).compute(pk.positions, pk.quaternions, pk.segments, pk.lx, pk.ly)
    b = Entanglement(poly).compute(pk.positions, pk.quaternions, seg_p, pk.lx, pk.ly)
    assert len(a.pairs) > 100
    assert set(map(tuple, a.pairs)) == set(map(tuple, b.pairs))
    assert np.array_equal(a.N, b.N) and np.array_equal(a.N_sym, b.N_sym)


# ---------------------------------------------------------- entanglement
def test_polygon_crossing_kernel_matches_the_reference(rng):
    polys = [
        np.array([[0, 0], [14, 0], [14, 5], [0, 5]], float),  # the u's rectangle
        np.array([[-7, 7], [-7, 0], [7, 0], [7, -7]], float),  # the z: a self-intersecting quadrilateral
        rng.uniform(-6, 6, size=(7, 2)),  # a random, self-intersecting heptagon
    ]
    n_true = 0
    for poly in polys:
        for _ in range(1500):
            a, b = rng.uniform(-8, 8, size=(2, 3))
            a[2], b[2] = rng.uniform(-3, 3, 2)
            q = rng.normal(size=4)
            R = quat_to_matrix(q / np.linalg.norm(q))
            O = rng.normal(size=3)
            args = (R @ a + O, R @ b + O, O, R[:, 0].copy(), R[:, 1].copy(), poly)
            got = segment_crosses_polygon(*args)
            assert got == ref.segment_crosses_polygon(*args)
            n_true += got
    assert n_true > 300


def z_pair(j_rotation, j_position, lw=0.5):
    """z particle i at the origin (identity) and j placed by hand; returns
    (shape, positions, quaternions, segments)."""
    shape = z_particle(lw)
    q = np.array([[1.0, 0, 0, 0], rotation_quaternion(j_rotation)])
    pos = np.array([[0.0, 0, 0], j_position])
    seg = np.array([shape.world_segments(p, quat_to_matrix(qq)) for p, qq in zip(pos, q)])
    return shape, pos, q, seg


# j's plane is i's xz-plane: its backbone along x, arm 1 up (+z), arm 2 down (-z)
UPRIGHT = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])


def crossings(shape, seg_j):
    """Which of j's segments cross i's region (i at the origin, identity)."""
    o, e1, e2 = shape.plane
    return [bool(segment_crosses_polygon(a, b, o, e1, e2, shape.region)) for a, b in seg_j]


def test_z_pair_through_one_triangle():
    # j's down arm pierces i's plane at (-4.5, 1.5): inside the triangle on the first arm's side
    shape, pos, q, seg = z_pair(UPRIGHT, [-11.5, 1.5, 3.0])
    assert ref.min_distance(seg) >= 1.0
    assert np.allclose(seg[1, 2, 1, :2], [-4.5, 1.5]) and seg[1, 2, 1, 2] < 0 < seg[1, 2, 0, 2]
    assert crossings(shape, seg[1]) == [False, False, True]
    ent = Entanglement(shape).compute(pos, q, seg)
    assert [p for p in ent.pairs.tolist() if p[0] == 0] == [[0, 1]] and ent.N[0] == 1


def test_z_pair_through_neither_triangle_but_through_the_u_rectangle():
    # (-2, 5) lies above the z's chord (y > -x): outside both triangles, but
    # inside the rectangle a u with the same backbone and first arm would span
    shape, pos, q, seg = z_pair(UPRIGHT, [-9.0, 5.0, 3.0])
    assert ref.min_distance(seg) >= 1.0
    assert crossings(shape, seg[1]) == [False, False, False]
    assert Entanglement(shape).compute(pos, q, seg).N[0] == 0
    u = u_particle(0.5)
    up = np.array([[0.0, -u.segments[0, 0, 1], 0], pos[1]])  # the u's backbone on the x axis
    useg = np.array([u.world_segments(up[0], np.eye(3)), seg[1]])
    assert Entanglement(u).compute(up, q, useg).N[0] == 1


def test_z_pair_through_both_triangles():
    # j in the vertical plane through Y = (-4.5, 1.5) and X = (4.5, -1.5), its
    # backbone tilted by 30 degrees: the backbone pierces i's plane at X (second
    # triangle), the first arm at Y (first triangle), the second arm outside
    h = np.array([9.0, -3.0, 0.0]) / math.sqrt(90.0)
    z = np.array([0.0, 0.0, 1.0])
    g = math.radians(30.0)
    d = math.cos(g) * h - math.sin(g) * z  # backbone direction (body x)
    a1 = -math.sin(g) * h - math.cos(g) * z  # first arm (body y)
    R = np.column_stack([d, a1, np.cross(d, a1)])
    X = np.array([4.5, -1.5, 0.0])
    P1 = X - math.sqrt(90.0) * math.cos(g) * d  # backbone start, above the plane
    shape, pos, q, seg = z_pair(R, P1 + 7.0 * d)
    assert ref.min_distance(seg) >= 1.0
    assert crossings(shape, seg[1]) == [True, True, False]
    ent = Entanglement(shape).compute(pos, q, seg)
    assert [p for p in ent.pairs.tolist() if p[0] == 0] == [[0, 1]]  # one partner, however many crossings
    assert ent.N[0] == 1 and ent.N_sym.tolist() == [1, 1]


@pytest.mark.parametrize("make", [lambda: z_particle(0.34), lambda: bent_particle(0.4, 60)],
                         ids=["z-0.34", "bent-0.4-60deg"])
def test_z_and_bent_packings_do_not_overlap_and_entangle_as_the_reference(make):
    shape = make()
    res = pack_study(shape, seed=3, lx=40.0, ly=40.0, height=20.0, max_fail=300)
    pk, ent = res["packing"], res["entanglement"]
    seg = pk.segments
    assert pk.n_particles > 30
    # independent O(N^2) check over the 9 lateral images
    assert ref.min_distance(seg, pk.lx, pk.ly) >= 1.0 - 1e-9
    assert seg[..., 2].min() >= 0.5 - 1e-12
    # the polygon kernel against the brute-force NumPy reference
    polys = np.array([shape.internal_polygon() @ quat_to_matrix(q).T + x for x, q in zip(pk.positions, pk.quaternions)])
    want = ref.entangled_pairs(polys, seg, pk.lx, pk.ly)
    assert set(map(tuple, ent.pairs)) == want
    assert len(want) > 0
    assert res["summary"]["N_mean"] == pytest.approx(len(want) / pk.n_particles)


# ---------------------------------------------------------- shapes, areas
def test_z_geometry_and_entangling_area():
    W, D = 14.0, 1.0
    for lw in (0.1, 0.34, 1.0):
        z, u = z_particle(lw), u_particle(lw)
        l = lw * W
        assert z.volume == pytest.approx(u.volume, rel=1e-13)  # same lengths, same right-angle corners
        assert np.allclose(union_volume_and_centroid(z.segments, D)[1], 0.0, atol=1e-12)
        assert z.internal_area == pytest.approx(W * l / 2, rel=1e-12)  # two triangles
        # two triangles, each eroded by D along its two legs: similar triangles
        s = max(0.0, 1 - D / l - 2 * D / W)
        assert z.entangling_area() == pytest.approx(W * l / 2 * s * s, rel=1e-12, abs=1e-12)
    # segment order as the u's: backbone, arm from the first end (+y), arm from the second end (-y)
    s = z_particle(0.5).segments
    assert np.allclose(s[1, 0], s[0, 0]) and np.allclose(s[2, 0], s[0, 1])
    assert s[1, 1, 1] > s[1, 0, 1] and s[2, 1, 1] < s[2, 0, 1]


def test_u_entangling_area_conventions():
    u = u_particle(0.5)
    l, w = 7.0, 14.0
    assert u.entangling_area() == pytest.approx((l - 1) * (w - 2), rel=1e-13)
    assert u.entangling_area(0.5) == pytest.approx((l - 0.5) * (w - 1), rel=1e-13)
    assert u.entangling_area(0.0) == pytest.approx(l * w, rel=1e-13) == u.internal_area
    assert u_particle(0.05).entangling_area() == 0.0  # l < D: nothing can cross
    X = theory.entanglement_factor(20.0, 900.0, l, w)
    assert theory.entanglement_factor(20.0, 900.0, 0, 0, area=u.entangling_area()) == pytest.approx(X, rel=1e-13)


def test_families_bent_and_c():
    b = bent_particle(0.4, 90)
    u = u_particle(0.4)
    assert b.volume == pytest.approx(u.volume, rel=1e-13)
    assert b.entangling_area() == pytest.approx(u.entangling_area(), rel=1e-12)
    # splayed arms hold a trapezoid: centre-line area (w + l cos(180-angle)) l sin(angle)
    for angle in (60.0, 120.0):
        l, th = 5.6, math.radians(angle)
        want = (14 - l * math.cos(th)) * l * math.sin(th)
        assert bent_particle(0.4, angle).internal_area == pytest.approx(want, rel=1e-12)
    c = c_particle(0.4, 180.0, 8)
    assert c.params["length"] == pytest.approx(u_particle(0.4).params["l"] * 2 + 14)
    L = np.linalg.norm(c.segments[:, 1] - c.segments[:, 0], axis=1)
    assert np.allclose(L, L[0]) and L.sum() == pytest.approx(25.2)
    expected = math.pi / 4 * L.sum() + math.pi / 6 + 7 * corner_term(math.pi / 8, 0.5)
    assert c.volume == pytest.approx(expected, rel=1e-13)
    # the half-disc's polygon: 8 isosceles triangles of apex angle 22.5 degrees
    R = c.params["radius"]
    assert c.internal_area == pytest.approx(8 * 0.5 * R * R * math.sin(math.pi / 8), rel=1e-12)
    inside = c.in_internal_region(np.array([[0.0, c.region[:, 1].min() + 2.0, 0.0], [0.0, -50.0, 0.0]]), 0.1)
    assert inside.tolist() == [True, False]
    assert family_shape(0.4, 1.0, 14.0, shape_spec("c", arc_angle=180.0)).volume == c.volume
    assert family_shape(0.4, 1.0, 14.0, shape_spec("u")).volume == u.volume
    assert shape_spec("u") == {}


def test_polyline_in_3d_and_in_units_of_D():
    flat = polyline_particle([[0, 0], [5, 0], [5, 3]])
    tilted = polyline_particle([[0, 0, 0], [0, 5 / math.sqrt(2), 5 / math.sqrt(2)],
                                [3, 5 / math.sqrt(2), 5 / math.sqrt(2)]])
    assert tilted.volume == pytest.approx(flat.volume, rel=1e-13)
    big = polyline_particle([[0, 0], [5, 0], [5, 3]], D=2.0)
    assert big.volume == pytest.approx(8 * flat.volume, rel=1e-13)
    straight = polyline_particle([[0, 0], [3, 0], [7, 0]])
    assert straight.plane is None and straight.volume == pytest.approx(spherocylinder_volume(7.0, 1.0), rel=1e-13)


# ----------------------------------------------------------------- bad input
@pytest.mark.parametrize("call, name", [
    (lambda: parse_vertices("0,0"), "vertices"),  # fewer than 2 vertices
    (lambda: parse_vertices("0,0;x,1"), "vertices"),  # not a number
    (lambda: parse_vertices("0,0;1,nan"), "vertices"),
    (lambda: parse_vertices("0,0;1,2,3"), "vertices"),  # mixed dimensions
    (lambda: polyline_particle("0,0,0;1,0,0;1,1,0;1,1,1"), "vertices"),  # not planar
    (lambda: polyline_particle("0,0;5,0;5,3;0,0.5"), "vertices"),  # overlaps itself
    (lambda: polyline_particle("0,0;4,0;1,0"), "vertices"),  # folds back
    (lambda: polyline_particle("0,0;14,0;0,0.3"), "vertices"),  # runs back 0.3 D from itself
    (lambda: polyline_particle("0,0;0,5;14,5;3,4.5"), "vertices"),  # the last segment runs back along the second
    (lambda: bent_particle(0.4, 2), "angle"),  # the arms run back along the backbone
    (lambda: c_particle(0.4, 355, 2), "arc_angle"),  # two segments that fold back
    (lambda: polyline_particle("0,0;0,0;1,0"), "vertices"),  # zero-length segment
    (lambda: bent_particle(0.4, 0), "angle"), (lambda: bent_particle(0.4, 180), "angle"),
    (lambda: bent_particle(0.4, -30), "angle"), (lambda: bent_particle(0.4, "x"), "angle"),
    (lambda: bent_particle(1.3, 30), "angle"),  # the arms cross
    (lambda: c_particle(0.4, 360), "arc_angle"), (lambda: c_particle(0.4, 355), "arc_angle"),
    (lambda: c_particle(0.4, 180, 1), "arc_segments"),
    (lambda: z_particle(1.5), "lw"),
    (lambda: make_shape("z", lw=0.3, angle=60), "angle"),
    (lambda: make_shape("bent", lw=0.3), "angle"),
    (lambda: make_shape("polyline", lw=0.3, vertices="0,0;1,0"), "lw"),
    (lambda: make_shape("star", lw=0.3), "shape"),
])
def test_bad_shapes_name_the_parameter(call, name):
    with pytest.raises(InputError, match=rf"^{name}\b"):
        call()


@pytest.mark.parametrize("family, params", [
    *[("u", {"lw": lw}) for lw in (1e-6, 0.02, 0.036, 0.08, 0.34, 1.3)],
    *[("z", {"lw": lw}) for lw in (1e-6, 0.08, 0.34, 1.0)],
    *[("bent", {"lw": lw, "angle": a}) for a in (45, 60, 75, 105, 135) for lw in (1e-6, 0.08, 0.4)],
    *[("c", {"lw": 0.4, "arc_angle": a, "arc_segments": k}) for a in (90, 180, 300) for k in (2, 8, 16)],
    ("c", {"lw": 0.3, "arc_angle": 30.0, "arc_segments": 20}),
    ("polyline", {"vertices": "0,0.5;0,0;14,0;14,0.5"}),  # a u with arms shorter than D
    ("polyline", {"vertices": "0,0;14,0;13.2,0.3"}),  # a stub shorter than D bent back at the end
    ("polyline", {"vertices": "0,0;14,0;0,1.05"}),  # a hairpin whose legs stay D apart
    ("polyline", {"vertices": "0,0;14,0;4,4"}),  # an acute bend whose far end clears the other leg
])
def test_bends_of_the_families_are_not_taken_for_folds(family, params):
    """Every bend of the shipped families (the studies' angles, arms down to the shortest l/w, arcs
    of many short segments) builds: the overlap of two rods at their joint is not a fold."""
    shape = make_shape(family, **params)
    assert shape.volume > 0


CMD = [sys.executable, "-m", "dem.cli", "mc", "excluded-volume", "--samples", "1000"]


@pytest.mark.parametrize("args, name", [
    (["--shape", "polyline", "--vertices", "0,0;5,0;5,3;0,0.5"], "overlaps itself"),
    (["--shape", "polyline", "--vertices", "0,0;14,0;0,0.3"],
     "segments 0 and 1 fold back onto each other: the far end of segment 0 lies 0.3 D from segment 1, less than D"),
    (["--shape", "polyline", "--vertices", "0,0"], "at least 2 vertices"),
    (["--shape", "polyline", "--vertices", "0,0;a,1"], "numbers"),
    (["--shape", "polyline", "--vertices", "0,0,0;1,0,0;1,1,0;1,1,1"], "not planar"),
    (["--shape", "bent", "--lw", "0.4", "--angle", "180"], "angle"),
    (["--shape", "bent", "--lw", "0.4", "--angle", "0"], "angle"),
    (["--shape", "z"], "lw is required"),
])
def test_bad_shape_input_on_the_command_line_is_one_line_and_exit_2(args, name):
    out = subprocess.run(CMD + args, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and "Traceback" not in out.stderr


def test_excluded_volume_command_with_a_shape():
    out = subprocess.run(CMD + ["--shape", "polyline", "--vertices", "0,4.76;0,0;14,0;14,4.76", "--seed", "4"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    rec = json.loads(out.stdout)
    assert rec["shape"] == "polyline" and rec["lw"] is None
    assert rec["v_p"] == pytest.approx(u_particle(0.34).volume, rel=1e-12)
    assert rec["shape_params"]["entangling_area"] == pytest.approx(3.76 * 12, rel=1e-12)


def test_sweep_of_another_shape_records_it_and_resumes(tmp_path):
    from dem.sweep import SweepSpec, ev_params, pack_params, run_sweep

    opts = {"lx": 40.0, "ly": 40.0, "height": 30.0, "max_fail": 100}
    spec = SweepSpec(lws=[0.3, 0.6, 0.9], replicas=1, samples=5000, seed=2, packing=opts, shape=shape_spec("z"))
    res = run_sweep(spec, tmp_path, jobs=1, progress=False)
    table = res["table"]
    assert np.allclose(table.area, [z_particle(lw).entangling_area() for lw in (0.3, 0.6, 0.9)], rtol=1e-12)
    assert np.allclose(table.X, table.v_p * table.area / (np.pi * table.v_e))
    spec_json = json.loads((tmp_path / "fits.json").read_text())["spec"]
    assert spec_json["shape"] == {"shape": "z"}
    point = json.loads((tmp_path / "points" / "pack_0600000_r0.json").read_text())
    assert point["params"]["shape"] == {"shape": "z"}
    again = run_sweep(spec, tmp_path, jobs=1, progress=False)
    assert again["timing"]["tasks_run"] == 0
    # the u's point parameters are those of every existing sweep: no shape key
    sd = {"D": 1.0, "W": 14.0, "samples": 10, "seed": 0, "packing": {}}
    assert "shape" not in ev_params(0.3, sd) and "shape" not in pack_params(0.3, 0, sd)
