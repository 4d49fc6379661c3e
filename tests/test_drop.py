"""Drop tests (dem.liggghts.drop, dem.mujoco.truths.staple_drop): a single sphere dropped onto the
plate in LIGGGHTS restitutes the spec's e (the Hertz-Mindlin damping is defined so for a binary
impact), the body starts where and as it was asked to, and the bounce is read as MuJoCo's is."""
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dem.errors import InputError
from dem.liggghts.drop import (check_impact_speed, check_start, drop, first_bounce, orientations,
                               rotation_matrix)
from dem.liggghts.runner import LiggghtsOutputError
from dem.liggghts.specs import G, column_spec

ROOT = Path(__file__).resolve().parent.parent
needs_liggghts = pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts is not installed")


# ------------------------------------------------------------------ reading a drop
def test_the_first_bounce_is_the_first_contact_phase():
    touching = np.array([0, 0, 0, 1, 1, 1, 0, 0, 1, 1, 0], bool)
    b = first_bounce(touching)
    assert (b.before, b.after) == (2, 6)  # the second contact is not the first's end
    assert first_bounce(np.array([0, 1, 1], bool)).after is None  # never left the plate
    with pytest.raises(LiggghtsOutputError, match="never touched"):
        first_bounce(np.zeros(5, bool))
    with pytest.raises(LiggghtsOutputError, match="first record"):
        first_bounce(np.array([1, 0], bool))


def test_orientations_are_seeded_unit_quaternions_and_turn_as_scipy_does():
    from scipy.spatial.transform import Rotation

    a, b = orientations(4, 7), orientations(4, 7)
    assert a == b and list(a)[0] == "flat" and len(a) == 5
    assert a != orientations(4, 8)
    for w, x, y, z in a.values():
        assert math.isclose(w * w + x * x + y * y + z * z, 1.0, rel_tol=1e-12)
        np.testing.assert_allclose(rotation_matrix((w, x, y, z)), Rotation.from_quat([x, y, z, w]).as_matrix(),
                                   atol=1e-12)
    with pytest.raises(InputError, match="unit quaternion"):
        rotation_matrix((1.0, 1.0, 0.0, 0.0))


@pytest.mark.parametrize("bad", [0.0, -0.3, 11.0, math.nan, "0.3", True])
def test_an_impact_speed_out_of_range_is_refused_in_one_line(bad):
    with pytest.raises(InputError, match=r"impact_speed must be in \[0.01, 10\] m/s"):
        check_impact_speed(bad)


def test_a_body_inserted_off_its_pose_is_caught(tmp_path):
    spheres = np.array([[0.0, 0.0, 0.0, 0.5e-3], [1e-3, 0.0, 0.0, 0.5e-3], [1e-3, 1e-3, 0.0, 0.5e-3]])
    dump = tmp_path / "start.txt"

    def write(xyz):
        rows = "".join(f"{i + 1} {x} {y} {z} 0.0005\n" for i, (x, y, z) in enumerate(xyz))
        dump.write_text(f"ITEM: TIMESTEP\n2\nITEM: NUMBER OF ATOMS\n{len(xyz)}\nITEM: ATOMS id x y z radius\n{rows}")

    lifted = spheres[:, :3] + [0.01, -0.02, 0.0105]  # lowest point 0.01 m above the plate
    write(lifted)
    check_start(dump, spheres, 0.01)
    with pytest.raises(LiggghtsOutputError, match="lowest point"):
        check_start(dump, spheres, 0.012)
    write(lifted @ rotation_matrix((math.cos(0.3), 0.0, 0.0, math.sin(0.3))).T)  # turned about z
    with pytest.raises(LiggghtsOutputError, match="off its pose"):
        check_start(dump, spheres, 0.01)


# ------------------------------------------------------------------ LIGGGHTS
@pytest.mark.liggghts
@needs_liggghts
@pytest.mark.parametrize("e", [0.5, 0.2])
def test_a_sphere_dropped_on_the_plate_restitutes_the_specs_e(e):
    """Hertz-Mindlin's damping is LIGGGHTS's for a binary impact of restitution e: at a resolved
    contact (0.05 Rayleigh times per step, ~70 steps per contact) the sphere's e is the spec's within a
    few %, and it approaches it as the step shrinks (the column's 0.2 Rayleigh times: further off)."""
    fine = drop(column_spec(1.0, restitution=e, dt_fraction=0.05), impact_speed=0.3, sphere=True)
    assert fine.left_plate and fine.v_before == pytest.approx(-0.3, rel=1e-3)
    assert fine.e == pytest.approx(e, rel=0.04)
    assert fine.ke_ratio == pytest.approx(fine.e**2, rel=0.01)  # no rotation in a head-on impact
    coarse = drop(column_spec(1.0, restitution=e), impact_speed=0.3, sphere=True)
    assert abs(coarse.e - e) > abs(fine.e - e)


@pytest.mark.liggghts
@needs_liggghts
@pytest.mark.parametrize("n", [2, 3])
def test_a_flat_chain_of_spheres_is_damped_for_the_whole_clumps_mass(n):
    """n spheres landing together each carry M/n, but LIGGGHTS damps each contact for the clump's
    mass M (its pair's m* is the rigid body's): the chain must restitute as one sphere whose damping
    ratio beta = ln e / sqrt(ln^2 e + pi^2) is sqrt(n) times the spec's (the same Hertz contact,
    sqrt(n) times the damping), which is far below the spec's e."""
    e = 0.5
    beta = math.sqrt(n) * math.log(e) / math.hypot(math.log(e), math.pi)
    e_damped = math.exp(math.pi * beta / math.sqrt(1 - beta * beta))
    chain = drop(column_spec(0.4, restitution=e, shape={"shape": "polyline", "vertices": [[0, 0], [n - 1, 0]]}),
                 impact_speed=0.3)
    sphere = drop(column_spec(0.4, restitution=e_damped), impact_speed=0.3, sphere=True)
    assert chain.left_plate and chain.e == pytest.approx(sphere.e, abs=0.01)
    assert chain.e < 0.8 * e


@pytest.mark.liggghts
@needs_liggghts
def test_a_tilted_staple_lands_as_it_was_released_and_loses_energy(tmp_path):
    quat = orientations(1, 1)["random0"]
    r = drop(column_spec(0.4, restitution=0.5), quat, impact_speed=1.0, workdir=tmp_path)
    assert r.gap == pytest.approx(1.0 / (2 * G), rel=1e-4)  # the lowest point where asked (checked again in drop)
    assert r.v_before == pytest.approx(-1.0, rel=1e-3)
    assert r.left_plate and 0.0 < r.ke_ratio < 1.0 and abs(r.e) < 1.0
    deck = (tmp_path / "drop.in").read_text()
    assert "fix ms all multisphere" in deck and "particletemplate/multisphere" in deck
    assert "wall/gran model hertz tangential history mesh n_meshes 1 meshes plate" in deck


# ------------------------------------------------------------------ MuJoCo
def test_a_mujoco_staple_starts_with_its_lowest_point_at_the_height():
    mujoco = pytest.importorskip("mujoco")
    from dem.mujoco.model import EngineSettings
    from dem.mujoco.truths import _staple

    spec = column_spec(1.0, restitution=0.3)
    for quat in orientations(3, 2).values():
        sm, data = _staple(spec, EngineSettings(), quat, height=0.004)
        mujoco.mj_forward(sm.model, data)
        lows = []
        for g in sm.staple_geoms[0]:
            half = sm.model.geom_size[g][1]
            axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
            lows += [data.geom_xpos[g][2] + s * half * axis[2] - spec.D / 2 for s in (-1, 1)]
        assert min(lows) == pytest.approx(0.004, abs=1e-12)


def test_a_mujoco_staple_drop_reads_its_speeds_and_energies():
    pytest.importorskip("mujoco")
    from dem.mujoco.model import EngineSettings
    from dem.mujoco.truths import staple_drop

    spec = column_spec(1.0, restitution=0.3)
    d = staple_drop(spec, EngineSettings(), 0.3**2 / (2 * G), orientations(1, 1)["random0"], seconds=0.15)
    assert d.v_before == pytest.approx(-0.3, rel=0.01)
    assert d.left_plate and d.e == pytest.approx(-d.v_after / d.v_before) and 0.0 < d.ke_ratio < 1.0


def test_the_restitution_study_refuses_bad_input_in_one_line(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "studies/engines/restitution.py"), "--phases", "0",
                          "--out", str(tmp_path / "o")], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 2
    assert out.stderr == "restitution.py: error: --phases must be an integer in [1, 100], got 0\n"
    assert list(tmp_path.iterdir()) == []
