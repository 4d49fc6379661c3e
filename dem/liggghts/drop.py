"""A drop test in LIGGGHTS: one staple (the column's clump) or one sphere released at rest onto the plate.

The deck (``drop.lmp.j2``) takes the column decks' shared set-up (materials, contact model, time
step, gravity), their plate (a ``mesh/surface`` of type 2 under ``wall/gran`` with the same model)
and, for a staple, their ``particletemplate/multisphere`` line and ``fix multisphere``; no tube, no
vibration.  The body starts at rest with its lowest point ``v^2 / (2 g)`` above the plate, so that
it hits the plate at ``v``, in the orientation given (a unit quaternion (w, x, y, z) turning the
body frame of :mod:`dem.geometry`, the u in the xy-plane, into the world; the spheres of the clump
file are turned, and LIGGGHTS inserts the body with the template's orientation).  Its centre of
mass, vertical velocity, gap to the plate and kinetic energies are recorded every step.

The restitution of a drop is measured as :func:`dem.mujoco.truths.restitution` measures MuJoCo's:
``e = -v_after / v_before``, the centre of mass's vertical velocity at the first record in which the
body no longer touches the plate after its first contact, over that at the last record before the
contact (a body touches the plate while its lowest point is below it).  ``ke_ratio`` is the kinetic
energy (translational + rotational) at that record over the one before the contact.  SI units.
"""
from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import io
from ..errors import InputError
from .clump import clump_spheres, write_clump_file
from .deck import render
from .layout import plate_box
from .mesh import plate_triangles, write_stl
from .runner import LiggghtsOutputError, execute
from .specs import G, ColumnSpec
from .stage import deck_context, prime_seed

DROP_DECK = "drop.in"
RECORD = "drop_record.txt"
START = "drop_start.txt"
#: Simulated time (s) after the impact within which the first contact must have ended.
AFTER_IMPACT = 0.1


@dataclass(frozen=True)
class Bounce:
    """The first contact of a drop: the records just before it (``before``) and just after it
    (``after``; None: the body never left the plate), as row indices of the drop's record."""

    before: int
    after: int | None


def first_bounce(touching: np.ndarray) -> Bounce:
    """The first contact phase in a record of contact flags, one per step (True: touching)."""
    touching = np.asarray(touching, bool)
    hits = np.flatnonzero(touching)
    if len(hits) == 0:
        raise LiggghtsOutputError("the body never touched the plate")
    k = int(hits[0])
    if k == 0:
        raise LiggghtsOutputError("the body touched the plate at its first record (released too low)")
    free = np.flatnonzero(~touching[k:])
    return Bounce(k - 1, k + int(free[0]) if len(free) else None)


@dataclass(frozen=True)
class DropResult:
    """One drop: its impact speed as asked (``impact_speed``, m/s) and as met (``v_before``, m/s,
    negative: downwards), the vertical velocity after the first contact (``v_after``), e =
    -v_after / v_before, the kinetic energy ratio over the contact, the contact's length in steps,
    and the lowest point's gap to the plate at release (m).  ``left_plate`` False: the body never
    left the plate within :data:`AFTER_IMPACT` s of the impact (e = ke_ratio = 0, v_after nan, as
    :func:`dem.mujoco.truths.staple_drop` records it)."""

    quat: tuple
    impact_speed: float
    v_before: float
    v_after: float
    e: float
    ke_ratio: float
    contact_steps: int
    gap: float
    left_plate: bool


def orientations(n_random: int, seed: int) -> dict[str, tuple]:
    """The drops' orientations: ``flat`` (the u's plane parallel to the plate) and ``n_random``
    uniformly random ones (seeded), as unit quaternions (w, x, y, z), by name."""
    from scipy.spatial.transform import Rotation

    if not (isinstance(n_random, int) and 0 <= n_random <= 1000):
        raise InputError(f"n_random must be an integer in [0, 1000], got {n_random!r}")
    out = {"flat": (1.0, 0.0, 0.0, 0.0)}
    if n_random:
        xyzw = Rotation.random(n_random, random_state=np.random.default_rng(seed)).as_quat()
        for i, (x, y, z, w) in enumerate(np.atleast_2d(xyzw)):
            out[f"random{i}"] = (float(w), float(x), float(y), float(z))
    return out


def rotation_matrix(quat) -> np.ndarray:
    """The rotation of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(c) for c in quat)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(n) and abs(n - 1.0) < 1e-6):
        raise InputError(f"orientation must be a unit quaternion (w, x, y, z), got {quat!r}")
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def check_impact_speed(v) -> float:
    """A drop's impact speed (m/s) as a float in [0.01, 10], or a one-line InputError."""
    if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0.01 <= v <= 10.0):
        raise InputError(f"impact_speed must be in [0.01, 10] m/s, got {v!r}")
    return float(v)


def drop(spec: ColumnSpec, quat=(1.0, 0.0, 0.0, 0.0), impact_speed: float = 0.3, sphere: bool = False,
         workdir=None, binary: str | None = None, timeout: float | None = None,
         template_dir: str | None = None) -> DropResult:
    """Drop one staple of ``spec`` (or, with ``sphere``, one of its clump's spheres) onto the plate
    in LIGGGHTS at ``impact_speed`` (m/s) in orientation ``quat``; the deck and its outputs go to
    ``workdir`` (default: a temporary folder, removed afterwards).  ``binary``, ``timeout`` and
    ``template_dir`` as for the column's stages."""
    v = check_impact_speed(impact_speed)
    turn = rotation_matrix(quat)
    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="dem-drop-") as scratch:
            return drop(spec, quat, v, sphere, scratch, binary, timeout, template_dir)
    run = Path(workdir)
    run.mkdir(parents=True, exist_ok=True)
    spheres = clump_spheres(spec)
    r = float(spheres[0, 3])
    if not np.allclose(spheres[:, 3], r):
        raise InputError("a drop takes clumps of equal spheres")
    body = np.column_stack([spheres[:, :3] @ turn.T, spheres[:, 3]])
    extent = 2 * float(np.linalg.norm(body[:, :3], axis=1).max()) + 2 * r  # the body's widest span
    gap = v * v / (2 * G)
    half = 1.5 * extent  # the plate: wide enough for the body to land and rock on
    xy = plate_box(half)
    probe_z = gap + 2 * extent
    ctx = deck_context(spec, run.name)
    ctx["seeds"] = ctx["seeds"] + [prime_seed(1000 * spec.seed + 2), prime_seed(1000 * spec.seed + 3)]
    fall_steps = int(math.floor(v / G / spec.dt))
    chunk_steps = 20
    ctx.update({
        "restart": None, "sphere": sphere, "radius": r, "clump": {"n": len(body)},
        "box": {"xlo": xy["lo"], "xhi": xy["hi"], "ylo": xy["lo"], "yhi": xy["hi"], "zlo": -extent,
                "zhi": probe_z + 2 * extent},
        "gap": gap, "impact_speed": v, "probe": [0.0, 0.0, probe_z], "tol": 1e-7,
        "record": RECORD, "start_dump": START, "thermo_every": 1000,
        "fall_steps": fall_steps, "chunk_steps": chunk_steps,
        "max_chunks": int(math.ceil(AFTER_IMPACT / spec.dt / chunk_steps)),
    })
    if not sphere:
        write_clump_file(run / ctx["clump_file"], body)
    write_stl(run / ctx["plate_stl"], plate_triangles(half))
    io.write_text(run / DROP_DECK, render("drop.lmp.j2", ctx, template_dir, run=str(run)))
    execute(run, DROP_DECK, binary, timeout=timeout)
    check_start(run / START, body[:1] if sphere else body, gap)
    return read_drop(run / RECORD, quat, v, gap)


def check_start(path, spheres: np.ndarray, gap: float, tol: float = 1e-6) -> None:
    """The body as LIGGGHTS inserted it (a ``write_dump`` of its spheres: id x y z radius) must be
    ``spheres`` (x, y, z, r; body frame, turned) up to a translation, with its lowest point ``gap``
    above the plate, within ``tol`` m; else a LiggghtsOutputError."""
    try:
        text = Path(path).read_text().splitlines()
        start = text.index(next(line for line in text if line.startswith("ITEM: ATOMS"))) + 1
        got = np.array([line.split()[1:5] for line in text[start:] if line.strip()], float)
    except (OSError, StopIteration, ValueError) as exc:
        raise LiggghtsOutputError(f"{path}: the body's start cannot be read ({exc})") from None
    if len(got) != len(spheres):
        raise LiggghtsOutputError(f"{path}: {len(got)} spheres inserted, expected {len(spheres)}")
    want = spheres[:, :3] - spheres[:, :3].mean(0)
    have = got[:, :3] - got[:, :3].mean(0)
    miss = max(float(np.min(np.linalg.norm(want - p, axis=1))) for p in have)
    low = float((got[:, 2] - got[:, 3]).min())
    if miss > tol or abs(low - gap) > tol:
        raise LiggghtsOutputError(f"{path}: the body starts off its pose (a sphere {miss:.3g} m from its place, "
                                  f"lowest point {low:.6g} m against {gap:.6g} m)")


def read_drop(path, quat, impact_speed: float, gap: float) -> DropResult:
    """A drop's result from its record (step, z_cm, vz_cm, gap, translational KE, rotational KE)."""
    from postprocess.vtk import DumpError, read_ave_time

    try:
        rows = read_ave_time(path)
    except DumpError as exc:
        raise LiggghtsOutputError(str(exc)) from None
    vz, gaps, ke = rows[:, 2], rows[:, 3], rows[:, 4] + rows[:, 5]
    b = first_bounce(gaps < 0)
    before = float(vz[b.before])
    if b.after is None:
        return DropResult(tuple(quat), impact_speed, before, math.nan, 0.0, 0.0, len(vz) - b.before - 1,
                          float(gaps[0]), False)
    after = float(vz[b.after])
    return DropResult(tuple(quat), impact_speed, before, after, -after / before, float(ke[b.after] / ke[b.before]),
                      b.after - b.before - 1, float(gaps[0]), True)
