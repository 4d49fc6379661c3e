"""The MuJoCo engine (dem.mujoco) against independent truths: closed forms of single-staple
mechanics, the exact volume and a Monte Carlo integration of the inertia tensor, refusal of what it
cannot honour, determinism.  Skipped only when ``mujoco`` is not installed."""
import math
from dataclasses import replace

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from dem.errors import InputError  # noqa: E402
from dem.geometry import make_shape, u_particle  # noqa: E402
from dem.liggghts.params import PARAMS  # noqa: E402
from dem.liggghts.specs import column_spec  # noqa: E402
from dem.mc.reference import segment_distance  # noqa: E402
from dem.mujoco import truths  # noqa: E402
from dem.mujoco.inertia import mass_properties  # noqa: E402
from dem.mujoco.model import (PARAM_STATUS, EngineSettings, PlateDrive, Poses, build_mjcf,  # noqa: E402
                              build_model, check_spec, mean_scheme_restitution, step)
from dem.mujoco.pour import loose_stack  # noqa: E402

SHAPES = [u_particle(0.4), u_particle(0.0), u_particle(1.3), make_shape("z", lw=0.5),
          make_shape("bent", lw=0.5, angle=60.0), make_shape("c", lw=0.5, arc_angle=180.0),
          make_shape("polyline", vertices=[[0, 3], [0, 0], [6, 2], [14, 0], [14, 3]])]


# ------------------------------------------------------------------ mass properties
@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.name + str(s.n_segments))
def test_volume_and_centroid_are_the_toolkits_exact_ones(shape):
    mp = mass_properties(shape, 7850.0)
    assert mp.volume == pytest.approx(shape.volume, rel=1e-12)
    assert np.abs(mp.centroid).max() < 1e-12 * shape.bounding_radius
    assert mp.mass == pytest.approx(7850.0 * shape.volume, rel=1e-12)


def test_rod_inertia_closed_form():
    """l/w = 0: a sphero-cylinder, cylinder plus two hemispheres shifted by the parallel axis rule."""
    rod = u_particle(0.0, D=2.0, W=10.0)
    r, L = 1.0, 10.0
    vc, vh = math.pi * r * r * L, 2 * math.pi * r**3 / 3
    axial = vc * r * r / 2 + 2 * (2 * vh * r * r / 5)
    # hemisphere about its own centroid (3r/8 from its face), then shifted to L/2 + 3r/8
    hemi_perp = vh * (2 * r * r / 5) - vh * (3 * r / 8) ** 2 + vh * (L / 2 + 3 * r / 8) ** 2
    perp = vc * (r * r / 4 + L * L / 12) + 2 * hemi_perp
    I = mass_properties(rod, 1.0).inertia
    assert I[0, 0] == pytest.approx(axial, rel=1e-12)  # the rod lies along x
    assert I[1, 1] == pytest.approx(perp, rel=1e-12) and I[2, 2] == pytest.approx(perp, rel=1e-12)


@pytest.mark.parametrize("shape", [u_particle(0.4), make_shape("z", lw=0.5)], ids=["u", "z"])
def test_inertia_against_monte_carlo(shape):
    """Brute force: uniform points in the bounding box, kept where within D/2 of a segment."""
    rng = np.random.default_rng(2024)
    pts = shape.segments.reshape(-1, 3)
    lo, hi = pts.min(0) - shape.D / 2, pts.max(0) + shape.D / 2
    box = float(np.prod(hi - lo))
    sums = np.zeros((3, 3))
    sq = np.zeros((3, 3))
    n_total = 0
    for _ in range(8):
        x = lo + (hi - lo) * rng.random((250_000, 3))
        dmin = np.full(len(x), np.inf)
        for a, b in shape.segments:
            dmin = np.minimum(dmin, segment_distance(np.broadcast_to(a, x.shape), np.broadcast_to(b, x.shape), x, x))
        w = (dmin < shape.D / 2)[:, None, None] * (np.sum(x * x, 1)[:, None, None] * np.eye(3)
                                                    - x[:, :, None] * x[:, None, :])
        sums += w.sum(0)
        sq += (w * w).sum(0)
        n_total += len(x)
    mean = sums / n_total
    err = np.sqrt((sq / n_total - mean**2) / n_total) * box
    mc = mean * box  # density 1, about the origin = the exact centre of mass
    exact = mass_properties(shape, 1.0).inertia
    scale = np.abs(exact).max()
    assert np.all(np.abs(mc - exact) <= 4 * err + 1e-9 * scale), (mc, exact, err)
    assert np.abs(mc - exact).max() < 5e-3 * scale


def test_arms_too_short_for_the_closed_form_are_refused():
    with pytest.raises(InputError, match="piece 0 of the centre line .*l >= D/2") as info:
        mass_properties(u_particle(0.02), 1.0)  # l = 0.28 D
    assert "\n" not in str(info.value)
    mass_properties(u_particle(0.5 / 14), 1.0)  # l = D/2 exactly: the wedges just fit


def test_model_carries_the_exact_mass_and_inertia():
    spec = truths.truth_spec()
    sm = build_model(spec, Poses([[0, 0, 0.01]], [[1, 0, 0, 0]]))
    mp = mass_properties(spec.shape, spec.material.density)
    body = sm.model.body(f"s{0}")
    assert body.mass[0] == pytest.approx(mp.mass, rel=1e-10)
    assert np.sort(body.inertia) == pytest.approx(np.sort(mp.principal), rel=1e-8)
    assert len(sm.staple_geoms[0]) == spec.shape.n_segments  # one capsule per segment
    assert 'inertiafromgeom="false"' in sm.mjcf


def test_the_sphere_geometry_is_the_liggghts_clump_with_the_same_mass():
    from dem.liggghts.clump import clump_spheres

    spec = truths.truth_spec()
    sm = build_model(spec, Poses([[0, 0, 0.01]], [[1, 0, 0, 0]]), EngineSettings(geometry="spheres"))
    chain = clump_spheres(spec)
    ids = sm.staple_geoms[0]
    assert len(ids) == len(chain) > spec.shape.n_segments
    assert np.all(sm.model.geom_type[ids] == 2)  # mjGEOM_SPHERE
    assert sm.model.geom_size[ids, 0] == pytest.approx(chain[:, 3], rel=1e-10)
    assert sm.model.geom_pos[ids] == pytest.approx(chain[:, :3], abs=1e-12)
    mp = mass_properties(spec.shape, spec.material.density)
    assert sm.model.body("s0").mass[0] == pytest.approx(mp.mass, rel=1e-10)


@pytest.mark.parametrize("truth", ["creep", "slide"])
def test_a_sphere_chain_staple_keeps_the_friction_truths(truth):
    spheres = EngineSettings(geometry="spheres")
    if truth == "creep":
        result = truths.creep(theta_deg=15.0, settings=spheres)
    else:
        result = truths.slide(theta_deg=30.0, settings=spheres)
    assert result.passed, result


def test_the_sphere_geometry_honours_the_chains_spacing_and_capsules_refuse_it():
    spec = column_spec(0.4, restitution=0.25, spacing=0.5)
    check_spec(spec, EngineSettings(geometry="spheres"))
    with pytest.raises(InputError, match="spacing"):
        check_spec(spec, EngineSettings())


# ------------------------------------------------------------------ refusals
def test_every_column_parameter_has_a_status():
    assert set(PARAM_STATUS) == {p.name for p in PARAMS} | {"shape_spec"}
    assert {s for s, _ in PARAM_STATUS.values()} == {"model", "protocol", "default only"}


@pytest.mark.parametrize("name,value", [("youngs", 1e8), ("poisson", 0.25), ("dt_fraction", 0.1), ("spacing", 0.5),
                                        ("section_thickness", 0.8), ("section_width", 1.5),
                                        ("rolling_friction", 0.1), ("tangential", "no_history"),
                                        ("normal", "hooke/stiffness")])
def test_unsupported_parameters_are_refused(name, value):
    spec = column_spec(0.4, restitution=0.09, **{name: value})
    with pytest.raises(InputError, match=name) as info:
        check_spec(spec)
    assert "\n" not in str(info.value)


def test_restitution_below_the_stick_floor_is_refused():
    with pytest.raises(InputError, match="restitution = 0.5 .*allowed: restitution <= 0.3") as info:
        build_mjcf(column_spec(0.4), Poses([[0, 0, 0.01]], [[1, 0, 0, 0]]), EngineSettings())
    assert "\n" not in str(info.value)
    build_mjcf(column_spec(0.4, restitution=0.3), Poses([[0, 0, 0.01]], [[1, 0, 0, 0]]), EngineSettings())  # honoured


@pytest.mark.parametrize("field,value", [("timeconst_steps", 1.5), ("steps_per_period", 2.5), ("impratio", 0.5),
                                         ("noslip_iterations", -1), ("impedance", 1.0), ("geometry", "cubes")])
def test_bad_engine_settings_are_refused(field, value):
    with pytest.raises(InputError, match=field):
        replace(EngineSettings(), **{field: value}).validate()


def test_bad_poses_are_refused():
    with pytest.raises(InputError, match="quaternions"):
        Poses([[0, 0, 0]], [[2, 0, 0, 0]])
    with pytest.raises(InputError, match="positions"):
        Poses([[0, 0, 0], [1, 0, 0]], [[1, 0, 0, 0]])


# ------------------------------------------------------------------ the truths
@pytest.mark.parametrize("noslip", [0, 3])
def test_a_staple_sticks_below_its_friction_angle(noslip):
    creep = truths.creep(theta_deg=15.0, noslip_iterations=noslip)
    assert math.tan(math.radians(15.0)) < creep.mu
    assert creep.passed, creep


def test_a_staple_slides_above_its_friction_angle_at_the_coulomb_rate():
    s = truths.slide(theta_deg=30.0)
    assert s.passed, s


def test_a_staple_on_a_plate_below_one_g_stays_in_contact():
    assert truths.takeoff(0.8).passed


@pytest.mark.parametrize("gamma", [1.5, 2.0])
def test_a_staple_takes_off_where_the_plate_falls_faster_than_g(gamma):
    t = truths.takeoff(gamma)
    assert t.passed, t


def test_restitution_is_measured_over_impact_phases():
    """Drops whose contacts start at evenly spread points within a step: their mean e is the
    spec's (the damping ratio is chosen for it from the scheme's arithmetic, the drops are MuJoCo's),
    at the default 2 steps and at 5."""
    r = truths.restitution()
    assert len(r.e_each) == 9 and 0.0 <= r.e_min <= r.e <= r.e_max < 1.0
    assert r.e == pytest.approx(r.spec_restitution, abs=0.05), r
    assert r.e == pytest.approx(r.e_scheme, abs=0.05), r
    soft = EngineSettings(timeconst_steps=5.0, min_dampratio=0.0)
    r = truths.restitution(spec=truths.truth_spec(restitution=0.5), settings=soft)
    assert r.e == pytest.approx(0.5, abs=0.05), r


def test_the_scheme_is_not_the_continuous_oscillator():
    """At 2 steps a damping ratio of 0.6 restitutes ~0.34, not the continuous oscillator's 0.095."""
    dt = EngineSettings().dt(30.0)
    e = mean_scheme_restitution(0.6, 2.0, 0.99, dt)
    assert 0.25 < e < 0.45
    assert math.exp(-math.pi * 0.6 / math.sqrt(1 - 0.36)) < 0.1


def test_a_bouncy_contact_walks_down_the_slope():
    """Why a small damping ratio is refused: its resting contact micro-bounces and creeps."""
    soft = EngineSettings(timeconst_steps=5.0, min_dampratio=0.0)
    c = truths.creep(spec=truths.truth_spec(restitution=0.5), settings=soft, window=0.1)
    assert abs(c.speed_um_s) > 10.0


def test_pile_overlaps_are_small():
    o = truths.pile_overlaps(n=12, settle=0.5)
    assert o.contacts > 12
    assert o.max_overlap_over_r < 0.01, o
    assert o.max_speed < 0.02, o


def test_plate_drive_lands_on_the_prescribed_motion():
    spec = truths.truth_spec()
    sm = build_model(spec, Poses([[0, 0, 0.05]], [[1, 0, 0, 0]]))
    data = mujoco.MjData(sm.model)
    drive = PlateDrive.at_gamma(2.0, spec.f)
    step(sm, data, drive, 100)
    assert data.qpos[sm.plate_qpos] == pytest.approx(drive.state(data.time)[0], abs=1e-12)


# ------------------------------------------------------------------ determinism
def _trajectory(seed):
    spec = truths.truth_spec()
    poses = loose_stack(spec.shape, 6, spec.tube_diameter / 2, seed)
    sm = build_model(spec, poses, tube_height=float(poses.positions[:, 2].max()) + spec.w)
    data = mujoco.MjData(sm.model)
    step(sm, data, PlateDrive(), 1500)
    return poses, data.qpos.copy()


def test_same_seed_same_trajectory():
    p1, q1 = _trajectory(3)
    p2, q2 = _trajectory(3)
    p3, _ = _trajectory(4)
    assert np.array_equal(p1.positions, p2.positions) and np.array_equal(q1, q2)
    assert not np.array_equal(p1.positions, p3.positions)


def test_loose_stack_does_not_overlap():
    spec = truths.truth_spec()
    poses = loose_stack(spec.shape, 15, spec.tube_diameter / 2, 9)
    sm = build_model(spec, poses, tube_height=float(poses.positions[:, 2].max()) + spec.w)
    data = mujoco.MjData(sm.model)
    mujoco.mj_forward(sm.model, data)
    assert data.ncon == 0
