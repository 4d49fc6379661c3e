"""The run store (after signac's job model), kept light to import.

A run directory is named by a hash of its normalised parameters and holds
them as ``params.json``; initialisation is idempotent; a run is done when its
``result.json`` exists (written last, atomically).  :class:`RunDir` owns a
run's whole life cycle: init (with the hash check), the lock, running (with a
heartbeat), failed (with the traceback), done, its state and its result.
"""
from __future__ import annotations

import fcntl
import hashlib
import json
import math
import os
import socket
import threading
import time
import traceback
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from . import io
from .errors import DemError, InputError

#: A running run rewrites its ``running.json`` every HEARTBEAT s; one whose last beat is older than
#: STALE_AFTER s (its host or worker died, or hangs) is shown as *stale*, not as running.
HEARTBEAT = 60.0
STALE_AFTER = 15 * 60.0
#: The records of a run directory: its parameters, its result (the mark of a finished run), the
#: lock (``flock``; the kernel releases it when its holder dies), and the running and failed records.
PARAMS, RESULT, LOCK, RUNNING, FAILED = "params.json", "result.json", "run.lock", "running.json", "failed.json"
#: Every attempt that ended (done, failed, interrupted, or vanished: its process died without a
#: word, as under kill -9), one JSON line each, oldest first: a retry never erases why an earlier
#: attempt ended.  Each line has the attempt's start ``since`` (time.time()) and its wall ``seconds``;
#: a vanished attempt is timed from its start to its last heartbeat, the time it is known to have
#: run (``seconds_at_least``: it may have run up to one heartbeat longer; ``seconds_at_most`` bounds
#: it when its record names its heartbeat period).
ATTEMPTS = "attempts.jsonl"
#: The states a run can be in (``campaign status``).
STATES = ("done", "failed", "running", "stale", "pending")


def param_hash(params: dict) -> str:
    """Stable hash of normalised parameters (ints and floats of equal value hash alike)."""
    text = json.dumps(_normalise(params), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _normalise(obj):
    if isinstance(obj, dict):
        return {str(k): _normalise(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_normalise(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (int, float, np.integer, np.floating)):
        v = float(obj)
        return repr(round(v, 12))  # floats and ints of equal value, formatted alike
    return obj


def as_floats(obj):
    """A copy of nested dicts/lists with every number (not bool) as a float, so that
    an int and a float of the same value are recorded, and hashed, alike."""
    if isinstance(obj, dict):
        return {k: as_floats(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [as_floats(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (int, float, np.integer, np.floating)):
        return float(obj)
    return obj


def read_record(path: Path):
    """A small JSON record: None when missing, {} when unreadable (or not an object)."""
    try:
        rec = io.read_json(path)
    except FileNotFoundError:
        return None
    except (OSError, ValueError):
        return {}
    return rec if isinstance(rec, dict) else {}


def failure_record(error) -> dict:
    """What ``failed.json`` says of ``error``: its one-line message, type and traceback, and the
    ``step`` that raised, the ``exit_code`` and the ``signal`` when the exception carries them
    (``dem_step``, ``returncode``, ``signal`` attributes); a message alone has no type."""
    if not isinstance(error, BaseException):
        return {"error": error_message(error), "type": None, "traceback": None}
    record = {"error": error_message(error) or type(error).__name__, "type": type(error).__name__,
              "traceback": "".join(traceback.format_exception(type(error), error, error.__traceback__))}
    for key, attr in (("step", "dem_step"), ("exit_code", "returncode"), ("signal", "signal")):
        value = getattr(error, attr, None)
        if value is not None:
            record[key] = value
    return record


def error_message(error) -> str | None:
    """The one-line message of a failure: a DemError's own, else ``Type: message`` (``Type`` alone
    when it has no message, as a bare KeyboardInterrupt)."""
    if isinstance(error, BaseException):
        if isinstance(error, DemError):
            return str(error)
        return f"{type(error).__name__}: {error}" if str(error) else type(error).__name__
    return None if error is None else str(error)


class RunDir:
    """One run directory and its life cycle.

    ``RunDir.init(root, prefix, params)`` creates (or finds, checking its
    ``params.json`` against the name) ``root/prefix-<hash>``.  A stage writes
    its outputs, then :meth:`write_result`; :meth:`result` reads it back (None:
    not finished).  A task runs the stage under :meth:`run`: the lock for the
    whole run, ``running.json`` with a heartbeat, ``failed.json`` with the
    traceback of whatever raised.  :meth:`state` is what ``campaign status``
    shows: done, failed, running, stale or pending, with the reason.
    """

    __slots__ = ("path",)

    def __init__(self, path):
        self.path = path if isinstance(path, Path) else Path(path)

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    def __eq__(self, other) -> bool:
        return isinstance(other, RunDir) and other.path == self.path

    def __hash__(self) -> int:
        return hash(self.path)

    @property
    def name(self) -> str:
        return self.path.name

    # ------------------------------------------------------------ identity
    @classmethod
    def at(cls, root, prefix: str, params: dict) -> "RunDir":
        """The run directory of ``params`` under ``root`` (nothing is created)."""
        return cls((root if isinstance(root, Path) else Path(root)) / f"{prefix}-{param_hash(params)}")

    @classmethod
    def init(cls, root, prefix: str, params: dict) -> "RunDir":
        """Create (or find) the run directory for ``params`` (:meth:`ensure`)."""
        return cls.at(root, prefix, params).ensure(params)

    def ensure(self, params: dict) -> "RunDir":
        """Create this directory with its ``params.json``, or check the one it has: a record that
        does not match (corrupted or edited) is an InputError, never overwritten."""
        record = self.path / PARAMS
        if record.exists():
            try:
                stored = io.read_json(record)
            except (OSError, ValueError):
                stored = None
            if not isinstance(stored, dict) or param_hash(stored) != param_hash(params):
                raise InputError(f"{self.path}: params.json does not match the directory's name (corrupted or "
                                 "edited); move the directory away to recompute")
        else:
            io.ensure_writable_dir(self.path, option="run directory")
            io.write_json(record, as_floats(params))
        return self

    def params(self) -> dict | None:
        return read_record(self.path / PARAMS)

    # ------------------------------------------------------------- result
    def result(self, *required: str) -> dict | None:
        """The result record, or None if the run has not finished: no readable ``result.json``,
        or one of its outputs missing (the ``required`` files, such as a preparation's restart,
        and those the record lists under ``outputs``).  Its ``run_dir`` is where the run is now
        (a store may have been moved or copied)."""
        try:
            rec = io.read_json(self.path / RESULT)
        except (OSError, ValueError):
            return None
        if not isinstance(rec, dict):
            return None
        outputs = rec.get("outputs") if isinstance(rec.get("outputs"), list) else []
        if any(not (self.path / str(name)).exists() for name in (*required, *outputs)):
            return None
        if "run_dir" in rec:
            rec["run_dir"] = str(self.path)
        return rec

    def write_result(self, record: dict) -> None:
        """Finish the run: ``result.json``, written last and atomically.  Its ``outputs`` (a list of
        file names, optional) must stand beside it for the run to count as done."""
        io.write_json(self.path / RESULT, record)

    def set_aside_result(self) -> Path | None:
        """Before a run is recomputed: a ``result.json`` that does not hold (its outputs are
        missing) is renamed to ``result.invalid-<time>.json``, so that it never counts as done
        while the run is redone.  Returns the new name (None: there was none)."""
        src = self.path / RESULT
        if not src.exists():
            return None
        dst = self.path / f"result.invalid-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}.json"
        os.replace(src, dst)
        return dst

    @property
    def is_done(self) -> bool:
        return self.result() is not None

    # ---------------------------------------------------------------- lock
    @contextmanager
    def lock(self, wait: bool = False, on_wait=None):
        """Hold the run's lock (``flock`` on ``run.lock``) inside the block; yields False at once,
        without it, when another process holds it (unless ``wait``: then block until it is free,
        calling ``on_wait(running_record)`` first)."""
        with open(self.path / LOCK, "a") as fh:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if not wait:
                    yield False
                    return
                if on_wait is not None:
                    on_wait(read_record(self.path / RUNNING) or {})
                fcntl.flock(fh, fcntl.LOCK_EX)
            yield True

    def wait_unlocked(self) -> None:
        """Block until no process holds the lock (another driver's run of it has ended)."""
        with self.lock(wait=True):
            pass

    # ------------------------------------------------------------- records
    def mark_running(self, since: float | None = None, heartbeat: float | None = None) -> float:
        """The run starts (or a failed one is retried): it shows as running, from ``since`` (default
        now; this attempt's own start, whatever an earlier attempt left).  A ``running.json`` left by
        a process that died (the caller holds the lock, so its writer is gone) first goes to the
        attempts' history as *vanished*, timed by its own record (:meth:`_vanished_timing`); the
        previous failure is there already.  ``heartbeat``: the period this attempt beats at, s
        (recorded so that a later attempt can bound this one's time if it dies)."""
        left = read_record(self.path / RUNNING)
        if left is not None:
            self._attempt("vanished", None, {k: left.get(k) for k in ("host", "pid", "beat")},
                          **self._vanished_timing(left))
        (self.path / FAILED).unlink(missing_ok=True)
        return self._write_running(since, heartbeat)

    def _write_running(self, since: float | None = None, heartbeat: float | None = None) -> float:
        now = time.time()
        since = now if since is None else since
        record = {"host": socket.gethostname(), "pid": os.getpid(), "since": since, "beat": now}
        if heartbeat is not None:
            record["heartbeat"] = heartbeat
        io.write_json(self.path / RUNNING, record)
        return since

    @staticmethod
    def _timing_of(left: dict | None) -> tuple[float | None, float | None]:
        """(start, seconds) of the attempt whose ``running.json`` record is ``left``: from its start
        to its last heartbeat, at least as long as it ran; (None, None) without a readable record."""
        try:
            since = float(left["since"])
            return since, max(0.0, float(left["beat"]) - since)
        except (KeyError, TypeError, ValueError):
            return None, None

    @classmethod
    def _vanished_timing(cls, left: dict) -> dict:
        """The timing of an attempt that died without a word, from the ``running.json`` it left:
        ``since``, ``seconds`` from its start to its last heartbeat (what it is known to have run),
        ``seconds_at_least`` (True), and ``seconds_at_most`` when the record names its heartbeat
        period (it died before its next beat was due).  Without a readable record, no timing:
        the history's sum is then unknown (:meth:`attempts_seconds` is None)."""
        since, seconds = cls._timing_of(left)
        if since is None:
            return {}
        timing = {"since": since, "seconds": seconds, "seconds_at_least": True}
        period = left.get("heartbeat")
        if isinstance(period, (int, float)) and not isinstance(period, bool) and period > 0:
            timing["seconds_at_most"] = min(seconds + float(period), max(seconds, time.time() - since))
        return timing

    def mark_failed(self, error, since: float | None = None, seconds: float | None = None) -> str | None:
        """``failed.json``: the error (an exception, with its type, traceback and, when it has
        them, the step that raised and the exit code or signal; or a message).  Returns its
        one-line message; a run directory that could not be made records nothing.  ``since``:
        when the attempt started (time.time()), for its wall seconds in the history (or
        ``seconds`` themselves)."""
        message = error_message(error)
        record = failure_record(error)
        if self.path.is_dir():
            io.write_json(self.path / FAILED, {**record, "at": time.time(), "host": socket.gethostname()})
            self._attempt("failed", error, since=since, seconds=seconds)
        return message

    def mark_done(self, since: float | None = None, seconds: float | None = None) -> None:
        """A run that succeeded has no failed record."""
        if self.path.is_dir():
            (self.path / FAILED).unlink(missing_ok=True)
            self._attempt("done", None, since=since, seconds=seconds)

    def _attempt(self, outcome: str, error, extra: dict | None = None, since: float | None = None,
                 seconds: float | None = None, **bounds) -> None:
        """One line of the history, with the attempt's start ``since`` and its wall ``seconds``
        (by default from ``since`` to now) when they are known, and any ``bounds`` on them
        (``seconds_at_least``, ``seconds_at_most``)."""
        now = time.time()
        if seconds is None and since is not None:
            seconds = max(0.0, now - since)
        timing = {k: v for k, v in (("since", since), ("seconds", seconds), *bounds.items()) if v is not None}
        line = {"outcome": outcome, "at": now, "host": socket.gethostname(), "pid": os.getpid(),
                **(failure_record(error) if error is not None else {}), **timing, **(extra or {})}
        line.pop("traceback", None)  # failed.json keeps it; the history keeps the one-line reasons
        with open(self.path / ATTEMPTS, "a") as fh:  # appends of one line each: no partial record is reused
            fh.write(json.dumps(line) + "\n")

    def attempts(self) -> list[dict]:
        """The history of ended attempts (:data:`ATTEMPTS`), oldest first; unreadable lines skipped."""
        try:
            lines = (self.path / ATTEMPTS).read_text().splitlines()
        except OSError:
            return []
        out = []
        for line in lines:
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if isinstance(rec, dict):
                out.append(rec)
        return out

    def attempts_seconds(self) -> float | None:
        """The wall seconds of the attempts since the history's last ``done`` (a finished run
        whose result was later set aside is recomputed from scratch: its time is not this
        result's).  A vanished attempt counts the time it is known to have run (to its last
        heartbeat), so that the sum is a lower bound when one vanished.  None if one of them has no
        timing: recorded by a version before attempts were timed, or a dead owner's unreadable
        ``running.json``."""
        total = 0.0
        for rec in self.attempts():
            if rec.get("outcome") == "done":
                total = 0.0
                continue
            seconds = rec.get("seconds")
            if total is None or not isinstance(seconds, (int, float)) or isinstance(seconds, bool):
                total = None
                continue
            total += float(seconds)
        return total

    def end(self, error=None, running: bool = True, since: float | None = None) -> str | None:
        """The end of a run: ``running.json`` is removed (``running``: the caller held the lock),
        then ``error`` (None: success) is recorded, with the attempt's start ``since``, if known.
        Never raises: a record that cannot be written (a full disk) leaves the message, which
        the caller reports.  Returns the error's one-line message."""
        message = error_message(error)
        seconds = None
        if since is None:  # a lost worker's attempt: timed by its running.json (to its last beat)
            since, seconds = self._timing_of(read_record(self.path / RUNNING)) if running else (None, None)
            seconds = 0.0 if seconds is None else seconds  # none: nothing ran
        try:
            if running and self.path.is_dir():
                (self.path / RUNNING).unlink(missing_ok=True)
            if error is None:
                self.mark_done(since, seconds)
            else:
                self.mark_failed(error, since, seconds)
        except OSError as exc:
            message = f"{message or 'done'} (and its record could not be written: {exc})"
        return message

    def interrupted(self, error: BaseException, since: float | None = None) -> None:
        """A run stopped by Ctrl-C, SIGTERM (a batch system's time limit, scancel) or the
        interpreter's exit: not a failure, but the history says so (with the attempt's wall
        seconds, given its start ``since``) and ``state`` shows it as pending with that reason."""
        try:
            if self.path.is_dir():
                (self.path / RUNNING).unlink(missing_ok=True)
                self._attempt("interrupted", error, since=since)
        except OSError:
            pass

    def failure(self) -> dict | None:
        """The ``failed.json`` record (None: none; {}: unreadable)."""
        return read_record(self.path / FAILED)

    # ----------------------------------------------------------------- run
    def run(self, work, heartbeat: float | None = None, wait: bool = False, on_wait=None,
            reraise: bool = False) -> tuple[str, str | None]:
        """``work()`` holding the lock for the whole run, marked running with a heartbeat every
        ``heartbeat`` s (default :data:`HEARTBEAT`).

        Returns ("done", None); ("failed", message), any Exception recorded in failed.json
        with its traceback (and raised again after that, with ``reraise``); or ("elsewhere",
        None) at once when another process holds the lock (another driver on a shared store
        runs it), unless ``wait``: then it waits for the lock (``on_wait``: see :meth:`lock`)
        and runs ``work`` after the other process, which should then find the run finished.
        KeyboardInterrupt, SystemExit and the like are recorded as an interrupted attempt and
        propagate (and the lock is released).
        """
        with self.lock(wait=wait, on_wait=on_wait) as held:
            if not held:
                return "elsewhere", None
            period = HEARTBEAT if heartbeat is None else heartbeat
            since = self.mark_running(heartbeat=period)
            stop = threading.Event()
            beat = threading.Thread(target=self._beat, args=(since, stop, period), daemon=True)
            beat.start()
            error = interruption = None
            try:
                work()
            except Exception as exc:  # every failure is a record, whatever raised it
                error = exc
            except BaseException as exc:  # Ctrl-C, SIGTERM: recorded below, then it propagates
                interruption = exc
                raise
            finally:
                stop.set()
                beat.join()  # before the records: the heartbeat must not rewrite running.json after them
                if interruption is not None:
                    self.interrupted(interruption, since)
            message = self.end(error, since=since)
        if error is not None and reraise:
            raise error
        return ("done", None) if error is None else ("failed", message)

    def _beat(self, since: float, stop: threading.Event, period: float) -> None:
        while not stop.wait(period):
            try:
                self._write_running(since, period)
            except OSError:  # a full disk must not kill the run; status will call it stale
                pass

    # --------------------------------------------------------------- state
    def state(self) -> dict:
        """``{"state", "reason", "run_dir"}``: done, failed, running, stale or pending.  Never
        raises: records may come and go while it looks (a run ending), and then it looks again."""
        for _ in range(2):
            if self.result() is not None:
                return self._row("done")
            failed = read_record(self.path / FAILED)
            if failed is not None:
                return self._row("failed", str(failed.get("error") or "failed (unreadable failed.json)"))
            running = read_record(self.path / RUNNING)
            if running is not None:
                return self._running_state(running)
            if not self.path.is_dir():
                break
        if (self.path / RESULT).exists():
            return self._row("pending", "result.json without its outputs; will be redone")
        last = self.attempts()[-1:]
        if last and last[0].get("outcome") == "interrupted":
            return self._row("pending", f"interrupted ({last[0].get('error') or last[0].get('type')}); will be redone")
        return self._row("pending")

    def _row(self, state: str, reason: str = "") -> dict:
        return {"state": state, "reason": reason, "run_dir": str(self.path)}

    def _running_state(self, info: dict) -> dict:
        host, pid = info.get("host"), info.get("pid")
        here = host == socket.gethostname()
        if here and isinstance(pid, int) and not _pid_alive(pid):
            return self._row("pending", "interrupted (worker gone); will be redone")
        beat = info.get("beat", info.get("since"))
        age = time.time() - beat if isinstance(beat, (int, float)) else math.inf
        # records without a heartbeat (older drivers) age only when they come from another host
        if age > STALE_AFTER and ("beat" in info or not here):
            return self._row("stale", f"no heartbeat for {age / 60:.0f} min (pid {pid} on {host}); a rerun redoes "
                                      "it unless its lock is still held" if math.isfinite(age)
                             else "unreadable running.json")
        return self._row("running", "" if here else f"on {host}")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True

