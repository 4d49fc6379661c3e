"""The collapse stage: restart a prepared column, take the tube away (or not), vibrate the base;
h(t), its fit and the frames.

A collapse runs in a directory inside its preparation's and reads the preparation's record
(:class:`~.results.PreparationResult`) when it is made.  It writes ``h.csv`` (h/h0 once per period),
``frames.pvd`` (its frames, with the plate and a kept tube) and its record,
:class:`~.results.CollapseResult`.  Its vibration writes checkpoints, from which an interrupted
collapse resumes (:mod:`.resume`).
"""
from __future__ import annotations

import math
import shutil
from functools import cached_property
from pathlib import Path

import numpy as np

from postprocess.vtk import mesh_part, write_pvd

from .. import io
from ..errors import InputError
from ..store import RunDir
from .checkpoint import (CHECKPOINT_SECONDS, SERIES, checkpoint_path, deck_digest, keep_attempt_logs, logged_h0,
                         read_series, remove_attempt_outputs)
from .deck import render
from .layout import plate_box
from .markers import DEM_STOP
from .mesh import plate_triangles, write_stl
from .progress import StepPlan
from .results import CollapseResult, PreparationResult
from .resume import RESUME_DECK, check_checkpoint_every, checkpoint_plan, fold_attempt, resume_point
from .rundirs import collapse_params, collapse_prefix
from .runner import LiggghtsOutputError
from .specs import (LIFT_SPEED, ColumnSpec, check_collapse_set, check_gamma, check_plate, check_same_column,
                    check_tube_removal, spec_of_record, with_collapse_set)
from .stage import Stage, StageInput, deck_context, period_steps

COLLAPSE_DECK = "collapse.in"
#: what a collapse's deck simulates (its timing, ``deck_digest``, ...), h0, and the steps it resumed from
TIMING = "timing.json"


class Collapse(Stage):
    """Restart a prepared column, take the tube away (or not), vibrate the base; h(t) and frames.

    ``prep_dir``: the finished preparation, whose record and spec are read here.  ``spec``: the
    preparation's column spec.  ``tube_removal``: "instant", "lift" (the tube rises at LIFT_SPEED
    first) or "kept" (the tube stays: the in-tube shaking of the preparation goes on).
    ``contacts``: a contact-level record, ``{"windows": [[start, length], ...] (s from the
    vibration start, whole periods), "every": steps}``: every clump-clump sphere contact is dumped
    in ``contacts/``.  ``collapse_set``: the collapse's own settings
    (:data:`~.specs.COLLAPSE_SET_KEYS`: the frequency, the contact law's coefficients), applied to
    ``spec`` (:attr:`collapse_spec`), so that a hypothesis is tested on the same prepared packing;
    they name the run.  A new frequency starts the vibration at the next whole period of its own
    after the restart (the freed column rests for less than one period).  ``checkpoint_every``:
    simulated seconds between checkpoints (0: none).
    """

    deck = COLLAPSE_DECK
    template = "collapse.lmp.j2"
    record = CollapseResult

    def __init__(self, prep_dir, spec: ColumnSpec, gamma: float, t_collapse: float | None = None,
                 dump_periods: int = 10, tube_removal: str = "instant", contacts: dict | None = None,
                 collapse_set: dict | None = None, checkpoint_every: float = CHECKPOINT_SECONDS, **kw):
        super().__init__(spec, **kw)
        self.prep_dir = Path(prep_dir)
        self.gamma = gamma
        self.t_collapse = spec.t_collapse if t_collapse is None else t_collapse
        self.dump_periods = dump_periods
        self.tube_removal = tube_removal
        self.contacts = contacts
        self.given_collapse_set = collapse_set or {}
        self.checkpoint_every = checkpoint_every
        #: the preparation's record and its spec as recorded (None: not a finished preparation)
        self.prep = PreparationResult.load(self.prep_dir)
        params = RunDir(self.prep_dir).params() if self.prep is not None else None
        self.prep_spec = spec_of_record(params["spec"]) if params and "spec" in params else None

    @cached_property
    def collapse_set(self) -> dict:
        """The collapse's own settings, checked, flat and sorted."""
        return check_collapse_set(self.given_collapse_set)

    @cached_property
    def collapse_spec(self) -> ColumnSpec:
        """The spec this collapse simulates: the preparation's with the collapse's own settings."""
        return with_collapse_set(self.spec, self.collapse_set)

    def windows(self) -> list:
        """The contact windows, checked: [[start, length], ...] (s)."""
        return check_contact_windows(self.collapse_spec, self.contacts, self.t_collapse)

    def check(self) -> None:
        check_gamma(self.gamma)
        t_collapse = self.t_collapse
        if not (math.isfinite(t_collapse) and t_collapse > 0):
            raise InputError(f"t_collapse must be > 0 s, got {t_collapse!r}")
        check_tube_removal(self.tube_removal)
        check_checkpoint_every(self.checkpoint_every)
        self.windows()  # checks the collapse set and the spec it makes too

    def location(self):
        """The collapse's directory, inside its preparation's."""
        if self.prep is None or self.prep_spec is None:
            raise InputError(f"{self.prep_dir}: not a finished preparation (no result.json, or no "
                             f"{', '.join(PreparationResult.required)}, or no params.json)")
        check_plate(self.prep_spec, self.collapse_spec)  # against the preparation as recorded
        check_same_column(self.prep_spec, self.collapse_spec, self.collapse_set)
        params = collapse_params(self.prep_dir.name, self.gamma, self.t_collapse, self.dump_periods,
                                 self.tube_removal, self.contacts, template_dir=self.template_dir,
                                 collapse_set=self.collapse_set)
        return self.prep_dir, collapse_prefix(self.gamma), params

    def write_input(self, run: RunDir) -> StageInput:
        """The deck and its files, for a fresh run; or, when the run holds a checkpoint of what it
        would simulate now, the deck that resumes from it (``resume.in``); or nothing, when
        LIGGGHTS already finished it and only the reading was cut short."""
        ctx, timing = self.context(run)
        # what the deck simulates, whatever its checkpoints (the deck without them): a run may resume
        # under another interval
        plain = {**ctx, "checkpoint": ctx["checkpoint"].without_checkpoints()}
        timing["deck_digest"] = deck_digest(render(self.template, plain, self.template_dir, run=str(run.path)))
        step = resume_point(run, TIMING, timing, ("deck_digest", "collapse_steps"), DEM_STOP)
        if step == "finished":
            return StageInput(None)
        if step is not None:
            return self._write_resume(run, ctx, timing, step)
        return self._write_fresh(run, ctx, timing)

    def context(self, run: RunDir) -> tuple[dict, dict]:
        """(the template's context, timing.json's record) of this collapse; touches no file."""
        spec, prep, run_dir = self.collapse_spec, self.prep, run.path
        prep_spec = self.prep_spec  # location() refused a plate narrower than the preparation's
        wider = spec.plate_half_width != prep_spec.plate_half_width
        ramp = spec.ramp_periods / spec.f
        spp = spec.steps_per_period
        chunk_steps = spec.chunk_periods * spp
        n_chunks = int(math.ceil(period_steps(spec, ramp + self.t_collapse) / chunk_steps))
        collapse_steps = n_chunks * chunk_steps
        windows = self.windows()
        window_ctx, done_steps = [], 0
        for start, length in windows:  # whole periods from the vibration start
            a, b = round(start * spec.f) * spp, round((start + length) * spec.f) * spp
            window_ctx.append({"before": a - done_steps, "steps": b - a})
            done_steps = b
        n_loop = int(math.ceil((collapse_steps - done_steps) / chunk_steps))
        lift_steps = period_steps(spec, 1.2 * prep.column_height / LIFT_SPEED) if self.tube_removal == "lift" else 0
        # the vibration starts on a whole period of its own (phase-0 samples): at once, unless the
        # collapse sets a frequency of its own
        wait_steps = -(int(prep.steps) + lift_steps) % spp
        t0_step = int(prep.steps) + lift_steps + wait_steps
        ctx = deck_context(spec, run_dir.name, self.mpi_procs)
        suffix = "" if spec.material.tangential == prep_spec.material.tangential else "_fresh"
        ctx.update({
            "restart": "../column.restart", "clump": {"n": prep.spheres_per_body},
            "tube_removal": self.tube_removal, "lift_speed": LIFT_SPEED, "lift_steps": lift_steps,
            "wait_steps": wait_steps,
            # another tangential model than the preparation's: fresh meshes, their contact history dropped
            "mesh_suffix": suffix,
            "grow_box": {**plate_box(spec.plate_half_width), "plate_stl": "plate_wide.stl"} if wider else None,
            "plate_id": "plate_wide" if wider else f"plate{suffix}",
            "vib": {"t0_step": t0_step, "amplitude": spec.amplitude(self.gamma), "omega": 2 * math.pi * spec.f,
                    "ramp": ramp},
            "dump_every": self.dump_periods * spp, "collapse_steps": collapse_steps,
            "stop_fraction": spec.stop_fraction, "bodies": prep.bodies,
            "contact_windows": window_ctx, "contact_every": int((self.contacts or {}).get("every", 0)),
            "checkpoint": checkpoint_plan(spec, n_loop * chunk_steps, self.checkpoint_every, t0_step + done_steps),
            "resume": None,
        })
        timing = {"lw": spec.lw, "gamma": self.gamma, "f": spec.f, "dt": spec.dt,
                  "steps_per_period": spec.steps_per_period, "t0_step": t0_step, "ramp": ramp,
                  "collapse_steps": done_steps + n_loop * chunk_steps}
        if self.collapse_set:
            timing["collapse_set"] = self.collapse_set
        return ctx, timing

    def _step_plan(self, start: int, timing: dict) -> StepPlan:
        """From ``start`` to the end of the record (or DEM_STOP, earlier)."""
        return StepPlan(start=start, end=timing["t0_step"] + timing["collapse_steps"], dt=self.collapse_spec.dt,
                        markers={DEM_STOP.name: lambda v, k, step: v})

    def _write_fresh(self, run: RunDir, ctx: dict, timing: dict) -> StageInput:
        spec, run_dir, prep_dir = self.collapse_spec, run.path, self.prep_dir
        deck = render(self.template, ctx, self.template_dir, run=str(run_dir))
        remove_attempt_outputs(run_dir)  # of an earlier attempt (another deck's, say): none may be taken for this one's
        frames = run_dir / "frames"
        if frames.exists():
            shutil.rmtree(frames)
        frames.mkdir()
        if ctx["contact_windows"]:
            if (run_dir / "contacts").exists():
                shutil.rmtree(run_dir / "contacts")
            (run_dir / "contacts").mkdir()
        for name in ("clump.txt", "plate.stl", "tube.stl"):
            io.write_with(run_dir / name, lambda tmp, src=prep_dir / name: shutil.copyfile(src, tmp))
        if spec.plate_half_width != self.prep_spec.plate_half_width:  # a plate of the collapse's own
            write_stl(run_dir / "plate_wide.stl", plate_triangles(spec.plate_half_width), "plate")
        io.write_json(run_dir / TIMING, timing)
        io.write_text(run_dir / COLLAPSE_DECK, deck)
        # from the restart's step, through the lift, to the end of the record
        return StageInput(COLLAPSE_DECK, self._step_plan(int(self.prep.steps), timing))

    def _write_resume(self, run: RunDir, ctx: dict, timing: dict, step: int) -> StageInput:
        """Resume from the checkpoint at ``step``: the earlier attempts' logs kept aside, their h(t)
        rows up to it kept, their frames after it removed, ``resume.in`` rendered."""
        run_dir = run.path
        end = timing["t0_step"] + timing["collapse_steps"]
        chunk_steps = ctx["checkpoint"].chunk_steps
        left, rem = divmod(end - step, chunk_steps)
        if rem or left < 1:
            raise LiggghtsOutputError(f"{run_dir}: checkpoint at step {step} is not a chunk boundary before the "
                                      f"end step {end}; remove {checkpoint_path(run_dir, step).name} to start again")
        h0 = {"h0": io.read_json(run_dir / TIMING).get("h0") or logged_h0(run_dir)}  # as the first attempt measured it
        keep_attempt_logs(run_dir, step)  # first: a log with DEM_STOP must not stand for this attempt's

        def measured_h0() -> dict:
            if h0["h0"] is None:  # runs rendered before DEM_H0 was logged: the first phase sample (6 digits)
                phase = read_series(run_dir, "h_phase", None)
                h0["h0"] = float(phase[phase[:, 0] >= timing["t0_step"]][0, 1])
            return h0

        older = fold_attempt(run_dir, TIMING, step, SERIES, "frames", measured_h0)
        ctx = {**ctx, "restart": checkpoint_path(run_dir, step).name,
               "resume": {"step": step, "h0": repr(float(h0["h0"]))},
               "checkpoint": checkpoint_plan(self.collapse_spec, left * chunk_steps, self.checkpoint_every, step, older)}
        self.render(run, ctx, RESUME_DECK)
        return StageInput(RESUME_DECK, self._step_plan(step, timing))

    def read_results(self, run: RunDir, written: StageInput) -> CollapseResult:
        return read_collapse(run.path, self.prep)


def collapse(prep_dir, spec: ColumnSpec, gamma: float, t_collapse: float | None = None, dump_periods: int = 10,
             tube_removal: str = "instant", binary: str | None = None, template_dir: str | None = None,
             timeout: float | None = None, contacts: dict | None = None, mpi_procs: int = 1,
             progress=False, collapse_set: dict | None = None, on_wait=None,
             checkpoint_every: float = CHECKPOINT_SECONDS) -> CollapseResult:
    """Collapse the prepared column at ``gamma``; returns the result record (see :class:`Collapse`).
    ``checkpoint_every``: simulated seconds between checkpoints (0: none), from which an
    interrupted run resumes when it is run again (:mod:`.resume`)."""
    return Collapse(prep_dir, spec, gamma, t_collapse, dump_periods, tube_removal, contacts, collapse_set,
                    checkpoint_every, binary=binary, template_dir=template_dir, timeout=timeout,
                    mpi_procs=mpi_procs, progress=progress).run(on_wait=on_wait)


def check_contact_windows(spec: ColumnSpec, contacts: dict | None, t_collapse: float) -> list:
    """The validated contact windows [[start, length], ...] (s), in order, inside the record."""
    if not contacts:
        return []
    if set(contacts) != {"windows", "every"}:
        raise InputError(f"contacts must have exactly the keys windows and every, got {sorted(contacts)}")
    every = contacts["every"]
    if not (isinstance(every, int) and 1 <= every <= spec.steps_per_period):
        raise InputError(f"contacts.every must be an integer in [1, {spec.steps_per_period}] steps, got {every!r}")
    out, end = [], 0.0
    for w in contacts["windows"]:
        try:
            start, length = float(w[0]), float(w[1])
        except (TypeError, ValueError, IndexError):
            raise InputError(f"contacts.windows: each window is [start, length] in s, got {w!r}") from None
        if not (start >= end and length > 0 and start + length <= t_collapse):
            raise InputError(f"contacts.windows must be in order, not overlapping, of length > 0 and within "
                             f"the record [0, {t_collapse:g}] s, got {w!r}")
        out.append([start, length])
        end = start + length
    return out


def read_collapse(run_dir, prep: PreparationResult | None = None) -> CollapseResult:
    """Read a finished collapse run's h(t), fit it, write h.csv and frames.pvd.

    Needs only the run directory (its ``timing.json``) and the preparation's record (None: read
    from the directory above), so a run can be refitted without running LIGGGHTS again.
    """
    from postprocess.collapse import collapse_fit

    run_dir = Path(run_dir)
    if prep is None:
        record = RunDir(run_dir.parent).result()
        if record is None:
            raise LiggghtsOutputError(f"{run_dir.parent}: no finished preparation record (result.json)")
        prep = PreparationResult.from_json(record)
    tm = io.read_json(run_dir / TIMING)
    dt, spp, t0_step, ramp = tm["dt"], tm["steps_per_period"], tm["t0_step"], tm["ramp"]
    log = (run_dir / "log.liggghts").read_text(errors="replace")
    stop = DEM_STOP.steps(log)
    if not stop:
        raise LiggghtsOutputError(f"{run_dir}: the collapse did not finish (no DEM_STOP in the log)")
    stop_step = stop[-1]
    resumed = tm.get("resumed_from") or [None]
    phase = read_series(run_dir, "h_phase", resumed[-1])
    mean = read_series(run_dir, "h_mean", resumed[-1])
    phase = phase[(phase[:, 0] >= t0_step) & (phase[:, 0] <= stop_step)]  # from the start of the vibration
    mean = mean[(mean[:, 0] > t0_step) & (mean[:, 0] <= stop_step)]
    expected = (stop_step - t0_step) // spp
    if len(mean) < expected or len(phase) < expected + 1:
        raise LiggghtsOutputError(f"{run_dir}: h(t) output truncated ({len(mean)} of {expected} periods)")
    n0 = prep.bodies
    present = np.interp(mean[:, 0], phase[:, 0], phase[:, 2])
    bodies_end = int(round(phase[-1, 2]))
    if bodies_end < 0.5 * n0:
        raise LiggghtsOutputError(f"{run_dir}: blow-up or runaway pile: {n0 - bodies_end} of {n0} bodies lost "
                                  "(enlarge plate_half_width if the pile spreads off the plate)")
    h0 = float(phase[0, 1])  # at rest, tube removed, before the first cycle
    t = (mean[:, 0] - t0_step) * dt  # from the start of the vibration (the ramp included)
    y = mean[:, 1] * present / n0 / h0  # lost bodies count as fully collapsed (height 0)
    import pandas as pd

    t_phase = (phase[:, 0] - t0_step) * dt
    series = pd.DataFrame({"t": t, "h_over_h0": y})
    series["h_phase_over_h0"] = np.interp(t, t_phase, phase[:, 1] * phase[:, 2] / n0 / h0)
    series["bodies"] = present
    io.write_csv(run_dir / "h.csv", series)
    write_pvd(run_dir / "frames.pvd", sorted((run_dir / "frames").glob("f_*.vtu")), t0_step, dt,
              scene_parts(run_dir))
    fit = collapse_fit(series, "phase")
    mean_fit = collapse_fit(series, "mean")
    return CollapseResult.from_json({
        "lw": tm["lw"], "gamma": tm["gamma"], "f": tm["f"], "collapse_set": tm.get("collapse_set", {}), "ramp": ramp,
        **fit,
        "fit_mean": {k: mean_fit[k] for k in ("tau", "tau_ci", "tau_fit", "beta", "floor", "t50", "model",
                                               "tau_censored", "series")},
        "phi_f": prep.phi_f, "bodies": prep.bodies, "lost_bodies": prep.bodies - bodies_end,
        "N_mean_dem": prep.N_mean_dem,
        "h0": h0, "sim_seconds": (stop_step - t0_step) * dt,
        "stopped_early": stop_step - t0_step < tm["collapse_steps"],
        # the steps it resumed from (wall_seconds then counts the last attempt only; wall_seconds_total all)
        "resumed_from": tm.get("resumed_from", []),
        "run_dir": str(run_dir),
    })


def scene_parts(run_dir) -> dict:
    """The static meshes shown with a collapse's frames (``frames.pvd``): the plate, and the
    tube when it stays (``tube_removal = "kept"``; removed, or lifted clear of the column, it
    takes no part in the frames).  The plate is at rest in every frame: frames fall on whole
    vibration periods."""
    run_dir = Path(run_dir)
    params = RunDir(run_dir).params() or {}
    parts = {}
    if (run_dir / "plate.stl").exists():
        parts["plate"] = mesh_part(run_dir / "plate.stl")
    if params.get("tube_removal") == "kept" and (run_dir / "tube.stl").exists():
        parts["tube"] = mesh_part(run_dir / "tube.stl")
    return parts
