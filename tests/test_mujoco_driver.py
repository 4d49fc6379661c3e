"""The MuJoCo collapse's engine process (dem.mujoco.driver): checkpoints and resume, frames,
contacts at the Coulomb limit, progress lines."""
import json
import math
import signal
import subprocess
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

mujoco = pytest.importorskip("mujoco")

from dem.liggghts.clump import clump_spheres  # noqa: E402
from dem.liggghts.poses import fit_poses  # noqa: E402
from dem.liggghts.specs import G, column_spec  # noqa: E402
from dem.mujoco import driver  # noqa: E402
from dem.mujoco.checkpoint import checkpoint_path, checkpoint_periods, latest_checkpoint  # noqa: E402
from dem.mujoco.coulomb import contact_forces, coulomb_counts, shares  # noqa: E402
from dem.mujoco.driver import CONTACTS, ENGINE, SERIES, CollapseInput, reset_outputs, run_collapse  # noqa: E402
from dem.mujoco.frames import frame_path, frame_periods, write_frame  # noqa: E402
from dem.mujoco.model import EngineSettings, PlateDrive, build_model, step  # noqa: E402
from dem.mujoco.pour import loose_stack  # noqa: E402
from dem.mujoco.truths import _flat_staple, _tilted, truth_spec  # noqa: E402
from postprocess.vtk import read_frame  # noqa: E402

#: a tiny column: 6 staples, 100 steps per period, a checkpoint every 2 periods, a frame every 2
PERIODS = 8
SETTINGS = EngineSettings(steps_per_period=100)


def tiny_input(run_dir: Path, periods=PERIODS, n=6, seed=3, **kw) -> CollapseInput:
    spec = column_spec(0.4, seed=seed, restitution=0.25, tube_diameter=0.018)
    poses = loose_stack(spec.shape, n, spec.tube_diameter / 2, seed)
    inp = CollapseInput(spec=spec.normalised(), positions=poses.positions.tolist(),
                        quaternions=poses.quaternions.tolist(), settings=asdict(SETTINGS), gamma=2.0,
                        ramp=1 / 30, periods=periods, chunk_periods=1, stop_fraction=0.01, t_settle=0.01,
                        relax_steps=10, tube_height=float(poses.positions[:, 2].max()) + spec.w,
                        checkpoint_every=2 / spec.f, dump_periods=2)
    inp = replace(inp, **kw)
    run_dir.mkdir(parents=True, exist_ok=True)
    inp.write(run_dir)
    return inp


OUTPUTS = (SERIES, CONTACTS, "import.json", "frames.pvd")


def outputs(run_dir: Path) -> dict:
    """The bytes of the run's outputs and frames (engine.json aside: it records the CPU time)."""
    files = {name: (run_dir / name).read_bytes() for name in OUTPUTS}
    files.update({f"f_{p}": frame_path(run_dir, p).read_bytes() for p in frame_periods(run_dir)})
    return files


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """A run of PERIODS periods, never interrupted."""
    run = tmp_path_factory.mktemp("straight")
    tiny_input(run)
    engine = run_collapse(run)
    return run, engine


class Interrupt(Exception):
    pass


def interrupted_at(run_dir: Path, period: int, monkeypatch):
    """Run the driver until it has written the checkpoint of ``period``, then interrupt it."""
    write = driver.write_checkpoint

    def write_then_stop(run, ck):
        path = write(run, ck)
        if ck.period == period:
            raise Interrupt
        return path

    with monkeypatch.context() as m:
        m.setattr(driver, "write_checkpoint", write_then_stop)
        with pytest.raises(Interrupt):
            run_collapse(run_dir)


def test_a_straight_run_writes_its_outputs_and_keeps_the_newest_two_checkpoints(straight):
    run, engine = straight
    series = pd.read_csv(run / SERIES)
    assert list(series["period"]) == list(range(PERIODS + 1)) and engine["resumed_from"] == []
    assert checkpoint_periods(run) == [4, 6]  # at 2, 4, 6 (none at the end); the oldest removed
    assert frame_periods(run) == [0, 2, 4, 6, 8]
    contacts = pd.read_csv(run / CONTACTS)
    assert list(contacts.columns) == ["period", "t", "kind", "contacts", "at_limit", "above_limit", "mean_ratio"]
    assert list(contacts["period"]) == [k for k in range(1, PERIODS + 1) for _ in (0, 1)]
    assert set(contacts["kind"]) == {"staple", "plate"} and contacts["contacts"].sum() > 0


def test_an_interrupted_run_resumes_to_bit_identical_outputs(straight, tmp_path, monkeypatch, capfd):
    run, _ = straight
    tiny_input(tmp_path)
    interrupted_at(tmp_path, 4, monkeypatch)
    assert checkpoint_periods(tmp_path) == [2, 4] and not (tmp_path / ENGINE).exists()
    capfd.readouterr()
    engine = run_collapse(tmp_path)
    out = capfd.readouterr().out
    assert "DEM_MUJOCO_RESUME from period 4" in out
    assert engine["resumed_from"] == [4]
    assert outputs(tmp_path) == outputs(run)  # h_series.csv, contacts.csv, import.json, the frames: byte for byte
    # the CPU time of the attempts that made the trajectory
    assert engine["cpu_seconds"] > latest_checkpoint(tmp_path, CollapseInput.read(tmp_path).digest()).cpu_seconds


def test_a_run_ended_by_sigterm_after_a_checkpoint_resumes_to_the_same_series(straight, tmp_path):
    run, _ = straight
    cut, full = tmp_path / "cut", tmp_path / "full"
    tiny_input(cut, periods=40)
    proc = subprocess.Popen([sys.executable, "-m", "dem.mujoco", str(cut)], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    deadline = time.time() + 120
    while not checkpoint_periods(cut) and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM and not (cut / ENGINE).exists()
    done = [int(line.split()[1].split("/")[0]) for line in stdout.splitlines() if line.startswith("DEM_MUJOCO_PERIOD")]
    assert done and done == list(range(1, len(done) + 1))  # one progress line per chunk, as it went
    kept = checkpoint_periods(cut)
    # the rest of the run, against the same 40 periods uninterrupted
    tiny_input(full, periods=40)
    engine = run_collapse(cut)
    assert engine["resumed_from"] == [kept[-1]] and kept[-1] < 40
    run_collapse(full)
    assert outputs(cut) == outputs(full)
    # and the first periods are the straight run's (the record's length does not change the trajectory)
    head = pd.read_csv(full / SERIES).iloc[:PERIODS + 1]
    pd.testing.assert_frame_equal(head, pd.read_csv(run / SERIES), check_exact=True)


def test_a_damaged_newest_checkpoint_gives_way_to_the_one_before(straight, tmp_path, monkeypatch):
    run, _ = straight
    tiny_input(tmp_path)
    interrupted_at(tmp_path, 4, monkeypatch)
    newest = checkpoint_path(tmp_path, 4)
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])  # cut short
    engine = run_collapse(tmp_path)
    assert engine["resumed_from"] == [2]
    assert outputs(tmp_path) == outputs(run)


def test_a_checkpoint_of_another_input_is_never_resumed(straight, tmp_path, monkeypatch):
    run, _ = straight
    inp = tiny_input(tmp_path)
    interrupted_at(tmp_path, 4, monkeypatch)
    # another Gamma: the same file names, another trajectory
    replace(inp, gamma=2.5).write(tmp_path)
    engine = run_collapse(tmp_path)
    assert engine["resumed_from"] == []
    assert (tmp_path / SERIES).read_bytes() != (run / SERIES).read_bytes()
    # another checkpoint_every only: the same trajectory, so it resumes
    other = tmp_path / "every"
    tiny_input(other)
    interrupted_at(other, 4, monkeypatch)
    replace(inp, checkpoint_every=1.0).write(other)  # rounded up to whole chunks: 30 periods
    assert run_collapse(other)["resumed_from"] == [4]
    assert (other / SERIES).read_bytes() == (run / SERIES).read_bytes()


def test_reset_outputs_keeps_the_checkpoints_of_the_same_input_only(tmp_path, monkeypatch):
    inp = tiny_input(tmp_path)
    interrupted_at(tmp_path, 2, monkeypatch)
    (tmp_path / ENGINE).write_text("{}")  # as if an earlier attempt had finished
    assert reset_outputs(tmp_path, replace(inp, checkpoint_every=5.0)) is True
    assert checkpoint_periods(tmp_path) == [2] and frame_periods(tmp_path) == [0, 2]
    assert not (tmp_path / ENGINE).exists() and not (tmp_path / "import.json").exists()
    assert reset_outputs(tmp_path, replace(inp, gamma=2.5)) is False
    assert checkpoint_periods(tmp_path) == [] and frame_periods(tmp_path) == []


def test_an_input_written_before_checkpoints_reads_with_the_defaults(tmp_path):
    inp = tiny_input(tmp_path)
    record = json.loads((tmp_path / "input.json").read_text())
    del record["checkpoint_every"], record["dump_periods"]
    (tmp_path / "input.json").write_text(json.dumps(record))
    old = CollapseInput.read(tmp_path)
    assert old.checkpoint_every == driver.CHECKPOINT_EVERY and old.dump_periods == driver.DUMP_PERIODS
    assert old.digest() == replace(inp, checkpoint_every=7.0, dump_periods=driver.DUMP_PERIODS).digest()
    assert old.digest() != inp.digest()  # the frames' interval is part of what the run writes


@pytest.mark.parametrize("key, value, match", [
    ("checkpoint_every", -1.0, r"checkpoint_every must be a number of simulated seconds in \[0, 1e6\]"),
    ("dump_periods", 2.5, r"dump_periods must be an integer in \[0, 1000000\]"),
])
def test_a_bad_checkpoint_or_frame_interval_is_a_one_line_error(tmp_path, key, value, match):
    tiny_input(tmp_path)
    record = json.loads((tmp_path / "input.json").read_text())
    record[key] = value
    (tmp_path / "input.json").write_text(json.dumps(record))
    proc = subprocess.run([sys.executable, "-m", "dem.mujoco", str(tmp_path)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and __import__("re").search(match, lines[0])
    assert not (tmp_path / ENGINE).exists()


# ------------------------------------------------------------------ frames
def test_a_frame_reads_back_as_the_staples_sphere_chains_at_their_poses(tmp_path):
    spec = column_spec(0.4, seed=5, restitution=0.25, tube_diameter=0.018)
    poses = loose_stack(spec.shape, 5, spec.tube_diameter / 2, 5)
    sm = build_model(spec, poses, SETTINGS, tube_height=float(poses.positions[:, 2].max()) + spec.w)
    data = mujoco.MjData(sm.model)
    step(sm, data, PlateDrive(0.0, spec.f), 300)  # falling and tumbling: poses away from the initial ones
    pos, quat = driver._poses(sm, data)
    template = clump_spheres(spec)
    write_frame(tmp_path / "f_0.vtu", template, pos, quat)
    frame = read_frame(tmp_path / "f_0.vtu")
    k = len(template)
    assert frame.n_bodies == 5 and list(np.unique(frame.body)) == [1, 2, 3, 4, 5]
    np.testing.assert_array_equal(np.bincount(frame.body)[1:], k)
    np.testing.assert_allclose(frame.radius, spec.D / 2, rtol=1e-12)
    # every sphere centre lies on the axis of one of its staple's capsules as MuJoCo places them
    mujoco.mj_forward(sm.model, data)
    for i in range(5):
        spheres = frame.points[frame.body == i + 1]
        dist = []
        for g in sm.staple_geoms[i]:
            c, axis, half = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)[:, 2], sm.model.geom_size[g][1]
            s = np.clip((spheres - c) @ axis, -half, half)
            dist.append(np.linalg.norm(spheres - (c + s[:, None] * axis), axis=1))
        assert np.min(dist, axis=0).max() < 1e-9 * spec.w
    # and the pose fit of the toolkit's LIGGGHTS import gives back the staples' poses
    _, fit_pos, fit_quat, rms = fit_poses(frame.points, frame.atom_id, frame.body, template[:, :3])
    np.testing.assert_allclose(fit_pos, pos, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(fit_quat * quat, axis=1)), 1.0, atol=1e-9)
    assert rms.max() < 1e-12


def test_the_collection_names_each_frame_at_its_time(straight):
    run, _ = straight
    text = (run / "frames.pvd").read_text()
    f = column_spec(0.4).f
    for p in frame_periods(run):
        assert f'timestep="{p / f:.9g}" part="0" file="frames/f_{p}.vtu"' in text
    assert 'file="plate.vtu" name="plate"' in text and (run / "plate.vtu").exists()


# ------------------------------------------------------------------ contacts at the Coulomb limit
def _settled(theta_deg: float, seconds: float):
    spec = truth_spec()
    sm, data = _flat_staple(spec, EngineSettings(), _tilted(theta_deg))
    step(sm, data, PlateDrive(), int(round(seconds / sm.dt)))
    return spec, sm, data


@pytest.mark.parametrize("theta", [0.0, 15.0])
def test_a_staple_at_rest_carries_its_weight_and_the_slope_pull(theta):
    """At rest, the contacts' normal components add up to m g cos(theta), and the contact forces,
    normal and tangential components together, to the staple's weight m g (sin, 0, -cos)(theta),
    with which it presses on the plate (tan 15 deg = 0.27 < mu = 0.4: it sticks)."""
    spec, sm, data = _settled(theta, 0.2)
    plate = contact_forces(sm, data)["plate"]
    assert plate.normal.size >= 2 and contact_forces(sm, data)["staple"].normal.size == 0
    th, mg = math.radians(theta), sm.mass.mass * G
    assert plate.normal.sum() == pytest.approx(mg * math.cos(th), rel=2e-3)
    total = plate.world_total()  # in world axes
    np.testing.assert_allclose(total, [mg * math.sin(th), 0.0, -mg * math.cos(th)], atol=2e-3 * mg)
    counts = coulomb_counts(sm, data)["plate"]
    assert counts.above_limit == 0 and counts.contacts == plate.normal.size


def test_a_sliding_staple_is_at_the_coulomb_limit_and_never_above():
    """On 30 deg (tan 30 deg = 0.58 > mu = 0.4) it slides: every contact that touches is at the limit."""
    spec, sm, data = _settled(30.0, 0.01)
    touched = at = above = 0
    for _ in range(300):
        step(sm, data, PlateDrive())
        c = coulomb_counts(sm, data)["plate"]
        touched, at, above = touched + c.contacts, at + c.at_limit, above + c.above_limit
    assert touched > 10 and at == touched and above == 0


def test_shares_add_the_rows_up_by_kind():
    rows = pd.DataFrame({"period": [1, 1, 2, 2], "t": [0.1, 0.1, 0.2, 0.2], "kind": ["staple", "plate"] * 2,
                         "contacts": [10, 4, 30, 0], "at_limit": [2, 1, 6, 0], "above_limit": [0, 0, 1, 0],
                         "mean_ratio": [0.5, 0.6, 0.4, math.nan]})
    out = shares(rows)
    assert out["staple"] == {"contacts": 40, "at_limit_share": 0.2, "above_limit_share": 0.025}
    assert out["plate"] == {"contacts": 4, "at_limit_share": 0.25, "above_limit_share": 0.0}


# ------------------------------------------------------------------ imports that cannot be packings
def test_a_staple_through_the_tube_wall_is_found_and_passes_through_it(tmp_path):
    import mujoco

    from dem.mujoco.model import Poses, exempt_from_tube

    spec = column_spec(0.4, seed=3, restitution=0.25, tube_diameter=0.018)
    R, r = spec.tube_diameter / 2, spec.D / 2
    inside = [0.0, 0.0, 0.004]
    # a staple whose backbone ends 1.5 r beyond the wall's inner face (LIGGGHTS's mesh let it through)
    end = max(abs(a[0]) for seg in spec.shape.segments for a in seg)
    through = [R - end + 1.5 * r, 0.0, 0.012]
    poses = Poses([inside, through], [[1, 0, 0, 0], [1, 0, 0, 0]])
    sm = build_model(spec, poses, SETTINGS, tube_height=0.03)
    data = mujoco.MjData(sm.model)
    assert driver.tube_crossers(sm, data) == [1]
    exempt_from_tube(sm, [1])
    mujoco.mj_forward(sm.model, data)
    staple = sm.staple_of_geom()
    names = [sm.model.geom(g).name for g in range(sm.model.ngeom)]
    touching = {(int(staple[a]), names[b][:4]) for a, b in (data.contact[i].geom for i in range(data.ncon))
                if staple[a] >= 0} | {(int(staple[b]), names[a][:4]) for a, b in
                                      (data.contact[i].geom for i in range(data.ncon)) if staple[b] >= 0}
    assert not any(name == "tube" for _, name in touching)
    assert driver.tube_crossers(sm, data) == []


def test_an_import_left_overlapping_fails_the_run():
    fine = {"settled": {"staple": {"max_over_r": 0.01}, "wall": {"max_over_r": 0.02}}}
    driver.check_import("run", fine)
    for kind in ("staple", "wall"):
        bad = json.loads(json.dumps(fine))
        bad["settled"][kind]["max_over_r"] = 1.9
        with pytest.raises(RuntimeError, match=f"{kind} overlaps of 1.9 r"):
            driver.check_import("run", bad)
