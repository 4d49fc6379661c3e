"""Campaigns: sweeps of l/w x Gamma x replicas over the DEM run store.

A campaign spec is a TOML file::

    name = "quick"
    preset = "quick"            # column preset (dem.liggghts.protocol.PRESETS)
    shapes = [0.15, 0.4, 1.0]   # l/w values, or {start = 0.1, stop = 0.7, step = 0.2}
    gammas = [2.0, 3.0]
    f = 30.0
    replicas = 3                # replica r is prepared with seed = seed + r
    seed = 1
    t_collapse = 1.0            # optional: seconds after the ramp (preset default otherwise)
    [overrides]                 # optional: any column parameter, e.g. youngs = 1e8, friction = 0.3
    friction = 0.5

Each (l/w, replica) has one preparation, shared by its collapses at every
Gamma.  The runs live in the ordinary run store (``prep-*/collapse-*``), so a
campaign resumes wherever it stopped: finished runs are skipped, and a run
without its ``result.json`` (killed half-way) is redone.

Execution uses a ``dask.distributed`` client passed in by the caller (the
command line makes a LocalCluster with one single-threaded worker process per
core, or connects to ``--scheduler``).  Preparations go first; each collapse
depends on its preparation's future.
"""
from __future__ import annotations

import json
import math
import os
import socket
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from . import io
from .errors import DemError, InputError
from .liggghts.protocol import GAMMA_RANGE, column_spec

SPEC_KEYS = {"name", "preset", "shapes", "gammas", "f", "replicas", "seed", "t_collapse", "overrides"}


@dataclass
class CampaignSpec:
    name: str
    shapes: list[float]
    gammas: list[float]
    preset: str = "quick"
    f: float = 30.0
    replicas: int = 1
    seed: int = 1
    t_collapse: float | None = None
    overrides: dict = field(default_factory=dict)

    @classmethod
    def from_toml(cls, path) -> "CampaignSpec":
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise InputError(f"campaign spec {path}: no such file") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"campaign spec {path}: not valid TOML ({exc})") from None
        unknown = set(data) - SPEC_KEYS
        if unknown:
            raise InputError(f"campaign spec {path}: unknown keys {sorted(unknown)}; allowed {sorted(SPEC_KEYS)}")
        for key in ("name", "shapes", "gammas"):
            if key not in data:
                raise InputError(f"campaign spec {path}: {key} is required")
        shapes = data["shapes"]
        if isinstance(shapes, dict):
            try:
                start, stop, step = float(shapes["start"]), float(shapes["stop"]), float(shapes["step"])
            except (KeyError, TypeError, ValueError):
                raise InputError("shapes must be a list or {start, stop, step}") from None
            if not step > 0:
                raise InputError(f"shapes.step must be > 0, got {step:g}")
            shapes = [round(start + k * step, 10) for k in range(int(math.floor((stop - start) / step + 1e-9)) + 1)]
        spec = cls(name=str(data["name"]), shapes=[float(s) for s in shapes],
                   gammas=[float(g) for g in data["gammas"]], preset=data.get("preset", "quick"),
                   f=float(data.get("f", 30.0)), replicas=int(data.get("replicas", 1)), seed=int(data.get("seed", 1)),
                   t_collapse=None if data.get("t_collapse") is None else float(data["t_collapse"]),
                   overrides=dict(data.get("overrides", {})))
        spec.validate()
        return spec

    def validate(self) -> None:
        if not self.shapes or not self.gammas:
            raise InputError("shapes and gammas must not be empty")
        if self.replicas < 1:
            raise InputError(f"replicas must be >= 1, got {self.replicas}")
        lo, hi = GAMMA_RANGE
        for g in self.gammas:
            if not (math.isfinite(g) and lo < g <= hi):
                raise InputError(f"gamma must be in ({lo:g}, {hi:g}], got {g:g}")
        if self.t_collapse is not None and not (math.isfinite(self.t_collapse) and self.t_collapse > 0):
            raise InputError(f"t_collapse must be > 0 s, got {self.t_collapse!r}")
        for lw in self.shapes:  # validates lw, f, preset and every override
            self.column(lw, 0)

    def column(self, lw: float, replica: int):
        from .column_cli import parse_overrides

        over = parse_overrides([f"{k}={v}" for k, v in self.overrides.items()])
        return column_spec(lw, self.seed + replica, self.preset, f=self.f, **over)


# ------------------------------------------------------------------- tasks
def _mark_running(run_dir: Path) -> None:
    io.write_json(run_dir / "running.json", {"host": socket.gethostname(), "pid": os.getpid(), "since": time.time()})


def _finish(run_dir: Path, error: str | None) -> None:
    if error is None:
        (run_dir / "failed.json").unlink(missing_ok=True)
    else:
        io.write_json(run_dir / "failed.json", {"error": error, "at": time.time()})
    (run_dir / "running.json").unlink(missing_ok=True)


def prepare_task(spec_json: str, root: str) -> dict:
    """Prepare one column (runs on a worker).  Never raises: failures are records."""
    from .liggghts import column
    from .liggghts.protocol import column_spec as make

    d = json.loads(spec_json)
    spec = make(d["lw"], d["seed"], d["preset"], **d["params"])
    run_dir = column.init_run(Path(root), f"prep-lw{spec.lw:.3f}-s{spec.seed}",
                              {"kind": "prepare", "spec": spec.normalised()})
    _mark_running(run_dir)
    try:
        res = column.prepare(spec, root)
    except DemError as exc:
        _finish(run_dir, str(exc))
        return {"status": "failed", "run_dir": str(run_dir), "error": str(exc), "spec": spec_json}
    _finish(run_dir, None)
    return {"status": "done", "run_dir": res["run_dir"], "spec": spec_json}


def collapse_task(prep: dict, gamma: float, t_collapse: float | None) -> dict:
    """Collapse a prepared column at gamma (runs on a worker)."""
    from .liggghts import column
    from .liggghts.protocol import column_spec as make

    if prep["status"] != "done":
        return {"status": "failed", "gamma": gamma, "error": f"preparation failed: {prep['error']}",
                "run_dir": None, "prep_dir": prep["run_dir"]}
    d = json.loads(prep["spec"])
    spec = make(d["lw"], d["seed"], d["preset"], **d["params"])
    t_c = spec.t_collapse if t_collapse is None else t_collapse
    params = {"kind": "collapse", "prep": Path(prep["run_dir"]).name, "gamma": gamma, "t_collapse": t_c,
              "dump_periods": 10, "tube_removal": "instant"}
    run_dir = column.init_run(Path(prep["run_dir"]), f"collapse-g{gamma:.3f}", params)
    _mark_running(run_dir)
    try:
        column.collapse(prep["run_dir"], spec, gamma, t_c)
    except DemError as exc:
        _finish(run_dir, str(exc))
        return {"status": "failed", "gamma": gamma, "error": str(exc), "run_dir": str(run_dir)}
    _finish(run_dir, None)
    return {"status": "done", "gamma": gamma, "run_dir": str(run_dir)}


def _spec_json(cs) -> str:
    params = {k: v for k, v in cs.normalised().items() if k not in ("lw", "seed", "preset")}
    return json.dumps({"lw": cs.lw, "seed": cs.seed, "preset": cs.preset, "params": params}, sort_keys=True)


# ------------------------------------------------------------------- driver
def run_campaign(spec: CampaignSpec, root, client, progress: bool = True) -> list[dict]:
    """Submit every preparation, then every collapse depending on it; wait for all.

    ``client``: a ``dask.distributed.Client``.  Returns the task records.
    """
    from distributed import as_completed
    from tqdm import tqdm

    from .liggghts.column import param_hash

    root = io.ensure_writable_dir(root, option="campaign directory")
    futures = []
    stamp = f"{time.time_ns():x}"  # keys unique per submission: the scheduler must not reuse old results
    for lw in spec.shapes:
        for r in range(spec.replicas):
            cs = spec.column(lw, r)
            token = param_hash({"root": str(Path(root).resolve()), "spec": cs.normalised()})[:10]
            prep = client.submit(prepare_task, _spec_json(cs), str(root), key=f"prep-lw{lw:g}-r{r}-{token}-{stamp}")
            futures.append(prep)
            for g in spec.gammas:
                futures.append(client.submit(collapse_task, prep, g, spec.t_collapse,
                                             key=f"collapse-lw{lw:g}-r{r}-g{g:g}-{token}-{stamp}"))
    records = []
    bar = tqdm(total=len(futures), desc=f"campaign {spec.name}", unit="run", disable=not progress,
               dynamic_ncols=True)
    failed = 0
    try:
        for fut in as_completed(futures):
            rec = fut.result()
            records.append(rec)
            failed += rec["status"] == "failed"
            bar.set_postfix(failed=failed)
            bar.update()
    except BaseException:
        client.cancel(futures)
        raise
    finally:
        bar.close()
    return records


def campaign_status(spec: CampaignSpec, root) -> list[dict]:
    """One row per expected run: done, failed (with the reason), running or pending."""
    from .liggghts.column import param_hash

    root = Path(root)
    rows = []
    for lw in spec.shapes:
        for r in range(spec.replicas):
            cs = spec.column(lw, r)
            prep_dir = root / f"prep-lw{cs.lw:.3f}-s{cs.seed}-{param_hash({'kind': 'prepare', 'spec': cs.normalised()})}"
            prep_state = _state(prep_dir)
            rows.append({"kind": "prepare", "lw": lw, "replica": r, "gamma": None, **prep_state})
            t_c = cs.t_collapse if spec.t_collapse is None else spec.t_collapse
            for g in spec.gammas:
                params = {"kind": "collapse", "prep": prep_dir.name, "gamma": g, "t_collapse": t_c,
                          "dump_periods": 10, "tube_removal": "instant"}
                d = prep_dir / f"collapse-g{g:.3f}-{param_hash(params)}"
                state = _state(d)
                if prep_state["state"] == "failed" and state["state"] == "pending":
                    state = {"state": "failed", "reason": "its preparation failed", "run_dir": str(d)}
                rows.append({"kind": "collapse", "lw": lw, "replica": r, "gamma": g, **state})
    return rows


def _state(run_dir: Path) -> dict:
    if (run_dir / "result.json").exists():
        return {"state": "done", "reason": "", "run_dir": str(run_dir)}
    if (run_dir / "failed.json").exists():
        try:
            reason = io.read_json(run_dir / "failed.json")["error"]
        except (OSError, ValueError, KeyError):
            reason = "failed (unreadable failed.json)"
        return {"state": "failed", "reason": reason, "run_dir": str(run_dir)}
    if (run_dir / "running.json").exists():
        try:
            info = io.read_json(run_dir / "running.json")
            alive = info["host"] == socket.gethostname() and _pid_alive(int(info["pid"]))
        except (OSError, ValueError, KeyError):
            alive = False
        if alive or info.get("host") != socket.gethostname():
            return {"state": "running", "reason": "", "run_dir": str(run_dir)}
        return {"state": "pending", "reason": "interrupted (worker gone); will be redone", "run_dir": str(run_dir)}
    return {"state": "pending", "reason": "", "run_dir": str(run_dir)}


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def format_status(rows: list[dict]) -> str:
    counts = {s: sum(r["state"] == s for r in rows) for s in ("done", "failed", "running", "pending")}
    lines = [f"{'kind':9s} {'l/w':>6s} {'rep':>3s} {'gamma':>6s}  {'state':8s} reason"]
    for r in rows:
        g = "" if r["gamma"] is None else f"{r['gamma']:g}"
        lines.append(f"{r['kind']:9s} {r['lw']:6.3f} {r['replica']:3d} {g:>6s}  {r['state']:8s} {r['reason']}")
    lines.append(", ".join(f"{v} {k}" for k, v in counts.items()) + f" of {len(rows)} runs")
    return "\n".join(lines)
