"""The MuJoCo run of a collapse, as ``python -m dem.mujoco RUN_DIR`` executes it in its directory.

It reads ``input.json`` (:class:`CollapseInput`: the column spec, the staples' poses, the
engine's settings and the protocol) and simulates: the imported column in its tube, its
overlaps measured (:func:`overlaps`); a relaxation of ``relax_steps`` steps in which the
staples' velocities are zeroed after every step (the soft contacts push overlapping capsules
apart by a fraction of their penetration per step, without launching them); free settling in
the tube for the rest of ``t_settle``; the tube taken away (its walls stop colliding); and the
plate vibrated, z(t) = A r(t) sin(2 pi f t) with the linear ramp r(t) of the LIGGGHTS collapse,
in chunks of ``chunk_periods`` periods until ``periods`` or until h * present / N0 falls below
``stop_fraction`` h0 at a chunk's end.  h is the mean height (m) of the centres of mass of the
staples still present (not fallen below the plate's top by more than a backbone length w),
as the LIGGGHTS deck measures it (its bodies' mean ``xcm`` z); h0 is h at the vibration's start.

At every chunk's end it prints ``DEM_MUJOCO_PERIOD k/periods h/h0=... bodies=...`` (h/h0 as the
stop rule reads it) and counts the contacts at the Coulomb limit (:mod:`dem.mujoco.coulomb`).
After every ``checkpoint_every`` simulated seconds (rounded up to whole chunks; 0: never) it
writes ``checkpoint.<k>.npz`` (:mod:`dem.mujoco.checkpoint`, the newest two kept); a run started
again on the same input resumes from the newest one that loads, and its outputs are
bit-identical to an uninterrupted run's.

Outputs, each written atomically, ``engine.json`` last: ``import.json`` (the overlaps at import,
after the relaxation and after the settling), ``h_series.csv`` (once per period k: t = k / f s,
h at phase 0 and the bodies present then, and h averaged over the steps of period k),
``contacts.csv`` (at every chunk's end, for staple-staple and staple-plate contacts apart:
period, t s, kind, the contacts carrying a normal force, those at and above the Coulomb limit,
the mean |F_t| / (mu F_n); also written at every checkpoint), ``frames/f_<k>.vtu`` every
``dump_periods`` periods from k = 0 and ``frames.pvd`` (:mod:`dem.mujoco.frames`; also written at
every checkpoint), and ``engine.json`` (h0, the simulated seconds, whether the stop rule ended
the run, the CPU seconds spent on the trajectory over all attempts, the periods it resumed
from, the seconds spent on frames, contact counts and checkpoints).  SI units throughout.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .. import io
from ..errors import InputError
from ..liggghts.specs import spec_of_record
from . import coulomb
from .checkpoint import (Checkpoint, checkpoint_path, checkpoint_periods, input_digest, latest_checkpoint,
                         remove_checkpoints, write_checkpoint)
from .frames import PVD, frame_path, remove_frames, write_collection, write_frame
from .model import TUBE_WALLS, exempt_from_tube, EngineSettings, PlateDrive, Poses, StapleModel, build_model, step

INPUT = "input.json"
IMPORT = "import.json"
SERIES = "h_series.csv"
CONTACTS = "contacts.csv"
ENGINE = "engine.json"
#: simulated seconds between checkpoints (rounded up to whole chunks); 0: none
CHECKPOINT_EVERY = 2.0
#: periods between frames, as the LIGGGHTS collapse dumps them; 0: none
DUMP_PERIODS = 10


@dataclass(frozen=True)
class CollapseInput:
    """What a MuJoCo collapse simulates (``input.json``).

    ``spec``: the column spec as :meth:`ColumnSpec.normalised` gives it; ``positions`` (N, 3) m and
    ``quaternions`` (N, 4) (w, x, y, z): the imported staples; ``settings``: EngineSettings as a
    dict; ``gamma``: peak plate acceleration / g; ``ramp`` s; ``periods``: vibration periods at
    most; ``chunk_periods``: periods between checks of the stop rule; ``stop_fraction``; ``t_settle``
    s in the tube (the relaxation included); ``relax_steps``; ``tube_height`` m; ``checkpoint_every``:
    simulated s between checkpoints (0: none; it does not change what is simulated, so a run may
    resume under another value); ``dump_periods``: periods between frames (0: none).  An input
    written before the last two existed reads with their defaults.
    """

    spec: dict
    positions: list
    quaternions: list
    settings: dict
    gamma: float
    ramp: float
    periods: int
    chunk_periods: int
    stop_fraction: float
    t_settle: float
    relax_steps: int
    tube_height: float
    checkpoint_every: float = CHECKPOINT_EVERY
    dump_periods: int = DUMP_PERIODS

    def write(self, run_dir: Path) -> None:
        io.write_json(Path(run_dir) / INPUT, asdict(self))

    def digest(self) -> str:
        """What the input simulates (:func:`~dem.mujoco.checkpoint.input_digest`): its checkpoints' key."""
        return input_digest(json.loads(json.dumps(asdict(self))))

    def validate(self) -> None:
        from ..liggghts.resume import check_checkpoint_every

        check_checkpoint_every(self.checkpoint_every)
        if isinstance(self.dump_periods, bool) or not isinstance(self.dump_periods, int) or not 0 <= self.dump_periods <= 10**6:
            raise InputError(f"dump_periods must be an integer in [0, 1000000] (0: no frames), got {self.dump_periods!r}")

    @classmethod
    def read(cls, run_dir: Path) -> CollapseInput:
        path = Path(run_dir) / INPUT
        try:
            record = io.read_json(path)
        except FileNotFoundError:
            raise InputError(f"RUN_DIR must hold {INPUT} (a MuJoCo collapse's input), but {path} does not exist") from None
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: not a readable JSON input ({exc})") from None
        try:
            inp = cls(**record)
        except TypeError as exc:
            raise InputError(f"{path}: not a MuJoCo collapse input ({exc})") from None
        try:
            inp.validate()
        except InputError as exc:
            raise InputError(f"{path}: {exc}") from None
        return inp


def reset_outputs(run_dir, inp: CollapseInput) -> bool:
    """Before ``inp`` is written to ``run_dir`` as its input.json: remove what an earlier attempt
    wrote that could be taken for this one's (import.json, h_series.csv, contacts.csv, frames.pvd,
    engine.json); its checkpoints and frames too unless the input there simulates the same
    (:meth:`CollapseInput.digest`).  True when they were kept."""
    run_dir = Path(run_dir)
    try:
        same = CollapseInput.read(run_dir).digest() == inp.digest()
    except InputError:
        same = False
    for name in (IMPORT, SERIES, CONTACTS, PVD, ENGINE):
        (run_dir / name).unlink(missing_ok=True)
    if not same:
        remove_checkpoints(run_dir)
        remove_frames(run_dir)
    return same


def overlaps(sm, data) -> dict:
    """The penetrations (m, and over the capsule radius r = D/2) of the contacts in ``data``
    (after ``mj_forward`` or a step): staple-staple and staple-wall (plate or tube) apart."""
    staple = sm.staple_of_geom()
    r = sm.spec.shape.D / 2
    n = data.ncon
    dist = np.array([data.contact[i].dist for i in range(n)])
    geoms = np.array([data.contact[i].geom for i in range(n)]).reshape(-1, 2)
    both = (staple[geoms[:, 0]] >= 0) & (staple[geoms[:, 1]] >= 0) if n else np.zeros(0, bool)
    out = {}
    for name, sel in (("staple", both), ("wall", ~both)):
        pen = np.maximum(-dist[sel], 0.0) if n else np.zeros(0)
        pen = pen[pen > 0]
        out[name] = {"contacts": int(pen.size),
                     "max_over_r": float(pen.max() / r) if pen.size else 0.0,
                     "median_over_r": float(np.median(pen) / r) if pen.size else 0.0}
    return out


def _heights(sm, data) -> tuple[float, int]:
    """(mean centre-of-mass height of the staples present (m), their number)."""
    z = data.qpos[sm.qpos_adr + 2]
    present = z > -sm.spec.w
    k = int(present.sum())
    return (float(z[present].mean()) if k else 0.0), k


def _remove_tube(sm: StapleModel) -> None:
    """Take the tube away: its walls touch nothing any more."""
    import mujoco

    model = sm.model
    tube = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"tube{k}") for k in range(TUBE_WALLS)]
    tube = [g for g in tube if g >= 0]
    model.geom_contype[tube] = 0
    model.geom_conaffinity[tube] = 0


def _prepare(sm: StapleModel, data, inp: CollapseInput) -> tuple[dict, int, int]:
    """The import, the relaxation and the settling in the tube: (import.json's record, relaxation
    steps, settling steps)."""
    rest = PlateDrive(0.0, sm.spec.f)
    record = {"import": {**overlaps(sm, data), "h": _heights(sm, data)[0]}}
    dof = (sm.qvel_adr[:, None] + np.arange(6)).ravel()
    relax = int(inp.relax_steps)
    for _ in range(relax):
        step(sm, data, rest)
        data.qvel[dof] = 0.0
    record["relaxed"] = {**overlaps(sm, data), "h": _heights(sm, data)[0]}
    settle = _settle_steps(sm, inp)
    step(sm, data, rest, settle)
    record["settled"] = {**overlaps(sm, data), "h": _heights(sm, data)[0]}
    record["settled"]["fastest_staple"] = float(np.max(np.linalg.norm(
        data.qvel[(sm.qvel_adr[:, None] + np.arange(3))], axis=1)))
    return record, relax, settle


def _settle_steps(sm: StapleModel, inp: CollapseInput) -> int:
    return max(0, int(math.ceil(inp.t_settle / sm.dt)) - int(inp.relax_steps))


def _poses(sm: StapleModel, data) -> tuple[np.ndarray, np.ndarray]:
    """The staples' positions (N, 3) m and quaternions (N, 4) after the last step (qpos, not the
    step's kinematics, which lag by one step)."""
    adr = sm.qpos_adr[:, None]
    return data.qpos[adr + np.arange(3)], data.qpos[adr + 3 + np.arange(4)]


def _write_contacts(run_dir: Path, rows: list) -> None:
    import pandas as pd

    frame = pd.DataFrame(rows, columns=list(coulomb.COLUMNS))
    frame["kind"] = [coulomb.KINDS[int(k)] for k in frame["kind"]]
    io.write_csv(run_dir / CONTACTS, frame)


#: A staple that the imported tube's walls overlap deeper than this (over the capsule radius) crosses
#: the wall: LIGGGHTS's mesh wall let one of its spheres through (an arm tip beyond the wall).  The
#: soft push-out cannot resolve it (it would trap the staple in the wall), so it does not touch the tube.
CROSSING_DEPTH = 0.5
#: The largest overlap (over the capsule radius) that the import may leave after the settling.
IMPORT_OVERLAP_LIMIT = 0.1
#: A pile whose mean height exceeds this many h0 has blown up: the run fails.
BLOWUP_HEIGHT = 3.0


def tube_crossers(sm, data) -> list[int]:
    """The staples that cross the tube's walls in the imported column (contacts with the tube deeper
    than :data:`CROSSING_DEPTH` r, after ``mj_forward``), sorted."""
    import mujoco

    mujoco.mj_forward(sm.model, data)
    staple = sm.staple_of_geom()
    names = [sm.model.geom(g).name for g in range(sm.model.ngeom)]
    r = sm.spec.shape.D / 2
    out = set()
    for i in range(data.ncon):
        c = data.contact[i]
        g1, g2 = c.geom
        for a, b in ((g1, g2), (g2, g1)):
            if staple[a] >= 0 and names[b].startswith("tube") and -c.dist > CROSSING_DEPTH * r:
                out.add(int(staple[a]))
    return sorted(out)


def check_import(run_dir, record: dict) -> None:
    """Fail the run (RuntimeError) when the settling left overlaps above :data:`IMPORT_OVERLAP_LIMIT` r:
    the imported column is not a packing of these staples."""
    for kind in ("staple", "wall"):
        worst = record["settled"][kind]["max_over_r"]
        if worst > IMPORT_OVERLAP_LIMIT:
            raise RuntimeError(f"{run_dir}: the import left {kind} overlaps of {worst:.3g} r after the settling "
                               f"(at most {IMPORT_OVERLAP_LIMIT:g} r): the column does not import")


def run_collapse(run_dir) -> dict:
    """Simulate the collapse that ``run_dir``'s input.json describes, from its newest checkpoint
    of this input if it holds one; write its outputs; engine.json's record."""
    import mujoco

    run_dir = Path(run_dir)
    inp = CollapseInput.read(run_dir)
    cpu0 = time.process_time()
    spec = spec_of_record(inp.spec)
    settings = EngineSettings(**inp.settings)
    poses = Poses(np.array(inp.positions), np.array(inp.quaternions))
    sm = build_model(spec, poses, settings, tube_height=inp.tube_height)
    model, data = sm.model, mujoco.MjData(sm.model)
    crossers = tube_crossers(sm, data)
    exempt_from_tube(sm, crossers)
    drive = PlateDrive.at_gamma(inp.gamma, spec.f, inp.ramp)
    drive_state = (drive.amplitude, drive.f, drive.ramp_time)
    digest = inp.digest()
    state_spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)  # qpos, qvel, time, forces applied, qacc_warmstart, ...

    ck = latest_checkpoint(run_dir, digest)
    if ck is not None and (tuple(ck.drive) != drive_state or ck.state_spec != state_spec
                           or ck.state.size != mujoco.mj_stateSize(model, state_spec)):
        ck = None
    if ck is None:  # afresh: no checkpoint of this input stands
        remove_checkpoints(run_dir)
        remove_frames(run_dir)
        mujoco.mj_forward(model, data)
        record, relax, settle = _prepare(sm, data, inp)
        record["tube_crossers"] = crossers
        check_import(run_dir, record)
        _remove_tube(sm)
        data.time = 0.0  # the vibration's start: phase 0
        h0, n0 = _heights(sm, data)
        rows = [(0, 0.0, h0, n0, math.nan)]
        contact_rows: list = []
        cpu_before, resumed_from, k = 0.0, [], 0
    else:
        for period in checkpoint_periods(run_dir):  # newer ones did not load; older ones are not needed
            if period != ck.period:
                checkpoint_path(run_dir, period).unlink(missing_ok=True)
        _remove_tube(sm)
        mujoco.mj_setState(model, data, ck.state, state_spec)
        record, relax, settle = ck.record, int(inp.relax_steps), _settle_steps(sm, inp)
        h0, n0, rows, contact_rows = ck.h0, ck.n0, list(ck.series), list(ck.contacts)
        cpu_before, resumed_from, k = ck.cpu_seconds, [*ck.resumed_from, ck.period], ck.period
        remove_frames(run_dir, after=k)
        print(f"DEM_MUJOCO_RESUME from period {k} ({checkpoint_path(run_dir, k).name})", flush=True)
    io.write_json(run_dir / IMPORT, record)

    spp, chunk = settings.steps_per_period, inp.chunk_periods
    per_checkpoint = math.ceil(inp.checkpoint_every * spec.f / chunk - 1e-9) if inp.checkpoint_every > 0 else 0
    template = None
    if inp.dump_periods:
        from ..liggghts.clump import clump_spheres

        template = clump_spheres(spec)
    cost = {"frames": 0.0, "contacts": 0.0, "checkpoints": 0.0}

    def frame(period: int) -> None:
        t0 = time.perf_counter()
        write_frame(frame_path(run_dir, period), template, *_poses(sm, data))
        cost["frames"] += time.perf_counter() - t0

    if template is not None and k == 0:
        frame(0)
    stopped = False
    while k < inp.periods and not stopped:
        for _ in range(chunk):
            k += 1
            total = 0.0
            for _ in range(spp):
                step(sm, data, drive)
                total += _heights(sm, data)[0]
            h, n = _heights(sm, data)
            rows.append((k, k / spec.f, h, n, total / spp))
            if template is not None and k % inp.dump_periods == 0:
                frame(k)
            if k >= inp.periods:
                break
        if not np.all(np.isfinite(data.qpos)):
            raise RuntimeError(f"{run_dir}: the MuJoCo state is no longer finite after {k} periods (blow-up)")
        if h > BLOWUP_HEIGHT * h0:
            raise RuntimeError(f"{run_dir}: the staples' mean height is {h / h0:.3g} h0 after {k} periods: the "
                               f"pile blew up (more than {BLOWUP_HEIGHT:g} h0)")
        h_rel = h * n / n0 / h0 if h0 > 0 else math.nan
        stopped = h * n / len(poses) < inp.stop_fraction * h0
        t0 = time.perf_counter()
        for kind, c in coulomb.coulomb_counts(sm, data).items():
            contact_rows.append((k, k / spec.f, coulomb.KINDS.index(kind), c.contacts, c.at_limit, c.above_limit,
                                 c.mean_ratio))
        cost["contacts"] += time.perf_counter() - t0
        print(f"DEM_MUJOCO_PERIOD {k}/{inp.periods} h/h0={h_rel:.6g} bodies={n}", flush=True)
        if per_checkpoint and k % chunk == 0 and (k // chunk) % per_checkpoint == 0 and k < inp.periods \
                and not stopped:
            t0 = time.perf_counter()
            state = np.empty(mujoco.mj_stateSize(model, state_spec))
            mujoco.mj_getState(model, data, state, state_spec)
            write_checkpoint(run_dir, Checkpoint(
                digest=digest, period=k, state=state, state_spec=state_spec, drive=drive_state, series=rows,
                contacts=contact_rows, h0=h0, n0=n0, record=record,
                cpu_seconds=cpu_before + time.process_time() - cpu0, resumed_from=resumed_from))
            _write_contacts(run_dir, contact_rows)
            write_collection(run_dir, spec.f, spec.plate_half_width)
            cost["checkpoints"] += time.perf_counter() - t0
    import pandas as pd

    io.write_csv(run_dir / SERIES, pd.DataFrame(rows, columns=["period", "t", "h_phase", "bodies", "h_mean"]))
    _write_contacts(run_dir, contact_rows)
    write_collection(run_dir, spec.f, spec.plate_half_width)
    engine = {"h0": h0, "bodies": len(poses), "periods": k, "sim_seconds": k / spec.f,
              "settle_seconds": (relax + settle) * sm.dt, "stopped_early": bool(stopped and k < inp.periods),
              "steps": (relax + settle) + k * spp, "dt": sm.dt,
              "cpu_seconds": cpu_before + time.process_time() - cpu0, "resumed_from": resumed_from,
              "overhead_seconds": cost, "mujoco": mujoco.__version__}
    io.write_json(run_dir / ENGINE, engine)
    return engine


def read_engine(run_dir) -> dict | None:
    """engine.json's record, or None when the run did not finish."""
    try:
        return json.loads((Path(run_dir) / ENGINE).read_text())
    except (OSError, ValueError):
        return None
