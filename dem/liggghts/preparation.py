"""The preparation stage: pour, settle and shake a column in its tube; its restart, its record.

A preparation writes ``column.restart`` (the collapses start from it), ``column.vtu`` (its final
frame), ``prep_series.csv`` (its height and packing fraction once per period) and its record,
:class:`~.results.PreparationResult`.  Its first (long) shaking writes checkpoints, from which an
interrupted preparation resumes (:mod:`.resume`).
"""
from __future__ import annotations

import math
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import io
from ..store import RunDir
from .checkpoint import (CHECKPOINT_SECONDS, PREP_SERIES, checkpoint_path, cut_log_history, deck_digest,
                         keep_attempt_logs, latest_checkpoint, log_history, logged_checkpoint, newest_kept_log,
                         pour_waves, read_series, remove_attempt_outputs, vib_start)
from .clump import clump_spheres, clump_volume, write_clump_file
from .deck import render
from .layout import PourLayout, pour_layout
from .markers import DEM_END, DEM_TOPUP, DEM_VIB_START
from .mesh import plate_triangles, tube_triangles, write_stl
from .poses import column_entanglement, fit_poses
from .progress import StepPlan
from .results import PreparationResult
from .resume import RESUME_DECK, check_checkpoint_every, checkpoint_plan, fold_attempt, resume_point
from .rundirs import prepare_params, prepare_prefix
from .runner import LiggghtsOutputError
from .specs import ColumnSpec
from .stage import Stage, StageInput, deck_context, period_steps, prime_seed

PREP_DECK = "prepare.in"
#: what a preparation's deck simulates (``deck_digest``, ...), and the steps it resumed from
PREP_PLAN = "prep_plan.json"


@dataclass(frozen=True)
class Pour:
    """What reading a preparation's output takes of its input: the clump's ``spheres`` (x, y, z, r
    in m, body frame) and the pour's ``layout``."""

    spheres: np.ndarray
    layout: PourLayout


class Preparation(Stage):
    """Pour, settle and shake a column in its tube; write its restart (``column.restart``).

    ``checkpoint_every``: simulated seconds between checkpoints in the first shaking (whole
    periods; 0: none), from which an interrupted preparation resumes when it is run again: the
    pour and the first part of the shaking are not simulated again (:mod:`.resume`).  The
    top-ups after it are short and have none."""

    deck = PREP_DECK
    template = "prepare.lmp.j2"
    record = PreparationResult

    def __init__(self, spec: ColumnSpec, root, checkpoint_every: float = CHECKPOINT_SECONDS, **kw):
        super().__init__(spec, **kw)
        self.root = Path(root)
        self.checkpoint_every = checkpoint_every

    def check(self) -> None:
        check_checkpoint_every(self.checkpoint_every)

    def location(self):
        return self.root, prepare_prefix(self.spec), prepare_params(self.spec, self.template_dir)

    def write_input(self, run: RunDir) -> StageInput:
        """The deck and its files for a fresh run; or, when the run holds a checkpoint of what it
        would simulate now, the deck that resumes from it (``resume.in``); or nothing, when
        LIGGGHTS already finished it and only the reading was cut short."""
        spec, run_dir = self.spec, run.path
        spheres = clump_spheres(spec)
        layout = pour_layout(spec, clump_volume(spheres) if spec.phi_prep > 0 else None)
        pour = Pour(spheres, layout)
        ctx = deck_context(spec, run_dir.name, self.mpi_procs)
        wave_steps = int(math.ceil(layout.t_wave / spec.dt))
        ramp = spec.ramp_periods / spec.f
        settle_steps = int(math.ceil(spec.t_settle / spec.dt))
        shake_steps = period_steps(spec, spec.t_prep + ramp)
        rest_steps = period_steps(spec, spec.t_rest)
        topup_steps = period_steps(spec, spec.t_topup + ramp)
        rounds = spec.max_topups if spec.height_tolerance > 0 else 0
        n_seeds = layout.max_waves * (1 + rounds) + 1
        ctx.update({
            "restart": None, "box": layout.box, "fill": layout.fill, "clump": {"n": len(spheres)},
            "pour": {"centroid_target": spec.column_height / 2, "per_wave": layout.per_wave,
                     "max_waves": layout.max_waves, "count": layout.pour_count, "phi_prep": spec.phi_prep,
                     "height_target": spec.column_height,
                     "wave_steps": wave_steps,
                     "seeds": [prime_seed(1000 * spec.seed + 2 + k) for k in range(n_seeds)]},
            "topup": {"rounds": rounds, "tolerance": spec.height_tolerance, "t_shake": spec.t_topup,
                      "centroid_min": (1 - spec.height_tolerance) * spec.column_height / 2,
                      "shake_steps": topup_steps},
            "prep_dump_every": spec.prep_dump_periods * spec.steps_per_period,
            "settle_steps": settle_steps, "shake_steps": shake_steps, "rest_steps": rest_steps,
            "vib": {"t0_step": "${now}", "amplitude": spec.amplitude(spec.gamma_prep),
                    "omega": 2 * math.pi * spec.f, "ramp": ramp},
            "restart_out": "column.restart", "dump_out": "column.vtu",
            "checkpoint": checkpoint_plan(spec, shake_steps, self.checkpoint_every, "${now}"), "resume": None,
        })
        # what the deck simulates, whatever its checkpoints (the deck without them)
        plain = {**ctx, "checkpoint": ctx["checkpoint"].without_checkpoints()}
        record = {"deck_digest": deck_digest(render(self.template, plain, self.template_dir, run=str(run_dir))),
                  "dt": spec.dt, "steps_per_period": spec.steps_per_period, "shake_steps": shake_steps}
        # the steps: the pour's waves are an estimate until the shaking starts (DEM_VIB_START), a
        # top-up (DEM_TOPUP) adds a wave and its shaking
        spp = spec.steps_per_period
        waves = math.ceil((layout.pour_count or layout.n_target) / layout.per_wave)
        after_pour = settle_steps + spp // 2 + shake_steps + rest_steps
        markers = {
            DEM_VIB_START.name: lambda v, k, step: v + (shake_steps if k == 1 else topup_steps) + rest_steps,
            DEM_TOPUP.name: lambda v, k, step: step + wave_steps + settle_steps + spp // 2 + topup_steps + rest_steps,
            DEM_END.name: lambda v, k, step: v,
        }
        step = resume_point(run, PREP_PLAN, record, ("deck_digest",), DEM_END)
        if step == "finished" and not all((run_dir / n).exists() for n in ("column.restart", "column.vtu")):
            step = None  # LIGGGHTS finished, but its column is gone (a record set aside for it): run it again
        if step == "finished":
            return StageInput(None, None, pour)
        if step is not None:
            start, step = self._write_resume(run, ctx, record, step)
            # every DEM_VIB_START of the resumed deck is a top-up's
            plan = StepPlan(start=step, end=start + shake_steps + rest_steps, dt=spec.dt, markers={
                **markers, DEM_VIB_START.name: lambda v, k, s: v + topup_steps + rest_steps})
            return StageInput(RESUME_DECK, plan, pour)
        remove_attempt_outputs(run_dir, PREP_SERIES)  # of an earlier attempt: none may be taken for this one's
        write_clump_file(run_dir / "clump.txt", spheres)
        write_stl(run_dir / "plate.stl", plate_triangles(spec.plate_half_width), "plate")
        write_stl(run_dir / "tube.stl", tube_triangles(spec.tube_diameter / 2, layout.tube_height), "tube")
        if spec.prep_dump_periods:
            frames = run_dir / "prep_frames"
            if frames.exists():
                shutil.rmtree(frames)
            frames.mkdir()
        io.write_json(run_dir / PREP_PLAN, record)
        self.render(run, ctx)
        return StageInput(PREP_DECK, StepPlan(start=0, end=waves * wave_steps + after_pour, dt=spec.dt,
                                              markers=markers), pour)

    def _write_resume(self, run: RunDir, ctx: dict, record: dict, step: int) -> tuple[int, int]:
        """Resume from the checkpoint at ``step`` (in the first shaking; or an older one, when the
        logs lack its line): the log up to it kept (:data:`~.checkpoint.LOG_HISTORY`), the
        interrupted attempts' logs set aside, the series' rows up to it kept, the frames after it
        removed, ``resume.in`` rendered; (the step at which the first shaking started, the step
        resumed from)."""
        run_dir = run.path
        # first set the interrupted attempt's log aside (a log with DEM_END must not stand for this attempt's),
        # then cut the history at the step (again, if an interruption came between the two)
        attempt_log = keep_attempt_logs(run_dir, step) or newest_kept_log(run_dir)
        while not logged_checkpoint(run_dir, step, attempt_log):  # a hard kill before the line was written
            checkpoint_path(run_dir, step).unlink(missing_ok=True)
            step = latest_checkpoint(run_dir)
            if step is None:
                raise LiggghtsOutputError(f"{run_dir}: no checkpoint has its DEM_CHECKPOINT line in the logs; "
                                          "remove checkpoint.*.restart to start again")
        cut_log_history(run_dir, step, attempt_log)
        history = log_history(run_dir)
        start, waves = vib_start(history), pour_waves(history)
        left = record["shake_steps"] - (step - start)
        if left < 1 or (step - start) % ctx["checkpoint"].chunk_steps:
            raise LiggghtsOutputError(f"{run_dir}: checkpoint at step {step} is not a chunk boundary of the first "
                                      f"shaking (from step {start}, {record['shake_steps']} steps); remove "
                                      f"{checkpoint_path(run_dir, step).name} to start again")
        older = fold_attempt(run_dir, PREP_PLAN, step, PREP_SERIES, "prep_frames")
        ctx = {**ctx, "restart": checkpoint_path(run_dir, step).name,
               "resume": {"step": step, "vib_start": start, "waves": waves, "left": left},
               "checkpoint": checkpoint_plan(self.spec, left, self.checkpoint_every, step, older)}
        self.render(run, ctx, RESUME_DECK)
        return start, step

    def read_results(self, run: RunDir, written: StageInput) -> PreparationResult:
        pour = written.reading
        return read_prepared(run.path, self.spec, pour.spheres, pour.layout)


def prepare(spec: ColumnSpec, root, binary: str | None = None, template_dir: str | None = None,
            timeout: float | None = None, mpi_procs: int = 1, progress=False, on_wait=None,
            checkpoint_every: float = CHECKPOINT_SECONDS) -> PreparationResult:
    """Prepare (or reuse, or resume) the column for ``spec``; returns its result record.
    ``mpi_procs`` > 1 runs LIGGGHTS under ``mpirun -np mpi_procs`` with the domain split in x and
    y; ``progress``: a bar of the run's steps (see :class:`~.stage.Stage`); ``on_wait``: see
    :meth:`~.stage.Stage.run`; ``checkpoint_every``: simulated seconds between checkpoints of the
    first shaking (0: none), from which an interrupted preparation resumes when it is run again."""
    return Preparation(spec, root, checkpoint_every, binary=binary, template_dir=template_dir, timeout=timeout,
                       mpi_procs=mpi_procs, progress=progress).run(on_wait=on_wait)


def read_prepared(run_dir: Path, spec: ColumnSpec, spheres: np.ndarray, layout: PourLayout) -> PreparationResult:
    """The record of the preparation in ``run_dir`` (its final frame and restart, its log over the
    whole trajectory, resumed or not), checked; writes ``prep_series.csv``."""
    from postprocess.vtk import read_frame

    frame = read_frame(run_dir / "column.vtu")
    if not (run_dir / "column.restart").exists():
        raise LiggghtsOutputError(f"{run_dir}: no restart file written")
    log = log_history(run_dir)
    try:
        resumed = io.read_json(run_dir / PREP_PLAN).get("resumed_from") or []
    except (OSError, ValueError):  # preparations made before their plan was recorded
        resumed = []
    inserted = sum(int(m) for m in re.findall(r"inserted (\d+) particle templates", log))
    # the pour: the bodies in before the first shaking (a pour to a count can end short of it when
    # a body caught high in the tube sits in the fill region, which insert/pack counts as filled)
    poured = sum(int(m) for m in re.findall(r"inserted (\d+) particle templates", DEM_VIB_START.before(log)))
    end = DEM_END.steps(log)
    if not end:
        raise LiggghtsOutputError(f"{run_dir}: the preparation did not reach its end (no DEM_END in the log)")
    ids, cen = frame.body_centroids()
    bodies = len(ids)
    if inserted - bodies > 0.05 * inserted:
        raise LiggghtsOutputError(f"{run_dir}: blow-up: {inserted - bodies} of {inserted} bodies lost during the "
                                  "preparation (the tube should hold them; check the time step and stiffness)")
    if bodies == 0:
        raise LiggghtsOutputError(f"{run_dir}: the column is empty")
    inside = np.hypot(cen[:, 0], cen[:, 1]) < spec.tube_diameter / 2
    h_c = float(cen[inside, 2].mean())
    v_clump = clump_volume(spheres)
    R_t = spec.tube_diameter / 2
    height = 2.0 * h_c  # a uniform column of this height has its centroid at h_c
    _, pos, quat, rms = fit_poses(frame.points, frame.atom_id, frame.body, spheres[:, :3])
    if rms.max() > 1e-3 * spec.D:
        raise LiggghtsOutputError(f"{run_dir}: clump pose fit residual {rms.max():.3g} m: atom order unexpected")
    ent = column_entanglement(spec.shape, pos, quat)
    topups = len(DEM_TOPUP.values(log))
    vib_starts = DEM_VIB_START.steps(log)
    write_prep_series(run_dir, spec, v_clump, vib_starts[0] if vib_starts else 0, resumed[-1] if resumed else None)
    return PreparationResult(
        lw=spec.lw, seed=spec.seed, preset=spec.preset,
        bodies=bodies, bodies_inserted=inserted, bodies_poured=poured, pour_count=layout.pour_count,
        column_height_target=spec.column_height,
        lost_bodies=inserted - bodies, steps=end[-1],
        N_mean_dem=ent.N_mean, N_sym_mean_dem=ent.N_sym_mean,
        N_hist_dem={str(k): v for k, v in ent.histogram.items()},
        spheres_per_body=len(spheres), centroid_height=h_c, column_height=height,
        height_ratio=height / spec.column_height, aspect_ratio=height / spec.tube_diameter,
        height_ok=spec.height_tolerance <= 0 or abs(height / spec.column_height - 1) <= spec.height_tolerance,
        topups=topups, vib_start_steps=vib_starts,
        t_shaken=spec.t_prep + topups * spec.t_topup,
        phi_f=bodies * v_clump / (math.pi * R_t**2 * height),
        v_clump=v_clump, v_p=spec.shape.volume,
        dt=spec.dt, steps_per_period=spec.steps_per_period, resumed_from=resumed,
        sim_seconds=end[-1] * spec.dt,
    )


def write_prep_series(run_dir: Path, spec: ColumnSpec, v_clump: float, vib_start: int,
                      resumed: int | None = None) -> None:
    """``prep_series.csv``: once per period of the preparation, t (s from the start of the
    first shaking; negative during the pour), the bodies' mean centroid height h_c (m), their
    number, the column height 2 h_c (m) and phi = N v_clump / (pi R^2 2 h_c) (the analogue
    of the paper's Fig. 2a).  ``resumed``: the last resume step (None: never resumed)."""
    import pandas as pd

    if not (run_dir / "prep_series.txt").exists():  # preparations rendered before the series existed
        return
    a = read_series(run_dir, "prep_series", resumed)
    a = a[a[:, 2] > 0]
    R_t = spec.tube_diameter / 2
    height = 2.0 * a[:, 1]
    io.write_csv(run_dir / "prep_series.csv", pd.DataFrame({
        "step": a[:, 0].astype(int), "t": (a[:, 0] - vib_start) * spec.dt, "centroid_height": a[:, 1],
        "bodies": a[:, 2], "column_height": height, "phi": a[:, 2] * v_clump / (math.pi * R_t**2 * height)}))
