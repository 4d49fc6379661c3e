"""Frames of a MuJoCo collapse for ParaView: the staples as the LIGGGHTS collapse's sphere chains.

``frames/f_<period>.vtu`` holds, at the end of vibration period ``period``, every staple as its
clump's template spheres (:func:`dem.liggghts.clump.clump_spheres`, body frame) moved by the
staple's pose: points (m) as vertices, with the point data of the LIGGGHTS collapse's frames
that :func:`postprocess.vtk.read_frame` reads: ``radius`` (m), ``id`` (sphere id, 1.. in body
order) and ``id_multisphere`` (staple index 1..N), plus ``body``, the same index under a plain
name.  ``frames.pvd`` is their ParaView collection (:func:`postprocess.vtk.write_pvd`), time in
s from the vibration's start, with the plate (``plate.vtu``, at rest at whole periods).
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .. import io

FRAMES = "frames"
PVD = "frames.pvd"
_FRAME = re.compile(r"^f_(\d+)\.vtu$")


def frame_path(run_dir, period: int) -> Path:
    return Path(run_dir) / FRAMES / f"f_{period}.vtu"


def frame_periods(run_dir) -> list[int]:
    """The periods of the frames in ``run_dir``, in order."""
    return sorted(int(m.group(1)) for p in (Path(run_dir) / FRAMES).glob("f_*.vtu") if (m := _FRAME.match(p.name)))


def staple_spheres(template: np.ndarray, positions: np.ndarray, quaternions: np.ndarray) -> np.ndarray:
    """The spheres (N k, 3) of N staples: ``template`` (k, 3) body-frame centres, rotated by the
    unit quaternions (N, 4) (w, x, y, z) and moved to ``positions`` (N, 3), staple by staple."""
    rot = Rotation.from_quat(np.asarray(quaternions)[:, [1, 2, 3, 0]]).as_matrix()  # (N, 3, 3)
    return (np.einsum("nij,kj->nki", rot, template) + np.asarray(positions)[:, None, :]).reshape(-1, 3)


def write_frame(path, template: np.ndarray, positions: np.ndarray, quaternions: np.ndarray) -> None:
    """Write one frame (see the module's docstring); ``template`` (k, 4): x, y, z, r (m)."""
    import meshio

    n, k = len(positions), len(template)
    points = staple_spheres(template[:, :3], positions, quaternions)
    body = np.repeat(np.arange(1, n + 1, dtype=np.int32), k)
    mesh = meshio.Mesh(points, [("vertex", np.arange(n * k).reshape(-1, 1))],
                       point_data={"radius": np.tile(template[:, 3], n), "id": np.arange(1, n * k + 1, dtype=np.int32),
                                   "id_multisphere": body, "body": body})
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    io.write_with(path, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))


def write_collection(run_dir, f: float, plate_half_width: float) -> None:
    """``frames.pvd``: the run's frames at t = period / f s, with the plate (``plate.vtu``)."""
    from postprocess.vtk import mesh_part, write_pvd

    from ..liggghts.mesh import plate_triangles, write_stl

    run_dir = Path(run_dir).resolve()  # the parts are named relative to the collection
    stl = run_dir / "plate.stl"
    if not stl.exists():
        write_stl(stl, plate_triangles(plate_half_width), "plate")
    frames = [frame_path(run_dir, p) for p in frame_periods(run_dir)]
    write_pvd(run_dir / PVD, frames, 0, 1.0 / f, {"plate": mesh_part(stl)})


def remove_frames(run_dir, after: int = -1) -> None:
    """Delete the frames of periods after ``after`` (-1: all of them)."""
    for p in frame_periods(run_dir):
        if p > after:
            frame_path(run_dir, p).unlink(missing_ok=True)
