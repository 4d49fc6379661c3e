"""One owner per run and every end recorded, whoever runs it: `dem column` commands hold the run's
lock and record their failures as campaign tasks do; a result whose outputs are gone is set aside
and redone; a timeout, Ctrl-C or SIGTERM ends LIGGGHTS's whole process group; an attempt that ends
(or dies) stays in the run's history.  The stand-in LIGGGHTS binary (tests/fake_liggghts.py)."""
import json
import os
import signal
import subprocess
import sys
import threading
import tomllib
from pathlib import Path

import pytest

from campaign_specs import TINY as TINY_SPEC
from fake_liggghts import wait_for
from dem.campaign import prepare_task, spec_json
from dem.campaign.driver import lost_task
from dem.errors import Terminated
from dem.liggghts.preparation import Preparation, prepare
from dem.liggghts.specs import column_spec
from dem.liggghts.runner import LiggghtsRunError, execute, stop_all
from dem.store import RunDir

TINY = tomllib.loads(TINY_SPEC.format(name="own", extra=""))["overrides"]  # the campaign tests' tiny column


def starts(log: Path) -> int:
    return sum(line.startswith("start") for line in log.read_text().splitlines()) if log.exists() else 0


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (exited, not yet reaped by its parent) is not running
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def spec(seed=5):
    return column_spec(0.3, seed, "quick", **TINY)


def test_a_column_command_records_its_failure_and_its_history(tmp_path, fake, monkeypatch):
    monkeypatch.setenv("FAKE_LIGGGHTS_FAIL", "prep-")
    with pytest.raises(LiggghtsRunError, match="exited with code 1"):
        prepare(spec(), tmp_path / "runs")
    run = RunDir(next((tmp_path / "runs").glob("prep-*")))
    failed = run.failure()
    assert failed["type"] == "LiggghtsRunError" and failed["step"] == "prepare: execute" and failed["exit_code"] == 1
    assert run.state()["state"] == "failed" and "exited with code 1" in run.state()["reason"]
    assert not (run.path / "running.json").exists()
    monkeypatch.delenv("FAKE_LIGGGHTS_FAIL")
    res = prepare(spec(), tmp_path / "runs")  # the retry succeeds; the first failure stays in the history
    assert res.software["mpi_procs"] == 1 and res.outputs == ["column.restart"]
    assert run.failure() is None and run.state()["state"] == "done"
    assert [a["outcome"] for a in run.attempts()] == ["failed", "done"]
    assert run.attempts()[0]["exit_code"] == 1 and "traceback" not in run.attempts()[0]


def test_a_result_without_its_outputs_is_not_done_and_is_redone(tmp_path, fake, monkeypatch):
    root = tmp_path / "runs"
    first = prepare(spec(), root)
    run = RunDir(first.run_dir)
    (run.path / "column.restart").unlink()
    assert run.state() == {"state": "pending", "reason": "result.json without its outputs; will be redone",
                           "run_dir": str(run.path)}
    monkeypatch.setenv("FAKE_LIGGGHTS_SLEEP", "0.5")
    again = prepare(spec(), root)
    assert starts(fake) == 2 and (run.path / "column.restart").exists() and run.state()["state"] == "done"
    # the redo is timed on its own: the first finish is not part of its cost
    assert again.wall_seconds >= 0.5 and again.wall_seconds_total == pytest.approx(again.wall_seconds)
    assert [a["outcome"] for a in run.attempts()] == ["done", "done"]
    invalid = list(run.path.glob("result.invalid-*.json"))
    assert len(invalid) == 1 and json.loads(invalid[0].read_text())["bodies"] == first.bodies


def test_a_finished_run_is_taken_without_the_binary(tmp_path, fake, monkeypatch):
    root = tmp_path / "runs"
    prepare(spec(), root)
    monkeypatch.setenv("DEM_LIGGGHTS", str(tmp_path / "no-such-binary"))
    rec = prepare_task(spec_json(spec()), str(root))
    assert rec["status"] == "done" and not (Path(rec["run_dir"]) / "failed.json").exists()
    assert prepare(spec(), root).bodies == 6


def test_a_process_that_died_holding_a_run_is_kept_in_its_history(tmp_path, fake):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stage = Preparation(spec(), tmp_path / "runs")
    run = stage.run_dir()
    (run.path / "running.json").write_text(json.dumps({"host": "here", "pid": dead.pid, "since": 1.0, "beat": 2.0}))
    stage.run(run)
    assert [(a["outcome"], a.get("pid")) for a in run.attempts()][0] == ("vanished", dead.pid)
    assert [a["outcome"] for a in run.attempts()][1:] == ["done"]


KILLABLE_OWNER = """import sys, time
from pathlib import Path
import dem.store
from dem.liggghts.preparation import prepare
from dem.liggghts.specs import column_spec
dem.store.HEARTBEAT = 0.2
prepare(column_spec(0.3, 5, "quick", **{overrides!r}), Path(sys.argv[1]))
"""


def test_a_run_killed_with_sigkill_is_resumed_and_each_attempt_timed_on_its_own(tmp_path, fake):
    """kill -9 of the owner's whole process group: no stand-in LIGGGHTS is left, and the next
    attempt records the killed one as vanished (timed to its last heartbeat, 0.2 s apart) and
    is timed from its own start."""
    import time

    root = tmp_path / "runs"
    env = {**os.environ, "FAKE_LIGGGHTS_HOLD": "prep-"}
    owner = subprocess.Popen([sys.executable, "-c", KILLABLE_OWNER.format(overrides=TINY), str(root)], env=env,
                             start_new_session=True)
    assert wait_for(lambda: any(root.glob("prep-*/fake_holding")), 60)
    held = next(root.glob("prep-*"))
    pid = int((held / "fake_holding").read_text())
    first = json.loads((held / "running.json").read_text())
    assert wait_for(lambda: json.loads((held / "running.json").read_text())["beat"] > first["since"] + 1.0, 30)
    os.killpg(owner.pid, signal.SIGKILL)
    owner.wait(10)
    killed_at = time.time()
    assert wait_for(lambda: not alive(pid), 10), "the stand-in LIGGGHTS outlived its owner"
    left = json.loads((held / "running.json").read_text())  # the killed owner could not clean up
    assert left["since"] == first["since"] and left["heartbeat"] == 0.2
    time.sleep(1.0)  # the gap between the kill and the rerun belongs to no attempt
    resumed_at = time.time()
    res = prepare(spec(), root)
    ended_at = time.time()
    vanished, done = RunDir(held).attempts()
    assert vanished["outcome"] == "vanished" and vanished["pid"] == owner.pid
    assert vanished["since"] == first["since"] and vanished["seconds_at_least"] is True
    assert vanished["seconds"] == pytest.approx(left["beat"] - first["since"])
    assert 1.0 < vanished["seconds"] <= killed_at - first["since"]
    assert vanished["seconds"] <= vanished["seconds_at_most"] <= vanished["seconds"] + 0.2 + 1e-6
    assert done["outcome"] == "done" and resumed_at <= done["since"] <= done["at"] <= ended_at
    assert done["seconds"] == pytest.approx(done["at"] - done["since"]) and done["seconds"] < ended_at - resumed_at
    assert res.wall_seconds_total == pytest.approx(vanished["seconds"] + res.wall_seconds)
    assert res.wall_seconds <= done["seconds"]


def test_a_second_owner_waits_for_the_first_and_takes_its_result(tmp_path, fake, monkeypatch):
    monkeypatch.setenv("FAKE_LIGGGHTS_SLEEP", "1.0")
    root = tmp_path / "runs"
    out, told = {}, []
    first = threading.Thread(target=lambda: out.setdefault("first", prepare(spec(), root)))
    first.start()
    assert wait_for(lambda: any(root.glob("prep-*/running.json")))
    second = prepare(spec(), root, on_wait=told.append)
    first.join(30)
    assert starts(fake) == 1 and second == out["first"]
    assert told and told[0]["pid"] == os.getpid()


def test_a_timeout_ends_the_whole_process_group(tmp_path):
    """A binary that leaves a child (as mpirun leaves its ranks) loses both at the timeout."""
    exe = tmp_path / "liggghts"
    exe.write_text("#!/bin/sh\ncase \"$1\" in -h) echo 'LIGGGHTS (Version FAKE)'; exit 0;; esac\n"
                   "sleep 300 &\necho $! > child.pid\nwait\n")
    exe.chmod(0o755)
    run = tmp_path / "run"
    run.mkdir()
    (run / "deck.in").write_text("")
    with pytest.raises(LiggghtsRunError, match="timed out after 1 s") as err:
        execute(run, "deck.in", str(exe), timeout=1.0)
    assert err.value.returncode is None and err.value.signal == "SIGTERM"
    child = int((run / "child.pid").read_text())
    assert wait_for(lambda: not alive(child), 10)


def test_stop_all_interrupts_the_runs_of_other_threads(tmp_path, fake, monkeypatch):
    monkeypatch.setenv("FAKE_LIGGGHTS_HOLD", "prep-")
    root = tmp_path / "runs"
    raised = []

    def work():
        try:
            prepare(spec(), root)
        except BaseException as exc:  # noqa: B036 - the interruption is what is tested
            raised.append(exc)

    t = threading.Thread(target=work)
    t.start()
    assert wait_for(lambda: any(root.glob("prep-*/fake_holding")))
    held = next(root.glob("prep-*"))
    pid = int((held / "fake_holding").read_text())
    stop_all(Terminated("terminated by signal 15 (SIGTERM)"))
    t.join(30)
    assert len(raised) == 1 and isinstance(raised[0], Terminated)
    assert not alive(pid)
    run = RunDir(held)
    assert run.failure() is None and [a["outcome"] for a in run.attempts()] == ["interrupted"]
    assert run.state()["state"] == "pending" and "interrupted (Terminated" in run.state()["reason"]


def test_sigterm_of_a_column_command_exits_143_and_leaves_no_liggghts(tmp_path, fake):
    env = {**os.environ, "FAKE_LIGGGHTS_HOLD": "prep-"}
    root = tmp_path / "runs"
    sets = [a for k, v in TINY.items() for a in ("--set", f"{k}={v}")]
    proc = subprocess.Popen([sys.executable, "-m", "dem.cli", "column", "prepare", "--lw", "0.3", "--seed", "5",
                             "--no-progress", "--root", str(root), *sets], env=env, stderr=subprocess.PIPE, text=True)
    assert wait_for(lambda: any(root.glob("prep-*/fake_holding")), 60)
    held = next(root.glob("prep-*"))
    pid = int((held / "fake_holding").read_text())
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143 and err.strip().splitlines() == [
        "dem: terminated (SIGTERM); finished results are kept, rerun to resume"]
    assert wait_for(lambda: not alive(pid), 10)
    assert [a["outcome"] for a in RunDir(held).attempts()] == ["interrupted"]


def test_a_lost_task_is_a_failed_record_unless_its_run_is_held(tmp_path):
    import fcntl

    run = RunDir.init(tmp_path, "prep", {"k": 1})
    rec = lost_task(run.path, None, RuntimeError("KilledWorker: worker died"))
    assert rec == {"status": "failed", "run_dir": str(run.path),
                   "error": "the task was lost: RuntimeError: KilledWorker: worker died"}
    assert run.state() == {"state": "failed", "reason": rec["error"], "run_dir": str(run.path)}
    other = RunDir.init(tmp_path, "prep", {"k": 2})
    with open(other.path / "run.lock", "a") as fh:  # someone runs it: their record, not ours
        fcntl.flock(fh, fcntl.LOCK_EX)
        assert lost_task(other.path, 2.0, RuntimeError("x"))["gamma"] == 2.0
    assert other.failure() is None
    assert lost_task(tmp_path / "never-made", 3.0, RuntimeError("x"))["status"] == "failed"


RANK_STAND_IN = ("#!/bin/sh\ncase \"$1\" in -h) echo 'LIGGGHTS (Version FAKE)'; exit 0;; esac\n"
                 "echo $$ > rank$OMPI_COMM_WORLD_RANK.pid\nexec sleep 300\n")


def _mpi_run(tmp_path):
    exe = tmp_path / "liggghts"
    exe.write_text(RANK_STAND_IN)
    exe.chmod(0o755)
    run = tmp_path / "run"
    run.mkdir()
    (run / "deck.in").write_text("")
    return exe, run


def _rank_pids(run) -> list[int]:
    files = [run / f"rank{r}.pid" for r in (0, 1)]
    assert wait_for(lambda: all(f.exists() and f.read_text().strip() for f in files), 60)
    return [int(f.read_text()) for f in files]


@pytest.mark.liggghts  # Open MPI's mpirun comes with Debian's liggghts
def test_mpirun_passes_the_term_of_a_dead_owner_on_to_its_ranks(tmp_path):
    """A run's owner killed outright (SIGKILL: no cleanup of its own runs) still leaves no rank
    behind: the kernel sends mpirun a TERM (pdeathsig), and mpirun ends its ranks."""
    exe, run = _mpi_run(tmp_path)
    owner = subprocess.Popen([sys.executable, "-c", "import sys; from dem.liggghts.runner import execute; "
                              "execute(sys.argv[1], 'deck.in', sys.argv[2], mpi_procs=2)", str(run), str(exe)])
    ranks = _rank_pids(run)
    assert all(alive(pid) for pid in ranks)
    owner.kill()
    owner.wait(10)
    assert wait_for(lambda: not any(alive(pid) for pid in ranks), 30), "an MPI rank outlived its owner"


@pytest.mark.liggghts
def test_a_timeout_under_mpirun_ends_every_rank(tmp_path):
    exe, run = _mpi_run(tmp_path)
    with pytest.raises(LiggghtsRunError, match="timed out after 3 s"):
        execute(run, "deck.in", str(exe), timeout=3.0, mpi_procs=2)
    ranks = [int((run / f"rank{r}.pid").read_text()) for r in (0, 1)]
    assert wait_for(lambda: not any(alive(pid) for pid in ranks), 10)
