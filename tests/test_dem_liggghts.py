"""Decks run by the real LIGGGHTS binary (marker ``liggghts``; never skipped in CI)."""
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dem.errors import InputError
from dem.liggghts.collapse import collapse
from dem.liggghts.preparation import prepare
from dem.liggghts.results import PreparationResult
from dem.liggghts.specs import column_spec
from dem.liggghts.runner import LiggghtsRunError
from postprocess.vtk import DumpError, read_ave_time, read_frame

pytestmark = pytest.mark.liggghts

if os.environ.get("CI") and shutil.which("liggghts") is None:
    raise RuntimeError("CI must install liggghts: these tests are never skipped there")

TINY = dict(t_prep=2 / 30, t_settle=0.02, t_rest=1 / 30, t_collapse=4 / 30, ramp_periods=2, column_height=0.006,
            tube_diameter=0.018, plate_half_width=0.04)


def tiny_spec(seed=3, **kw):
    return column_spec(0.4, seed=seed, preset="quick", **{**TINY, **kw})


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    if shutil.which("liggghts") is None:
        pytest.skip("liggghts is not installed (make test installs it)")
    root = tmp_path_factory.mktemp("runs")
    spec = tiny_spec()
    return spec, root, prepare(spec, root)


@pytest.fixture(scope="module")
def collapsed(prepared):
    spec, root, prep = prepared
    return collapse(prep.run_dir, spec, 2.5, dump_periods=2)


def test_prepare_deck_runs_and_fills_the_tube(prepared):
    spec, root, prep = prepared
    assert prep.bodies == prep.bodies_inserted > 10
    assert prep.lost_bodies == 0
    # filled to the target height, not to a body count
    assert 0.8 * prep.column_height_target < prep.column_height < 1.6 * prep.column_height_target
    assert 0.03 < prep.phi_f < 0.4
    # <N> of the column is the mean of its histogram, over every body
    hist = {int(k): v for k, v in prep.N_hist_dem.items()}
    assert sum(hist.values()) == prep.bodies
    assert prep.N_mean_dem == pytest.approx(sum(k * v for k, v in hist.items()) / prep.bodies, rel=1e-12)
    assert prep.steps % prep.steps_per_period == 0
    assert "LIGGGHTS-PUBLIC 3.8.0" in prep.software["liggghts"]
    assert json.loads(Path(prep.run_dir, "params.json").read_text())["kind"] == "prepare"
    # the typed record is result.json, key for key, in the order the stage has always written it
    on_disk = json.loads(Path(prep.run_dir, "result.json").read_text())
    assert list(on_disk) == list(prep.to_json()) and prep.extra == {}
    assert PreparationResult.load(prep.run_dir) == prep


def test_collapse_deck_runs_and_reports_the_contract_keys(collapsed, prepared):
    for key in ("lw", "gamma", "f", "tau", "tau_ci", "beta", "beta_ci", "floor", "t50", "model", "collapsed",
                "phi_f", "bodies", "lost_bodies", "N_mean_dem", "sim_seconds", "wall_seconds", "run_dir"):
        assert key in collapsed.to_json(), key
    assert collapsed.gamma == 2.5 and collapsed.bodies == prepared[2].bodies
    # the model reported is the one with the smaller AICc, and the floor is given for it only
    assert collapsed.model == min(collapsed.aicc, key=collapsed.aicc.get)
    assert (collapsed.floor is not None) == (collapsed.model == "floor")
    assert collapsed.time_origin == "vibration start"


def test_refit_from_h_csv_reproduces_the_run_and_reads_the_old_time_origin(collapsed, tmp_path):
    """Reports refit every collapse from its h.csv: that must give the run's own
    fit, and a run written with t from the end of the ramp is shifted back."""

    import pandas as pd

    from postprocess.collapse import load_collapse

    h, fit = load_collapse(collapsed.run_dir)
    assert h.t.iloc[0] > 0 and fit["tau_fit"] == pytest.approx(collapsed.tau_fit, rel=1e-9)
    old = tmp_path / "old"
    shutil.copytree(collapsed.run_dir, old, ignore=shutil.ignore_patterns("frames"))
    ramp = json.loads((old / "timing.json").read_text())["ramp"]
    table = pd.read_csv(old / "h.csv")
    table["t"] -= ramp
    table.to_csv(old / "h.csv", index=False)
    res = json.loads((old / "result.json").read_text())
    (old / "result.json").write_text(json.dumps({**res, "t_from_ramp_end": True}))
    h_old, fit_old = load_collapse(old)
    assert np.allclose(h_old.t, h.t) and fit_old["tau_fit"] == pytest.approx(fit["tau_fit"], rel=1e-9)


def test_h_from_dumps_matches_liggghts_own_output(collapsed, prepared):
    spec = prepared[0]
    run = collapsed.run_dir
    phase = read_ave_time(os.path.join(run, "h_phase.txt"))
    by_step = {int(s): h for s, h, _ in phase}
    frames = sorted(os.listdir(os.path.join(run, "frames")))
    frames = [f for f in frames if f.startswith("f_") and f.endswith(".vtu")]
    assert len(frames) >= 3
    checked = 0
    for name in frames:
        step = int(name[2:-4])
        if step in by_step:
            _, cen = read_frame(os.path.join(run, "frames", name)).body_centroids()
            # LIGGGHTS's centre of mass is of the sphere union, ours the mean sphere centre
            assert cen[:, 2].mean() == pytest.approx(by_step[step], abs=0.02 * spec.D)
            checked += 1
    assert checked >= 3


def test_rerun_is_skipped_and_a_corrupted_record_is_reported(prepared, tmp_path):
    spec, root, prep = prepared
    again = prepare(spec, root)
    assert again == prep  # read back, not recomputed
    params = Path(prep.run_dir, "params.json")
    saved = params.read_text()
    try:
        params.write_text('{"kind": "prepare", "spec": {"lw": 9}}')
        with pytest.raises(InputError, match="params.json does not match"):
            prepare(spec, root)
    finally:
        params.write_text(saved)


def test_a_liggghts_error_names_the_run_and_exit_code(prepared, tmp_path):
    spec, root, prep = prepared
    (tmp_path / "collapse.lmp.j2").write_text("units si\nnot_a_command 1 2 3\n")
    with pytest.raises(LiggghtsRunError, match=r"collapse-g1\.500-.*exited with code [1-9].*ERROR") as err:
        collapse(prep.run_dir, spec, 1.5, template_dir=str(tmp_path))
    # and the run directory says so: the step, the exit code, the error line
    failed = json.loads(next(Path(prep.run_dir).glob("collapse-g1.500-*/failed.json")).read_text())
    assert failed["step"] == "collapse: execute" and failed["exit_code"] == err.value.returncode != 0
    assert "ERROR" in failed["error"] and failed["type"] == "LiggghtsRunError"


def test_missing_and_truncated_dumps_are_reported(collapsed, tmp_path):
    with pytest.raises(DumpError, match="missing"):
        read_frame(tmp_path / "none.vtu")
    frames = os.path.join(collapsed.run_dir, "frames")
    name = sorted(f for f in os.listdir(frames) if f.endswith(".vtu"))[-1]
    text = Path(frames, name).read_text()
    bad = tmp_path / "cut.vtu"
    bad.write_text(text[: len(text) // 2])
    with pytest.raises(DumpError, match="truncated"):
        read_frame(bad)


def test_cli_prepares_collapses_and_plots(tmp_path):
    import subprocess
    import sys

    sets = []
    for k, v in {**TINY, "column_height": 0.004}.items():
        sets += ["--set", f"{k}={v}"]
    out = subprocess.run([sys.executable, "-m", "dem.cli", "column", "collapse", "--lw", "0.3", "--seed", "4",
                          "--gamma", "2,3", "--root", str(tmp_path), *sets],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    lines = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    assert [r["gamma"] for r in lines] == [2.0, 3.0]
    prep = next(tmp_path.glob("prep-*"))
    for png in ("collapse.png", "column_before.png"):
        assert (prep / png).stat().st_size > 5000
    assert len(list(prep.glob("collapse-*/column_after.png"))) == 2
    assert len(list(prep.glob("collapse-*/frames.pvd"))) == 2
    # a second call reuses everything: no new LIGGGHTS run
    logs = sorted(p.stat().st_mtime_ns for p in prep.glob("**/log.liggghts"))
    again = subprocess.run([sys.executable, "-m", "dem.cli", "column", "collapse", "--lw", "0.3", "--seed", "4",
                            "--gamma", "2,3", "--root", str(tmp_path), *sets],
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0
    assert sorted(p.stat().st_mtime_ns for p in prep.glob("**/log.liggghts")) == logs


def test_a_blow_up_is_an_error(tmp_path):
    from dem.liggghts.runner import LiggghtsOutputError, LiggghtsRunError

    from dataclasses import replace

    # four Rayleigh times per step: unstable, and refused by column_spec (dt_fraction <= 0.3); the
    # output checks must still catch it, so the spec is made past the validation
    spec = replace(tiny_spec(seed=8), dt_fraction=4.0)
    with pytest.raises((LiggghtsOutputError, LiggghtsRunError), match="blow-up|lost|ERROR"):
        prepare(spec, tmp_path)


def test_reference_bed_deck_runs(tmp_path):
    from dem import io
    from dem.liggghts.deck import render
    from dem.liggghts.runner import execute
    from dem.liggghts.stage import deck_context, prime_seed

    spec = tiny_spec()
    ctx = deck_context(spec, "bed")
    ctx["seeds"] = ctx["seeds"] + [prime_seed(7)]
    L = 10 * spec.D
    ctx.update({"restart": None, "box": {"xlo": 0.0, "xhi": L, "ylo": 0.0, "yhi": L, "zlo": -0.001, "zhi": 2 * L},
                "n_spheres": 100, "diameter": spec.D, "settle_steps": 100, "steps": 100, "dump_out": "bed.vtu"})
    io.write_text(tmp_path / "bed.in", render("reference_bed.lmp.j2", ctx))
    execute(tmp_path, "bed.in")
    import meshio

    assert len(meshio.read(tmp_path / "bed.vtu").points) == 100


def test_a_run_over_its_time_limit_is_stopped(prepared):
    spec, root, prep = prepared
    with pytest.raises(LiggghtsRunError, match="timed out after 0.5 s"):
        collapse(prep.run_dir, spec, 1.25, t_collapse=5.0, timeout=0.5)
    failed = json.loads(next(Path(prep.run_dir).glob("collapse-g1.250-*/failed.json")).read_text())
    assert failed["signal"] == "SIGTERM" and failed["step"] == "collapse: execute"


def test_rolling_resistance_and_flat_sections_run_in_liggghts(tmp_path):
    """The binary accepts EPSD2 rolling resistance on multisphere clumps and a
    flat (two-chain) section; both give a column and a collapse."""
    spec = tiny_spec(seed=4, material={"rolling_friction": 0.2}, section_width=2.0)
    prep = prepare(spec, tmp_path)
    assert prep.bodies > 5 and prep.lost_bodies == 0
    from dem.liggghts.clump import sphere_chain

    n_round = len(sphere_chain(spec.shape, spec.D))
    assert 2 * n_round - 2 <= prep.spheres_per_body <= 2 * n_round + 4  # inner and outer chains differ in length
    deck = Path(prep.run_dir, "prepare.in").read_text()
    assert "rolling_friction epsd2" in deck and "coefficientRollingFriction" in deck
    res = collapse(prep.run_dir, spec, 2.0)
    assert res.bodies == prep.bodies and np.isfinite(res.tau_fit)


def test_preparation_tops_up_to_the_target_height_and_records_its_series(tmp_path):
    # a pour calibrated far too low (phi_prep 0.04) must be topped up to the target height
    spec = tiny_spec(seed=5, phi_prep=0.04, height_tolerance=0.1, t_topup=2 / 30, max_topups=3,
                     prep_dump_periods=1)
    prep = prepare(spec, tmp_path)
    run = Path(prep.run_dir)
    assert prep.topups >= 1
    assert prep.height_ok and abs(prep.height_ratio - 1) <= 0.1
    assert prep.aspect_ratio == pytest.approx(prep.column_height / spec.tube_diameter)
    assert len(prep.vib_start_steps) == 1 + prep.topups
    # the pour reached its count, and the top-ups added to it
    assert prep.pour_count > 0 and prep.bodies_poured == prep.pour_count < prep.bodies_inserted
    series = pd.read_csv(run / "prep_series.csv")
    assert series.loc[series["t"] <= 0, "bodies"].iloc[-1] == prep.bodies_poured
    assert series["bodies"].iloc[-1] == prep.bodies
    assert series["t"].iloc[0] < 0 < series["t"].iloc[-1]  # the pour, then the shaking
    assert 0 < series["phi"].iloc[-1] < 0.5
    assert len(list((run / "prep_frames").glob("p_*.vtu"))) >= 3


def test_contact_record_lists_every_clump_contact_with_body_ids(prepared):
    from postprocess.contacts import ContactStatistics, contact_files, read_contact_dump

    spec, root, prep = prepared
    every = 20
    res = collapse(prep.run_dir, spec, 3.0, dump_periods=2, contacts={"windows": [[0, 2 / 30]], "every": every})
    files = contact_files(res.run_dir)
    assert len(files) == 2 * spec.steps_per_period // every
    n_sph = prep.spheres_per_body
    rows = np.concatenate([read_contact_dump(f)[1] for f in files])
    assert len(rows) > 0 and (rows[:, 12] > 0).all()
    # ms_id: the bodies of the two spheres (atom ids are consecutive per body)
    assert np.array_equal(rows[:, 13], (rows[:, 0] - 1) // n_sph + 1)
    assert np.array_equal(rows[:, 14], (rows[:, 1] - 1) // n_sph + 1)
    assert (rows[:, 13] != rows[:, 14]).all()  # no contacts inside a body
    m = spec.material
    cs = ContactStatistics(m.friction, spec.D / 2, m.youngs, m.poisson, every, spec.dt).compute(
        read_contact_dump(f) for f in files)
    # LIGGGHTS rescales sliding springs to mu |F_n|: ratios above 1 only by the motion within a step
    assert np.percentile(cs.spring_ratio(rows), 99) < 1.2
    # Gamma = 3 from the first period: some contacts slide, and bodies in contact move along each other's chain
    assert cs.coulomb_fraction > 0 and cs.handovers > 0
    # the same run without a record has another name: ordinary runs keep theirs
    assert Path(res.run_dir).name != Path(collapse(prep.run_dir, spec, 3.0, dump_periods=2).run_dir).name


def test_a_z_column_prepares_and_collapses_in_liggghts(tmp_path):
    spec = tiny_spec(shape={"shape": "z"}, tube_diameter=0.022)
    prep = prepare(spec, tmp_path)
    run = Path(prep.run_dir)
    assert run.name.startswith("prep-z-lw0.400-s3-")
    assert prep.bodies == prep.bodies_inserted > 10 and prep.lost_bodies == 0
    # the pose fit (checked to 1e-3 D inside read_prepared) placed every z; its entanglements use
    # the z's two triangles, so the count differs from the u's on the same pour (seed 3)
    u = prepare(tiny_spec(), tmp_path / "u")
    assert prep.N_mean_dem > 0 and u.N_mean_dem > 0 and prep.N_mean_dem != u.N_mean_dem
    res = collapse(prep.run_dir, spec, 2.5, dump_periods=2)
    assert res.bodies == prep.bodies and res.lost_bodies == 0


def test_a_collapse_of_its_own_settings_runs_on_the_same_preparation(prepared):
    """f, friction and the tangential model set for the collapse only: LIGGGHTS takes them from
    the restart's preparation; the vibration starts on a whole period of the new frequency."""
    spec, root, prep = prepared
    before = Path(prep.run_dir, "result.json").read_text()
    own = {"f": 20, "tangential": "no_history", "friction": 0.7}
    res = collapse(prep.run_dir, spec, 2.0, dump_periods=2, collapse_set=own)
    run = Path(res.run_dir)
    plain = Path(collapse(prep.run_dir, spec, 2.0, dump_periods=2).run_dir)
    assert run.parent == plain.parent == Path(prep.run_dir) and run.name != plain.name
    assert res.f == 20.0 and res.collapse_set == {"f": 20.0, "friction": 0.7, "tangential": "no_history"}
    assert json.loads((run / "params.json").read_text())["set"] == res.collapse_set
    assert Path(prep.run_dir, "result.json").read_text() == before  # the preparation is untouched
    deck = (run / "collapse.in").read_text()
    assert "pair_style      gran model hertz tangential no_history" in deck and "0.7 0.5 0.5" in deck
    tm = json.loads((run / "timing.json").read_text())
    spp20 = column_spec(0.4, seed=3, preset="quick", **{**TINY, "f": 20}).steps_per_period
    assert tm["steps_per_period"] == spp20 and tm["t0_step"] % spp20 == 0
    wait = tm["t0_step"] - prep.steps
    assert 0 < wait < spp20 and f"run {wait}" in deck  # the freed column waits for the next whole period
    phase = read_ave_time(run / "h_phase.txt")
    assert phase[phase[:, 0] >= tm["t0_step"]][0, 0] == tm["t0_step"]
    # the phase samples fall once per period of the new frequency, from the vibration start
    steps = phase[phase[:, 0] >= tm["t0_step"], 0]
    assert (np.diff(np.unique(steps)) == spp20).all()
    assert res.sim_seconds == pytest.approx(tm["collapse_steps"] * tm["dt"])
    h = pd.read_csv(run / "h.csv")
    assert np.isfinite(h["h_phase_over_h0"]).all() and h["h_phase_over_h0"].iloc[0] == pytest.approx(1, abs=0.05)


def test_a_collapse_with_constant_springs_runs_on_a_hertz_preparation(prepared):
    """model hooke/stiffness (the ratcheting hypothesis) restarts a Hertz-prepared packing: LIGGGHTS reads
    the springs' tables, and the freed column stands (h/h0 near 1 after the ramp)."""
    spec, root, prep = prepared
    res = collapse(prep.run_dir, spec, 1.5, dump_periods=2, collapse_set={"normal": "hooke/stiffness"})
    run = Path(res.run_dir)
    assert res.collapse_set == {"normal": "hooke/stiffness"}
    deck = (run / "collapse.in").read_text()
    assert "pair_style      gran model hooke/stiffness tangential history" in deck
    assert "property/global kn peratomtypepair 3" in deck
    h = pd.read_csv(run / "h.csv")
    assert np.isfinite(h["h_phase_over_h0"]).all() and h["h_phase_over_h0"].iloc[0] == pytest.approx(1, abs=0.05)


def test_a_collapse_on_a_wider_plate_grows_the_domain_and_keeps_the_bodies(prepared):
    """plate_half_width set for the collapse only: a plate of its own in a domain grown to hold it
    (fresh plate mesh); a narrower plate than the preparation's is a one-line error."""
    spec, root, prep = prepared
    wide = 2 * spec.plate_half_width
    res = collapse(prep.run_dir, spec, 2.0, dump_periods=2, collapse_set={"plate_half_width": wide})
    run = Path(res.run_dir)
    deck = (run / "collapse.in").read_text()
    assert f"change_box      all x final {-1.05 * wide} {1.05 * wide}" in deck
    assert "fix shake all move/mesh mesh plate_wide" in deck
    assert res.lost_bodies == 0
    h = pd.read_csv(run / "h.csv")  # the column stands on the new plate when the vibration starts
    assert h["h_phase_over_h0"].iloc[0] == pytest.approx(1, abs=0.05)
    xs = [float(line.split()[1]) for line in (run / "plate_wide.stl").read_text().splitlines()
          if line.strip().startswith("vertex")]
    assert max(xs) == pytest.approx(wide)
    before = sorted(p.name for p in Path(prep.run_dir).iterdir())
    with pytest.raises(InputError, match="plate_half_width must be >= the preparation's"):
        collapse(prep.run_dir, spec, 2.0, dump_periods=2, collapse_set={"plate_half_width": spec.plate_half_width / 2 + 0.01})
    assert sorted(p.name for p in Path(prep.run_dir).iterdir()) == before  # nothing written


def _interrupt_after_checkpoint(run_once, run_glob, min_step):
    """Run ``run_once`` in a thread and interrupt it (stop_all, as Ctrl-C does) once its run holds a
    checkpoint at step >= ``min_step(run_dir)``; the exception it raised."""
    import threading
    import time

    from dem.liggghts.checkpoint import latest_checkpoint
    from dem.liggghts.runner import stop_all

    raised = []

    def work():
        try:
            run_once()
        except BaseException as exc:  # noqa: B036 - the interruption is what is tested
            raised.append(exc)

    t = threading.Thread(target=work)
    t.start()
    while t.is_alive():
        runs = list(run_glob())
        step = latest_checkpoint(runs[0]) if runs else None
        if step is not None and step >= min_step(runs[0]):
            stop_all(KeyboardInterrupt())
            break
        time.sleep(0.05)
    t.join(60)
    assert raised, "the collapse finished before it could be interrupted"
    return raised[0]


def _timing(run_dir):
    return json.loads((run_dir / "timing.json").read_text())


@pytest.mark.parametrize("tube_removal, own, corrupt", [("instant", {}, True), ("kept", {"plate_half_width": 0.08}, False)],
                         ids=["instant-newest-checkpoint-corrupt", "kept-wide-plate"])
def test_an_interrupted_collapse_resumes_from_its_checkpoint(prepared, tmp_path, tube_removal, own, corrupt):
    """Writing checkpoints leaves h(t) bit for bit as it is without.  A collapse interrupted after a
    checkpoint resumes from it when run again: its h(t) up to the
    checkpoint is the interrupted attempt's, bit for bit as an uninterrupted run's; the resumed state is
    the checkpointed one (h at the resume step as the uninterrupted run's); after it the two runs part
    only as granular restarts do (LIGGGHTS: velocities at full, not half, steps), < 1 % in the first
    period; the record is whole (every period, every frame once), and no checkpoint is left.  Two
    checkpoints are kept: when the newest is unreadable (a crash while it was written), the resume
    from it fails, and the next run resumes from the one before."""
    from dem.liggghts.checkpoint import checkpoint_path, checkpoint_steps, read_series
    from dem.store import RunDir

    spec, _, prep = prepared
    kw = dict(t_collapse=28 / 30, dump_periods=2, tube_removal=tube_removal, collapse_set=own,
              checkpoint_every=5 / 30)  # 6 chunks of 5 periods, a checkpoint after each of the first 5
    copies = []
    for name in ("reference", "resumed", "plain"):  # the same prepared column, three times
        dst = tmp_path / name / Path(prep.run_dir).name
        shutil.copytree(prep.run_dir, dst, ignore=shutil.ignore_patterns("collapse-*", "run.lock"))
        copies.append(dst)
    ref = collapse(copies[0], spec, 2.5, **kw)
    plain = collapse(copies[2], spec, 2.5, **{**kw, "checkpoint_every": 0})
    assert np.array_equal(read_ave_time(Path(ref.run_dir) / "h_phase.txt"),
                          read_ave_time(Path(plain.run_dir) / "h_phase.txt"))  # checkpoints change nothing
    exc = _interrupt_after_checkpoint(lambda: collapse(copies[1], spec, 2.5, **kw),
                                      lambda: copies[1].glob("collapse-g2.500-*"),
                                      lambda d: _timing(d)["t0_step"] + 3 * 5 * _timing(d)["steps_per_period"])
    assert isinstance(exc, KeyboardInterrupt)
    run_dir = next(copies[1].glob("collapse-g2.500-*"))
    assert not (run_dir / "result.json").exists()
    kept = checkpoint_steps(run_dir)
    assert len(kept) == 2  # the newest and the one before
    outcomes = ["interrupted", "done"]
    if corrupt:
        checkpoint_path(run_dir, kept[-1]).write_bytes(b"cut short")
        with pytest.raises(LiggghtsRunError):
            collapse(copies[1], spec, 2.5, **kw)
        outcomes = ["interrupted", "failed", "done"]
    res = collapse(copies[1], spec, 2.5, **kw)
    assert Path(res.run_dir) == run_dir
    assert [a["outcome"] for a in RunDir(run_dir).attempts()] == outcomes
    tm = json.loads((run_dir / "timing.json").read_text())
    step = tm["resumed_from"][-1]
    assert tm["resumed_from"] == ([kept[-1]] if corrupt else []) + [kept[0] if corrupt else kept[-1]]
    assert res.resumed_from == tm["resumed_from"]
    assert tm["h0"] == float(re.search(r"^DEM_H0 (\S+)", (Path(ref.run_dir) / "log.liggghts").read_text(),
                                        flags=re.M).group(1))  # as the first attempt measured it
    spp = tm["steps_per_period"]
    assert (step - tm["t0_step"]) % (5 * spp) == 0 and step < tm["t0_step"] + tm["collapse_steps"]
    assert (run_dir / "resume.in").exists() and (run_dir / f"log.to{step}.liggghts").exists()
    ref_dir = Path(ref.run_dir)
    for name in ("h_phase", "h_mean"):
        a, b = read_series(ref_dir, name, None), read_series(run_dir, name, step)
        assert a[:, 0].tolist() == b[:, 0].tolist()  # every period, once
        before = a[:, 0] <= step
        assert np.array_equal(a[before], b[before])
    at = read_ave_time(run_dir / "h_phase.resume.txt")
    ref_phase = read_ave_time(ref_dir / "h_phase.txt")
    assert at[0, 0] == step and at[0, 1] == ref_phase[ref_phase[:, 0] == step][0, 1]
    mean_a, mean_b = read_ave_time(ref_dir / "h_mean.txt"), read_series(run_dir, "h_mean", step)
    first = mean_a[:, 0] == step + spp
    assert abs(mean_b[first][0, 1] / mean_a[first][0, 1] - 1) < 0.01
    assert sorted(p.name for p in (ref_dir / "frames").iterdir()) == sorted(p.name for p in (run_dir / "frames").iterdir())
    assert not list(run_dir.glob("checkpoint*")) and not list(run_dir.glob("restart_forced_*"))
    assert res.sim_seconds == ref.sim_seconds and res.lost_bodies == ref.lost_bodies == 0
    assert len(pd.read_csv(run_dir / "h.csv")) == len(pd.read_csv(ref_dir / "h.csv"))


def test_a_collapse_whose_liggghts_run_finished_is_read_not_run_again(prepared, tmp_path):
    """Interrupted after LIGGGHTS ended (DEM_STOP logged) but before its record was written: the
    next run reads the outputs, and runs nothing; after a failed attempt it runs again (from the
    start: this short record has no checkpoint)."""
    spec, _, prep = prepared
    dst = tmp_path / Path(prep.run_dir).name
    shutil.copytree(prep.run_dir, dst, ignore=shutil.ignore_patterns("collapse-*", "run.lock"))
    first = collapse(dst, spec, 2.5, dump_periods=2)
    run_dir = Path(first.run_dir)
    (run_dir / "result.json").unlink()
    stamp = (run_dir / "stdout.txt").stat().st_mtime_ns
    again = collapse(dst, spec, 2.5, dump_periods=2)
    assert (run_dir / "stdout.txt").stat().st_mtime_ns == stamp  # LIGGGHTS did not run
    assert again.t50 == first.t50 and again.sim_seconds == first.sim_seconds
    # but after a failed attempt (outputs that could not be read, say) the outputs are made again
    from dem.store import RunDir

    (run_dir / "result.json").unlink()
    RunDir(run_dir).mark_failed(ValueError("h(t) output truncated"))
    third = collapse(dst, spec, 2.5, dump_periods=2)
    assert (run_dir / "stdout.txt").stat().st_mtime_ns != stamp
    assert third.t50 == first.t50  # the same seed, the same run


def test_an_interrupted_preparation_resumes_from_its_checkpoint(tmp_path):
    """A preparation checkpoints its first shaking without changing it (the column bit for bit as
    without checkpoints).  Interrupted after a checkpoint, with the newest checkpoint then cut short,
    it resumes (after one failed attempt) from the one before: the pour is not run again, the series
    and frames up to the resume step are the uninterrupted run's, the resumed state is the
    checkpointed one, and the top-ups after it run; the record reads the whole trajectory's log."""
    from dem.liggghts.checkpoint import checkpoint_path, checkpoint_steps, read_series
    from dem.store import RunDir
    from dem.liggghts.runner import LiggghtsRunError

    # a pour far too low, topped up after the shaking; 30 periods of shaking = 6 chunks of 5 periods
    spec = tiny_spec(seed=5, t_prep=28 / 30, phi_prep=0.04, height_tolerance=0.1, t_topup=2 / 30, max_topups=3,
                     prep_dump_periods=1)
    ref = prepare(spec, tmp_path / "reference", checkpoint_every=5 / 30)
    plain = prepare(spec, tmp_path / "plain", checkpoint_every=0)
    ref_dir, plain_dir = Path(ref.run_dir), Path(plain.run_dir)
    assert np.array_equal(read_frame(ref_dir / "column.vtu").points, read_frame(plain_dir / "column.vtu").points)
    assert (ref_dir / "prep_series.txt").read_text() == (plain_dir / "prep_series.txt").read_text()
    assert ref.topups >= 1 and ref.resumed_from == []
    assert not list(ref_dir.glob("checkpoint*"))

    def after_three_chunks(d):
        m = re.search(r"^DEM_VIB_START (\d+)", (d / "log.liggghts").read_text(), flags=re.M)
        return int(m.group(1)) + 3 * 5 * spec.steps_per_period if m else 10**12

    root = tmp_path / "resumed"
    exc = _interrupt_after_checkpoint(lambda: prepare(spec, root, checkpoint_every=5 / 30),
                                      lambda: root.glob("prep-*"), after_three_chunks)
    assert isinstance(exc, KeyboardInterrupt)
    run_dir = next(root.glob("prep-*"))
    kept = checkpoint_steps(run_dir)
    assert len(kept) == 2 and not (run_dir / "result.json").exists()
    checkpoint_path(run_dir, kept[-1]).write_bytes(b"cut short")
    with pytest.raises(LiggghtsRunError):
        prepare(spec, root, checkpoint_every=5 / 30)
    res = prepare(spec, root, checkpoint_every=5 / 30)
    attempts = RunDir(run_dir).attempts()
    assert [a["outcome"] for a in attempts] == ["interrupted", "failed", "done"]
    # the cost of the column is every attempt's (the interrupted one made most of it)
    assert all(a["seconds"] > 0 for a in attempts) and attempts[-1]["seconds"] >= res.wall_seconds
    assert res.wall_seconds_total == pytest.approx(attempts[0]["seconds"] + attempts[1]["seconds"]
                                                      + res.wall_seconds)
    assert ref.wall_seconds_total == ref.wall_seconds  # one attempt
    step = kept[0]
    assert res.resumed_from == [kept[-1], step]
    assert (run_dir / "resume.in").exists() and (run_dir / f"log.to{step}.liggghts").exists()
    # the pour and the start of the shaking were not run again
    assert res.bodies_poured == ref.bodies_poured and res.vib_start_steps[0] == ref.vib_start_steps[0]
    assert res.topups >= 1 and len(res.vib_start_steps) == 1 + res.topups
    assert res.height_ok and res.lost_bodies == 0
    a, b = read_ave_time(ref_dir / "prep_series.txt"), read_series(run_dir, "prep_series", step)
    before = a[:, 0] <= step
    assert np.array_equal(a[before], b[b[:, 0] <= step])
    assert np.all(np.diff(b[:, 0]) > 0)  # every period once
    at = read_ave_time(run_dir / "prep_series.resume.txt")
    assert at[0, 0] == step and np.array_equal(at[0], a[a[:, 0] == step][0])  # the checkpointed state
    series = pd.read_csv(run_dir / "prep_series.csv")
    assert series["bodies"].iloc[-1] == res.bodies and len(series) == len(b[b[:, 2] > 0])
    def frame_steps(d):
        return sorted(int(p.stem[2:]) for p in (d / "prep_frames").glob("p_*.vtu"))

    frames, ref_frames = frame_steps(run_dir), frame_steps(ref_dir)
    upto = [k for k in ref_frames if k <= step]
    assert frames[:len(upto)] == upto and len(set(frames)) == len(frames) and frames[-1] > step
    assert not list(run_dir.glob("checkpoint*")) and not list(run_dir.glob("restart_forced_*"))
    # the resumed column collapses like any other
    assert collapse(res.run_dir, spec, 2.5, dump_periods=2).bodies == res.bodies


def test_the_pour_reaches_its_count_when_the_pile_grows_into_the_insertion_region(tmp_path):
    """insert/pack counts the bodies already in its region towards particles_in_region; a pour whose
    loose pile outgrows the expected height (a loose-packing guess far too high here) reached the
    region's bottom and stopped short of its count (63 of 74 bodies before the fix).  The region now
    starts above the pile, so the pour reaches its count."""
    spec = tiny_spec(phi_prep=0.4, phi_guess=0.6)
    prep = prepare(spec, tmp_path)
    log = (Path(prep.run_dir) / "log.liggghts").read_text()
    bottoms = [float(v) for v in re.findall(r"^DEM_WAVE (\S+)", log.split("DEM_VIB_START")[0], flags=re.M)]
    assert len(bottoms) >= 3 and max(bottoms) > bottoms[0] + spec.D  # the region rose above the pile
    assert prep.bodies_poured == prep.pour_count == prep.bodies_inserted
