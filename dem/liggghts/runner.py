"""Running the LIGGGHTS binary (after ASE's calculators: write, execute, read).

The binary is resolved from an argument, then ``$DEM_LIGGGHTS``, then
``liggghts`` on PATH.  It runs with an argument list in the run directory (``cwd=``),
never through a shell, its screen output going to ``stdout.txt``, which a
progress bar may read as it grows (``progress``).  Each stage has its own error type; messages name
the run directory and, for a failed run, the exit code and LIGGGHTS's own
error line.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import signal
import subprocess
import threading
import time
from functools import lru_cache
from pathlib import Path

from .. import io
from ..errors import DemError, InputError


class LiggghtsError(DemError):
    """Base class of the DEM stage errors."""


class BinaryNotFound(LiggghtsError):
    pass


class LiggghtsRunError(LiggghtsError):
    """LIGGGHTS exited with a non-zero status, or reported an ERROR, or timed out.  ``returncode``:
    its exit status (None: we ended it at the timeout, with SIGTERM then SIGKILL); ``signal``: the
    name of the signal that ended it, if one did (SIGTERM for a timeout)."""

    def __init__(self, message: str, returncode: int | None = None, signal: str | None = None):
        super().__init__(message)
        self.returncode = returncode
        self.signal = signal


class LiggghtsOutputError(LiggghtsError):
    """A run finished but its output is missing, truncated or unphysical."""


def resolve_binary(binary: str | None = None) -> str:
    """The LIGGGHTS binary's path: ``binary`` (--liggghts), else ``$DEM_LIGGGHTS``, else ``liggghts``
    on PATH.  An empty name is an error, never a silent fall-back to another binary."""
    env = os.environ.get("DEM_LIGGGHTS")
    if binary is not None and not str(binary).strip():
        raise BinaryNotFound("--liggghts must name a LIGGGHTS binary, got an empty string")
    if binary is None and env is not None and not env.strip():
        raise BinaryNotFound("$DEM_LIGGGHTS is set but empty: name a LIGGGHTS binary, or unset it to use PATH")
    candidate = binary or env or "liggghts"
    path = shutil.which(candidate)
    if path is None:
        raise BinaryNotFound(f"LIGGGHTS binary {candidate!r} not found: give --liggghts, set $DEM_LIGGGHTS, "
                             "or install Debian's package (sudo apt-get install liggghts)")
    return path


@lru_cache(maxsize=8)
def binary_version(binary: str) -> str:
    """The version line LIGGGHTS prints, e.g. 'LIGGGHTS-PUBLIC 3.8.0, compiled ...'."""
    import tempfile

    with tempfile.TemporaryDirectory() as scratch:  # LIGGGHTS writes a log file wherever it starts
        out = subprocess.run([binary, "-h", "-log", "none"], capture_output=True, text=True, timeout=60, cwd=scratch)
    m = re.search(r"\(Version ([^)]*)\)", out.stdout)
    return m.group(1) if m else out.stdout.splitlines()[0] if out.stdout else "unknown"


def check_limits(timeout: float | None, mpi_procs: int) -> None:
    """A run's wall-clock limit (None, or a finite number of seconds > 0) and its number of MPI
    processes (an integer in [1, 4 x the cores]); an InputError names the one that is wrong."""
    if timeout is not None and not (isinstance(timeout, (int, float)) and not isinstance(timeout, bool)
                                    and math.isfinite(timeout) and timeout > 0):
        raise InputError(f"timeout must be a finite number of seconds > 0, got {timeout!r}")
    most = (os.cpu_count() or 1) * 4
    if not (isinstance(mpi_procs, int) and not isinstance(mpi_procs, bool) and 1 <= mpi_procs <= most):
        raise InputError(f"mpi_procs must be an integer in [1, {most}], got {mpi_procs!r}")


def execute(run_dir: Path, deck: str, binary: str | None = None, timeout: float | None = None,
            log: str = "log.liggghts", mpi_procs: int = 1, progress=None) -> None:
    """Run ``deck`` in ``run_dir``; raise :class:`LiggghtsRunError` on failure.  ``mpi_procs`` > 1
    runs it under ``mpirun -np mpi_procs`` ($DEM_MPIRUN, else mpirun on PATH).  ``progress``: a
    :class:`~dem.liggghts.progress.RunProgress` fed with the run's screen output as it grows
    (None: quiet, as in campaigns)."""
    check_limits(timeout, mpi_procs)
    exe = resolve_binary(binary)
    run_dir = Path(run_dir)
    args = [exe, "-in", deck, "-log", log, "-echo", "none"]
    env = None
    if mpi_procs > 1:
        mpirun = shutil.which(os.environ.get("DEM_MPIRUN", "mpirun"))
        if mpirun is None:
            raise BinaryNotFound("mpirun not found: install OpenMPI (Debian's openmpi-bin) or set $DEM_MPIRUN")
        args = [mpirun, "-np", str(mpi_procs)] + args
        env = {**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}
    # LIGGGHTS aborts through MPI on errors, losing its block-buffered output
    # (the ERROR line included); line buffering keeps it
    stdbuf = shutil.which("stdbuf")
    if stdbuf:
        args = [stdbuf, "-oL", "-eL"] + args
    # and it must not outlive us: if the thread that starts it (a campaign worker's, say) dies,
    # the kernel signals it; mpirun passes a TERM on to its ranks, where a KILL would orphan them
    setpriv = shutil.which("setpriv")
    if setpriv:
        args = [setpriv, "--pdeathsig", "TERM" if mpi_procs > 1 else "KILL"] + args
    io.write_json(run_dir / "software.json", {**io.provenance(), "liggghts": binary_version(exe), "binary": exe,
                                              "mpi_procs": mpi_procs, **deck_record(run_dir, deck)})
    with open(run_dir / "stdout.txt", "w") as out:
        # its own process group, so that a timeout or Ctrl-C ends mpirun's ranks with it (the
        # terminal's Ctrl-C no longer reaches it: stop_all ends the runs of other threads)
        proc = subprocess.Popen(args, cwd=run_dir, stdout=out, env=env, stderr=subprocess.STDOUT,
                                start_new_session=True)
        with _LIVE_LOCK:
            _LIVE.add(proc)
        try:
            _wait(proc, timeout, run_dir / "stdout.txt", progress)
        except subprocess.TimeoutExpired:
            raise LiggghtsRunError(f"{run_dir}: LIGGGHTS timed out after {timeout:g} s", None, "SIGTERM") from None
        finally:
            with _LIVE_LOCK:
                _LIVE.discard(proc)
                reason = _STOPPED.pop(proc, None)
    if reason is not None:  # ended by stop_all (Ctrl-C or SIGTERM in another thread): an interruption
        raise type(reason)(*reason.args)
    error = _error_line(run_dir / "stdout.txt") or _error_line(run_dir / log)
    if proc.returncode != 0 or error:
        sig = _signal_name(-proc.returncode) if proc.returncode < 0 else None
        raise LiggghtsRunError(f"{run_dir}: LIGGGHTS exited with code {proc.returncode}"
                               + (f" ({sig})" if sig else "") + (f": {error}" if error else ""),
                               proc.returncode, sig)


#: The LIGGGHTS processes this process is running (one per thread that runs a stage), and those
#: that stop_all ended, with the interruption their threads raise.
_LIVE: set = set()
_STOPPED: dict = {}
_LIVE_LOCK = threading.Lock()


def stop_all(reason: BaseException) -> None:
    """End every LIGGGHTS run of this process (their process groups, TERM then KILL): what a
    command that runs stages in threads calls when Ctrl-C or SIGTERM reaches its main thread.
    Each run's thread then raises an exception of ``reason``'s type (its run is recorded as
    interrupted, not failed)."""
    with _LIVE_LOCK:
        procs = list(_LIVE)
        _STOPPED.update({proc: reason for proc in procs})
    for proc in procs:
        _kill_group(proc)


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def _kill_group(proc: subprocess.Popen, grace: float = 5.0) -> None:
    """End ``proc`` and its process group (mpirun and its ranks): TERM, then KILL after ``grace`` s
    (the KILL goes to the group even when the leader is gone: its ranks may not be)."""
    _signal_group(proc, signal.SIGTERM)
    try:
        proc.wait(timeout=grace)
    except subprocess.TimeoutExpired:
        pass
    _signal_group(proc, signal.SIGKILL)
    proc.wait()


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):  # the group is gone already
        pass


#: How often (s) a run's output is read for its progress bar.
POLL = 0.5


def _wait(proc: subprocess.Popen, timeout: float | None, stdout: Path, progress) -> None:
    """Wait for ``proc`` (raising subprocess.TimeoutExpired after ``timeout`` s), feeding
    ``progress`` with what it writes to ``stdout``.  Whatever ends the wait early (the timeout,
    Ctrl-C) kills the process first, as subprocess.run does."""
    try:
        if progress is None:
            proc.wait(timeout=timeout)
            return
        deadline = None if timeout is None else time.monotonic() + timeout
        with open(stdout, errors="replace") as out, progress:
            shown = True
            while True:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    raise subprocess.TimeoutExpired(proc.args, timeout)
                try:
                    proc.wait(timeout=POLL if left is None else min(POLL, left))
                    break
                except subprocess.TimeoutExpired:
                    shown = shown and _feed(progress, out.read())
            if shown:
                _feed(progress, out.read())
    except BaseException:
        _kill_group(proc)
        raise


def _feed(progress, text: str) -> bool:
    """Show ``text`` in the bar; a bar that fails is given up, never the run."""
    try:
        progress.feed(text)
    except Exception:
        return False
    return True


def deck_record(run_dir: Path, deck: str) -> dict:
    """What rendered the deck: DECK_VERSION, the digest of the template override (from the
    run's params.json; None: the shipped templates) and the sha256 of the deck itself."""
    import hashlib

    from .deck import DECK_VERSION

    try:
        params = io.read_json(run_dir / "params.json")
    except (OSError, ValueError):
        params = {}
    try:
        deck_sha = hashlib.sha256((run_dir / deck).read_bytes()).hexdigest()
    except OSError:
        deck_sha = None
    return {"deck_version": DECK_VERSION, "templates": params.get("templates") if isinstance(params, dict) else None,
            "deck_sha256": deck_sha}


def _error_line(path: Path) -> str | None:
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith("ERROR"):
            return line.strip()
    return None
