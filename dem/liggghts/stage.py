"""The life cycle of a LIGGGHTS stage of a column in its run directory, and what both decks share.

Both stages (:class:`~.preparation.Preparation`, :class:`~.collapse.Collapse`) follow one
pattern, after ASE's FileIOCalculator: ``write_input`` writes the deck and its files into the run
directory, ``execute`` runs LIGGGHTS there, ``read_results`` reads the output back and checks it;
:meth:`Stage.run` composes them around the run directory's life cycle (:class:`dem.store.RunDir`:
the name carries a hash of the normalised parameters, ``params.json`` holds them, and a run is
done when its ``result.json``, written last and atomically, exists).  A rerun therefore skips
finished work, and a run killed half-way is redone (or resumed, :mod:`.resume`).  A stage keeps
no state between its steps: ``write_input`` returns what ``execute`` and ``read_results`` take.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .. import __version__, io
from ..store import RunDir
from .checkpoint import remove_checkpoints, remove_forced_restarts
from .contact import contact_context
from .deck import render
from .progress import RunProgress, StepPlan
from .runner import binary_version, check_limits, execute, resolve_binary
from .specs import G, ColumnSpec


@dataclass(frozen=True)
class StageInput:
    """What ``write_input`` wrote: the ``deck`` to run (None: LIGGGHTS already finished it and
    only the reading was cut short), the steps it goes through (``plan``, for a progress bar), and
    what ``read_results`` needs besides the run directory (``reading``; the stage's own)."""

    deck: str | None
    plan: StepPlan | None = None
    reading: Any = None


class Stage:
    """One LIGGGHTS stage of a column in its run directory: write_input -> execute ->
    read_results (after ASE's FileIOCalculator), composed by :meth:`run`.

    Subclasses give the run's identity (:meth:`location`: the store and the parameters that
    name the directory), the deck (``deck``, rendered from ``template``), the result record's
    type (``record``, whose ``required`` outputs must exist besides ``result.json`` for a
    finished run to be reused), and the three steps.  ``progress``: False (quiet, as in
    campaigns), True, or a dict of tqdm options (``position``, ...): a bar of the run's steps
    with an ETA.
    """

    deck = ""
    template = ""
    record: type | None = None  # PreparationResult, CollapseResult

    def __init__(self, spec: ColumnSpec, binary: str | None = None, template_dir: str | None = None,
                 timeout: float | None = None, mpi_procs: int = 1, progress=False):
        check_limits(timeout, mpi_procs)
        self.spec = spec
        self.binary = binary
        self.template_dir = template_dir
        self.timeout = timeout
        self.mpi_procs = mpi_procs
        self.progress = progress

    @property
    def required(self) -> tuple[str, ...]:
        """The outputs that must stand beside ``result.json`` for the run to be done."""
        return self.record.required

    # the run's identity
    def check(self) -> None:
        """Checks of the arguments, before anything is looked up or written."""

    def location(self) -> tuple[Path, str, dict]:
        """(root, prefix, params) of the run directory."""
        raise NotImplementedError

    # the engine
    def engine_binary(self) -> str:
        """The engine's executable, found (or a one-line BinaryNotFound): LIGGGHTS's."""
        return resolve_binary(self.binary)

    def engine_software(self, exe: str) -> dict:
        """What the result record's ``software`` says of the engine that ran ``exe``."""
        return {"liggghts": binary_version(exe), "mpi_procs": self.mpi_procs}

    # the three steps
    def write_input(self, run: RunDir) -> StageInput:
        raise NotImplementedError

    def execute(self, run: RunDir, written: StageInput, exe: str | None = None) -> None:
        """Run the deck that write_input wrote (none: LIGGGHTS finished it already) with the binary
        ``exe`` (None: the stage's, resolved)."""
        if written.deck is None:
            return
        progress = None
        if self.progress and written.plan is not None:
            options = self.progress if isinstance(self.progress, dict) else {}
            progress = RunProgress(written.plan, **{"desc": f"{self.deck.split('.')[0]} {run.name}", **options})
        execute(run.path, written.deck, exe or resolve_binary(self.binary), timeout=self.timeout,
                mpi_procs=self.mpi_procs, progress=progress)

    def read_results(self, run: RunDir, written: StageInput):
        raise NotImplementedError

    def render(self, run: RunDir, ctx: dict, deck: str | None = None) -> str:
        """Render the stage's template with ``ctx`` into ``deck`` (default: the stage's) in ``run``;
        the file's name."""
        deck = deck or self.deck
        io.write_text(run.path / deck, render(self.template, ctx, self.template_dir, run=str(run.path)))
        return deck

    def run_dir(self) -> RunDir:
        """The stage's run directory, created (or found) with its params.json, after the checks of
        its arguments: the one place a run's identity is computed.  Before a new directory is
        made, the binary must be found (a finished run needs none)."""
        self.check()
        root, prefix, params = self.location()
        run = RunDir.at(root, prefix, params)
        if not run.path.is_dir():
            self.engine_binary()
        return run.ensure(params)

    def finished(self, run: RunDir):
        """``run``'s result record if it holds (``result.json`` and the outputs it needs), else None."""
        return self.record.load(run.path)

    def run(self, run: RunDir | None = None, on_wait=None):
        """The stage's result record: a finished run's as it stands, else the run's, computed by
        its one owner.  The run directory's lock is held for the whole run (another process that
        runs it is waited for, ``on_wait(running_record)`` told first, and its result taken), and
        every failure is recorded in the directory (``failed.json``, ``attempts.jsonl``) before
        it propagates.  ``run``: the directory :meth:`run_dir` gave, if the caller has it."""
        if run is None:
            run = self.run_dir()
        done = self.finished(run)
        if done is not None:
            return done
        box = {}
        run.run(lambda: box.update(result=self.compute(run)), wait=True, on_wait=on_wait, reraise=True)
        return box["result"]

    def compute(self, run: RunDir):
        """The three steps in ``run``, whose lock the caller holds (:meth:`run`, or a campaign task
        under :meth:`RunDir.run`); a run that finished meanwhile is returned as it stands.  An
        exception is tagged with the step that raised it (``dem_step``)."""
        done = self.finished(run)
        if done is not None:
            return done
        run.set_aside_result()  # a result.json whose outputs are gone must not count while this runs
        t0 = time.perf_counter()
        step = "resolve_binary"
        try:
            exe = self.engine_binary()
            step = "write_input"
            written = self.write_input(run)
            step = "execute"
            self.execute(run, written, exe)
            step = "read_results"
            result = self.read_results(run, written)
        except Exception as exc:
            exc.dem_step = f"{self.deck.split('.')[0]}: {step}"
            raise
        wall = time.perf_counter() - t0
        earlier = run.attempts_seconds()  # the attempts before this one (interrupted, failed, ...)
        result = replace(result, run_dir=result.run_dir or str(run.path), wall_seconds=wall,
                         wall_seconds_total=None if earlier is None else earlier + wall,
                         software={**io.provenance(), **self.engine_software(exe)},
                         outputs=list(self.required))  # what must stand beside result.json for the run to be done
        run.write_result(result.to_json())
        self.finish(run)
        return result

    def finish(self, run: RunDir) -> None:
        """After the record is written: remove what only an unfinished run needs (the restarts
        that LIGGGHTS itself writes when a signal ends it, the checkpoints)."""
        remove_forced_restarts(run.path)
        remove_checkpoints(run.path)  # the run is whole and recorded: its checkpoints are of no more use


def deck_context(spec: ColumnSpec, run_id: str, mpi_procs: int = 1) -> dict:
    """What every deck's template takes: the version and run, the MPI layout, the contact model
    (:func:`~.contact.contact_context`), the neighbour lists, the time step, gravity, the seeds
    and the file names of the clump and the meshes."""
    D = spec.D
    return {
        "version": __version__, "run_id": run_id,
        "processors": "1 1 1" if mpi_procs == 1 else "* * 1",  # MPI: split the domain across the plate
        **contact_context(spec),
        "neighbor": {"skin": 0.5 * D, "binsize": 2.5 * D},
        "dt": spec.dt, "steps_per_period": spec.steps_per_period, "g": G,
        "seeds": [prime_seed(1000 * spec.seed), prime_seed(1000 * spec.seed + 1)],
        "clump_file": "clump.txt", "plate_stl": "plate.stl", "tube_stl": "tube.stl",
    }


def prime_seed(k: int) -> int:
    """The smallest prime above 10^5 + 7919 k (LIGGGHTS wants prime seeds > 10000)."""
    n = 100_000 + 7919 * int(k)
    while True:
        n += 1
        if all(n % d for d in range(2, int(n**0.5) + 1)):
            return n


def period_steps(spec: ColumnSpec, seconds: float) -> int:
    """Whole vibration periods covering ``seconds``, in steps."""
    return int(math.ceil(seconds * spec.f)) * spec.steps_per_period
