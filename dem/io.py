"""Atomic output: everything is written to a temporary name, then renamed.

A reader therefore sees either the old file or the complete new one, never a
half-written file, even if the writer is killed.
"""
from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
from pathlib import Path

from .errors import OutputError

_UMASK = os.umask(0)
os.umask(_UMASK)


def ensure_writable_dir(path, option: str = "--out") -> Path:
    """Create ``path`` if needed and check that files can be written in it."""
    path = Path(path)
    try:
        if path.exists() and not path.is_dir():
            raise OutputError(f"{option}: {path} exists and is not a directory")
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(f"{option}: cannot write to {path}: {exc.strerror or exc}") from None
    return path


def _atomic(path: Path, write) -> None:
    path = Path(path)
    # the temporary name keeps the suffix last, for writers that go by it
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        _fsync(tmp)  # the data is on disk before the new name points at it
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync(path.parent)  # and so is the rename


def _fsync(path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_text(path, text: str) -> None:
    def w(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)

    _atomic(Path(path), w)


def write_json(path, obj) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=False, default=_json_default) + "\n")


def _json_default(o):
    import numpy as np

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_csv(path, frame) -> None:
    """Write a pandas DataFrame (floats round-trip exactly: 17 significant digits; no index)."""
    _atomic(Path(path), lambda tmp: frame.to_csv(tmp, index=False, float_format="%.17g"))


def write_with(path, writer) -> None:
    """Atomically write ``path`` with ``writer(tmp_path)`` (the tmp keeps the suffix)."""
    _atomic(Path(path), writer)


def read_json(path):
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def provenance() -> dict:
    """Versions of the software that produced a result."""
    import numba
    import numpy
    import scipy

    from . import __version__

    return {
        "dem": __version__,
        "python": sys.version.split()[0],
        "numpy": numpy.__version__,
        "numba": numba.__version__,
        "scipy": scipy.__version__,
        "platform": platform.platform(),
    }
