"""A store packed on one machine resumes on another: finished runs stay finished (nothing is rerun),
an unfinished run keeps its two newest checkpoints (as its decks do), the machine's own records stay behind, and
unpacking never overwrites a run that is there (the stand-in binary; real Dask)."""
import json
import subprocess
import sys
import tarfile

import pytest

import fake_liggghts  # noqa: F401  (the stand-in binary's module, used through fake_env)
from dem.campaign.driver import campaign_status
from dem.campaign.spec import CampaignSpec
from dem.campaign.transfer import pack_store, run_files, unpack_store
from dem.errors import InputError

from campaign_specs import TINY
from test_campaign_reliability import campaign_cmd, fake_env, fake_log

pytestmark = pytest.mark.slow


def finished_store(tmp_path):
    spec_path = tmp_path / "tiny.toml"
    spec_path.write_text(TINY.format(name="tiny", extra=""))
    root = tmp_path / "runs"
    proc = subprocess.run(campaign_cmd(spec_path, root), capture_output=True, text=True, env=fake_env(tmp_path),
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return spec_path, root


def test_a_packed_store_resumes_elsewhere_without_rerunning_anything(tmp_path):
    spec_path, root = finished_store(tmp_path)
    spec = CampaignSpec.from_toml(spec_path)
    runs = campaign_status(spec, root)
    assert runs and all(r["state"] == "done" for r in runs)
    # an unfinished run: three checkpoints, a lock and a running record of this machine
    some = next(r for r in runs if r["kind"] == "collapse")
    unfinished = root / "prep-extra"
    unfinished.mkdir()
    for name, text in (("checkpoint.100.restart", "old"), ("checkpoint.900.restart", "older"),
                       ("checkpoint.2000.restart", "new"), ("run.lock", ""),
                       ("running.json", json.dumps({"host": "here", "pid": 1})), ("params.json", "{}")):
        (unfinished / name).write_text(text)
    assert [p.name for p in run_files(unfinished)] == ["checkpoint.2000.restart", "checkpoint.900.restart",
                                                       "params.json"]
    assert not any(p.name.startswith("checkpoint.") for p in run_files(root / some["run_dir"]))

    out = tmp_path / "packed" / "store.tar.gz"
    summary = pack_store([spec], root, out)
    assert summary.finished == len(runs) and summary.unfinished == 0 and out.stat().st_size == summary.bytes
    with tarfile.open(out) as tar:
        names = tar.getnames()
    assert not any(n.split("/")[-1] in ("run.lock", "running.json") or "/frames/" in n for n in names)
    assert not any(n.startswith("prep-extra") for n in names)  # not a run of the packed campaign

    elsewhere = tmp_path / "elsewhere"
    got = unpack_store(out, elsewhere)
    assert len(got.added) == len(runs) and got.kept == []
    moved = campaign_status(spec, elsewhere)
    assert [r["state"] for r in moved] == ["done"] * len(runs)
    before = len(fake_log(tmp_path))
    proc = subprocess.run(campaign_cmd(spec_path, elsewhere), capture_output=True, text=True, env=fake_env(tmp_path),
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(fake_log(tmp_path)) == before  # the stand-in binary ran nothing: every run was finished

    # a second unpack keeps what is there, and says so
    again = unpack_store(out, elsewhere)
    assert again.added == [] and len(again.kept) == len(runs)


def test_bad_archives_and_stores_are_one_line_errors(tmp_path):
    spec_path = tmp_path / "tiny.toml"
    spec_path.write_text(TINY.format(name="tiny", extra=""))
    spec = CampaignSpec.from_toml(spec_path)
    with pytest.raises(InputError, match="--root must be an existing run store"):
        pack_store([spec], tmp_path / "missing", tmp_path / "a.tar.gz")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="holds no run directory"):
        pack_store([spec], tmp_path / "empty", tmp_path / "a.tar.gz")
    assert not list(tmp_path.glob("*.tar.gz")) and not list(tmp_path.glob(".a.tar.gz.*"))
    evil = tmp_path / "evil.tar.gz"
    with tarfile.open(evil, "w:gz") as tar:
        (tmp_path / "x").write_text("x")
        tar.add(tmp_path / "x", arcname="../x")
    with pytest.raises(InputError, match="unexpected member"):
        unpack_store(evil, tmp_path / "store")
    (tmp_path / "junk.tar.gz").write_text("not a tar")
    proc = subprocess.run([sys.executable, "-m", "dem.cli", "campaign", "unpack", str(tmp_path / "junk.tar.gz"),
                           "--root", str(tmp_path / "store")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "not a packed store" in proc.stderr
