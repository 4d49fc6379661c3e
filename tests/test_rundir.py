"""dem.store.RunDir: one owner of a run's life cycle (init with the hash check, lock, running with
a heartbeat, failed with the traceback, done, state, result).  No LIGGGHTS here."""
import fcntl
import json
import math
import os
import socket
import subprocess
import sys
import threading
import time

import pytest

from dem import io, store
from dem.errors import InputError
from dem.store import LOCK, STALE_AFTER, RunDir, param_hash


def test_init_names_the_directory_by_its_parameters_and_checks_the_record(tmp_path):
    params = {"kind": "collapse", "gamma": 2, "prep": "p"}
    at = RunDir.at(tmp_path, "collapse-g2.000", params)
    assert at.name == f"collapse-g2.000-{param_hash(params)}" and not at.path.exists()  # at() creates nothing
    run = RunDir.init(tmp_path, "collapse-g2.000", params)
    assert run == at and json.loads((run.path / "params.json").read_text())["gamma"] == 2.0  # numbers as floats
    assert RunDir.init(tmp_path, "collapse-g2.000", {**params, "gamma": 2.0}) == run  # idempotent, type-blind
    assert run.params() == {"kind": "collapse", "gamma": 2.0, "prep": "p"}
    (run.path / "params.json").write_text('{"kind": "collapse", "gamma": 3.0, "prep": "p"}')
    with pytest.raises(InputError, match="params.json does not match the directory's name"):
        RunDir.init(tmp_path, "collapse-g2.000", params)
    (run.path / "params.json").write_text("{ half")
    with pytest.raises(InputError, match="does not match"):
        RunDir.init(tmp_path, "collapse-g2.000", params)


def test_result_is_the_mark_of_a_finished_run_and_follows_a_moved_store(tmp_path):
    run = RunDir.init(tmp_path / "a", "prep", {"k": 1})
    assert run.result() is None and not run.is_done and run.state()["state"] == "pending"
    run.write_result({"bodies": 6, "run_dir": str(run.path)})
    assert run.result() == {"bodies": 6, "run_dir": str(run.path)} and run.is_done
    assert run.result("column.restart") is None  # a required output is missing: not reusable
    (run.path / "column.restart").write_text("x")
    assert run.result("column.restart")["bodies"] == 6
    moved = tmp_path / "b"
    run.path.parent.rename(moved)
    again = RunDir(moved / run.name)
    assert again.result()["run_dir"] == str(again.path) and again.is_done
    (again.path / "result.json").write_text("{ half")  # half-written: not finished
    assert again.result() is None


def test_a_run_is_marked_running_beats_and_ends_done(tmp_path):
    run = RunDir.init(tmp_path, "r", {})
    io.write_json(run.path / "failed.json", {"error": "the last attempt"})
    assert run.state()["state"] == "failed"
    seen = []

    def work():
        for _ in range(3):
            rec = json.loads((run.path / "running.json").read_text())
            assert rec["host"] == socket.gethostname() and rec["pid"] == os.getpid()
            seen.append((rec["beat"], run.state()["state"], (run.path / "failed.json").exists()))
            time.sleep(0.25)

    assert run.run(work, heartbeat=0.05) == ("done", None)
    assert [s for _, s, _ in seen] == ["running"] * 3 and not any(f for _, _, f in seen)  # a retry is running
    assert seen[-1][0] > seen[0][0]  # the heartbeat
    assert not (run.path / "running.json").exists() and not (run.path / "failed.json").exists()


def test_any_exception_is_a_failed_record_with_its_traceback(tmp_path):
    run = RunDir.init(tmp_path, "r", {})

    def broken():
        raise OSError(28, "No space left on device")

    assert run.run(broken) == ("failed", "OSError: [Errno 28] No space left on device")
    failed = run.failure()
    assert failed["type"] == "OSError" and "in broken" in failed["traceback"] and failed["host"]
    assert run.state() == {"state": "failed", "reason": "OSError: [Errno 28] No space left on device",
                           "run_dir": str(run.path)}
    assert not (run.path / "running.json").exists()
    # a DemError keeps its own message; a message alone is recorded without a traceback
    assert run.run(lambda: (_ for _ in ()).throw(InputError("gamma must be in (0, 10], got 11"))) == \
        ("failed", "gamma must be in (0, 10], got 11")
    assert run.end("LIGGGHTS exit code 1", running=False) == "LIGGGHTS exit code 1"
    assert run.failure()["traceback"] is None
    run.mark_running()
    assert run.state()["state"] == "running" and run.failure() is None
    run.write_result({})
    run.end(None)
    assert run.state()["state"] == "done" and run.failure() is None
    # a directory that could not be made records nothing, but the message is kept
    assert RunDir(tmp_path / "never").end(ValueError("bad")) == "ValueError: bad"
    assert not (tmp_path / "never").exists()


def test_every_attempt_is_timed_and_the_history_sums_them(tmp_path):
    run = RunDir.init(tmp_path, "r", {})
    with pytest.raises(KeyboardInterrupt):
        run.run(lambda: (time.sleep(0.2), (_ for _ in ()).throw(KeyboardInterrupt))[1])
    assert run.run(lambda: time.sleep(0.1) or (_ for _ in ()).throw(ValueError("bad")))[0] == "failed"
    now = time.time()  # a process that died: from its start to its last heartbeat (every 10 s)
    io.write_json(run.path / "running.json", {"host": "h", "pid": 1, "since": now - 30.0, "beat": now - 5.0,
                                              "heartbeat": 10.0})
    before = time.time()
    assert run.run(lambda: time.sleep(0.1) or (_ for _ in ()).throw(OSError("disk full")))[0] == "failed"
    history = run.attempts()
    assert [a["outcome"] for a in history] == ["interrupted", "failed", "vanished", "failed"]
    seconds = [a["seconds"] for a in history]
    assert 0.2 <= seconds[0] < 5 and 0.1 <= seconds[1] < 5 and seconds[2] == pytest.approx(25.0)
    # the dead attempt ran at least to its last beat and died before its next one was due
    assert history[2]["since"] == pytest.approx(now - 30.0) and history[2]["seconds_at_least"] is True
    assert history[2]["seconds_at_most"] == pytest.approx(30.0, abs=0.5)
    # the attempt after it is timed from its own start, not from the dead one's
    assert history[3]["since"] >= before and 0.1 <= seconds[3] < 5
    assert all(a["at"] - a["since"] == pytest.approx(a["seconds"]) for a in history if a["outcome"] != "vanished")
    assert run.attempts_seconds() == pytest.approx(sum(seconds))
    before = time.time()
    assert run.run(lambda: time.sleep(0.1)) == ("done", None)
    last = run.attempts()[-1]
    assert last["outcome"] == "done" and last["since"] >= before and 0.1 <= last["seconds"] <= time.time() - before
    assert run.attempts_seconds() == 0.0  # the run is done: nothing before counts for a later redo
    with open(run.path / "attempts.jsonl", "a") as fh:  # a line of a version before attempts were timed
        fh.write(json.dumps({"outcome": "interrupted", "at": now}) + "\n")
    assert run.attempts_seconds() is None


def test_a_recomputed_run_costs_only_the_attempts_after_its_last_finish(tmp_path):
    """A finished run whose result was set aside is redone from scratch: the time before its
    last ``done`` is not the new result's.  A worker lost without a trace (KilledWorker) is
    timed by the running.json it left; a failure before the run could start costs nothing."""
    run = RunDir.init(tmp_path, "r", {})
    assert run.run(lambda: time.sleep(0.2)) == ("done", None)
    run.set_aside_result()
    assert run.attempts_seconds() == 0.0
    now = time.time()
    io.write_json(run.path / "running.json", {"host": "h", "pid": 1, "since": now - 90.0, "beat": now - 30.0})
    assert run.end("KilledWorker: the worker died", running=True) == "KilledWorker: the worker died"
    assert run.attempts()[-1]["outcome"] == "failed" and run.attempts()[-1]["seconds"] == pytest.approx(60.0)
    run.end(ValueError("bad params.json"), running=False)  # before the run could start
    assert run.attempts()[-1]["seconds"] == 0.0
    assert run.attempts_seconds() == pytest.approx(60.0)


def test_a_run_cost_counts_every_attempt_when_it_is_known():
    from postprocess.reports import run_cost_seconds

    assert run_cost_seconds({"wall_seconds": 5.0, "wall_seconds_total": 12.0, "resumed_from": [9]}) == 12.0
    assert run_cost_seconds({"wall_seconds": 5.0, "resumed_from": []}) == 5.0  # one attempt, before timing
    assert math.isnan(run_cost_seconds({"wall_seconds": 5.0, "resumed_from": [9]}))  # earlier attempts untimed
    assert math.isnan(run_cost_seconds({"wall_seconds": 5.0, "wall_seconds_total": None}))


def test_ctrl_c_propagates_and_releases_the_lock(tmp_path):
    run = RunDir.init(tmp_path, "r", {})

    def interrupted():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run.run(interrupted)
    assert run.failure() is None  # not a failure
    with open(run.path / LOCK) as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)


def test_a_locked_run_is_elsewhere_and_can_be_waited_for(tmp_path):
    run = RunDir.init(tmp_path, "r", {})
    calls = []
    with open(run.path / LOCK, "a") as other:  # another driver holds it
        fcntl.flock(other, fcntl.LOCK_EX)
        assert run.run(lambda: calls.append(1)) == ("elsewhere", None) and calls == []
        assert not (run.path / "running.json").exists()
        with run.lock() as held:
            assert held is False
        waiter = threading.Thread(target=run.wait_unlocked)
        waiter.start()
        time.sleep(0.2)
        assert waiter.is_alive()
    waiter.join(10)
    assert not waiter.is_alive()
    with run.lock() as held:
        assert held is True
        assert RunDir(run.path).run(lambda: calls.append(1)) == ("elsewhere", None)  # held by us, here


def test_states_running_stale_interrupted_and_records_that_vanish(tmp_path, monkeypatch):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    old = time.time() - 2 * STALE_AFTER

    def running(name, **kw):
        run = RunDir(tmp_path / name)
        run.path.mkdir()
        io.write_json(run.path / "running.json", {"host": socket.gethostname(), "pid": os.getpid(),
                                                  "since": time.time(), "beat": time.time(), **kw})
        return run

    assert running("a").state()["state"] == "running"
    assert running("b", pid=dead.pid).state()["reason"].startswith("interrupted")
    assert running("c", host="node7").state() == {"state": "running", "reason": "on node7",
                                                  "run_dir": str(tmp_path / "c")}
    assert running("d", host="node7", beat=old).state()["state"] == "stale"
    assert running("e", beat=old).state()["state"] == "stale"
    (tmp_path / "f").mkdir()
    (tmp_path / "f" / "running.json").write_text("[1, 2]")
    assert RunDir(tmp_path / "f").state()["state"] == "stale"  # unreadable
    assert RunDir(tmp_path / "none").state()["state"] == "pending"
    # a run that ends between the checks and the read
    run = running("g")
    real = io.read_json

    def ending(path):
        if os.path.basename(path) == "running.json":
            io.write_json(run.path / "result.json", {})
            os.unlink(path)
        return real(path)

    monkeypatch.setattr(io, "read_json", ending)
    assert run.state()["state"] == "done"
    assert set(store.STATES) == {"done", "failed", "running", "stale", "pending"}
