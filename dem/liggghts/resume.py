"""Resuming a stage from its checkpoint: the chunk loop's plan, whether a run can resume, and the
resume itself, one implementation for the preparation and the collapse.

Both stages vibrate in chunks of whole periods and end a round of chunks with a checkpoint
(:class:`CheckpointPlan`).  A run that is run again either finds LIGGGHTS's part done (its end
marker in the log), or resumes from its newest checkpoint of what the deck simulates now
(:func:`resume_point`), or starts afresh.  :func:`fold_attempt` sets the interrupted attempt's
outputs aside up to the checkpoint and records the resume; the file-level pieces are in
:mod:`.checkpoint`.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from .. import io
from ..errors import InputError
from ..store import RunDir
from .checkpoint import (checkpoint_path, drop_resumed_series, fold_resumed_series, keep_newest_two,
                         latest_checkpoint, ran_past, remove_forced_restarts, trim_frames)
from .markers import Marker
from .specs import ColumnSpec

#: The deck of a run resumed from its checkpoint.
RESUME_DECK = "resume.in"


@dataclass(frozen=True)
class CheckpointPlan:
    """A chunk loop with checkpoints, as both decks run it.

    The loop runs ``rounds`` rounds of ``chunks_per_round`` chunks of ``chunk_steps`` steps, each
    round ended by a checkpoint, then ``last_chunks`` chunks without one (at least 1 when there
    are chunks, so that no checkpoint is written at the end), then ``tail_steps`` steps (fewer
    than a chunk; a preparation's shaking need not be whole chunks).  ``chunks_per_round`` is 0
    when there are no checkpoints.  ``start`` and ``older``: the steps (or a LIGGGHTS ``${...}``
    reference) of the previous two checkpoints, which the deck's first checkpoint keeps and
    removes (none yet: the loop's start)."""

    chunk_steps: int
    chunks_per_round: int
    rounds: int
    last_chunks: int
    tail_steps: int
    start: int | str
    older: int | str

    @property
    def chunks(self) -> int:
        """Every chunk of the loop."""
        return self.rounds * self.chunks_per_round + self.last_chunks

    def without_checkpoints(self) -> "CheckpointPlan":
        """The same loop without checkpoints: what the deck simulates, whatever its checkpoints."""
        return replace(self, chunks_per_round=0, rounds=0, last_chunks=self.chunks)

    def to_json(self) -> dict:
        return asdict(self)


def checkpoint_plan(spec: ColumnSpec, steps: int, checkpoint_every: float, start, older=None) -> CheckpointPlan:
    """The plan of ``steps`` steps of vibration in chunks of the spec's ``chunk_periods``, a
    checkpoint about every ``checkpoint_every`` simulated seconds (whole chunks; 0: none).  The
    chunks do not depend on the checkpoints, so neither does the trajectory.  ``start``/``older``:
    see :class:`CheckpointPlan` (``older`` defaults to ``start``)."""
    chunk = int(spec.chunk_periods) * spec.steps_per_period
    n_chunks, tail = divmod(int(steps), chunk)
    per = int(math.ceil(checkpoint_every * spec.f / spec.chunk_periods)) if checkpoint_every else 0
    rounds = (n_chunks - 1) // per if per and n_chunks else 0
    return CheckpointPlan(chunk_steps=chunk, chunks_per_round=per, rounds=rounds, last_chunks=n_chunks - rounds * per,
                          tail_steps=tail, start=start, older=start if older is None else older)


def check_checkpoint_every(value) -> float:
    """Simulated seconds between a run's checkpoints: a number in [0, 1e6] (0: none)."""
    if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            and 0 <= value <= 1e6):
        raise InputError(f"checkpoint_every must be a number of simulated seconds in [0, 1e6] (0: none), got {value!r}")
    return float(value)


def resume_point(run: RunDir, record_file: str, record: dict, same_deck_keys: tuple[str, ...], end: Marker):
    """Where a run goes on from: "finished" (LIGGGHTS ended this deck, ``end`` in its log, and the
    last attempt did not fail), the step of the newest checkpoint of what this deck simulates
    (``record``, the deck's record, equal to the earlier attempt's ``record_file`` in
    ``same_deck_keys``; also after a failure such as a timeout; one from which a resume failed is
    removed, and the older one taken), or None (start afresh: no checkpoint, or a run of another
    deck)."""
    run_dir = run.path
    try:
        before = io.read_json(run_dir / record_file)
    except (OSError, ValueError):
        return None
    if not isinstance(before, dict) or any(before.get(k) != record[k] for k in same_deck_keys):
        return None
    attempts = run.attempts()
    failed = bool(attempts) and attempts[-1].get("outcome") == "failed"
    try:  # after a failure (outputs that could not be read, say) the outputs are made again
        if not failed and end.found((run_dir / "log.liggghts").read_text(errors="replace")):
            return "finished"
    except OSError:
        pass
    step = latest_checkpoint(run_dir)
    resumed = before.get("resumed_from") or []
    if (failed and step is not None and resumed and resumed[-1] == step
            and not ran_past(run_dir / "log.liggghts", step)):  # a checkpoint that fails to resume (not a timeout)
        checkpoint_path(run_dir, step).unlink(missing_ok=True)
        step = latest_checkpoint(run_dir)
    return step


def fold_attempt(run_dir: Path, record_file: str, step: int, series: tuple[str, ...], frames: str,
                 record_update=None) -> int:
    """Set the interrupted attempts' outputs aside for a resume from the checkpoint at ``step`` (the
    caller has kept their logs, :func:`~.checkpoint.keep_attempt_logs`): the ``series``' rows up to
    it kept, ``step`` added to ``resumed_from`` in ``record_file`` (with ``record_update()``'s keys,
    computed once the series are folded), the resumed series dropped, the ``frames`` after it
    removed, the forced restarts removed, the checkpoints but it and the one before removed.
    Returns the step of the one before (-1: none)."""
    before = io.read_json(run_dir / record_file)
    resumed = list(before.get("resumed_from", []))
    fold_resumed_series(run_dir, resumed[-1] if resumed else None, step, series)
    extra = record_update() if record_update is not None else {}
    io.write_json(run_dir / record_file, {**before, **extra, "resumed_from": resumed + [step]})
    drop_resumed_series(run_dir, series)
    trim_frames(run_dir, step, frames)
    remove_forced_restarts(run_dir)
    return keep_newest_two(run_dir, step)  # the deck keeps two checkpoints: this one, and the one before it
