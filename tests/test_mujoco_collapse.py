"""A MuJoCo collapse of a LIGGGHTS-prepared column (dem.mujoco.collapse, python -m dem.mujoco)."""
import json
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("mujoco")

from dem.errors import InputError  # noqa: E402
from dem.liggghts.rundirs import collapse_dir, collapse_params  # noqa: E402
from dem.liggghts.specs import column_spec  # noqa: E402
from dem.mujoco.collapse import MujocoCollapse, MujocoCollapseResult, mujoco_collapse  # noqa: E402
from dem.mujoco.driver import ENGINE, SERIES, CollapseInput  # noqa: E402
from dem.mujoco.model import EngineSettings  # noqa: E402
from dem.mujoco.pour import loose_stack  # noqa: E402

from test_dem_liggghts import tiny_spec  # noqa: E402

#: MuJoCo honours restitution <= 0.34 with static friction at its default settings
SET = {"restitution": 0.25}
T_COLLAPSE = 0.1


@pytest.fixture(scope="module")
def prepared_and_collapsed(tmp_path_factory):
    if shutil.which("liggghts") is None:
        pytest.skip("liggghts is not installed (make test installs it)")
    from dem.liggghts.preparation import prepare

    spec = tiny_spec()
    prep = prepare(spec, tmp_path_factory.mktemp("runs"))
    res = mujoco_collapse(prep.run_dir, spec, 2.5, T_COLLAPSE, collapse_set=SET)
    return spec, prep, res


@pytest.fixture(scope="module")
def liggghts_collapsed(prepared_and_collapsed):
    """The LIGGGHTS collapse of the same column, Gamma and record."""
    from dem.liggghts.collapse import collapse

    spec, prep, _ = prepared_and_collapsed
    return collapse(prep.run_dir, spec, 2.5, T_COLLAPSE, dump_periods=100, collapse_set=SET)


@pytest.mark.liggghts
@pytest.mark.slow
def test_a_mujoco_collapse_of_a_liggghts_column_runs_end_to_end(prepared_and_collapsed, liggghts_collapsed):
    spec, prep, res = prepared_and_collapsed
    run = Path(res.run_dir)
    assert isinstance(res, MujocoCollapseResult) and res.engine == "mujoco"
    assert res.bodies == prep.bodies and res.lost_bodies == 0
    # h.csv has the LIGGGHTS collapse's columns and times: one row per period, the same record
    h = pd.read_csv(run / "h.csv")
    h_liggghts = pd.read_csv(Path(liggghts_collapsed.run_dir) / "h.csv")
    assert list(h.columns) == list(h_liggghts.columns) == ["t", "h_over_h0", "h_phase_over_h0", "bodies"]
    np.testing.assert_allclose(h["t"], h_liggghts["t"], rtol=1e-9)
    np.testing.assert_allclose(h["t"], np.arange(1, len(h) + 1) / spec.f, rtol=1e-12)
    assert res.sim_seconds == pytest.approx(liggghts_collapsed.sim_seconds) and T_COLLAPSE < res.sim_seconds
    assert res.ramp == pytest.approx(liggghts_collapsed.ramp) and not res.stopped_early
    assert np.all(np.isfinite(h[["h_over_h0", "h_phase_over_h0"]].to_numpy()))
    # the import: the poses fitted to column.vtu put the staples' centres of mass where LIGGGHTS's
    # bodies' are (the LIGGGHTS collapse's h0, their mean xcm height) and where the preparation's
    # sphere centroids are (its centroid height), within 3 %
    ov = res.overlaps
    assert ov["import"]["h"] == pytest.approx(liggghts_collapsed.h0, rel=0.03)
    assert ov["import"]["h"] == pytest.approx(prep.centroid_height, rel=0.03)
    # capsules are fuller than sphere chains: the import overlaps, the relaxation removes them
    assert ov["import"]["staple"]["contacts"] > 0 and ov["import"]["staple"]["max_over_r"] > 0.05
    assert ov["relaxed"]["staple"]["max_over_r"] < 0.01 * ov["import"]["staple"]["max_over_r"]
    assert ov["settled"]["staple"]["max_over_r"] < 0.01
    # h0 (tube taken away, before the first cycle): the preparation's column, lifted by the
    # removal of the overlaps (each staple by at most its own layers' penetrations): within 12 %
    assert res.h0 == pytest.approx(ov["settled"]["h"], rel=1e-12)
    assert 0.97 < res.h0 / prep.centroid_height < 1.12
    assert res.h0_prep == prep.centroid_height
    # the record is result.json, key for key, and names the engine's settings
    on_disk = json.loads((run / "result.json").read_text())
    assert on_disk == json.loads(json.dumps(res.to_json()))
    assert res.settings == asdict(EngineSettings()) and "mujoco" in res.software


@pytest.mark.liggghts
@pytest.mark.slow
def test_a_finished_mujoco_collapse_is_not_run_again_and_is_named_apart_from_liggghts(prepared_and_collapsed,
                                                                                     monkeypatch):
    spec, prep, res = prepared_and_collapsed
    run = Path(res.run_dir)
    stamp = (run / ENGINE).stat().st_mtime_ns

    def no_rerun(*a, **k):
        raise AssertionError("a finished run was run again")

    monkeypatch.setattr(MujocoCollapse, "execute", no_rerun)
    again = mujoco_collapse(prep.run_dir, spec, 2.5, T_COLLAPSE, collapse_set=SET)
    assert again == res and (run / ENGINE).stat().st_mtime_ns == stamp
    # the engine and its settings name the run; the LIGGGHTS collapse's name is its own
    liggghts = collapse_dir(prep.run_dir, 2.5, T_COLLAPSE, collapse_set=SET)
    assert run.name.startswith("collapse-mujoco-g2.500-") and liggghts.name.startswith("collapse-g2.500-")
    assert run.name.split("-")[-1] != liggghts.name.split("-")[-1]
    params = json.loads((run / "params.json").read_text())
    base = collapse_params(Path(prep.run_dir).name, 2.5, T_COLLAPSE, collapse_set=SET)
    assert {k: params[k] for k in base} == json.loads(json.dumps(base))
    # a setting added later (the geometry) names a run only away from the value earlier runs had
    first = {k: v for k, v in asdict(EngineSettings()).items() if k != "geometry"}
    assert params["engine"] == "mujoco" and params["settings"] == first
    # other settings, another run
    for settings in (EngineSettings(iterations=30), EngineSettings(geometry="spheres")):
        other = MujocoCollapse(prep.run_dir, spec, 2.5, T_COLLAPSE, collapse_set=SET, settings=settings).location()
        assert other[2] != params and other[1] == "collapse-mujoco-g2.500"


@pytest.mark.liggghts
@pytest.mark.slow
def test_the_cost_of_the_tiny_run_is_recorded(prepared_and_collapsed):
    spec, prep, res = prepared_and_collapsed
    simulated = res.sim_seconds + res.settle_seconds
    assert res.cpu_seconds > 0 and simulated > 0
    print(f"MuJoCo tiny collapse: {prep.bodies} staples, {res.cpu_seconds:.2f} core-s for {simulated:.3f} "
          f"simulated s: {res.cpu_seconds / simulated:.1f} core-s per simulated s")



@pytest.mark.liggghts
@pytest.mark.slow
def test_an_interrupted_mujoco_collapse_is_recorded_as_interrupted(prepared_and_collapsed, monkeypatch):
    spec, prep, _ = prepared_and_collapsed

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr("dem.mujoco.collapse.subprocess.run", interrupted)
    stage = MujocoCollapse(prep.run_dir, spec, 2.0, T_COLLAPSE, collapse_set=SET)
    with pytest.raises(KeyboardInterrupt):
        stage.run()
    run = stage.run_dir().path
    attempts = [json.loads(line) for line in (run / "attempts.jsonl").read_text().splitlines()]
    assert attempts[-1]["outcome"] == "interrupted" and not (run / "result.json").exists()


@pytest.mark.parametrize("kwargs, match", [
    ({}, r"^restitution = 0.5 cannot be honoured by the MuJoCo engine.*allowed: restitution <= 0\.3"),
    ({"collapse_set": {"restitution": 0.25, "tangential": "no_history"}},
     r"^collapse_set: tangential is a parameter of LIGGGHTS's contact law"),
    ({"collapse_set": SET, "t_settle": -1.0}, r"^t_settle must be in \[0, 10\] s, got -1.0$"),
    ({"collapse_set": SET, "settings": EngineSettings(steps_per_period=3)},
     r"^steps_per_period must be an integer in \[10, 10000000\], got 3$"),
])
def test_a_bad_argument_is_a_one_line_error_before_anything_is_written(tmp_path, kwargs, match):
    with pytest.raises(InputError, match=match) as err:
        MujocoCollapse(tmp_path, tiny_spec(), 2.5, **kwargs).run_dir()
    assert "\n" not in str(err.value)
    assert list(tmp_path.iterdir()) == []


def _loose_input(run_dir: Path, n=6, periods=2, seed=3) -> CollapseInput:
    """A small input without LIGGGHTS: a loose stack dropped into the tube."""
    spec = column_spec(0.4, seed=seed, restitution=0.25, tube_diameter=0.018)
    poses = loose_stack(spec.shape, n, spec.tube_diameter / 2, seed)
    inp = CollapseInput(spec=spec.normalised(), positions=poses.positions.tolist(),
                        quaternions=poses.quaternions.tolist(), settings=asdict(EngineSettings()), gamma=2.0,
                        ramp=1 / 30, periods=periods, chunk_periods=1, stop_fraction=0.1, t_settle=0.01,
                        relax_steps=10, tube_height=float(poses.positions[:, 2].max()) + spec.w)
    run_dir.mkdir(parents=True, exist_ok=True)
    inp.write(run_dir)
    return inp


def _engine(run_dir, timeout=120):
    return subprocess.run([sys.executable, "-m", "dem.mujoco", str(run_dir)], capture_output=True, text=True,
                          timeout=timeout)


def test_the_engine_process_refuses_a_bad_run_dir_in_one_line(tmp_path):
    for arg, match in ((tmp_path / "missing", "RUN_DIR must be an existing directory"),
                       (tmp_path, "RUN_DIR must hold input.json")):
        proc = _engine(arg)
        assert proc.returncode == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and match in lines[0], proc.stderr
        assert "Traceback" not in proc.stderr
    assert not (tmp_path / ENGINE).exists()


def test_the_engine_process_gives_the_same_series_for_the_same_input(tmp_path):
    runs = [tmp_path / "a", tmp_path / "b"]
    for run in runs:
        _loose_input(run)
        proc = _engine(run)
        assert proc.returncode == 0, proc.stderr
    a, b = ((run / SERIES).read_text() for run in runs)
    assert a == b and len(pd.read_csv(runs[0] / SERIES)) == 3  # phase 0 and two periods


def test_sigterm_ends_the_engine_process_without_a_finished_record(tmp_path):
    _loose_input(tmp_path, n=6, periods=10_000)
    proc = subprocess.Popen([sys.executable, "-m", "dem.mujoco", str(tmp_path)], stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while not (tmp_path / "import.json").exists() and time.time() < deadline:  # it is simulating
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 128 + signal.SIGTERM
    assert not (tmp_path / ENGINE).exists() and not (tmp_path / SERIES).exists()


@pytest.mark.liggghts
@pytest.mark.slow
def test_the_record_counts_the_contacts_at_the_coulomb_limit_and_keeps_no_checkpoint(prepared_and_collapsed):
    spec, prep, res = prepared_and_collapsed
    run = Path(res.run_dir)
    for kind in ("staple", "plate"):
        c = res.coulomb[kind]
        assert c["contacts"] > 0 and 0 <= c["at_limit_share"] <= 1
        assert c["above_limit_share"] <= 0.01  # the elliptic cone: none beyond the limit but for the tolerance
    assert not list(run.glob("checkpoint.*.npz"))
    from postprocess.vtk import read_frame

    frames = sorted(run.glob("frames/f_*.vtu"), key=lambda p: int(p.stem[2:]))
    assert [int(p.stem[2:]) for p in frames] == list(range(0, int(round(res.sim_seconds * spec.f)) + 1, 10))
    assert read_frame(frames[-1]).n_bodies == prep.bodies and (run / "frames.pvd").exists()


@pytest.mark.liggghts
@pytest.mark.slow
def test_an_interrupted_stage_resumes_from_its_checkpoint_to_the_same_series(prepared_and_collapsed, monkeypatch):
    """The stage's second attempt keeps the first's checkpoints (the same input; checkpoint_every
    aside) and the engine resumes from them: the same h.csv as the uninterrupted collapse."""
    from dem.mujoco import driver

    spec, prep, res = prepared_and_collapsed
    write_input = MujocoCollapse.write_input

    def often(self, run):  # a checkpoint every chunk (the default, 2 s, exceeds this record)
        written = write_input(self, run)
        inp = CollapseInput.read(run.path)
        from dataclasses import replace

        replace(inp, checkpoint_every=1 / spec.f).write(run.path)
        return written

    class Cut(Exception):
        pass

    def cut_after_the_first(run_dir, ck):
        write(run_dir, ck)
        raise Cut(ck.period)

    write = driver.write_checkpoint
    in_process = lambda self, run, written, exe=None: driver.run_collapse(run.path)  # noqa: E731
    stage = MujocoCollapse(prep.run_dir, spec, 2.5, T_COLLAPSE, collapse_set=SET,
                           settings=EngineSettings(iterations=99))  # a run of its own
    with monkeypatch.context() as m:
        m.setattr(MujocoCollapse, "write_input", often)
        m.setattr(MujocoCollapse, "execute", in_process)
        m.setattr(driver, "write_checkpoint", cut_after_the_first)
        with pytest.raises(Cut) as cut:
            stage.run()
    period = cut.value.args[0]
    run = stage.run_dir().path
    assert [p.name for p in run.glob("checkpoint.*.npz")] == [f"checkpoint.{period}.npz"]
    monkeypatch.setattr(MujocoCollapse, "execute", in_process)
    again = stage.run()  # checkpoint_every back at its default: the same input, so it resumes
    assert again.resumed_from == [period] and not list(run.glob("checkpoint.*.npz"))
    straight = MujocoCollapse(prep.run_dir, spec, 2.5, T_COLLAPSE, collapse_set=SET,
                              settings=EngineSettings(iterations=99))
    resumed = {name: (run / name).read_bytes() for name in ("h.csv", "contacts.csv")}
    shutil.rmtree(run)
    fresh = straight.run()
    assert fresh.resumed_from == [] and fresh.h0 == again.h0
    assert {name: (run / name).read_bytes() for name in resumed} == resumed
