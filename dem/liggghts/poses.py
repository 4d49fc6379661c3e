"""Rigid-body poses of DEM clumps from their spheres, and the column's entanglements."""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..entanglement import Entanglement
from ..geometry import Shape


def fit_poses(points: np.ndarray, atom_id: np.ndarray, body: np.ndarray, template: np.ndarray):
    """Best rigid fit of the clump template to each body's spheres.

    ``template`` (n, 3) are the sphere centres in the body frame, in the order
    LIGGGHTS inserts them (consecutive atom ids).  Returns (body ids,
    positions (m, 3) of the body-frame origin, quaternions (m, 4) as
    (w, x, y, z), rms residual per body).
    """
    order = np.lexsort((atom_id, body))
    pts, bid = points[order], body[order]
    ids, start, counts = np.unique(bid, return_index=True, return_counts=True)
    n = len(template)
    tc = template - template.mean(axis=0)
    pos = np.empty((len(ids), 3))
    quat = np.empty((len(ids), 4))
    rms = np.empty(len(ids))
    for k, (s, c) in enumerate(zip(start, counts)):
        if c != n:
            raise ValueError(f"body {ids[k]} has {c} spheres, the template {n}")
        p = pts[s:s + c]
        pc = p.mean(axis=0)
        rot, _ = Rotation.align_vectors(p - pc, tc)
        R = rot.as_matrix()
        pos[k] = pc - R @ template.mean(axis=0)
        x, y, z, w = rot.as_quat()
        quat[k] = (w, x, y, z)
        rms[k] = float(np.sqrt(np.mean(np.sum((p - (pos[k] + tc @ R.T + R @ template.mean(axis=0))) ** 2, axis=1))))
    return ids, pos, quat, rms


def column_entanglement(shape: Shape, positions: np.ndarray, quaternions: np.ndarray) -> Entanglement:
    """Entanglement numbers of the bodies (no periodic images), with the MC kernel."""
    from ..mc.kernels import quat_to_matrix

    segs = np.array([shape.world_segments(p, quat_to_matrix(q)) for p, q in zip(positions, quaternions)])
    return Entanglement(shape).compute(positions, quaternions, segs, 0.0, 0.0)
