"""A campaign survives being killed, a dying worker, and bad stores (real LIGGGHTS, real Dask)."""
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from dem.campaign import CampaignSpec, campaign_status, run_campaign

from test_campaign import TINY

pytestmark = [pytest.mark.liggghts, pytest.mark.slow]


def write_spec(tmp_path, name):
    """The tiny campaign with longer preparations (a few seconds each)."""
    path = tmp_path / f"{name}.toml"
    path.write_text(TINY.format(name=name, extra="").replace("t_prep = 0.0667", "t_prep = 0.2"))
    return path


def liggghts_in(root: Path) -> list[int]:
    """LIGGGHTS processes whose working directory is inside ``root``."""
    pids = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            if "liggghts" in (p / "comm").read_text() and str(root) in os.readlink(p / "cwd"):
                pids.append(int(p.name))
        except OSError:
            continue
    return pids


def wait_for(predicate, timeout=120):
    end = time.time() + timeout
    while time.time() < end:
        if predicate():
            return True
        time.sleep(0.2)
    return False


def test_sigkill_of_the_driver_and_children_then_resume(tmp_path):
    spec_path = write_spec(tmp_path, "kill")
    root = tmp_path / "runs"
    cmd = [sys.executable, "-m", "dem.cli", "campaign", "run", str(spec_path), "--root", str(root), "--workers", "2",
           "--no-progress"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # kill once something has finished and something else is running
    assert wait_for(lambda: any(root.glob("**/result.json")) and liggghts_in(root))
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert wait_for(lambda: not liggghts_in(root), timeout=20), "LIGGGHTS outlived its campaign"
    spec = CampaignSpec.from_toml(spec_path)
    # the workers die with the driver (at once, or as soon as they lose their scheduler)
    assert wait_for(lambda: all(r["state"] != "running" for r in campaign_status(spec, root)), timeout=60)
    rows = campaign_status(spec, root)
    done = {r["run_dir"]: Path(r["run_dir"], "result.json").stat().st_mtime_ns for r in rows if r["state"] == "done"}
    assert 0 < len(done) < 6
    for r in rows:  # nothing half-written counts as finished
        assert r["state"] in ("done", "pending")
        if r["state"] == "done" and r["kind"] == "prepare":
            assert Path(r["run_dir"], "column.restart").exists()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-2000:]
    rows = campaign_status(spec, root)
    assert [r["state"] for r in rows] == ["done"] * 6
    for run_dir, stamp in done.items():  # nothing finished was recomputed
        assert Path(run_dir, "result.json").stat().st_mtime_ns == stamp


def test_a_worker_that_dies_mid_run_does_not_lose_the_campaign(tmp_path):
    from distributed import Client, LocalCluster

    spec = CampaignSpec.from_toml(write_spec(tmp_path, "worker"))
    root = tmp_path / "runs"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      host="127.0.0.1") as cluster, Client(cluster) as client:
        out = {}
        t = threading.Thread(target=lambda: out.setdefault("records", run_campaign(spec, root, client, False)))
        t.start()
        assert wait_for(lambda: liggghts_in(root))
        pids = client.run(os.getpid)
        os.kill(next(iter(pids.values())), signal.SIGKILL)
        t.join(600)
        assert not t.is_alive()
    assert [r["state"] for r in campaign_status(spec, root)] == ["done"] * 6


def test_unwritable_campaign_directory_is_a_clear_error(tmp_path):
    spec_path = write_spec(tmp_path, "nowhere")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    out = subprocess.run([sys.executable, "-m", "dem.cli", "campaign", "run", str(spec_path), "--root",
                          str(blocker / "runs"), "--workers", "1", "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 2
    assert "campaign directory" in out.stderr and "cannot write" in out.stderr
    assert "Traceback" not in out.stderr


def test_a_corrupted_record_fails_that_run_only(tmp_path):
    from distributed import Client, LocalCluster

    spec = CampaignSpec.from_toml(write_spec(tmp_path, "corrupt"))
    root = tmp_path / "runs"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      host="127.0.0.1") as cluster, Client(cluster) as client:
        run_campaign(spec, root, client, False)
        victim = sorted(root.glob("prep-*/collapse-*"))[0]
        (victim / "result.json").unlink()
        (victim / "params.json").write_text('{"kind": "collapse", "gamma": 99}')
        records = run_campaign(spec, root, client, False)
    failed = [r for r in records if r["status"] == "failed"]
    assert len(failed) == 1 and "params.json does not match" in failed[0]["error"]


def test_ctrl_c_stops_cleanly_and_keeps_finished_results(tmp_path):
    spec_path = write_spec(tmp_path, "ctrlc")
    root = tmp_path / "runs"
    cmd = [sys.executable, "-m", "dem.cli", "campaign", "run", str(spec_path), "--root", str(root), "--workers", "2",
           "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert wait_for(lambda: any(root.glob("**/result.json")) and liggghts_in(root))
    proc.send_signal(signal.SIGINT)  # what Ctrl-C sends to the driver
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert "interrupted" in err and "Traceback" not in err
    assert wait_for(lambda: not liggghts_in(root), timeout=30), "LIGGGHTS outlived Ctrl-C"
    spec = CampaignSpec.from_toml(spec_path)
    assert any(r["state"] == "done" for r in campaign_status(spec, root))
