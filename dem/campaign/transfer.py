"""Moving a campaign's store to another machine: pack what a resume needs, unpack it into a store.

A packed store holds, for every run directory of the given campaigns that exists, its records and
outputs without the frame series (``frames/``, ``prep_frames/``, unless asked for) and without what
belongs to the machine that ran it (``run.lock``, ``running.json``).  A finished run keeps no
checkpoints (its outputs are final); an unfinished one keeps its two newest, as its decks do (a resume
that fails on the newest takes the one before), from which the next ``campaign run`` resumes.  Unpacking never overwrites a run directory that exists: runs
already in the store are left as they are and reported.
"""
from __future__ import annotations

import os
import tarfile
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from ..store import LOCK, RESULT, RUNNING, RunDir
from .driver import campaign_status

#: What stays on the machine that ran a run.
MACHINE_FILES = (LOCK, RUNNING)
FRAME_DIRS = ("frames", "prep_frames")


@dataclass(frozen=True)
class PackSummary:
    """What :func:`pack_store` wrote: run directories packed (finished, unfinished), bytes."""

    archive: Path
    finished: int
    unfinished: int
    bytes: int


@dataclass(frozen=True)
class UnpackSummary:
    """What :func:`unpack_store` did: the run directories added, and those left as they were."""

    added: list[str] = field(default_factory=list)
    kept: list[str] = field(default_factory=list)


def _checkpoint_step(path: Path) -> int:
    try:
        return int(path.name.split(".")[1])
    except (IndexError, ValueError):
        return -1


def run_files(run_dir: Path, frames: bool = False) -> list[Path]:
    """The files of one run directory that a packed store holds (its sub-runs excluded)."""
    finished = (run_dir / RESULT).is_file()
    # LIGGGHTS's restarts (checkpoint.<step>.restart) or MuJoCo's states (checkpoint.<period>.npz)
    checkpoints = sorted([*run_dir.glob("checkpoint.*.restart"), *run_dir.glob("checkpoint.*.npz")],
                         key=_checkpoint_step)
    kept = set() if finished else set(checkpoints[-2:])
    out = []
    for p in sorted(run_dir.iterdir()):
        if p.is_dir():
            if p.name in FRAME_DIRS and frames:
                out.extend(q for q in sorted(p.rglob("*")) if q.is_file())
            continue  # sub-runs are packed as runs of their own
        if p.name in MACHINE_FILES or (p in checkpoints and p not in kept):
            continue
        out.append(p)
    return out


def pack_store(specs, root, out, frames: bool = False) -> PackSummary:
    """Pack the run directories of ``specs`` (CampaignSpecs) in the store ``root`` into the
    gzipped tar ``out``, written under a temporary name and renamed into place."""
    root, out = Path(root), Path(out)
    if not root.is_dir():
        raise InputError(f"--root must be an existing run store, got {root}")
    if out.is_dir():
        raise InputError(f"--out must be a file name for the archive, got the directory {out}")
    runs = {}
    for spec in specs:
        for row in campaign_status(spec, root):
            d = Path(row["run_dir"])
            if d.is_dir():
                runs[d.resolve()] = RunDir(d).is_done
    if not runs:
        raise InputError(f"--root {root} holds no run directory of these campaigns")
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    os.close(fd)
    base = root.resolve()
    try:
        with tarfile.open(tmp, "w:gz") as tar:
            for d in sorted(runs):
                for f in run_files(d, frames):
                    tar.add(f, arcname=str(f.relative_to(base)), recursive=False)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    done = sum(runs.values())
    return PackSummary(out, done, len(runs) - done, out.stat().st_size)


def unpack_store(archive, root) -> UnpackSummary:
    """Unpack a packed store into ``root``.  Each run directory is extracted whole into a temporary
    directory and renamed into place; one that exists in ``root`` is kept, not overwritten."""
    archive, root = Path(archive), Path(root)
    if not archive.is_file():
        raise InputError(f"archive must be a packed store (dem campaign pack), got {archive}")
    try:
        tar = tarfile.open(archive, "r:*")
    except (tarfile.TarError, OSError):
        raise InputError(f"archive {archive} is not a packed store: not a readable tar archive") from None
    root.mkdir(parents=True, exist_ok=True)
    summary = UnpackSummary()
    with tar, tempfile.TemporaryDirectory(prefix=".unpack-", dir=root) as scratch:
        members = tar.getmembers()
        for m in members:
            parts = Path(m.name).parts
            if (m.name.startswith("/") or ".." in parts or not parts or not parts[0].startswith("prep-")
                    or not (m.isfile() or m.isdir())):
                raise InputError(f"archive {archive} is not a packed store: unexpected member {m.name!r}")
        tar.extractall(scratch, members=members, filter="data")
        # a preparation that is not in the store lands whole, its collapses with it (one rename); into
        # one that is, each collapse that is not lands on its own
        for prep in sorted({Path(m.name).parts[0] for m in members}):
            src, dst = Path(scratch, prep), root / prep
            if not dst.exists():
                os.rename(src, dst)
                summary.added.append(prep)
                summary.added.extend(f"{prep}/{c.name}" for c in sorted(dst.glob("collapse-*")) if c.is_dir())
                continue
            summary.kept.append(prep)
            for c in sorted(p for p in src.glob("collapse-*") if p.is_dir()):
                name = f"{prep}/{c.name}"
                if (dst / c.name).exists():
                    summary.kept.append(name)
                else:
                    os.rename(c, dst / c.name)
                    summary.added.append(name)
    return summary
