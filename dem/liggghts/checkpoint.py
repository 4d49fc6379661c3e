"""Checkpoints of collapse and preparation runs, and resuming from them.

A collapse deck writes ``checkpoint.<step>.restart`` every few chunks of its vibration, a
preparation deck during its first (long) shaking (under a temporary name, renamed into place,
the one before the previous removed), so the newest such file is always complete.  A run that
was interrupted (Ctrl-C, SIGTERM, a SLURM time limit, a lost node) and is run again resumes from
it, provided the deck it would render now simulates what the first deck did
(:func:`deck_digest`); otherwise it starts again.  A resumed run's ave/time outputs go to
``<series>.resume.txt`` (a collapse's ``h_phase`` and ``h_mean``, a preparation's
``prep_series``); the rows of the earlier attempts are kept in ``<series>.txt`` up to the last
resume step (recorded as ``resumed_from``, in ``timing.json`` or ``prep_plan.json``), and
:func:`read_series` joins the two.  A preparation's log up to its last resume step is kept in
``log.resumed.liggghts`` (:func:`cut_log_history`), which its reader reads before the resumed
attempt's.  The functions here touch files only; :mod:`.resume` and the stages
(:class:`~dem.liggghts.preparation.Preparation`, :class:`~dem.liggghts.collapse.Collapse`) decide when
to call them.
"""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

from .. import io
from .markers import DEM_CHECKPOINT, DEM_H0, DEM_VIB_START, DEM_WAVE

#: Simulated seconds between checkpoints (rounded up to whole chunks of a collapse, whole periods
#: of a preparation's shaking); 0: none.
CHECKPOINT_SECONDS = 1.0

CHECKPOINT_GLOB = "checkpoint.*.restart"
_CHECKPOINT = re.compile(r"^checkpoint\.(\d+)\.restart$")
_FRAME = re.compile(r"^[fp]_(?:boundingBox_)?(\d+)\.vt[ur]$")  # a frame, and the bounding box LIGGGHTS writes beside it
#: the ave/time outputs of a collapse deck, without their ``.txt``
SERIES = ("h_phase", "h_mean")
#: the ave/time output of a preparation deck
PREP_SERIES = ("prep_series",)
#: a preparation's log up to its last resume step
LOG_HISTORY = "log.resumed.liggghts"


def deck_digest(text: str) -> str:
    """sha256 of what a deck simulates: its commands, without comments, blank lines and the
    ``processors`` layout (a run may resume on another number of MPI processes)."""
    lines = [ln.strip() for ln in text.splitlines()]
    kept = [ln for ln in lines if ln and not ln.startswith("#") and not ln.startswith("processors")]
    return hashlib.sha256("\n".join(kept).encode()).hexdigest()


def checkpoint_steps(run_dir) -> list[int]:
    """The steps of the complete checkpoints in ``run_dir``, oldest first."""
    return sorted(int(m.group(1)) for p in Path(run_dir).glob(CHECKPOINT_GLOB) if (m := _CHECKPOINT.match(p.name)))


def latest_checkpoint(run_dir) -> int | None:
    """The step of the newest complete checkpoint in ``run_dir``, or None."""
    steps = checkpoint_steps(run_dir)
    return steps[-1] if steps else None


def checkpoint_note(run_dir) -> str:
    """"checkpoint at 12.3 of 40.3 s" for a collapse that holds one (the simulated seconds of
    vibration it resumes from, of its record), "checkpoint at 12.3 of 20.3 s of shaking" for a
    preparation, else ""."""
    run_dir = Path(run_dir)
    step = latest_checkpoint(run_dir)
    if step is None:
        return ""
    try:
        if (run_dir / "timing.json").exists():
            tm = io.read_json(run_dir / "timing.json")
            t, total = (step - tm["t0_step"]) * tm["dt"], tm["collapse_steps"] * tm["dt"]
            return f"checkpoint at {t:.1f} of {total:.1f} s"
        plan = io.read_json(run_dir / "prep_plan.json")
        start = vib_start(log_history(run_dir))
        return f"checkpoint at {(step - start) * plan['dt']:.1f} of {plan['shake_steps'] * plan['dt']:.1f} s of shaking"
    except (OSError, ValueError, KeyError, TypeError):
        return f"checkpoint at step {step}"


def checkpoint_path(run_dir, step: int) -> Path:
    return Path(run_dir) / f"checkpoint.{step}.restart"


def remove_forced_restarts(run_dir) -> None:
    """Delete the restarts that LIGGGHTS itself writes when a signal ends it
    (``restart_forced_liggghts_<step>.data``: at no chunk boundary, never resumed from)."""
    for p in Path(run_dir).glob("restart_forced_liggghts_*.data"):
        p.unlink(missing_ok=True)


def remove_attempt_outputs(run_dir, series: tuple[str, ...] = SERIES) -> None:
    """Before a run starts afresh: everything an earlier attempt of it wrote that a later one could
    take for its own (logs with DEM_STOP or DEM_END, the ave/time ``series``, checkpoints, a resume deck)."""
    run_dir = Path(run_dir)
    remove_checkpoints(run_dir)
    remove_forced_restarts(run_dir)
    names = ["log.liggghts", "stdout.txt", "resume.in", LOG_HISTORY] + [f"{n}{s}.txt" for n in series
                                                                         for s in ("", ".resume")]
    kept = [*run_dir.glob("log.to*.liggghts"), *run_dir.glob("stdout.to*.txt")]
    for p in [run_dir / n for n in names] + kept:
        p.unlink(missing_ok=True)


def logged_h0(run_dir) -> float | None:
    """h0 (m) as the run's first attempt logged it (``DEM_H0``, full precision), else None."""
    run_dir = Path(run_dir)
    for log in [run_dir / "log.liggghts", *sorted(run_dir.glob("log.to*.liggghts"))]:
        try:
            h0 = DEM_H0.first(log.read_text(errors="replace"))
        except OSError:
            continue
        if h0 is not None:
            return float(h0)
    return None


def remove_checkpoints(run_dir) -> None:
    """Delete every checkpoint of a run, and a temporary one that an interruption left."""
    run_dir = Path(run_dir)
    for p in [*run_dir.glob(CHECKPOINT_GLOB), run_dir / "checkpoint.tmp"]:
        p.unlink(missing_ok=True)


def _rows(path: Path) -> tuple[list[str], list[tuple[int, str]]]:
    """(comment lines, [(step, line), ...]) of an ave/time file (none if it is missing); a line
    with fewer fields than the first (one cut short by the interruption) is dropped."""
    if not path.exists():
        return [], []
    head, rows, width = [], [], None
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith("#"):
            head.append(line)
            continue
        fields = line.split()
        width = width or len(fields) or None
        if fields and len(fields) == width:
            try:
                rows.append((int(float(fields[0])), line))
            except ValueError:
                continue
    return head, rows


def fold_resumed_series(run_dir, last: int | None, upto: int, series: tuple[str, ...] = SERIES) -> None:
    """Before a resume from step ``upto``: each series' rows up to ``last`` (the previous resume's
    step; None: every row of the main file) and the previous attempt's resumed rows in
    (``last``, ``upto``] become the main file, written atomically.  Rows after ``upto`` (the
    trajectory that the interruption cut short) are dropped; the caller then records ``upto``
    and removes the ``.resume.txt`` files (:func:`drop_resumed_series`)."""
    run_dir = Path(run_dir)
    for name in series:
        head, main = _rows(run_dir / f"{name}.txt")
        _, resumed = _rows(run_dir / f"{name}.resume.txt")
        cut = upto if last is None else min(last, upto)  # upto < last: a resume from the checkpoint before
        kept = [ln for s, ln in main if s <= cut] + [ln for s, ln in resumed if last is not None and last < s <= upto]
        io.write_text(run_dir / f"{name}.txt", "\n".join(head + kept) + "\n")


def drop_resumed_series(run_dir, series: tuple[str, ...] = SERIES) -> None:
    for name in series:
        (Path(run_dir) / f"{name}.resume.txt").unlink(missing_ok=True)


def read_series(run_dir, name: str, last: int | None):
    """The rows of series ``name`` ("h_phase", "h_mean") over the whole run: the main file's up to
    ``last`` (the last resume step; None: a run never resumed, the main file only) and the
    resumed attempt's after it."""
    import numpy as np

    from postprocess.vtk import read_ave_time

    run_dir = Path(run_dir)
    main = read_ave_time(run_dir / f"{name}.txt")
    if last is None:
        return main
    resumed = read_ave_time(run_dir / f"{name}.resume.txt")
    return np.concatenate([main[main[:, 0] <= last], resumed[resumed[:, 0] > last]])


def trim_frames(run_dir, upto: int, folder: str = "frames") -> int:
    """Delete the frames in ``folder`` (a collapse's ``frames/f_*``, a preparation's
    ``prep_frames/p_*``) and their bounding boxes after step ``upto`` (the resumed run writes them
    again); how many files."""
    n = 0
    for p in (Path(run_dir) / folder).glob("[fp]_*.vt?"):
        m = _FRAME.match(p.name)
        if m and int(m.group(1)) > upto:
            p.unlink()
            n += 1
    return n


def keep_attempt_logs(run_dir, step: int) -> Path | None:
    """Keep an interrupted attempt's log and screen output as ``log.to<step>.liggghts`` and
    ``stdout.to<step>.txt`` (``log.to<step>.2.liggghts``, ... when attempts resumed from one step
    before), so that the resumed attempt starts its own; the kept log (None: there was none)."""
    run_dir = Path(run_dir)
    kept_log = None
    for name, stem, ext in (("log.liggghts", f"log.to{step}", "liggghts"), ("stdout.txt", f"stdout.to{step}", "txt")):
        if not (run_dir / name).exists():
            continue
        kept, k = run_dir / f"{stem}.{ext}", 1
        while kept.exists():
            k += 1
            kept = run_dir / f"{stem}.{k}.{ext}"
        (run_dir / name).replace(kept)
        if ext == "liggghts":
            kept_log = kept
    return kept_log


def newest_kept_log(run_dir) -> Path | None:
    """The attempt log set aside last (``log.to*.liggghts``), or None."""
    logs = list(Path(run_dir).glob("log.to*.liggghts"))
    return max(logs, key=lambda p: p.stat().st_mtime_ns) if logs else None


def log_history(run_dir) -> str:
    """The text of a preparation's log over its whole trajectory so far: the log up to its last
    resume step (:data:`LOG_HISTORY`, none if it never resumed), then the present attempt's."""
    return _history_and(run_dir, Path(run_dir) / "log.liggghts")


def _history_and(run_dir, attempt_log: Path | None) -> str:
    run_dir = Path(run_dir)
    parts = [run_dir / LOG_HISTORY] + ([attempt_log] if attempt_log is not None else [])
    return "".join(p.read_text(errors="replace") for p in parts if p.exists())


def logged_checkpoint(run_dir, step: int, attempt_log: Path | None) -> bool:
    """Whether the history and ``attempt_log`` hold checkpoint ``step``'s ``DEM_CHECKPOINT`` line
    (a hard kill can leave a checkpoint whose line the log's buffer never wrote)."""
    return DEM_CHECKPOINT.line_end(_history_and(run_dir, attempt_log), step) is not None


def cut_log_history(run_dir, step: int, attempt_log: Path | None) -> None:
    """Before a preparation resumes from its checkpoint at ``step``: :data:`LOG_HISTORY` becomes
    the trajectory's log up to that checkpoint's ``DEM_CHECKPOINT`` line: the history so far,
    then ``attempt_log`` (the interrupted attempt's, set aside by :func:`keep_attempt_logs`; it
    carries on from the last resume step), and what follows the line is the trajectory the
    interruption cut short.  Written atomically; cutting again at the same step changes nothing
    (the line's first occurrence is in the history by then)."""
    text = _history_and(run_dir, attempt_log)
    end = DEM_CHECKPOINT.line_end(text, step)
    if end is None:
        raise ValueError(f"{run_dir}: no {DEM_CHECKPOINT} {step} line in the logs")
    io.write_text(Path(run_dir) / LOG_HISTORY, text[:end])


def ran_past(log: Path, step: int) -> bool:
    """Whether LIGGGHTS's log ``log`` has a thermo row after ``step`` (an attempt that got going;
    one whose restart could not be read has none)."""
    try:
        text = log.read_text(errors="replace")
    except OSError:
        return False
    for m in re.finditer(r"^\s*(\d+)((?:\s+[-+\d.eE]+){2,})\s*$", text, flags=re.M):
        if int(m.group(1)) > step:
            return True
    return False


def vib_start(log: str) -> int:
    """The step at which a preparation's first shaking started (its first ``DEM_VIB_START``)."""
    step = DEM_VIB_START.first(log)
    if step is None:
        raise ValueError(f"no {DEM_VIB_START} line in the log")
    return int(step)


def pour_waves(log: str) -> int:
    """The pour waves a preparation ran before its first shaking (its ``DEM_WAVE`` lines)."""
    return DEM_WAVE.count(DEM_VIB_START.before(log))


def keep_newest_two(run_dir, step: int) -> int:
    """Before a resume from ``step``: remove every checkpoint but it and the one before it (the deck
    keeps two); the step of the one before (-1, which names no file, if there is none: the deck's
    first new checkpoint must not remove the one it resumed from)."""
    steps = checkpoint_steps(run_dir)
    older = max((k for k in steps if k < step), default=-1)
    for k in steps:
        if k not in (step, older):
            checkpoint_path(run_dir, k).unlink(missing_ok=True)
    return older
