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

Outputs, each written atomically, ``engine.json`` last: ``import.json`` (the overlaps at import,
after the relaxation and after the settling), ``h_series.csv`` (once per period k: t = k / f s,
h at phase 0 and the bodies present then, and h averaged over the steps of period k), and
``engine.json`` (h0, the simulated seconds, whether the stop rule ended the run, CPU seconds).
SI units throughout.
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
from .model import TUBE_WALLS, EngineSettings, PlateDrive, Poses, build_model, step

INPUT = "input.json"
IMPORT = "import.json"
SERIES = "h_series.csv"
ENGINE = "engine.json"


@dataclass(frozen=True)
class CollapseInput:
    """What a MuJoCo collapse simulates (``input.json``).

    ``spec``: the column spec as :meth:`ColumnSpec.normalised` gives it; ``positions`` (N, 3) m and
    ``quaternions`` (N, 4) (w, x, y, z): the imported staples; ``settings``: EngineSettings as a
    dict; ``gamma``: peak plate acceleration / g; ``ramp`` s; ``periods``: vibration periods at
    most; ``chunk_periods``: periods between checks of the stop rule; ``stop_fraction``; ``t_settle``
    s in the tube (the relaxation included); ``relax_steps``; ``tube_height`` m.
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

    def write(self, run_dir: Path) -> None:
        io.write_json(Path(run_dir) / INPUT, asdict(self))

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
            return cls(**record)
        except TypeError as exc:
            raise InputError(f"{path}: not a MuJoCo collapse input ({exc})") from None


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


def run_collapse(run_dir) -> dict:
    """Simulate the collapse that ``run_dir``'s input.json describes; write its outputs; engine.json's record."""
    import mujoco

    run_dir = Path(run_dir)
    inp = CollapseInput.read(run_dir)
    cpu0 = time.process_time()
    spec = spec_of_record(inp.spec)
    settings = EngineSettings(**inp.settings)
    poses = Poses(np.array(inp.positions), np.array(inp.quaternions))
    sm = build_model(spec, poses, settings, tube_height=inp.tube_height)
    model, data = sm.model, mujoco.MjData(sm.model)
    mujoco.mj_forward(model, data)
    record = {"import": {**overlaps(sm, data), "h": _heights(sm, data)[0]}}

    rest = PlateDrive(0.0, spec.f)
    dof = (sm.qvel_adr[:, None] + np.arange(6)).ravel()
    relax = int(inp.relax_steps)
    for _ in range(relax):
        step(sm, data, rest)
        data.qvel[dof] = 0.0
    record["relaxed"] = {**overlaps(sm, data), "h": _heights(sm, data)[0]}
    settle = max(0, int(math.ceil(inp.t_settle / sm.dt)) - relax)
    step(sm, data, rest, settle)
    record["settled"] = {**overlaps(sm, data), "h": _heights(sm, data)[0]}
    record["settled"]["fastest_staple"] = float(np.max(np.linalg.norm(
        data.qvel[(sm.qvel_adr[:, None] + np.arange(3))], axis=1)))
    io.write_json(run_dir / IMPORT, record)

    tube = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"tube{k}") for k in range(TUBE_WALLS)]
    tube = [g for g in tube if g >= 0]
    model.geom_contype[tube] = 0  # the tube is taken away: its walls touch nothing any more
    model.geom_conaffinity[tube] = 0
    data.time = 0.0  # the vibration's start: phase 0
    drive = PlateDrive.at_gamma(inp.gamma, spec.f, inp.ramp)
    spp = settings.steps_per_period
    h0, n0 = _heights(sm, data)
    rows = [(0, 0.0, h0, n0, math.nan)]
    stopped = False
    k = 0
    while k < inp.periods and not stopped:
        for _ in range(inp.chunk_periods):
            k += 1
            total = 0.0
            for _ in range(spp):
                step(sm, data, drive)
                total += _heights(sm, data)[0]
            h, n = _heights(sm, data)
            rows.append((k, k / spec.f, h, n, total / spp))
            if k >= inp.periods:
                break
        stopped = h * n / len(poses) < inp.stop_fraction * h0
        if not np.all(np.isfinite(data.qpos)):
            raise RuntimeError(f"{run_dir}: the MuJoCo state is no longer finite after {k} periods (blow-up)")
    import pandas as pd

    io.write_csv(run_dir / SERIES, pd.DataFrame(rows, columns=["period", "t", "h_phase", "bodies", "h_mean"]))
    engine = {"h0": h0, "bodies": len(poses), "periods": k, "sim_seconds": k / spec.f,
              "settle_seconds": (relax + settle) * sm.dt, "stopped_early": bool(stopped and k < inp.periods),
              "steps": (relax + settle) + k * spp, "dt": sm.dt,
              "cpu_seconds": time.process_time() - cpu0, "mujoco": mujoco.__version__}
    io.write_json(run_dir / ENGINE, engine)
    return engine


def read_engine(run_dir) -> dict | None:
    """engine.json's record, or None when the run did not finish."""
    try:
        return json.loads((Path(run_dir) / ENGINE).read_text())
    except (OSError, ValueError):
        return None
