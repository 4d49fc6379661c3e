"""A stand-in LIGGGHTS binary for tests of the machinery around it (no CPU-heavy physics).

``install(folder)`` writes an executable ``folder/liggghts`` (the test's Python runs it)
that behaves like ``liggghts -in DECK -log log.liggghts`` as far as dem reads it back:

- ``-h``: a version line;
- ``prepare.in``: ``column.vtu`` (6 bodies of the run's ``clump.txt`` stacked in the tube),
  ``column.restart`` and a log with ``inserted 6 particle templates`` and ``DEM_END 0``;
- ``collapse.in``: ``h_phase.txt`` and ``h_mean.txt`` (h/h0 = 0.4 + 0.6 exp(-k/3) per period k,
  from ``timing.json``) and a log with ``DEM_STOP``.

Environment: ``FAKE_LIGGGHTS_LOG`` (a file: ``start``/``end`` lines per run, with the run
directory, ``$FAKE_DRIVER``, the pid and the time, and ``deleted`` if the run's files vanished
while it ran),
``FAKE_LIGGGHTS_SLEEP`` (s per run), ``FAKE_LIGGGHTS_FAIL`` (runs whose directory name contains
this fail with an ERROR line), ``FAKE_LIGGGHTS_HOLD`` (runs whose directory name contains this
write ``fake_holding`` and wait until killed).
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

N_BODIES = 6


def wait_for(predicate, timeout: float = 30.0, poll: float = 0.05) -> bool:
    """For the tests that watch a run: poll ``predicate()`` until it holds (True) or ``timeout`` s pass."""
    end = time.time() + timeout
    while time.time() < end:
        if predicate():
            return True
        time.sleep(poll)
    return False


def install(folder) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    exe = folder / "liggghts"  # so that /proc/PID/comm says liggghts
    exe.write_text(f"#!{sys.executable}\nimport sys\nsys.path.insert(0, {str(Path(__file__).parent)!r})\n"
                   "import fake_liggghts\nsys.exit(fake_liggghts.main(sys.argv[1:]))\n")
    exe.chmod(0o755)
    return exe


def _log(event: str, cwd: Path) -> None:
    path = os.environ.get("FAKE_LIGGGHTS_LOG")
    if path:
        with open(path, "a") as fh:  # one short append per line: atomic between processes
            fh.write(f"{event} {cwd} {os.environ.get('FAKE_DRIVER', '-')} {os.getpid()} {time.time():.6f}\n")


def _vtu(path: Path, points, radius, atom, body) -> None:
    n = len(points)
    def arr(kind, name, values, comps=""):
        return (f'<DataArray type="{kind}" Name="{name}" {comps}format="ascii">\n'
                + " ".join(str(v) for v in values) + "\n</DataArray>\n")
    flat = [c for p in points for c in p]
    text = ('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">\n'
            f'<UnstructuredGrid>\n<Piece NumberOfPoints="{n}" NumberOfCells="{n}">\n<PointData>\n'
            + arr("Int32", "id", atom) + arr("Int32", "id_multisphere", body) + arr("Float64", "radius", radius)
            + "</PointData>\n<Points>\n"
            + arr("Float64", "Points", flat, 'NumberOfComponents="3" ') + "</Points>\n<Cells>\n"
            + arr("Int32", "connectivity", range(n)) + arr("Int32", "offsets", range(1, n + 1))
            + arr("UInt8", "types", [1] * n) + "</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")
    path.write_text(text)


def _prepare(cwd: Path) -> str:
    spec = json.loads((cwd / "params.json").read_text())["spec"]
    D = spec["w"] * spec["d_over_w"]
    spheres = [list(map(float, line.split())) for line in (cwd / "clump.txt").read_text().splitlines()
               if line.strip() and not line.startswith("#")]
    points, radius, atom, body = [], [], [], []
    for b in range(N_BODIES):  # translated copies, atoms numbered in template order, as LIGGGHTS does
        for k, (x, y, z, r) in enumerate(spheres):
            points.append((x, y, z + D * (1 + 1.5 * b)))
            radius.append(r)
            atom.append(b * len(spheres) + k + 1)
            body.append(b + 1)
    _vtu(cwd / "column.vtu", points, radius, atom, body)
    (cwd / "column.restart").write_text("fake restart\n")
    return f"inserted {N_BODIES} particle templates\nDEM_END 0\n"


def _collapse(cwd: Path) -> str:
    import math

    tm = json.loads((cwd / "timing.json").read_text())
    bodies = json.loads((cwd.parent / "result.json").read_text())["bodies"]
    spp, t0, n = int(tm["steps_per_period"]), int(tm["t0_step"]), int(tm["collapse_steps"]) // int(tm["steps_per_period"])
    h = [0.005 * (0.4 + 0.6 * math.exp(-k / 3.0)) for k in range(n + 1)]
    (cwd / "h_phase.txt").write_text("# TimeStep c_hz v_nbody\n"
                                     + "".join(f"{t0 + k * spp} {h[k]:.9g} {bodies}\n" for k in range(n + 1)))
    (cwd / "h_mean.txt").write_text("# TimeStep c_hz\n"
                                    + "".join(f"{t0 + k * spp} {h[k]:.9g}\n" for k in range(1, n + 1)))
    return f"DEM_STOP {t0 + n * spp}\n"


def main(argv) -> int:
    if "-h" in argv:
        print("LIGGGHTS (Version FAKE 0.0, for tests)")
        return 0
    deck = argv[argv.index("-in") + 1]
    log = argv[argv.index("-log") + 1] if "-log" in argv else "log.liggghts"
    cwd = Path.cwd()
    _log("start", cwd)
    (cwd / "fake_running").write_text(str(os.getpid()))
    hold = os.environ.get("FAKE_LIGGGHTS_HOLD")
    if hold and hold in cwd.name:
        (cwd / "fake_holding").write_text(str(os.getpid()))
        while True:
            time.sleep(1)
    time.sleep(float(os.environ.get("FAKE_LIGGGHTS_SLEEP", "0")))
    fail = os.environ.get("FAKE_LIGGGHTS_FAIL")
    if fail and fail in cwd.name:
        (cwd / log).write_text("ERROR: fake failure for tests (fake_liggghts.py)\n")
        print("ERROR: fake failure for tests (fake_liggghts.py)")
        _log("end", cwd)
        return 1
    text = _prepare(cwd) if "prepare" in deck else _collapse(cwd)
    (cwd / log).write_text("LIGGGHTS (Version FAKE 0.0)\n" + text)
    if not (cwd / "fake_running").exists() or ("collapse" in deck and not (cwd / "frames").is_dir()):
        _log("deleted", cwd)
    (cwd / "fake_running").unlink(missing_ok=True)
    _log("end", cwd)
    return 0
