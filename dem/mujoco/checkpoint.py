"""Checkpoints of a MuJoCo collapse's vibration: ``checkpoint.<period>.npz``, and resuming from them.

A checkpoint holds everything the driver needs to go on from the end of period ``k`` exactly as
an uninterrupted run would: MuJoCo's integration state (``mj_getState`` with
``mjSTATE_INTEGRATION``: time, positions, velocities, applied forces and the solver's warm start
``qacc_warmstart``), the plate's drive (amplitude m, f Hz, ramp s), the rows of ``h_series.csv``
and of ``contacts.csv`` so far, k, h0 (m), n0, import.json's record, the CPU seconds spent on
the trajectory so far, the periods earlier attempts resumed from, and the digest of the input it
belongs to (:func:`input_digest`), so that a checkpoint of another input is never resumed.  Each
is written under a temporary name and renamed into place; the newest two are kept.
"""
from __future__ import annotations

import hashlib
import json
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import io

CHECKPOINT_GLOB = "checkpoint.*.npz"
_NAME = re.compile(r"^checkpoint\.(\d+)\.npz$")
#: how many checkpoints a run keeps (the newest; an older one stands in when the newest is damaged)
KEEP = 2
#: the keys of the input that do not change what the run simulates
UNSIMULATED = ("checkpoint_every",)


def input_digest(record: dict) -> str:
    """sha256 of what an input simulates: its record (``asdict`` of a CollapseInput) less
    :data:`UNSIMULATED`, as canonical JSON."""
    kept = {k: v for k, v in record.items() if k not in UNSIMULATED}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


@dataclass
class Checkpoint:
    """The driver's state at the end of period ``period`` (see the module's docstring).

    ``state``: MuJoCo's integration state (``state_spec``: the mjtState bits it was taken with);
    ``drive``: (amplitude m, f Hz, ramp s); ``series``: h_series.csv's rows (period, t s, h_phase m,
    bodies, h_mean m); ``contacts``: contacts.csv's rows (:data:`dem.mujoco.coulomb.COLUMNS`, the
    kind as its index in :data:`~dem.mujoco.coulomb.KINDS`); ``record``: import.json's;
    ``cpu_seconds``: spent on the trajectory up to here; ``resumed_from``: periods earlier
    attempts resumed from."""

    digest: str
    period: int
    state: np.ndarray
    state_spec: int
    drive: tuple
    series: list
    contacts: list
    h0: float
    n0: int
    record: dict
    cpu_seconds: float
    resumed_from: list = field(default_factory=list)


def checkpoint_path(run_dir, period: int) -> Path:
    return Path(run_dir) / f"checkpoint.{period}.npz"


def checkpoint_periods(run_dir) -> list[int]:
    """The periods of the checkpoints in ``run_dir``, oldest first."""
    return sorted(int(m.group(1)) for p in Path(run_dir).glob(CHECKPOINT_GLOB) if (m := _NAME.match(p.name)))


def write_checkpoint(run_dir, ck: Checkpoint) -> Path:
    """Write ``ck`` atomically as ``checkpoint.<period>.npz`` and delete all but the newest :data:`KEEP`."""
    path = checkpoint_path(run_dir, ck.period)
    meta = {"digest": ck.digest, "period": ck.period, "state_spec": ck.state_spec, "drive": list(ck.drive),
            "h0": ck.h0, "n0": ck.n0, "record": ck.record, "cpu_seconds": ck.cpu_seconds,
            "resumed_from": list(ck.resumed_from)}
    arrays = {"state": np.asarray(ck.state, float), "series": np.asarray(ck.series, float).reshape(-1, 5),
              "contacts": np.asarray(ck.contacts, float).reshape(-1, 7),
              "meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)}
    io.write_with(path, lambda tmp: np.savez(tmp, **arrays))
    for old in checkpoint_periods(run_dir)[:-KEEP]:
        checkpoint_path(run_dir, old).unlink(missing_ok=True)
    return path


def read_checkpoint(path) -> Checkpoint:
    """A checkpoint file's content; ValueError, OSError, KeyError or BadZipFile when it is damaged."""
    with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:  # a damaged file is closed too
        meta = json.loads(bytes(z["meta"]).decode())
        state, series, contacts = z["state"], z["series"], z["contacts"]
    series_rows = [(int(p), float(t), float(h), int(n), float(m)) for p, t, h, n, m in series]
    contact_rows = [(int(r[0]), float(r[1]), int(r[2]), int(r[3]), int(r[4]), int(r[5]), float(r[6]))
                    for r in contacts]
    if not series_rows or series_rows[-1][0] != meta["period"]:
        raise ValueError(f"{path}: its h series does not end at its period {meta['period']}")
    return Checkpoint(digest=meta["digest"], period=int(meta["period"]), state=state,
                      state_spec=int(meta["state_spec"]), drive=tuple(meta["drive"]), series=series_rows,
                      contacts=contact_rows, h0=float(meta["h0"]), n0=int(meta["n0"]), record=meta["record"],
                      cpu_seconds=float(meta["cpu_seconds"]), resumed_from=list(meta["resumed_from"]))


def latest_checkpoint(run_dir, digest: str) -> Checkpoint | None:
    """The newest checkpoint in ``run_dir`` that loads and belongs to the input of ``digest``
    (a damaged one is skipped for the one before it), or None."""
    for period in reversed(checkpoint_periods(run_dir)):
        try:
            ck = read_checkpoint(checkpoint_path(run_dir, period))
        except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile):
            continue
        if ck.digest == digest and ck.period == period:
            return ck
    return None


def remove_checkpoints(run_dir) -> None:
    """Delete every checkpoint of a run (and a temporary one an interruption left)."""
    run_dir = Path(run_dir)
    for p in [*run_dir.glob(CHECKPOINT_GLOB), *run_dir.glob(".checkpoint.*.npz.*.tmp.npz")]:
        p.unlink(missing_ok=True)


def checkpoint_note(run_dir) -> str:
    """"checkpoint at 12.3 of 40.3 s" for a MuJoCo collapse that holds a checkpoint (the simulated
    seconds of vibration it resumes from, of its record), else ""."""
    periods = checkpoint_periods(run_dir)
    if not periods:
        return ""
    try:
        inp = io.read_json(Path(run_dir) / "input.json")
        f = float(inp["spec"]["f"])
        return f"checkpoint at {periods[-1] / f:.1f} of {int(inp['periods']) / f:.1f} s"
    except (OSError, ValueError, KeyError, TypeError):
        return f"checkpoint at period {periods[-1]}"
