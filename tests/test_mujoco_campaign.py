"""MuJoCo collapses in campaigns and on the command line: ``engine = "mujoco"`` in a spec, ``dem column
collapse --engine mujoco``; the same preparations as LIGGGHTS's, the engine in the run's identity."""
import json
import shutil
import subprocess
import sys

import pytest

from campaign_specs import TINY
from dem.campaign.spec import CampaignSpec, expand
from dem.errors import InputError

#: MuJoCo honours restitution <= 0.34 with static friction at its default settings
MUJOCO = 'engine = "mujoco"\n'
SET = '[collapse_overrides]\nrestitution = 0.25\n'


def write(tmp_path, head="", tail="", name="tiny"):
    """The tiny campaign with ``head`` (top-level keys) and ``tail`` (tables after [overrides])."""
    text = TINY.format(name=name, extra="")
    lines = text.splitlines(keepends=True)
    path = tmp_path / f"{name}.toml"
    path.write_text(lines[0] + lines[1] + head + "".join(lines[2:]) + tail)
    return path


def test_a_mujoco_campaign_collapses_the_liggghts_preparations(tmp_path):
    ligg = CampaignSpec.from_toml(write(tmp_path, tail=SET, name="ligg"))
    mj = CampaignSpec.from_toml(write(tmp_path, MUJOCO, SET, name="mj"))
    runs_l, runs_m = expand(ligg), expand(mj)
    assert [r.kind for r in runs_l] == [r.kind for r in runs_m]
    for a, b in zip(runs_l, runs_m):
        # the same packings: every preparation's directory is LIGGGHTS's
        assert a.prep_dir(tmp_path) == b.prep_dir(tmp_path)
        if a.kind == "collapse":
            da, db = a.run_dir(tmp_path), b.run_dir(tmp_path)
            assert da.parent == db.parent and da != db
            assert da.name.startswith(f"collapse-g{a.gamma:.3f}-")
            assert db.name.startswith(f"collapse-mujoco-g{b.gamma:.3f}-")
            assert b.engine == "mujoco" and b.describe()["engine"] == "mujoco"
    assert "engine mujoco" in mj.settings() and "engine" not in ligg.settings()


def test_the_engine_settings_name_the_runs(tmp_path):
    base = CampaignSpec.from_toml(write(tmp_path, MUJOCO, SET, name="a"))
    other = CampaignSpec.from_toml(write(tmp_path, MUJOCO, SET + "[engine_settings]\niterations = 30\n", name="b"))
    same = CampaignSpec.from_toml(write(tmp_path, MUJOCO, SET + "[engine_settings]\niterations = 100\n", name="c"))
    dirs = [[r.run_dir(tmp_path) for r in expand(s) if r.kind == "collapse"] for s in (base, other, same)]
    assert dirs[0] != dirs[1]
    assert dirs[0] == dirs[2]  # the default, written out, is the default
    assert other.engine_options().settings.iterations == 30
    spheres = CampaignSpec.from_toml(write(tmp_path, MUJOCO, SET + '[engine_settings]\ngeometry = "spheres"\n', name="d"))
    assert spheres.engine_options().settings.geometry == "spheres"
    assert "mujoco geometry=spheres" in spheres.settings() and "mujoco iterations=30" in other.settings()
    assert [r.run_dir(tmp_path) for r in expand(spheres) if r.kind == "collapse"] != dirs[0]


@pytest.mark.parametrize("head, tail, words", [
    ('engine = "bullet"\n', SET, ["engine", "liggghts, mujoco"]),
    ("", SET + "[engine_settings]\niterations = 30\n", ["engine_settings", "MuJoCo"]),
    (MUJOCO + 'tube_removal = "lift"\n', SET, ["tube_removal", "instant"]),
    (MUJOCO, "[collapse_overrides]\nrestitution = 0.25\ntangential = \"no_history\"\n", ["tangential", "restitution"]),
    (MUJOCO, "", ["restitution = 0.5", "0.34"]),  # the toolkit's default restitution: refused, with the bound
    (MUJOCO, SET + "[engine_settings]\nsolver = 1\n", ["engine_settings", "solver", "iterations"]),
    (MUJOCO, SET + "[engine_settings]\niterations = 2.5\n", ["iterations", "integer"]),
    (MUJOCO, SET + "[engine_settings]\nt_settle = 50\n", ["t_settle", "[0, 10]"]),
    (MUJOCO, SET + "[engine_settings]\nsteps_per_period = 3\n", ["steps_per_period", "[10,"]),
    (MUJOCO, SET + '[engine_settings]\nimpratio = "ten"\n', ["impratio", "number"]),
    (MUJOCO, SET + '[engine_settings]\ngeometry = "cubes"\n', ["geometry", "capsules, spheres"]),
    (MUJOCO, SET + '[engine_settings]\ngeometry = 1\n', ["geometry", "string"]),
])
def test_bad_engine_specs_are_refused_in_one_line(tmp_path, head, tail, words):
    with pytest.raises(InputError) as err:
        CampaignSpec.from_toml(write(tmp_path, head, tail))
    message = str(err.value)
    assert "\n" not in message
    for word in words:
        assert word in message


def dem(*args, cwd):
    return subprocess.run([sys.executable, "-m", "dem.cli", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("args, words", [
    (["column", "prepare", "--lw", "0.4", "--engine", "mujoco"], ["engine = mujoco", "LIGGGHTS-prepared"]),
    (["column", "collapse", "--lw", "0.4", "--gamma", "2", "--engine", "mujoco"], ["restitution = 0.5", "0.34"]),
    (["column", "collapse", "--lw", "0.4", "--gamma", "2", "--engine", "mujoco", "--collapse-set",
      "restitution=0.25", "--tube-removal", "lift"], ["tube_removal", "instant"]),
    (["column", "collapse", "--lw", "0.4", "--gamma", "2", "--engine", "mujoco", "--collapse-set",
      "restitution=0.25", "--engine-set", "iterations=0"], ["iterations", "[1, 10000]"]),
    (["column", "collapse", "--lw", "0.4", "--gamma", "2", "--engine", "mujoco", "--collapse-set",
      "restitution=0.25", "--engine-set", "iterations"], ["engine-set", "KEY=VALUE"]),
    (["column", "collapse", "--lw", "0.4", "--gamma", "2", "--engine-set", "iterations=30"],
     ["engine-set", "--engine mujoco"]),
])
def test_bad_engine_options_exit_2_in_one_line_before_anything_is_written(tmp_path, args, words):
    out = dem(*args, "--root", str(tmp_path / "runs"), cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    for word in words:
        assert word in lines[0]
    assert not (tmp_path / "runs").exists()


@pytest.mark.liggghts
@pytest.mark.slow
def test_a_mujoco_campaign_runs_its_collapses_on_the_liggghts_packings(tmp_path):
    pytest.importorskip("mujoco")
    if shutil.which("liggghts") is None:
        pytest.skip("liggghts is not installed (make test installs it)")
    path = write(tmp_path, MUJOCO, SET + "[engine_settings]\niterations = 30\n", name="mj")
    path.write_text(path.read_text().replace("shapes = [0.3, 0.6]", "shapes = [0.3]"))
    root = tmp_path / "store"
    out = dem("campaign", "run", str(path), "--root", str(root), "--workers", "1", "--no-progress", cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    status = dem("campaign", "status", str(path), "--root", str(root), cwd=tmp_path)
    assert status.returncode == 0 and "3 done" in status.stdout, status.stdout
    spec = CampaignSpec.from_toml(path)
    from postprocess.campaign_data import collapse_table, finished

    collapses = finished(spec, root, "collapse")
    assert len(collapses) == 2
    for run in collapses:
        assert run.path.name.startswith("collapse-mujoco-g")
        assert run.result["engine"] == "mujoco" and run.result["settings"]["iterations"] == 30
        params = json.loads((run.path / "params.json").read_text())
        assert params["engine"] == "mujoco" and params["set"] == {"restitution": 0.25}
    table = collapse_table(spec, root)
    assert len(table) == 2 and table["bodies"].gt(0).all()
    # a factor study from one shared store (--root)
    study = dem("campaign", "compare", str(path), "--root", str(root), "--out", str(tmp_path / "study"), cwd=tmp_path)
    assert study.returncode == 0, study.stderr
    import pandas as pd

    rows = pd.read_csv(tmp_path / "study" / "study.csv")
    assert list(rows.campaign) == ["mj"] and "engine mujoco" in rows.settings[0] and rows.collapses[0] == 2
    # run again: nothing to do, the same runs
    again = dem("campaign", "run", str(path), "--root", str(root), "--workers", "1", "--no-progress", cwd=tmp_path)
    assert again.returncode == 0
    assert sorted(p.name for p in collapses[0].path.parent.glob("collapse-*")) == sorted(
        r.path.name for r in collapses)


def test_an_unfinished_mujoco_run_says_where_it_resumes_and_packs_its_two_newest_checkpoints(tmp_path):
    from dem import io
    from dem.campaign.transfer import run_files
    from dem.mujoco.checkpoint import checkpoint_note

    run = tmp_path / "collapse-mujoco-g2.000-0123456789abcdef"
    run.mkdir()
    assert checkpoint_note(run) == ""
    io.write_json(run / "input.json", {"spec": {"f": 30.0}, "periods": 610})
    for period in (60, 120, 180):
        (run / f"checkpoint.{period}.npz").write_bytes(b"state")
    assert checkpoint_note(run) == "checkpoint at 6.0 of 20.3 s"
    packed = {p.name for p in run_files(run)}
    assert {"checkpoint.120.npz", "checkpoint.180.npz", "input.json"} <= packed
    assert "checkpoint.60.npz" not in packed
    io.write_json(run / "result.json", {"done": True})  # a finished run keeps none
    assert not any(name.startswith("checkpoint.") for name in (p.name for p in run_files(run)))
