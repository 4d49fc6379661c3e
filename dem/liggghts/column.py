"""Prepare a column once, collapse it at several Gamma: the two stages.

Both stages follow one pattern, after ASE's FileIOCalculator: ``write_input``
writes the deck and its files into the run directory, ``execute`` runs
LIGGGHTS there, ``read_results`` reads the output back and checks it;
:meth:`Stage.run` composes them around the run directory's life cycle
(:class:`dem.store.RunDir`: the name carries a hash of the normalised
parameters, ``params.json`` holds them, and a run is done when its
``result.json``, written last and atomically, exists).  A rerun therefore
skips finished work, and a run killed half-way is redone.
"""
from __future__ import annotations

import math
import re
import shutil
import time
from pathlib import Path

import numpy as np

from postprocess.vtk import mesh_part, write_pvd

from .. import __version__, io
from ..errors import InputError
from ..store import RunDir
from .rundirs import collapse_params, collapse_prefix, prepare_params, prepare_prefix
from .checkpoint import (CHECKPOINT_SECONDS, PREP_SERIES, checkpoint_path, cut_log_history, deck_digest,
                         drop_resumed_series, fold_resumed_series, keep_attempt_logs, keep_newest_two,
                         latest_checkpoint, log_history, logged_checkpoint, logged_h0, newest_kept_log, pour_waves,
                         ran_past, read_series, remove_attempt_outputs, remove_checkpoints, remove_forced_restarts,
                         trim_frames, vib_start)
from .clump import sphere_chain, write_clump_file
from .deck import render
from .mesh import plate_triangles, tube_triangles, write_stl
from .poses import column_entanglement, fit_poses
from .progress import RunProgress, StepPlan
from .protocol import (G, LIFT_SPEED, ColumnSpec, check_gamma, check_plate, check_same_column, check_tube_removal,
                       collapse_overrides, spec_of_record, with_collapse_overrides)
from .runner import LiggghtsOutputError, binary_version, check_limits, execute, resolve_binary

PREP_DECK = "prepare.in"
COLLAPSE_DECK = "collapse.in"
RESUME_DECK = "resume.in"  # a run resumed from its checkpoint
PREP_PLAN = "prep_plan.json"  # what a preparation's deck simulates, and where it resumed
#: The series and fits of collapse runs live in postprocess.collapse; kept here for callers of
#: this module, imported when first asked for (scipy's fits are not needed to run LIGGGHTS).
_FITS = ("SERIES", "collapse_fit", "collapse_series", "load_collapse")


def __getattr__(name):
    if name in _FITS:
        import postprocess.collapse

        return getattr(postprocess.collapse, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# -------------------------------------------------------------- preparation
def prepare_layout(spec: ColumnSpec, v_clump: float | None = None) -> dict:
    """Geometry of the pour: body count, insertion region, waves, box.

    With ``spec.phi_prep > 0`` the pour stops at ``pour_count`` bodies (the number that
    fills ``column_height`` at ``phi_prep``; ``v_clump``, m^3, is a body's volume), and the
    insertion region starts above the loose pile that number is expected to make; the deck
    raises it above the pile if the pile is higher (LIGGGHTS's insert/pack counts the bodies
    already in its region).
    """
    shape = spec.shape
    D = spec.D
    R_t = spec.tube_diameter / 2
    v_p = shape.volume
    n_target = max(1, int(math.ceil(spec.phi_guess * math.pi * R_t**2 * spec.column_height / v_p)))  # sizes waves
    pour_count = 0
    loose = 1.0  # height of the poured pile, in column heights
    if spec.phi_prep > 0:
        pour_count = max(1, int(math.ceil(spec.phi_prep * math.pi * R_t**2 * spec.column_height
                                          / (v_clump or v_p))))
        n_target = max(n_target, pour_count)
        loose = max(1.0, 1.3 * spec.phi_prep / spec.phi_guess)  # a poured pile is looser than phi_guess
    extent = 2 * shape.bounding_radius + D
    r_fill = R_t - D
    h_fill = max(2.0 * extent, 2.0 * spec.column_height)
    z_lo = loose * spec.column_height + 0.5 * extent
    z_hi = z_lo + h_fill
    per_wave = max(1, int(0.04 * math.pi * r_fill**2 * h_fill / v_p))
    vz = -0.5
    t_fall = (vz + math.sqrt(vz * vz + 2 * G * z_hi)) / G + 0.1  # fall, then settle before the height check
    xy = _plate_box(spec.plate_half_width)
    return {
        "n_target": n_target, "pour_count": pour_count, "per_wave": per_wave,
        "max_waves": 4 * int(math.ceil(n_target / per_wave)) + 4,
        "t_wave": t_fall,
        # each wave's region starts at zlo, or a wire diameter (gap) above the pile, at most zlo_max
        "fill": {"radius": r_fill, "zlo": z_lo, "zhi": z_hi, "vz": vz, "gap": D, "zlo_max": z_hi - extent},
        "tube_height": z_hi + D,
        "box": {"xlo": xy["lo"], "xhi": xy["hi"], "ylo": xy["lo"], "yhi": xy["hi"], "zlo": -0.01, "zhi": z_hi + 0.01},
    }


def _plate_box(half_width: float) -> dict:
    """The domain's extent in x and y (m) around a plate of this half width: 5 % beyond its edges."""
    return {"lo": -1.05 * half_width, "hi": 1.05 * half_width}


def prime_seed(k: int) -> int:
    """The smallest prime above 10^5 + 7919 k (LIGGGHTS wants prime seeds > 10000)."""
    n = 100_000 + 7919 * int(k)
    while True:
        n += 1
        if all(n % d for d in range(2, int(n**0.5) + 1)):
            return n


def _context(spec: ColumnSpec, run_id: str, mpi_procs: int = 1) -> dict:
    m = spec.material
    D = spec.D
    return {
        "version": __version__, "run_id": run_id,
        "processors": "1 1 1" if mpi_procs == 1 else "* * 1",  # MPI: split the domain across the plate
        "mat": {"youngs": m.youngs, "poisson": m.poisson, "restitution": m.restitution, "friction": m.friction,
                "wall_friction": m.wall_friction, "tube_friction": m.tube_friction, "density": m.density,
                "rolling_friction": m.rolling_friction},
        # Hertz-Mindlin (or constant springs) with tangential history; elastic-plastic rolling resistance
        # (EPSD2) when asked for
        "contact_model": f"model {m.normal} tangential {m.tangential}"
                         + (" rolling_friction epsd2" if m.rolling_friction > 0 else ""),
        "springs": hooke_stiffness(spec) if m.normal == "hooke/stiffness" else None,
        "neighbor": {"skin": 0.5 * D, "binsize": 2.5 * D},
        "dt": spec.dt, "steps_per_period": spec.steps_per_period, "g": G,
        "seeds": [prime_seed(1000 * spec.seed), prime_seed(1000 * spec.seed + 1)],
        "clump_file": "clump.txt", "plate_stl": "plate.stl", "tube_stl": "tube.stl",
    }


def hooke_stiffness(spec: ColumnSpec) -> dict:
    """The constant springs of ``model hooke/stiffness``, per atom-type pair (1 staples, 2 plate, 3 tube):
    {"kn", "kt", "gamman", "gammat"}, each 3 x 3 nested lists.

    kn (N/m) is LIGGGHTS hooke's rule: the linear spring that reaches the Hertz contact's peak overlap in a
    head-on impact at ``hooke_velocity``, kn = 16/15 Y* sqrt(R*) (15 m* v^2 / (16 Y* sqrt(R*)))^(1/5), with
    Y* = E / (2 (1 - nu^2)), R* = r/2 and m* = M/2 between staples (M: a staple's mass, the rigid body's,
    as LIGGGHTS's pair uses it) and R* = r, m* = M against a wall.  kt = kt_over_kn kn (0: Hertz-Mindlin's
    ratio of its two springs in LIGGGHTS, 8 G* / (4/3 Y*) = 3 (1 - nu) / (2 - nu)).  The dampings (1/s;
    LIGGGHTS multiplies them by m*) give the coefficient of restitution e of a linear spring-dashpot,
    gamman = 2 zeta sqrt(kn / m*) with zeta = -ln e / sqrt(pi^2 + ln^2 e), and gammat = gamman sqrt(kt / kn)
    (the same damping ratio, as Hertz-Mindlin's)."""
    m = spec.material
    r = spec.section_thickness * spec.D / 2
    mass = m.density * clump_volume(clump_spheres(spec))
    y_eff = m.youngs / (2 * (1 - m.poisson**2))
    ratio = m.kt_over_kn or 3 * (1 - m.poisson) / (2 - m.poisson)
    log_e = math.log(m.restitution)
    zeta = -log_e / math.sqrt(math.pi**2 + log_e**2)
    v = m.hooke_velocity

    def springs(r_eff, m_eff):
        sq = math.sqrt(r_eff)
        kn = 16 / 15 * y_eff * sq * (15 * m_eff * v**2 / (16 * y_eff * sq)) ** 0.2
        gn = 2 * zeta * math.sqrt(kn / m_eff)
        return {"kn": kn, "kt": ratio * kn, "gamman": gn, "gammat": gn * math.sqrt(ratio)}

    pair, wall = springs(r / 2, mass / 2), springs(r, mass)
    # staple-staple on the diagonal's first entry; every pair with a wall type takes the wall's springs
    # (walls never meet walls)
    return {key: [[pair[key] if (i, j) == (0, 0) else wall[key] for j in range(3)] for i in range(3)]
            for key in pair}


def _steps(spec: ColumnSpec, seconds: float) -> int:
    """Whole vibration periods covering ``seconds``, in steps."""
    return int(math.ceil(seconds * spec.f)) * spec.steps_per_period


def clump_spheres(spec: ColumnSpec) -> np.ndarray:
    """The clump of ``spec``'s particle: its spheres (x, y, z, r in m, body frame)."""
    return sphere_chain(spec.shape, spec.spacing * spec.D, spec.section_thickness * spec.D, spec.section_width * spec.D)


def clump_volume(spheres: np.ndarray, samples: int = 400_000, seed: int = 0) -> float:
    """Volume of the union of the clump's spheres (m^3), by seeded Monte Carlo."""
    rng = np.random.default_rng(seed)
    r = spheres[:, 3]
    lo = (spheres[:, :3] - r[:, None]).min(0)
    hi = (spheres[:, :3] + r[:, None]).max(0)
    pts = lo + (hi - lo) * rng.random((samples, 3))
    inside = np.zeros(samples, bool)
    for x, y, z, rr in spheres:
        inside |= ((pts - (x, y, z)) ** 2).sum(1) < rr * rr
    return float(np.prod(hi - lo) * inside.mean())


# ------------------------------------------------------------------- stages
class Stage:
    """One LIGGGHTS stage of a column in its run directory: write_input -> execute ->
    read_results (after ASE's FileIOCalculator), composed by :meth:`run`.

    Subclasses give the run's identity (:meth:`location`: the store and the parameters that
    name the directory), the deck (``deck``, rendered from ``template``), the outputs that
    must exist besides ``result.json`` for a finished run to be reused (``required``), and
    the three steps.  ``progress``: False (quiet, as in campaigns), True, or a dict of tqdm
    options (``position``, ...): a bar of the run's steps with an ETA.
    """

    deck = ""
    template = ""
    required: tuple[str, ...] = ()

    def __init__(self, spec: ColumnSpec, binary: str | None = None, template_dir: str | None = None,
                 timeout: float | None = None, mpi_procs: int = 1, progress=False):
        check_limits(timeout, mpi_procs)
        self.spec = spec
        self.binary = binary
        self.template_dir = template_dir
        self.timeout = timeout
        self.mpi_procs = mpi_procs
        self.progress = progress
        self.exe: str | None = None
        self.plan: StepPlan | None = None  # the steps the deck goes through (write_input sets it)
        self.deck_file: str | None = None  # the deck to run, when not ``deck`` (write_input sets it)
        self.skip_execute = False  # write_input found LIGGGHTS's part done already

    # the run's identity
    def check(self) -> None:
        """Checks of the arguments, before anything is looked up or written."""

    def location(self) -> tuple[Path, str, dict]:
        """(root, prefix, params) of the run directory."""
        raise NotImplementedError

    # the three steps
    def write_input(self, run: RunDir) -> None:
        raise NotImplementedError

    def execute(self, run: RunDir) -> None:
        """Run the deck that write_input wrote (``deck_file``; none when it set ``skip_execute``)."""
        if self.skip_execute:
            return
        progress = None
        if self.progress and self.plan is not None:
            options = self.progress if isinstance(self.progress, dict) else {}
            progress = RunProgress(self.plan, **{"desc": f"{self.deck.split('.')[0]} {run.name}", **options})
        execute(run.path, self.deck_file or self.deck, self.exe, timeout=self.timeout, mpi_procs=self.mpi_procs,
                progress=progress)

    def read_results(self, run: RunDir) -> dict:
        raise NotImplementedError

    def summary(self, result: dict) -> dict:
        """Keys of the result record that follow the wall time."""
        return {}

    def render(self, run: RunDir, ctx: dict) -> None:
        io.write_text(run.path / self.deck, render(self.template, ctx, self.template_dir, run=str(run.path)))

    def run_dir(self) -> RunDir:
        """The stage's run directory, created (or found) with its params.json, after the checks of
        its arguments: the one place a run's identity is computed.  Before a new directory is
        made, the binary must be found (a finished run needs none)."""
        self.check()
        root, prefix, params = self.location()
        run = RunDir.at(root, prefix, params)
        if not run.path.is_dir():
            resolve_binary(self.binary)
        return run.ensure(params)

    def finished(self, run: RunDir) -> dict | None:
        """``run``'s result record if it holds (``result.json`` and the outputs it needs), else None."""
        return run.result(*self.required)

    def run(self, run: RunDir | None = None, on_wait=None) -> dict:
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

    def compute(self, run: RunDir) -> dict:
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
            self.exe = resolve_binary(self.binary)
            step = "write_input"
            self.write_input(run)
            step = "execute"
            self.execute(run)
            step = "read_results"
            result = self.read_results(run)
        except Exception as exc:
            exc.dem_step = f"{self.deck.split('.')[0]}: {step}"
            raise
        result.setdefault("run_dir", str(run.path))
        result["wall_seconds"] = time.perf_counter() - t0
        earlier = run.attempts_seconds()  # the attempts before this one (interrupted, failed, ...)
        result["wall_seconds_total"] = None if earlier is None else earlier + result["wall_seconds"]
        result.update(self.summary(result))
        result["software"] = {**io.provenance(), "liggghts": binary_version(self.exe), "mpi_procs": self.mpi_procs}
        result["outputs"] = list(self.required)  # what must stand beside result.json for the run to be done
        run.write_result(result)
        self.finish(run)
        return result

    def finish(self, run: RunDir) -> None:
        """After the record is written: remove what only an unfinished run needs (the restarts
        that LIGGGHTS itself writes when a signal ends it, the checkpoints)."""
        remove_forced_restarts(run.path)
        remove_checkpoints(run.path)  # the run is whole and recorded: its checkpoints are of no more use

    # resuming (dem.liggghts.checkpoint)
    record_file = ""  # the JSON record of what the deck simulates (``deck_digest``, ...) and ``resumed_from``
    end_marker = ""  # the line the deck prints when LIGGGHTS has done its part
    same_deck_keys: tuple[str, ...] = ("deck_digest",)

    def _resumable(self, run: RunDir, record: dict):
        """"finished" (LIGGGHTS ended this deck, ``end_marker`` in its log, and the last attempt did
        not fail), the step of the newest checkpoint of what this deck simulates (``record`` equal
        to the earlier attempt's in ``same_deck_keys``; also after a failure such as a timeout; one
        from which a resume failed is removed, and the older one taken), or None (start afresh: no
        checkpoint, or a run of another deck)."""
        run_dir = run.path
        try:
            before = io.read_json(run_dir / self.record_file)
        except (OSError, ValueError):
            return None
        if not isinstance(before, dict) or any(before.get(k) != record[k] for k in self.same_deck_keys):
            return None
        attempts = run.attempts()
        failed = bool(attempts) and attempts[-1].get("outcome") == "failed"
        try:  # after a failure (outputs that could not be read, say) the outputs are made again
            if not failed and re.search(rf"^{self.end_marker} \d+", (run_dir / "log.liggghts").read_text(
                    errors="replace"), flags=re.M):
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


class Preparation(Stage):
    """Pour, settle and shake a column in its tube; write its restart (``column.restart``).

    ``checkpoint_every``: simulated seconds between checkpoints in the first shaking (whole
    periods; 0: none), from which an interrupted preparation resumes when it is run again: the
    pour and the first part of the shaking are not simulated again (:mod:`.checkpoint`).  The
    top-ups after it are short and have none."""

    deck = PREP_DECK
    template = "prepare.lmp.j2"
    required = ("column.restart",)
    record_file = PREP_PLAN
    end_marker = "DEM_END"

    def __init__(self, spec: ColumnSpec, root, checkpoint_every: float = CHECKPOINT_SECONDS, **kw):
        super().__init__(spec, **kw)
        self.root = Path(root)
        self.checkpoint_every = checkpoint_every
        self.spheres = None
        self.layout = None

    def check(self) -> None:
        check_checkpoint_every(self.checkpoint_every)

    def location(self):
        return self.root, prepare_prefix(self.spec), prepare_params(self.spec, self.template_dir)

    def _checkpoints(self, steps: int, start, older) -> dict:
        """The first shaking's plan: ``steps`` of vibration in chunks of ``chunk`` steps (the spec's
        ``chunk_periods``, as a collapse's), then ``tail`` steps; ``rounds`` of ``per`` chunks each
        ended by a checkpoint (about every ``checkpoint_every`` s; none when 0), then ``last``
        chunks without one (at least 1, so that no checkpoint is written at the end).  The chunks
        do not depend on the checkpoints, so neither does the trajectory.  ``start``/``older``:
        the steps (or a LIGGGHTS ``${...}`` reference) of the previous two checkpoints (none yet:
        the start)."""
        spec = self.spec
        chunk = int(spec.chunk_periods) * spec.steps_per_period
        n_chunks, tail = divmod(steps, chunk)
        per = int(math.ceil(self.checkpoint_every * spec.f / spec.chunk_periods)) if self.checkpoint_every else 0
        rounds = (n_chunks - 1) // per if per and n_chunks else 0
        return {"chunk": chunk, "per": per, "rounds": rounds, "last": n_chunks - rounds * per, "tail": tail,
                "start": start, "older": older}

    def write_input(self, run: RunDir) -> None:
        """The deck and its files for a fresh run; or, when the run holds a checkpoint of what it
        would simulate now, the deck that resumes from it (``resume.in``); or nothing, when
        LIGGGHTS already finished it and only the reading was cut short."""
        spec, run_dir = self.spec, run.path
        self.spheres = spheres = clump_spheres(spec)
        self.layout = layout = prepare_layout(spec, clump_volume(spheres) if spec.phi_prep > 0 else None)
        ctx = _context(spec, run_dir.name, self.mpi_procs)
        wave_steps = int(math.ceil(layout["t_wave"] / spec.dt))
        ramp = spec.ramp_periods / spec.f
        settle_steps = int(math.ceil(spec.t_settle / spec.dt))
        shake_steps = _steps(spec, spec.t_prep + ramp)
        rest_steps = _steps(spec, spec.t_rest)
        topup_steps = _steps(spec, spec.t_topup + ramp)
        rounds = spec.max_topups if spec.height_tolerance > 0 else 0
        n_seeds = layout["max_waves"] * (1 + rounds) + 1
        ctx.update({
            "restart": None, "box": layout["box"], "fill": layout["fill"], "clump": {"n": len(spheres)},
            "pour": {"centroid_target": spec.column_height / 2, "per_wave": layout["per_wave"],
                     "max_waves": layout["max_waves"], "count": layout["pour_count"], "phi_prep": spec.phi_prep,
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
            "checkpoint": self._checkpoints(shake_steps, "${now}", "${now}"), "resume": None,
        })
        # what the deck simulates, whatever its checkpoints (the deck without them)
        cp = ctx["checkpoint"]
        plain = {**ctx, "checkpoint": {**cp, "rounds": 0, "last": cp["last"] + cp["rounds"] * cp["per"]}}
        record = {"deck_digest": deck_digest(render(self.template, plain, self.template_dir, run=str(run_dir))),
                  "dt": spec.dt, "steps_per_period": spec.steps_per_period, "shake_steps": shake_steps}
        # the steps: the pour's waves are an estimate until the shaking starts (DEM_VIB_START), a
        # top-up (DEM_TOPUP) adds a wave and its shaking
        spp = spec.steps_per_period
        waves = math.ceil((layout["pour_count"] or layout["n_target"]) / layout["per_wave"])
        after_pour = settle_steps + spp // 2 + shake_steps + rest_steps
        markers = {
            "DEM_VIB_START": lambda v, k, step: v + (shake_steps if k == 1 else topup_steps) + rest_steps,
            "DEM_TOPUP": lambda v, k, step: step + wave_steps + settle_steps + spp // 2 + topup_steps + rest_steps,
            "DEM_END": lambda v, k, step: v,
        }
        self.deck_file, self.skip_execute = PREP_DECK, False
        step = self._resumable(run, record)
        if step == "finished" and not all((run_dir / n).exists() for n in ("column.restart", "column.vtu")):
            step = None  # LIGGGHTS finished, but its column is gone (a record set aside for it): run it again
        if step == "finished":
            self.skip_execute, self.plan = True, None
        elif step is not None:
            start, step = self._write_resume(run, ctx, record, step)
            # every DEM_VIB_START of the resumed deck is a top-up's
            self.plan = StepPlan(start=step, end=start + shake_steps + rest_steps, dt=spec.dt, markers={
                **markers, "DEM_VIB_START": lambda v, k, s: v + topup_steps + rest_steps})
        else:
            remove_attempt_outputs(run_dir, PREP_SERIES)  # of an earlier attempt: none may be taken for this one's
            write_clump_file(run_dir / "clump.txt", spheres)
            write_stl(run_dir / "plate.stl", plate_triangles(spec.plate_half_width), "plate")
            write_stl(run_dir / "tube.stl", tube_triangles(spec.tube_diameter / 2, layout["tube_height"]), "tube")
            if spec.prep_dump_periods:
                frames = run_dir / "prep_frames"
                if frames.exists():
                    shutil.rmtree(frames)
                frames.mkdir()
            io.write_json(run_dir / PREP_PLAN, record)
            self.render(run, ctx)
            self.plan = StepPlan(start=0, end=waves * wave_steps + after_pour, dt=spec.dt, markers=markers)

    def _write_resume(self, run: RunDir, ctx: dict, record: dict, step: int) -> tuple[int, int]:
        """Resume from the checkpoint at ``step`` (in the first shaking; or an older one, when the
        logs lack its line): the log up to it kept (:data:`~.checkpoint.LOG_HISTORY`), the
        interrupted attempts' logs set aside, the series' rows up to it kept, the frames after it
        removed, ``resume.in`` rendered; (the step at which the first shaking started, the step
        resumed from)."""
        run_dir = run.path
        before = io.read_json(run_dir / PREP_PLAN)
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
        if left < 1 or (step - start) % ctx["checkpoint"]["chunk"]:
            raise LiggghtsOutputError(f"{run_dir}: checkpoint at step {step} is not a chunk boundary of the first "
                                      f"shaking (from step {start}, {record['shake_steps']} steps); remove "
                                      f"{checkpoint_path(run_dir, step).name} to start again")
        resumed = list(before.get("resumed_from", []))
        fold_resumed_series(run_dir, resumed[-1] if resumed else None, step, PREP_SERIES)
        io.write_json(run_dir / PREP_PLAN, {**before, "resumed_from": resumed + [step]})
        drop_resumed_series(run_dir, PREP_SERIES)
        trim_frames(run_dir, step, "prep_frames")
        remove_forced_restarts(run_dir)
        older = keep_newest_two(run_dir, step)
        ctx = {**ctx, "restart": checkpoint_path(run_dir, step).name,
               "resume": {"step": step, "vib_start": start, "waves": waves, "left": left},
               "checkpoint": self._checkpoints(left, step, older)}
        self.deck_file = RESUME_DECK
        io.write_text(run_dir / RESUME_DECK, render(self.template, ctx, self.template_dir, run=str(run_dir)))
        return start, step

    def read_results(self, run: RunDir) -> dict:
        return read_prepared(run.path, self.spec, self.spheres, self.layout)

    def summary(self, result: dict) -> dict:
        return {"sim_seconds": result["steps"] * self.spec.dt}


def prepare(spec: ColumnSpec, root, binary: str | None = None, template_dir: str | None = None,
            timeout: float | None = None, mpi_procs: int = 1, progress=False, on_wait=None,
            checkpoint_every: float = CHECKPOINT_SECONDS) -> dict:
    """Prepare (or reuse, or resume) the column for ``spec``; returns its result record.
    ``mpi_procs`` > 1 runs LIGGGHTS under ``mpirun -np mpi_procs`` with the domain split in x and
    y; ``progress``: a bar of the run's steps (see :class:`Stage`); ``on_wait``: see
    :meth:`Stage.run`; ``checkpoint_every``: simulated seconds between checkpoints of the first
    shaking (0: none), from which an interrupted preparation resumes when it is run again."""
    return Preparation(spec, root, checkpoint_every, binary=binary, template_dir=template_dir, timeout=timeout,
                       mpi_procs=mpi_procs, progress=progress).run(on_wait=on_wait)


def prepared(prep_dir) -> dict | None:
    """The record of the finished preparation in ``prep_dir`` (its result.json and restart), else None."""
    return RunDir(prep_dir).result(*Preparation.required)


def read_prepared(run_dir: Path, spec: ColumnSpec, spheres: np.ndarray, layout: dict) -> dict:
    """The record of the preparation in ``run_dir`` (its final frame and restart, its log over the
    whole trajectory, resumed or not), checked."""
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
    poured = sum(int(m) for m in re.findall(r"inserted (\d+) particle templates", log.split("DEM_VIB_START")[0]))
    end = re.findall(r"^DEM_END (\d+)", log, flags=re.M)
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
    topups = len(re.findall(r"^DEM_TOPUP \d+", log, flags=re.M))
    vib_starts = [int(v) for v in re.findall(r"^DEM_VIB_START (\d+)", log, flags=re.M)]
    write_prep_series(run_dir, spec, v_clump, vib_starts[0] if vib_starts else 0, resumed[-1] if resumed else None)
    return {
        "lw": spec.lw, "seed": spec.seed, "preset": spec.preset,
        "bodies": bodies, "bodies_inserted": inserted, "bodies_poured": poured, "pour_count": layout["pour_count"],
        "column_height_target": spec.column_height,
        "lost_bodies": inserted - bodies, "steps": int(end[-1]),
        "N_mean_dem": ent.N_mean, "N_sym_mean_dem": ent.N_sym_mean,
        "N_hist_dem": {str(k): v for k, v in ent.histogram.items()},
        "spheres_per_body": len(spheres), "centroid_height": h_c, "column_height": height,
        "height_ratio": height / spec.column_height, "aspect_ratio": height / spec.tube_diameter,
        "height_ok": spec.height_tolerance <= 0 or abs(height / spec.column_height - 1) <= spec.height_tolerance,
        "topups": topups, "vib_start_steps": vib_starts,
        "t_shaken": spec.t_prep + topups * spec.t_topup,
        "phi_f": bodies * v_clump / (math.pi * R_t**2 * height),
        "v_clump": v_clump, "v_p": spec.shape.volume,
        "dt": spec.dt, "steps_per_period": spec.steps_per_period, "resumed_from": resumed,
    }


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


# ----------------------------------------------------------------- collapse
class Collapse(Stage):
    """Restart a prepared column, take the tube away (or not), vibrate the base; h(t) and frames.

    ``tube_removal``: "instant", "lift" (the tube rises at LIFT_SPEED first) or "kept" (the tube
    stays: the in-tube shaking of the preparation goes on).  ``contacts``: a contact-level
    record, ``{"windows": [[start, length], ...] (s from the vibration start, whole periods),
    "every": steps}``: every clump-clump sphere contact is dumped in ``contacts/``.
    ``collapse_set``: the collapse's own settings (:data:`~.protocol.COLLAPSE_SETTABLE`: the
    frequency, the contact law's coefficients), applied to ``spec`` (the preparation's), so that
    a hypothesis is tested on the same prepared packing; they name the run.  A new frequency
    starts the vibration at the next whole period of its own after the restart (the freed
    column rests for less than one period).
    """

    deck = COLLAPSE_DECK
    template = "collapse.lmp.j2"
    required = ("h.csv", "timing.json")
    record_file = "timing.json"
    end_marker = "DEM_STOP"
    same_deck_keys = ("deck_digest", "collapse_steps")

    def __init__(self, prep_dir, spec: ColumnSpec, gamma: float, t_collapse: float | None = None,
                 dump_periods: int = 10, tube_removal: str = "instant", contacts: dict | None = None,
                 collapse_set: dict | None = None, checkpoint_every: float = CHECKPOINT_SECONDS, **kw):
        super().__init__(spec, **kw)
        self.checkpoint_every = checkpoint_every
        self.collapse_set = collapse_set or {}
        self.prep_dir = Path(prep_dir)
        self.gamma = gamma
        self.t_collapse = spec.t_collapse if t_collapse is None else t_collapse
        self.dump_periods = dump_periods
        self.tube_removal = tube_removal
        self.contacts = contacts
        self.windows: list = []
        self.prep: dict | None = None

    def check(self) -> None:
        check_gamma(self.gamma)
        t_collapse = self.t_collapse
        if not (math.isfinite(t_collapse) and t_collapse > 0):
            raise InputError(f"t_collapse must be > 0 s, got {t_collapse!r}")
        check_tube_removal(self.tube_removal)
        check_checkpoint_every(self.checkpoint_every)
        self.collapse_set = collapse_overrides(self.collapse_set)
        self.spec = with_collapse_overrides(self.spec, self.collapse_set)
        self.windows = _contact_windows(self.spec, self.contacts, t_collapse)

    def location(self):
        """The collapse's directory, inside its preparation's, whose record it reads first."""
        self.prep = prepared(self.prep_dir)
        if self.prep is None:
            raise InputError(f"{self.prep_dir}: not a finished preparation (no result.json, or no "
                             f"{', '.join(Preparation.required)})")
        self.prep_spec = spec_of_record(RunDir(self.prep_dir).params()["spec"])
        check_plate(self.prep_spec, self.spec)  # against the preparation as recorded
        check_same_column(self.prep_spec, self.spec, self.collapse_set)
        params = collapse_params(self.prep_dir.name, self.gamma, self.t_collapse, self.dump_periods,
                                 self.tube_removal, self.contacts, template_dir=self.template_dir,
                                 collapse_set=self.collapse_set)
        return self.prep_dir, collapse_prefix(self.gamma), params

    def write_input(self, run: RunDir) -> None:
        """The deck and its files, for a fresh run; or, when the run holds a checkpoint of what it
        would simulate now, the deck that resumes from it (``resume.in``); or nothing, when
        LIGGGHTS already finished it and only the reading was cut short."""
        ctx, timing = self._deck_context(run)
        # what the deck simulates, whatever its checkpoints (the deck without them): a run may resume
        # under another interval
        cp = ctx["checkpoint"]
        plain = {**cp, "chunks": 0, "rounds": 0, "last": cp["rounds"] * cp["chunks"] + cp["last"]}
        timing["deck_digest"] = deck_digest(render(self.template, {**ctx, "checkpoint": plain}, self.template_dir,
                                                   run=str(run.path)))
        self.deck_file, self.skip_execute = COLLAPSE_DECK, False
        step = self._resumable(run, timing)
        if step == "finished":
            self.skip_execute, self.plan = True, None
        elif step is not None:
            self._write_resume(run, ctx, timing, step)
        else:
            self._write_fresh(run, render(self.template, ctx, self.template_dir, run=str(run.path)), timing)

    def _deck_context(self, run: RunDir) -> tuple[dict, dict]:
        """(the template's context, timing.json's record) of this collapse; touches no file."""
        spec, prep, run_dir = self.spec, self.prep, run.path
        prep_spec = self.prep_spec  # location() refused a plate narrower than the preparation's
        wider = spec.plate_half_width != prep_spec.plate_half_width
        ramp = spec.ramp_periods / spec.f
        spp = spec.steps_per_period
        chunk_steps = spec.chunk_periods * spp
        n_chunks = int(math.ceil(_steps(spec, ramp + self.t_collapse) / chunk_steps))
        collapse_steps = n_chunks * chunk_steps
        window_ctx, done_steps = [], 0
        for start, length in self.windows:  # whole periods from the vibration start
            a, b = round(start * spec.f) * spp, round((start + length) * spec.f) * spp
            window_ctx.append({"before": a - done_steps, "steps": b - a})
            done_steps = b
        n_loop = int(math.ceil((collapse_steps - done_steps) / chunk_steps))
        lift_steps = _steps(spec, 1.2 * prep["column_height"] / LIFT_SPEED) if self.tube_removal == "lift" else 0
        # the vibration starts on a whole period of its own (phase-0 samples): at once, unless the
        # collapse sets a frequency of its own
        wait_steps = -(int(prep["steps"]) + lift_steps) % spp
        t0_step = int(prep["steps"]) + lift_steps + wait_steps
        ctx = _context(spec, run_dir.name, self.mpi_procs)
        suffix = "" if spec.material.tangential == prep_spec.material.tangential else "_fresh"
        ctx.update({
            "restart": "../column.restart", "clump": {"n": prep["spheres_per_body"]},
            "tube_removal": self.tube_removal, "lift_speed": LIFT_SPEED, "lift_steps": lift_steps,
            "wait_steps": wait_steps,
            # another tangential model than the preparation's: fresh meshes, their contact history dropped
            "mesh_suffix": suffix,
            "grow_box": {**_plate_box(spec.plate_half_width), "plate_stl": "plate_wide.stl"} if wider else None,
            "plate_id": "plate_wide" if wider else f"plate{suffix}",
            "vib": {"t0_step": t0_step, "amplitude": spec.amplitude(self.gamma), "omega": 2 * math.pi * spec.f,
                    "ramp": ramp},
            "dump_every": self.dump_periods * spp, "collapse_steps": collapse_steps, "chunk_steps": chunk_steps,
            "stop_fraction": spec.stop_fraction, "bodies": prep["bodies"],
            "contact_windows": window_ctx, "contact_every": int((self.contacts or {}).get("every", 0)),
            "checkpoint": self._checkpoints(n_loop, t0_step + done_steps), "resume": None,
        })
        timing = {"lw": spec.lw, "gamma": self.gamma, "f": spec.f, "dt": spec.dt,
                  "steps_per_period": spec.steps_per_period, "t0_step": t0_step, "ramp": ramp,
                  "collapse_steps": done_steps + n_loop * chunk_steps}
        if self.collapse_set:
            timing["collapse_set"] = self.collapse_set
        return ctx, timing

    def _checkpoints(self, n_chunks: int, start: int) -> dict:
        """The chunk loop's plan: ``rounds`` of ``chunks`` chunks, each round ending in a checkpoint
        (about every ``checkpoint_every`` s; none when 0), then ``last`` chunks without one (at least
        1, so that no checkpoint is written at the end).  ``start``: the step the loop starts at;
        ``older``: the step of the checkpoint kept before it (none yet: ``start``)."""
        if self.checkpoint_every:
            per = max(1, int(math.ceil(self.checkpoint_every * self.spec.f / self.spec.chunk_periods)))
            rounds = (n_chunks - 1) // per
        else:
            per, rounds = 0, 0
        return {"chunks": per, "rounds": rounds, "last": n_chunks - rounds * per, "start": start, "older": start}

    def _write_fresh(self, run: RunDir, deck: str, timing: dict) -> None:
        spec, prep, run_dir, prep_dir = self.spec, self.prep, run.path, self.prep_dir
        remove_attempt_outputs(run_dir)  # of an earlier attempt (another deck's, say): none may be taken for this one's
        frames = run_dir / "frames"
        if frames.exists():
            shutil.rmtree(frames)
        frames.mkdir()
        if self.windows:
            if (run_dir / "contacts").exists():
                shutil.rmtree(run_dir / "contacts")
            (run_dir / "contacts").mkdir()
        for name in ("clump.txt", "plate.stl", "tube.stl"):
            io.write_with(run_dir / name, lambda tmp, src=prep_dir / name: shutil.copyfile(src, tmp))
        if spec.plate_half_width != self.prep_spec.plate_half_width:  # a plate of the collapse's own
            write_stl(run_dir / "plate_wide.stl", plate_triangles(spec.plate_half_width), "plate")
        io.write_json(run_dir / "timing.json", timing)
        io.write_text(run_dir / COLLAPSE_DECK, deck)
        # from the restart's step, through the lift, to the end of the record (or DEM_STOP, earlier)
        self.plan = StepPlan(start=int(prep["steps"]), end=timing["t0_step"] + timing["collapse_steps"], dt=spec.dt,
                             markers={"DEM_STOP": lambda v, k, step: v})

    def _write_resume(self, run: RunDir, ctx: dict, timing: dict, step: int) -> None:
        """Resume from the checkpoint at ``step``: the earlier attempts' logs kept aside, their h(t)
        rows up to it kept, their frames after it removed, ``resume.in`` rendered."""
        run_dir = run.path
        end = timing["t0_step"] + timing["collapse_steps"]
        left, rem = divmod(end - step, ctx["chunk_steps"])
        if rem or left < 1:
            raise LiggghtsOutputError(f"{run_dir}: checkpoint at step {step} is not a chunk boundary before the "
                                      f"end step {end}; remove {checkpoint_path(run_dir, step).name} to start again")
        before = io.read_json(run_dir / "timing.json")
        h0 = before.get("h0") or logged_h0(run_dir)  # as the first attempt measured it
        keep_attempt_logs(run_dir, step)  # first: a log with DEM_STOP must not stand for this attempt's
        resumed = list(before.get("resumed_from", []))
        fold_resumed_series(run_dir, resumed[-1] if resumed else None, step)
        if h0 is None:  # runs rendered before DEM_H0 was logged: the first phase sample (6 digits)
            phase = read_series(run_dir, "h_phase", None)
            h0 = float(phase[phase[:, 0] >= timing["t0_step"]][0, 1])
        io.write_json(run_dir / "timing.json", {**before, "h0": h0, "resumed_from": resumed + [step]})
        drop_resumed_series(run_dir)
        trim_frames(run_dir, step)
        remove_forced_restarts(run_dir)
        older = keep_newest_two(run_dir, step)  # the deck keeps two checkpoints: this one, and the one before it
        ctx = {**ctx, "restart": checkpoint_path(run_dir, step).name, "resume": {"step": step, "h0": repr(float(h0))},
               "checkpoint": {**self._checkpoints(int(left), step), "older": older}}
        self.deck_file = RESUME_DECK
        io.write_text(run_dir / RESUME_DECK, render(self.template, ctx, self.template_dir, run=str(run_dir)))
        self.plan = StepPlan(start=step, end=end, dt=self.spec.dt, markers={"DEM_STOP": lambda v, k, s: v})

    def read_results(self, run: RunDir) -> dict:
        return read_collapse(run.path, self.prep)


def check_checkpoint_every(value) -> float:
    """Simulated seconds between a collapse's checkpoints: a number in [0, 1e6] (0: none)."""
    if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            and 0 <= value <= 1e6):
        raise InputError(f"checkpoint_every must be a number of simulated seconds in [0, 1e6] (0: none), got {value!r}")
    return float(value)


def collapse(prep_dir, spec: ColumnSpec, gamma: float, t_collapse: float | None = None, dump_periods: int = 10,
             tube_removal: str = "instant", binary: str | None = None, template_dir: str | None = None,
             timeout: float | None = None, contacts: dict | None = None, mpi_procs: int = 1,
             progress=False, collapse_set: dict | None = None, on_wait=None,
             checkpoint_every: float = CHECKPOINT_SECONDS) -> dict:
    """Collapse the prepared column at ``gamma``; returns the result record (see :class:`Collapse`).
    ``checkpoint_every``: simulated seconds between checkpoints (0: none), from which an
    interrupted run resumes when it is run again (:mod:`dem.liggghts.checkpoint`)."""
    return Collapse(prep_dir, spec, gamma, t_collapse, dump_periods, tube_removal, contacts, collapse_set,
                    checkpoint_every, binary=binary, template_dir=template_dir, timeout=timeout,
                    mpi_procs=mpi_procs, progress=progress).run(on_wait=on_wait)


def _contact_windows(spec: ColumnSpec, contacts: dict | None, t_collapse: float) -> list:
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


def read_collapse(run_dir, prep: dict | None = None) -> dict:
    """Read a finished collapse run's h(t), fit it, write h.csv and frames.pvd.

    Needs only the run directory (its ``timing.json``) and the preparation's
    record, so a run can be refitted without running LIGGGHTS again.
    """
    from postprocess.collapse import collapse_fit

    run_dir = Path(run_dir)
    if prep is None:
        prep = RunDir(run_dir.parent).result()
    tm = io.read_json(run_dir / "timing.json")
    dt, spp, t0_step, ramp = tm["dt"], tm["steps_per_period"], tm["t0_step"], tm["ramp"]
    log = (run_dir / "log.liggghts").read_text(errors="replace")
    stop = re.findall(r"^DEM_STOP (\d+)", log, flags=re.M)
    if not stop:
        raise LiggghtsOutputError(f"{run_dir}: the collapse did not finish (no DEM_STOP in the log)")
    stop_step = int(stop[-1])
    resumed = tm.get("resumed_from") or [None]
    phase = read_series(run_dir, "h_phase", resumed[-1])
    mean = read_series(run_dir, "h_mean", resumed[-1])
    phase = phase[(phase[:, 0] >= t0_step) & (phase[:, 0] <= stop_step)]  # from the start of the vibration
    mean = mean[(mean[:, 0] > t0_step) & (mean[:, 0] <= stop_step)]
    expected = (stop_step - t0_step) // spp
    if len(mean) < expected or len(phase) < expected + 1:
        raise LiggghtsOutputError(f"{run_dir}: h(t) output truncated ({len(mean)} of {expected} periods)")
    n0 = prep["bodies"]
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
    return {
        "lw": tm["lw"], "gamma": tm["gamma"], "f": tm["f"], "collapse_set": tm.get("collapse_set", {}), "ramp": ramp,
        **fit,
        "fit_mean": {k: mean_fit[k] for k in ("tau", "tau_ci", "tau_fit", "beta", "floor", "t50", "model",
                                               "tau_censored", "series")},
        "phi_f": prep["phi_f"], "bodies": prep["bodies"], "lost_bodies": prep["bodies"] - bodies_end,
        "N_mean_dem": prep.get("N_mean_dem"),
        "h0": h0, "sim_seconds": (stop_step - t0_step) * dt,
        "stopped_early": stop_step - t0_step < tm["collapse_steps"],
        # the steps it resumed from (wall_seconds then counts the last attempt only; wall_seconds_total all)
        "resumed_from": tm.get("resumed_from", []),
        "run_dir": str(run_dir),
    }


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
