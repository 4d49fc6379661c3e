"""A campaign survives being killed, a dying worker, Ctrl-C, a second driver on its store, and bad
stores (real Dask; real LIGGGHTS where marked ``liggghts``, else the stand-in binary)."""
import os
import signal
import subprocess
import sys
import threading
from collections import Counter
from pathlib import Path

import pytest

import fake_liggghts
from dem.campaign import CampaignSpec, campaign_status, run_campaign

from campaign_specs import TINY

pytestmark = pytest.mark.slow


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
    return fake_liggghts.wait_for(predicate, timeout, poll=0.2)


@pytest.mark.liggghts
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


@pytest.mark.liggghts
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


@pytest.mark.liggghts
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


def fake_env(tmp_path, driver="A", **settings) -> dict:
    """The environment of a driver whose workers run the stand-in binary (tests/fake_liggghts.py)."""
    env = {**os.environ, "DEM_LIGGGHTS": str(fake_liggghts.install(tmp_path / "bin")),
           "FAKE_LIGGGHTS_LOG": str(tmp_path / "fake.log"), "FAKE_DRIVER": driver,
           **{k: str(v) for k, v in settings.items()}}
    env.pop("DEM_TEMPLATES", None)
    return env


def fake_log(tmp_path) -> list[list[str]]:
    path = tmp_path / "fake.log"
    return [line.split() for line in path.read_text().splitlines()] if path.exists() else []


def campaign_cmd(spec_path, root, workers=2):
    return [sys.executable, "-m", "dem.cli", "campaign", "run", str(spec_path), "--root", str(root), "--workers",
            str(workers), "--no-progress"]


def test_ctrl_c_stops_cleanly_and_keeps_finished_results(tmp_path):
    """Deterministic: the stand-in binary holds every Gamma = 3 collapse until it is killed, so the
    campaign cannot end before the signal, and the test waits for explicit markers, not for time."""
    spec_path = write_spec(tmp_path, "ctrlc")
    root = tmp_path / "runs"
    # the driver reacts to SIGINT as at a terminal even when the tests run as a background job (a shell starts
    # those with SIGINT ignored, and Python then keeps it ignored)
    proc = subprocess.Popen(campaign_cmd(spec_path, root), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=fake_env(tmp_path, FAKE_LIGGGHTS_HOLD="collapse-g3.000"),
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # markers: a finished preparation, and a run held inside the binary
    assert wait_for(lambda: any(root.glob("prep-*/result.json")) and any(root.glob("prep-*/collapse-*/fake_holding")))
    proc.send_signal(signal.SIGINT)  # what Ctrl-C sends to the driver
    try:
        _, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted" in err and "Traceback" not in err
    assert wait_for(lambda: not liggghts_in(root), timeout=30), "LIGGGHTS outlived Ctrl-C"
    spec = CampaignSpec.from_toml(spec_path)
    held = {str(p.parent) for p in root.glob("prep-*/collapse-*/fake_holding")}
    assert wait_for(lambda: all(r["state"] == "pending" for r in campaign_status(spec, root) if r["run_dir"] in held))
    rows = campaign_status(spec, root)
    assert any(r["state"] == "done" and r["kind"] == "prepare" for r in rows)
    assert all(r["state"] in ("done", "pending") for r in rows)


def test_two_drivers_on_one_store_run_each_run_exactly_once(tmp_path):
    """Two `campaign run` on one store at once: every run is done once, by one of them, and nothing
    is deleted under a running one (the stand-in binary checks its files at the end of each run)."""
    spec_path = write_spec(tmp_path, "shared")
    root = tmp_path / "runs"
    procs = [subprocess.Popen(campaign_cmd(spec_path, root, workers=1), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=fake_env(tmp_path, driver, FAKE_LIGGGHTS_SLEEP=1))
             for driver in ("A", "B")]
    outs = [p.communicate(timeout=600) for p in procs]
    for p, (_, err) in zip(procs, outs):
        assert p.returncode == 0, err[-2000:]
    spec = CampaignSpec.from_toml(spec_path)
    rows = campaign_status(spec, root)
    assert [r["state"] for r in rows] == ["done"] * 6
    log = fake_log(tmp_path)
    ran = Counter(line[1] for line in log if line[0] == "start")
    assert sorted(ran) == sorted(r["run_dir"] for r in rows) and set(ran.values()) == {1}
    assert not [line for line in log if line[0] == "deleted"]
    by = Counter(line[2] for line in log if line[0] == "start")
    print(f"runs per driver: {dict(by)}")  # the drivers share the work (not asserted: it depends on timing)
