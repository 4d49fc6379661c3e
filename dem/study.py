"""One packing study: pack, count entanglements, write the files of ``dem mc pack``."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from . import __version__, io
from .entanglement import Entanglement
from .geometry import Shape
from .packing import Packing


def pack_study(shape: Shape, seed: int = 0, key: tuple[int, ...] = (), **packing_options) -> dict:
    """Pack ``shape`` and measure it.  Returns the packing, entanglement and summary."""
    packing = Packing(shape, **packing_options)
    packing.compute(seed=seed, key=key)
    t0 = time.perf_counter()
    ent = Entanglement(shape).compute(
        packing.positions, packing.quaternions, packing.segments,
        packing.lx if packing.periodic else 0.0, packing.ly if packing.periodic else 0.0,
    )
    t_ent = time.perf_counter() - t0
    s = packing.summary()
    summary = {
        "lw": shape.params.get("lw"),
        "D": shape.D,
        "W": shape.params.get("W"),
        "L": shape.params.get("l"),
        "lx": packing.lx,
        "ly": packing.ly,
        "height": packing.height,
        "periodic": packing.periodic,
        "n_particles": s["n_particles"],
        "phi_f": s["phi_f"],
        "phi_bulk": s["phi_bulk"],
        "pile_height": s["pile_height"],
        "N_mean": ent.N_mean,
        "N_sym_mean": ent.N_sym_mean,
        "N_hist": {str(k): v for k, v in ent.histogram.items()},
        "trial_moves": s["trial_moves"],
        "accepted_moves": s["accepted_moves"],
        "seconds": s["seconds"] + t_ent,
        "seed": int(seed),
        "version": __version__,
        # beyond the contract
        "v_p": shape.volume,
        "phi_f_surface": s["phi_f_surface"],
        "pile_height_surface": s["pile_height_surface"],
        "phi_insert": s["phi_insert"],
        "insert_attempts": s["insert_attempts"],
        "converged": s["converged"],
        "sweeps": s["sweeps"],
        "options": {
            "max_fail": packing.max_fail,
            "n_cap": packing.n_cap,
            "step": packing.step,
            "rotate": packing.rotate,
            "block": packing.block,
            "tol": packing.tol,
            "max_sweeps": packing.max_sweeps,
        },
        "seconds_detail": {
            "insert": s["seconds_insert"],
            "settle": s["seconds_settle"],
            "measure": s["seconds_measure"],
            "entanglement": t_ent,
        },
        "software": io.provenance(),
    }
    return {"packing": packing, "entanglement": ent, "summary": summary}


def write_pack(out: Path, result: dict) -> None:
    """Write summary.json, particles.csv, segments.csv, entanglements.csv and
    packing.vtu into ``out``; each file atomically, summary.json last (it is
    the postcondition of a finished run)."""
    import meshio

    out = Path(out)
    packing, ent = result["packing"], result["entanglement"]
    pos, quat, seg = packing.positions, packing.quaternions, packing.segments
    n, ns = seg.shape[0], seg.shape[1]
    particles = pd.DataFrame({
        "id": np.arange(n),
        "x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2],
        "qw": quat[:, 0], "qx": quat[:, 1], "qy": quat[:, 2], "qz": quat[:, 3],
    })
    flat = seg.reshape(n * ns, 6)
    segments = pd.DataFrame({
        "particle": np.repeat(np.arange(n), ns),
        "segment": np.tile(np.arange(ns), n),
        **{name: flat[:, k] for k, name in enumerate(["x0", "y0", "z0", "x1", "y1", "z1"])},
    })
    pairs = pd.DataFrame({"i": ent.pairs[:, 0], "j": ent.pairs[:, 1]})
    io.write_csv(out / "particles.csv", particles)
    io.write_csv(out / "segments.csv", segments)
    io.write_csv(out / "entanglements.csv", pairs)
    points = seg.reshape(-1, 3)
    lines = np.arange(len(points)).reshape(-1, 2)
    mesh = meshio.Mesh(
        points,
        [("line", lines)],
        cell_data={
            "particle": [np.repeat(np.arange(n), ns).astype(np.int32)],
            "segment": [np.tile(np.arange(ns), n).astype(np.int32)],
            "N": [np.repeat(ent.N, ns).astype(np.int32)],
            "N_sym": [np.repeat(ent.N_sym, ns).astype(np.int32)],
        },
    )
    io.write_with(out / "packing.vtu", lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))
    io.write_json(out / "summary.json", result["summary"])
