"""Campaign tasks and status with a stand-in LIGGGHTS: every failure a record, one owner per run,
a status that never crashes.  No LIGGGHTS physics runs here."""
import fcntl
import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from campaign_specs import TINY
from dem import campaign, io
from dem.campaign import CampaignSpec, campaign_status, collapse_task, format_status, prepare_task, spec_json
from dem.liggghts.collapse import Collapse
from dem.liggghts.preparation import Preparation, prepare
from dem.store import LOCK, STALE_AFTER, RunDir


def tiny(tmp_path, name="tasks"):
    path = tmp_path / f"{name}.toml"
    path.write_text(TINY.format(name=name, extra=""))
    return CampaignSpec.from_toml(path)


def starts(log: Path) -> list[str]:
    return [line.split()[1] for line in log.read_text().splitlines() if line.startswith("start")] \
        if log.exists() else []


def test_a_non_dem_error_in_a_task_is_a_record_with_its_traceback(tmp_path, fake, monkeypatch):
    spec = tiny(tmp_path)
    root = tmp_path / "runs"
    cs = spec.column(0.3, 0)

    def broken(*a, **k):
        raise ValueError("a fit went wrong")

    original = Preparation.compute
    monkeypatch.setattr(Preparation, "compute", broken)
    rec = prepare_task(spec_json(cs), str(root))
    assert rec["status"] == "failed" and rec["error"] == "ValueError: a fit went wrong"
    run = Path(rec["run_dir"])
    failed = json.loads((run / "failed.json").read_text())
    assert failed["type"] == "ValueError" and "a fit went wrong" in failed["traceback"]
    assert "Traceback (most recent call last)" in failed["traceback"] and "in broken" in failed["traceback"]
    assert not (run / "running.json").exists()
    assert RunDir(run).state() == {"state": "failed", "reason": "ValueError: a fit went wrong", "run_dir": str(run)}
    later = collapse_task(rec, 2.0, None)
    assert later["status"] == "failed" and "preparation failed: ValueError" in later["error"]
    # the campaign goes on: a full disk in a collapse is a record too
    monkeypatch.setattr(Preparation, "compute", original)
    rec = prepare_task(spec_json(cs), str(root))
    assert rec["status"] == "done" and not (run / "failed.json").exists()

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Collapse, "compute", full)
    out = collapse_task(rec, 2.0, None)
    assert out["status"] == "failed" and out["error"] == "OSError: [Errno 28] No space left on device"
    assert json.loads(Path(out["run_dir"], "failed.json").read_text())["type"] == "OSError"

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(Collapse, "compute", interrupted)
    with pytest.raises(KeyboardInterrupt):  # Ctrl-C is not a failure: it stops the task
        collapse_task(rec, 3.0, None)
    d = next(Path(rec["run_dir"]).glob("collapse-g3.000-*"))
    with open(d / LOCK) as fh:  # and the lock is released
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    # the attempt is recorded as interrupted, and the run shows as pending with that reason
    assert RunDir(d).state() == {"state": "pending", "reason": "interrupted (KeyboardInterrupt); will be redone",
                         "run_dir": str(d)}
    assert [a["outcome"] for a in RunDir(d).attempts()] == ["interrupted"]


def test_a_locked_run_is_left_to_its_owner_and_its_result_used(tmp_path, fake, monkeypatch):
    from dem.liggghts.rundirs import prepare_params, prepare_prefix

    spec = tiny(tmp_path)
    root = tmp_path / "runs"
    cs = spec.column(0.6, 0)
    run = RunDir.init(root, prepare_prefix(cs), prepare_params(cs)).path
    monkeypatch.setenv("FAKE_LIGGGHTS_SLEEP", "1.5")
    # "another driver" (a `dem column prepare`, which takes the run's lock itself) runs the preparation
    other = threading.Thread(target=prepare, args=(cs, root))
    other.start()
    deadline = time.time() + 30
    while not (run / "running.json").exists() and time.time() < deadline:
        time.sleep(0.02)
    rec = prepare_task(spec_json(cs), str(root))
    assert rec["status"] == "elsewhere" and rec["error"] is None
    # its collapses wait for it, then use its result
    out = {}
    waiting = threading.Thread(target=lambda: out.setdefault("rec", collapse_task(rec, 2.0, None)))
    waiting.start()
    time.sleep(0.3)
    assert waiting.is_alive()
    other.join(60)
    waiting.join(60)
    assert out["rec"]["status"] == "done"
    assert starts(fake) == [str(run), out["rec"]["run_dir"]]  # each run once
    # a preparation that ended elsewhere without a result fails its collapses with the reason
    bad = RunDir.init(root, prepare_prefix(spec.column(0.3, 0)), prepare_params(spec.column(0.3, 0))).path
    io.write_json(bad / "failed.json", {"error": "LIGGGHTS exited with code 1"})
    rec = collapse_task({"status": "elsewhere", "run_dir": str(bad), "spec": spec_json(spec.column(0.3, 0))}, 2.0, None)
    assert rec["status"] == "failed" and rec["error"] == "preparation did not finish elsewhere: LIGGGHTS exited with code 1"


def running_record(run: Path, **kw):
    run.mkdir(parents=True, exist_ok=True)
    io.write_json(run / "running.json", {"host": socket.gethostname(), "pid": os.getpid(), "since": time.time(),
                                         "beat": time.time(), **kw})
    return run


def test_status_tells_running_from_stale_and_interrupted(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    old = time.time() - 2 * STALE_AFTER
    cases = {
        "here": (running_record(tmp_path / "a"), "running", ""),
        "dead worker": (running_record(tmp_path / "b", pid=dead.pid), "pending", "interrupted"),
        "other host": (running_record(tmp_path / "c", host="elsewhere-node"), "running", "on elsewhere-node"),
        "other host, silent": (running_record(tmp_path / "d", host="elsewhere-node", beat=old), "stale",
                               "no heartbeat for 30 min"),
        "hung here": (running_record(tmp_path / "e", beat=old), "stale", "no heartbeat"),
        "old driver here": (tmp_path / "f", "running", ""),  # no heartbeat in its record: the pid decides
    }
    (tmp_path / "f").mkdir()
    io.write_json(tmp_path / "f" / "running.json", {"host": socket.gethostname(), "pid": os.getpid(), "since": old})
    for name, (run, state, reason) in cases.items():
        row = RunDir(run).state()
        assert row["state"] == state and reason in row["reason"], (name, row)
    (tmp_path / "g").mkdir()
    (tmp_path / "g" / "running.json").write_text("{ half")
    assert RunDir(tmp_path / "g").state()["state"] == "stale"
    (tmp_path / "h").mkdir()
    (tmp_path / "h" / "failed.json").write_text("{ half")
    assert RunDir(tmp_path / "h").state() == {"state": "failed", "reason": "failed (unreadable failed.json)",
                                      "run_dir": str(tmp_path / "h")}
    assert RunDir(tmp_path / "none").state()["state"] == "pending"
    rows = [{"kind": "prepare", "lw": 0.4, "replica": 0, "gamma": None, **RunDir(r).state()} for r, _, _ in cases.values()]
    assert format_status(rows).splitlines()[-1] == "0 done, 0 failed, 3 running, 2 stale, 1 pending of 6 runs"


def test_failures_do_not_stop_the_campaign_and_are_retried(tmp_path, fake, monkeypatch):
    from distributed import Client, LocalCluster

    spec = tiny(tmp_path, "fails")
    root = tmp_path / "runs"
    monkeypatch.setenv("FAKE_LIGGGHTS_FAIL", "prep-lw0.300")
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        records = campaign.run_campaign(spec, root, client, progress=False)
        assert sorted(r["status"] for r in records) == ["done"] * 3 + ["failed"] * 3
        rows = campaign_status(spec, root)
        assert [r["state"] for r in rows] == ["failed"] * 3 + ["done"] * 3
        assert "ERROR: fake failure" in rows[0]["reason"] and rows[1]["reason"] == "its preparation failed"
        monkeypatch.delenv("FAKE_LIGGGHTS_FAIL")
        campaign.run_campaign(spec, root, client, progress=False)  # the next run retries the failures only
    assert [r["state"] for r in campaign_status(spec, root)] == ["done"] * 6
    ran = starts(fake)
    assert len(ran) == 4 + 3 and len(set(ran)) == 6  # 4 runs, then the failed one and its 2 collapses


def test_slurm_tasks_run_every_run_and_wait_for_one_running_elsewhere(tmp_path, fake):
    from dem.campaign import run_task, task_list
    from dem.liggghts.rundirs import prepare_params, prepare_prefix

    spec = tiny(tmp_path, "slurm")
    root = tmp_path / "runs"
    cs = spec.column(0.3, 0)
    run = RunDir.init(root, prepare_prefix(cs), prepare_params(cs)).path
    out = {}
    with open(run / LOCK, "a") as lock:  # another driver holds preparation 0, then dies without a result
        fcntl.flock(lock, fcntl.LOCK_EX)
        waiting = threading.Thread(target=lambda: out.setdefault("rec", run_task(spec, root, 0)))
        waiting.start()
        time.sleep(0.3)
        assert waiting.is_alive() and starts(fake) == []
    waiting.join(60)
    assert out["rec"]["status"] == "done" and starts(fake) == [str(run)]  # then it ran here, once
    for i in range(1, len(task_list(spec))):
        assert run_task(spec, root, i)["status"] == "done"
    assert [r["state"] for r in campaign_status(spec, root)] == ["done"] * 6 and len(starts(fake)) == 6


def test_a_campaign_over_particle_families_runs_each_and_reports_them_apart(tmp_path, fake):
    from distributed import Client, LocalCluster

    from dem.campaign import write_report

    path = tmp_path / "families.toml"
    path.write_text(TINY.format(name="families", extra="").replace(
        "shapes = [0.3, 0.6]", 'shapes = [0.4, {shape = "z", lw = 0.4}, {shape = "bent", lw = 0.4, angle = 60}]')
        .replace("tube_diameter = 0.018", "tube_diameter = 0.022"))
    spec = CampaignSpec.from_toml(path)
    root = tmp_path / "runs"
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        records = campaign.run_campaign(spec, root, client, progress=False)
    assert sorted(r["status"] for r in records) == ["done"] * 9
    preps = sorted(p.name.rsplit("-", 1)[0] for p in root.glob("prep-*"))
    assert preps == ["prep-bent60-lw0.400-s5", "prep-lw0.400-s5", "prep-z-lw0.400-s5"]
    for d in root.glob("prep-*"):  # each preparation was built from its own family's clump
        assert io.read_json(d / "params.json")["spec"].get("shape_spec", {}) == (
            {} if d.name.startswith("prep-lw") else {"shape": "z"} if "-z-" in d.name
            else {"shape": "bent", "angle": 60.0})
    rep = write_report(spec, root)
    import pandas as pd

    shapes = pd.read_csv(rep / "shapes.csv")
    assert sorted(shapes["shape"]) == ["bent60", "u", "z"] and (shapes.collapses == 2).all()
    assert {p.name for p in rep.glob("fig3b_*.png")} == {"fig3b_lw0.400.png", "fig3b_z_lw0.400.png",
                                                         "fig3b_bent60_lw0.400.png"}


def test_collapse_overrides_share_the_preparations_and_name_their_own_collapses(tmp_path, fake):
    from dem.campaign.spec import expand
    from dem.errors import InputError

    base = tiny(tmp_path, "base")
    path = tmp_path / "own.toml"
    path.write_text(TINY.format(name="own", extra='[collapse_overrides]\ntangential = "no_history"\nf = 15'))
    own = CampaignSpec.from_toml(path)
    root = tmp_path / "runs"
    b, o = expand(base), expand(own)
    assert [r.prep_dir(root) for r in b] == [r.prep_dir(root) for r in o]  # the same prepared packings
    for rb, ro in zip(b, o):
        assert (rb.run_dir(root) == ro.run_dir(root)) == (rb.kind == "prepare")
    assert "collapse f=15, collapse tangential=no_history" in own.settings()
    # the task runs the collapse with its own settings, under the name the status looks for
    prep = prepare_task(spec_json(o[0].column), str(root))
    rec = collapse_task(prep, 2.0, o[2].t_collapse, collapse_set=o[2].collapse_set)
    assert rec["status"] == "done" and Path(rec["run_dir"]) == o[2].run_dir(root)
    assert io.read_json(Path(rec["run_dir"]) / "params.json")["set"] == {"f": 15.0, "tangential": "no_history"}
    deck = (Path(rec["run_dir"]) / "collapse.in").read_text()
    assert "tangential no_history" in deck
    assert [r["state"] for r in campaign_status(own, root)][:3] == ["done", "done", "pending"]
    path.write_text(TINY.format(name="bad", extra="[collapse_overrides]\nyoungs = 1e8"))
    with pytest.raises(InputError, match="^youngs cannot differ between a preparation and its collapse"):
        CampaignSpec.from_toml(path)
