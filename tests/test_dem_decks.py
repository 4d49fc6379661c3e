from pathlib import Path

import numpy as np
import pytest

from dem.liggghts.clump import sphere_chain
from dem.liggghts.deck import DeckError, render
from dem.liggghts.poses import fit_poses
from dem.liggghts.specs import column_spec

from geometry_refs import point_segment_distance
from stage_records import finished_preparation

GOLDEN = Path(__file__).parent / "data" / "golden"


def golden_context(kind):
    """A fixed, hand-written context: the golden decks depend on nothing else."""
    ctx = {
        "version": "golden", "run_id": "golden", "processors": "1 1 1",
        "mat": {"youngs": 1e7, "poisson": 0.3, "restitution": 0.5, "friction": 0.5, "wall_friction": 0.4,
                "tube_friction": 0.3, "density": 7850, "rolling_friction": 0.0},
        "contact_model": "model hertz tangential history", "springs": None,
        "neighbor": {"skin": 0.0004, "binsize": 0.002}, "dt": 6.4e-06, "steps_per_period": 5202, "g": 9.81,
        "seeds": [100003, 100019], "clump_file": "clump.txt", "plate_stl": "plate.stl", "tube_stl": "tube.stl",
        "clump": {"n": 27},
        "vib": {"t0_step": 104040, "amplitude": 0.00055, "omega": 188.5, "ramp": 0.333},
    }
    if kind == "prepare":
        ctx.update({
            "restart": None, "box": {"xlo": -0.1, "xhi": 0.1, "ylo": -0.1, "yhi": 0.1, "zlo": -0.01, "zhi": 0.08},
            "fill": {"radius": 0.0126, "zlo": 0.027, "zhi": 0.068, "vz": -0.5, "gap": 0.00084, "zlo_max": 0.0551},
            "pour": {"centroid_target": 0.00875, "per_wave": 66, "max_waves": 16, "wave_steps": 19890,
                     "seeds": [100043, 100049], "count": 0, "phi_prep": 0.0, "height_target": 0.0175},
            "topup": {"rounds": 0, "tolerance": 0.0, "t_shake": 2.0, "centroid_min": 0.00875, "shake_steps": 10000},
            "prep_dump_every": 0,
            "settle_steps": 23410, "shake_steps": 208080, "rest_steps": 20808,
            "restart_out": "column.restart", "dump_out": "column.vtu",
            "checkpoint": {"chunk_steps": 26010, "chunks_per_round": 6, "rounds": 1, "last_chunks": 2,
                           "tail_steps": 0, "start": "${now}", "older": "${now}"},
            "resume": None,
        })
        ctx["vib"]["t0_step"] = "${now}"
    else:
        ctx.update({"restart": "../column.restart", "tube_removal": "instant", "lift_speed": 0.05, "lift_steps": 0,
                    "dump_every": 52020, "collapse_steps": 286110,
                    "checkpoint": {"chunk_steps": 26010, "chunks_per_round": 6, "rounds": 1, "last_chunks": 5,
                                   "tail_steps": 0, "start": 104040, "older": 104040},
                    "resume": None,
                    "stop_fraction": 0.25, "bodies": 140, "contact_windows": [], "contact_every": 0,
                    "wait_steps": 0, "mesh_suffix": "", "grow_box": None, "plate_id": "plate"})
    return ctx


def golden_topup_context():
    """The preparation to the target height: a calibrated pour, two top-up rounds, frames."""
    ctx = golden_context("prepare")
    ctx["pour"].update({"count": 232, "phi_prep": 0.195})
    ctx["topup"] = {"rounds": 2, "tolerance": 0.05, "t_shake": 2.0, "centroid_min": 0.0083125, "shake_steps": 10000}
    ctx["prep_dump_every"] = 78030
    return ctx


@pytest.mark.parametrize("kind", ["prepare", "collapse", "prepare_topup"])
def test_decks_match_the_golden_files(kind):
    ctx = golden_topup_context() if kind == "prepare_topup" else golden_context(kind)
    text = render(f"{kind.split('_')[0]}.lmp.j2", ctx)
    assert text == (GOLDEN / f"{kind}.in").read_text()


#: Real column specs, rendered by the stages themselves (dem.liggghts.preparation.Preparation and
#: dem.liggghts.collapse.Collapse): the golden files spec_*.in were rendered by the code before the stages existed.
REAL_SPECS = {
    "quick": lambda: column_spec(0.4),
    "paper": lambda: column_spec(0.4, seed=2, preset="paper"),
    "topup": lambda: column_spec(0.15, seed=3, friction=0.3, rolling_friction=0.1, spacing=0.5, phi_prep=0.2,
                                 height_tolerance=0.05, prep_dump_periods=20),
}
COLLAPSES = {"instant": {}, "lift": {"tube_removal": "lift"}, "kept": {"tube_removal": "kept"},
             "contacts": {"contacts": {"windows": [[0.5, 0.2], [0.8, 0.1]], "every": 50}},
             # a collapse's own settings: a new frequency waits for its next whole period; no_history, friction
             "set": {"collapse_set": {"f": 20, "tangential": "no_history", "friction": 0.7}}}


def stage_input(stage):
    """What a stage writes before LIGGGHTS runs: its run directory and its deck (the version
    line made neutral)."""
    from dem import __version__

    run = stage.run_dir()
    written = stage.write_input(run)
    assert written.deck == stage.deck  # a fresh run
    text = (run.path / stage.deck).read_text()
    return run, text.replace(f"Rendered by dem {__version__} for run", "Rendered by dem VERSION for run")


def finished_fake_prep(spec, root):
    """A preparation's run directory as a finished one leaves it (its deck, its record, an empty
    restart), made without LIGGGHTS."""
    from dem.liggghts.preparation import Preparation

    prep, _ = stage_input(Preparation(spec, root))
    # a preparation ends on a whole vibration period (its shaking, ramp and rest are whole periods)
    finished_preparation(prep.path, spec, bodies=140, steps=40 * spec.steps_per_period, column_height=0.0175)
    return prep


@pytest.mark.parametrize("name", REAL_SPECS)
def test_decks_rendered_from_real_specs_match_the_golden_files(tmp_path, monkeypatch, name):
    import json

    from dem.liggghts.collapse import Collapse
    from dem.liggghts.preparation import Preparation

    monkeypatch.delenv("DEM_TEMPLATES", raising=False)
    spec = REAL_SPECS[name]()
    prep, text = stage_input(Preparation(spec, tmp_path))
    assert text == (GOLDEN / f"spec_prepare_{name}.in").read_text()  # its header names the run (pinned in test_store.py)
    # a preparation ends on a whole vibration period (its shaking, ramp and rest are whole periods)
    finished_preparation(prep.path, spec, bodies=140, steps=40 * spec.steps_per_period, column_height=0.0175)
    timing = json.loads((GOLDEN / "spec_timing.json").read_text())
    for case, kw in COLLAPSES.items():
        key = f"collapse_{name}_{case}"
        if key not in timing:
            continue
        run, text = stage_input(Collapse(prep.path, spec, 2.0, **kw))
        assert text == (GOLDEN / f"spec_{key}.in").read_text(), key
        assert json.loads((run.path / "timing.json").read_text()) == timing[key]
        assert {f.name for f in run.path.iterdir()} >= {"clump.txt", "plate.stl", "tube.stl", "frames", "params.json"}


def test_missing_variable_is_a_deck_error_naming_the_run():
    ctx = golden_context("collapse")
    del ctx["mat"]
    with pytest.raises(DeckError, match=r"^run-x: template collapse.lmp.j2: 'mat' is undefined"):
        render("collapse.lmp.j2", ctx, run="run-x")


def test_a_user_template_folder_overrides_the_shipped_one(tmp_path):
    (tmp_path / "_common.lmp.j2").write_text("# my own set-up {{ dt }}\n")
    text = render("collapse.lmp.j2", golden_context("collapse"), template_dir=str(tmp_path))
    assert "# my own set-up 6.4e-06" in text and "atom_style" not in text


def test_pose_fit_recovers_known_rotations(rng):
    spec = column_spec(0.6)
    tmpl = sphere_chain(spec.shape, spec.D)[:, :3]
    from dem.mc.reference import quaternion_matrices

    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    q[q[:, 0] < 0] *= -1
    pos = rng.uniform(-0.05, 0.05, size=(20, 3))
    R = quaternion_matrices(q)
    pts = np.concatenate([pos[k] + tmpl @ R[k].T for k in range(20)])
    pts += rng.normal(scale=1e-9, size=pts.shape)
    body = np.repeat(np.arange(20) + 1, len(tmpl))
    atom = np.arange(len(pts)) + 1
    perm = rng.permutation(len(pts))  # dump order is arbitrary
    ids, p, qq, rms = fit_poses(pts[perm], atom[perm], body[perm], tmpl)
    qq[qq[:, 0] < 0] *= -1
    assert np.allclose(p, pos, atol=1e-8)
    assert np.allclose(qq, q, atol=1e-6)
    assert rms.max() < 1e-8


def test_sphere_chain_spacing_and_joints():
    spec = column_spec(0.4)
    s1 = sphere_chain(spec.shape, spec.D)
    s2 = sphere_chain(spec.shape, spec.D / 2)
    assert len(s1) == 15 + 2 * 6 and len(s2) == 29 + 2 * 12
    d = np.linalg.norm(s1[:, None, :3] - s1[None, :, :3], axis=2) + np.eye(len(s1))
    assert d.min() > 0.9 * spec.D  # no duplicated joint spheres
    assert np.allclose(s1[:, 3], spec.D / 2)


def test_run_hash_is_stable_and_number_type_blind(tmp_path):
    from dem.errors import InputError
    from dem.store import RunDir, param_hash

    assert param_hash({"gamma": 2, "spec": {"seed": 1}}) == param_hash({"spec": {"seed": 1.0}, "gamma": 2.0})
    assert param_hash({"gamma": 2}) != param_hash({"gamma": 2.5})
    a = RunDir.init(tmp_path, "collapse", {"gamma": 2})
    assert RunDir.init(tmp_path, "collapse", {"gamma": 2.0}) == a  # idempotent
    (a.path / "params.json").write_text('{"gamma": 3.0}')
    with pytest.raises(InputError, match="does not match"):
        RunDir.init(tmp_path, "collapse", {"gamma": 2})


def test_bad_column_parameters_name_the_parameter():
    from dem.errors import InputError

    for kw, name in (({"lw": -1}, "lw"), ({"f": 0}, "f"), ({"gamma_prep": 20}, "gamma_prep"),
                     ({"tube_diameter": 0.001}, "tube_diameter"), ({"spacing": 3}, "spacing"),
                     ({"preset": "huge"}, "preset")):
        args = {"lw": 0.4, **kw}
        with pytest.raises(InputError, match=rf"^{name} "):
            column_spec(**args)


def test_flat_section_is_parallel_chains_across_the_plane():
    """Real staples are 1.27 mm wide in their plane and 0.5 mm thick: chains of
    0.6 D spheres, side by side within the u's plane, following it round the corners."""
    from dem.liggghts.clump import _centre_polyline, _offset_polyline

    spec = column_spec(0.4, section_thickness=0.6, section_width=1.52, spacing=0.6)
    D = spec.D
    flat = sphere_chain(spec.shape, 0.6 * D, 0.6 * D, 1.52 * D)
    assert np.allclose(flat[:, 2], 0.0) and np.allclose(flat[:, 3], 0.3 * D)  # one layer: thin normal to the plane
    poly = _centre_polyline(spec.shape)
    # (1.52 - 0.6) / 0.6 -> 2 gaps, 3 chains at -0.46, 0, +0.46 D; every sphere lies on one of them
    offs = [_offset_polyline(poly, s * D) for s in (-0.46, 0.0, 0.46)]
    def dist_to(p, line):
        return min(point_segment_distance(p, a, b) for a, b in zip(line[:-1], line[1:]))
    d = np.array([[dist_to(p, line) for line in offs] for p in flat[:, :3]])
    assert np.all(d.min(axis=1) < 1e-9 * D) and np.all(np.bincount(d.argmin(axis=1)) > 20)
    # the section spans 1.52 D across the backbone
    mid = flat[np.abs(flat[:, 0]) < 0.25 * spec.w]
    assert np.isclose(mid[:, 1].max() - mid[:, 1].min() + 0.6 * D, 1.52 * D)
    # neighbours along a chain touch (spacing <= diameter)
    for line in offs:
        on = flat[np.array([dist_to(p, line) < 1e-9 * D for p in flat[:, :3]])]
        nn = np.sort(np.linalg.norm(on[:, None, :3] - on[None, :, :3], axis=2) + np.eye(len(on)) * 9, axis=1)[:, 0]
        assert nn.max() <= 0.6 * D * (1 + 1e-9)
    # the time step follows the smaller spheres
    assert spec.rayleigh_time == pytest.approx(0.6 * column_spec(0.4).rayleigh_time)


def test_new_parameters_at_their_defaults_keep_run_names():
    from dem.liggghts.rundirs import prepare_params

    spec = column_spec(0.4)
    assert "section_width" not in spec.normalised()
    assert "section_width" not in prepare_params(spec)["spec"]
    assert prepare_params(column_spec(0.4, section_width=2.0))["spec"]["section_width"] == 2.0


@pytest.mark.parametrize("over, match", [({"section_width": 0.5}, "section_width must be >= section_thickness"),
                                         ({"section_thickness": 5.0, "section_width": 5.0}, "section_thickness must be"),
                                         ({"section_thickness": 0.4, "spacing": 1.0}, "spacing must be <= 2 x")])
def test_bad_sections_are_one_line_errors(over, match):
    from dem.errors import InputError

    with pytest.raises(InputError, match=match):
        column_spec(0.4, **over)


def test_rolling_resistance_enters_the_contact_model(tmp_path):
    """EPSD2 rolling resistance: in the pair style, every wall and its coefficient table; absent at 0."""
    from dem.liggghts.deck import render
    from dem.liggghts.stage import deck_context

    for r, present in ((0.0, False), (0.1, True)):
        ctx = {**golden_context("collapse"), **{k: v for k, v in deck_context(column_spec(0.4, material={"rolling_friction": r}),
                                                                          "t").items() if k in ("mat", "contact_model")}}
        deck = render("collapse.lmp.j2", ctx)
        assert ("rolling_friction epsd2" in deck) == present
        assert ("coefficientRollingFriction" in deck) == present
        if present:
            assert deck.count("rolling_friction epsd2") == 1 + deck.count("fix walls")


def test_hooke_springs_reach_the_hertz_peak_overlap_and_the_restitution():
    """hooke/stiffness's constant springs, checked against independent truths: the Hertz contact's peak
    overlap in a head-on impact at hooke_velocity (its energy integral, solved numerically), and the
    restitution of the linear spring-dashpot (its equation of motion, integrated); kt / kn as asked."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    from dem.liggghts.clump import clump_volume
    from dem.liggghts.contact import hooke_stiffness

    spec = column_spec(0.4, material={"normal": "hooke/stiffness", "hooke_velocity": 0.15, "restitution": 0.4})
    m = spec.material
    springs = hooke_stiffness(spec)
    spheres = sphere_chain(spec.shape, spec.D, spec.D, spec.D)
    mass = m.density * clump_volume(spheres)
    r, y_eff = spec.D / 2, m.youngs / (2 * (1 - m.poisson**2))
    for (i, j), r_eff, m_eff in (((0, 0), r / 2, mass / 2), ((0, 1), r, mass), ((2, 0), r, mass)):
        kn, kt = springs["kn"][i][j], springs["kt"][i][j]
        # Hertz: F = 4/3 Y* sqrt(R*) delta^(3/2), potential 8/15 Y* sqrt(R*) delta^(5/2) = m* v^2 / 2
        peak = brentq(lambda d: 8 / 15 * y_eff * np.sqrt(r_eff) * d**2.5 - 0.5 * m_eff * 0.15**2, 0, r)
        assert 0.5 * kn * peak**2 == pytest.approx(0.5 * m_eff * 0.15**2, rel=1e-9)
        assert kt / kn == pytest.approx(3 * (1 - m.poisson) / (2 - m.poisson))
        gamma = springs["gamman"][i][j] * m_eff  # LIGGGHTS multiplies by the effective mass

        def rhs(t, y):
            return [y[1], -(kn * y[0] + gamma * y[1]) / m_eff]

        leave = lambda t, y: y[0]  # noqa: E731
        leave.terminal, leave.direction = True, -1
        sol = solve_ivp(rhs, (0, 1), [0.0, 0.15], events=leave, rtol=1e-10, atol=1e-14, max_step=1e-5)
        assert -sol.y_events[0][0][1] / 0.15 == pytest.approx(0.4, rel=1e-4)
        assert springs["gammat"][i][j] / springs["gamman"][i][j] == pytest.approx(np.sqrt(kt / kn))
    half = hooke_stiffness(column_spec(0.4, material={"normal": "hooke/stiffness", "kt_over_kn": 2 / 7}))
    assert half["kt"][0][0] / half["kn"][0][0] == pytest.approx(2 / 7)


def test_hooke_settings_need_the_hooke_model_and_enter_the_deck():
    from dem.errors import InputError
    from dem.liggghts.stage import deck_context

    with pytest.raises(InputError, match="hooke_velocity applies only with normal=hooke/stiffness"):
        column_spec(0.4, material={"hooke_velocity": 0.2})
    assert "normal" not in column_spec(0.4).normalised()["material"]  # Hertz runs keep their names
    spec = column_spec(0.4, material={"normal": "hooke/stiffness"})
    ctx = {**golden_context("collapse"), **{k: v for k, v in deck_context(spec, "t").items()
                                            if k in ("mat", "contact_model", "springs")}}
    deck = render("collapse.lmp.j2", ctx)
    assert "pair_style      gran model hooke/stiffness tangential history" in deck
    for key in ("kn", "kt", "gamman", "gammat"):
        assert f"property/global {key} peratomtypepair 3" in deck
    assert deck.count("gran model hooke/stiffness") == 1 + deck.count("fix walls")


def test_paper_preset_material_is_refined_not_replaced_by_overrides():
    spec = column_spec(0.4, preset="paper", material={"friction": 0.8})
    assert spec.material.youngs == 1.0e8 and spec.material.friction == 0.8
    assert column_spec(0.4, preset="paper", material={"youngs": 1e7}).material.youngs == 1e7
    assert column_spec(0.4).material.youngs == 1e7 and column_spec(0.4).dt_fraction == 0.2


def _walls_at_end(deck: str) -> tuple[set, list]:
    """(the mesh fixes still defined at the end of ``deck``, the meshes of its last wall fix)."""
    meshes, walls = set(), []
    for line in deck.splitlines():
        words = line.split()
        if len(words) >= 4 and words[0] == "fix" and words[3] == "mesh/surface":
            meshes.add(words[1])
        elif words[:1] == ["unfix"]:
            meshes.discard(words[1])
        elif len(words) >= 4 and words[0] == "fix" and words[3] == "wall/gran":
            walls = words[words.index("meshes") + 1:]
    return meshes, walls


@pytest.mark.parametrize("case", ["instant", "lift", "kept", "instant-wide", "kept-wide", "lift-fresh", "kept-fresh"])
def test_a_resume_deck_has_the_meshes_and_walls_the_run_had_at_its_checkpoints(tmp_path, monkeypatch, case):
    """The contact histories of the walls are in the checkpoint under the IDs of the mesh and wall
    fixes that stood when it was written; the resume deck must define those, the lifted tube aside
    (it is in no wall), and vibrate the same plate; its h0 is the one given, and it writes its own series."""
    from dem.liggghts.collapse import Collapse

    monkeypatch.delenv("DEM_TEMPLATES", raising=False)
    spec = column_spec(0.4)
    prep = finished_fake_prep(spec, tmp_path)
    removal, *rest = case.split("-")
    own = {"plate_half_width": 0.2} if "wide" in rest else {"tangential": "no_history"} if "fresh" in rest else {}
    stage = Collapse(prep.path, spec, 2.0, tube_removal=removal, collapse_set=own)
    run = stage.run_dir()
    ctx, _ = stage.context(run)
    fresh = render("collapse.lmp.j2", ctx)
    resume = render("collapse.lmp.j2", {**ctx, "restart": "checkpoint.999.restart",
                                        "resume": {"step": 999, "h0": "0.0081234567"}})
    meshes, walls = _walls_at_end(fresh)
    r_meshes, r_walls = _walls_at_end(resume)
    assert r_walls == walls and set(walls) <= r_meshes
    assert r_meshes == (meshes - {"tube"} if removal == "lift" else meshes) - ({"tube_fresh"} if removal == "lift" else set())
    shake = [line for line in fresh.splitlines() if line.startswith("fix shake")]
    assert shake and shake == [line for line in resume.splitlines() if line.startswith("fix shake")]
    assert "read_restart    checkpoint.999.restart" in resume and "variable h0 equal 0.0081234567" in resume
    assert "h_phase.resume.txt" in resume and "h_phase.resume.txt" not in fresh
    for word in ("change_box", "fix lift", "compute contacts", "run 0"):
        assert word not in resume


@pytest.mark.parametrize("other", [{"chunk_periods": 10}, {"stop_fraction": 0.1}, {"ramp_periods": 4},
                                   {"material": {"youngs": 1e8}}])
def test_a_collapse_refuses_a_column_spec_other_than_its_preparations(tmp_path, monkeypatch, other):
    """The run name of a collapse carries its preparation's name, Gamma, the record and its own
    settings; a spec that differs from the preparation's in anything else would simulate another
    collapse under that name.  The record length and the collapse's own settings may differ."""
    from dem.errors import InputError
    from dem.liggghts.collapse import Collapse

    monkeypatch.delenv("DEM_TEMPLATES", raising=False)
    spec = column_spec(0.4)
    prep = finished_fake_prep(spec, tmp_path)
    before = sorted(p.name for p in prep.path.iterdir())
    key = next(iter(other["material"])) if "material" in other else next(iter(other))
    with pytest.raises(InputError, match=rf"must be its preparation's, but differs in {key} "):
        Collapse(prep.path, column_spec(0.4, **other), 2.0).run_dir()
    assert sorted(p.name for p in prep.path.iterdir()) == before  # nothing written
    Collapse(prep.path, column_spec(0.4, t_collapse=7.0), 2.0, collapse_set={"friction": 0.7}).run_dir()
