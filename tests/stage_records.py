"""Finished preparations made without LIGGGHTS: their whole record (:class:`PreparationResult`),
written as the stage writes it, beside an empty restart."""
import math
from pathlib import Path

from dem import io
from dem.liggghts.results import PreparationResult


def finished_preparation(run_dir, spec, bodies: int, steps: int, column_height: float, spheres_per_body: int = 27,
                         N_mean_dem: float = 2.0, phi_f: float | None = None) -> PreparationResult:
    """Write the record of a preparation of ``spec`` in ``run_dir`` that ended at step ``steps`` with
    ``bodies`` bodies in a column ``column_height`` m high (phi_f from them and the particle's volume,
    unless given), and an empty ``column.restart``; the record."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    v_clump = spec.shape.volume
    area = math.pi * (spec.tube_diameter / 2) ** 2
    record = PreparationResult(
        lw=spec.lw, seed=spec.seed, preset=spec.preset, bodies=bodies, bodies_inserted=bodies, bodies_poured=bodies,
        pour_count=0, column_height_target=spec.column_height, lost_bodies=0, steps=steps,
        N_mean_dem=N_mean_dem, N_sym_mean_dem=N_mean_dem, N_hist_dem={str(round(N_mean_dem)): bodies},
        spheres_per_body=spheres_per_body, centroid_height=column_height / 2, column_height=column_height,
        height_ratio=column_height / spec.column_height, aspect_ratio=column_height / spec.tube_diameter,
        height_ok=True, topups=0, vib_start_steps=[0], t_shaken=spec.t_prep,
        phi_f=bodies * v_clump / (area * column_height) if phi_f is None else phi_f,
        v_clump=v_clump, v_p=spec.shape.volume, dt=spec.dt, steps_per_period=spec.steps_per_period, resumed_from=[],
        run_dir=str(run_dir), wall_seconds=1.0, wall_seconds_total=1.0, sim_seconds=steps * spec.dt,
        software={"dem": "test"}, outputs=list(PreparationResult.required))
    (run_dir / "column.restart").write_text("")
    io.write_json(run_dir / "result.json", record.to_json())
    return record
