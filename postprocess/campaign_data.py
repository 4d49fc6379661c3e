"""A campaign's finished runs as the studies read them: the runs themselves
(:func:`finished`, through :meth:`dem.store.RunDir.result`), the table of its preparations and the
table of its collapses (both h(t) series), the tidy table that the activation fits take, and what a
run's dumps say (<N> of the bodies, the share of them at the free surface).

It sits with the campaign layer (it reads stores through a spec's expansion); the fits and
tables that need no store are :mod:`postprocess.fits` and :mod:`postprocess.reports`.  Every
table names a run by ``run_dir``, its directory relative to the store.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dem.campaign.report import FinishedRun, collect_results, finished

from .collapse import load_collapse
from .reports import run_cost_seconds
from .vtk import read_frame

__all__ = ["FinishedRun", "finished", "preparation_table", "collapse_row", "collapse_table", "tidy_table", "template",
           "frame_times", "mean_entanglement", "surface_share", "shortest_record"]


# ----------------------------------------------------------------- dumps
def template(run_dir) -> np.ndarray:
    """The clump's sphere centres in the body frame (m), from the run's clump.txt."""
    return np.loadtxt(Path(run_dir) / "clump.txt", comments="#")[:, :3]


def frame_times(run_dir, pattern: str, t0_step: int, dt: float) -> list[tuple[float, Path]]:
    """``(t, path)`` of the dumps matching ``pattern`` in ``run_dir`` (named ``*_STEP.vtu``), t in s
    from the step ``t0_step`` at time step ``dt`` s, in time order."""
    return sorted(((int(p.stem.split("_")[-1]) - t0_step) * dt, p) for p in Path(run_dir).glob(pattern))


def mean_entanglement(vtu, shape, tmpl: np.ndarray, inside_radius: float | None = None) -> float:
    """<N> of the bodies of one dump (pose fit, then the Monte Carlo kernel's entanglement
    count; ``shape``: the particle, ``tmpl``: :func:`template`); with ``inside_radius`` (m),
    the mean over the bodies whose centroid lies within it of the axis.  NaN without bodies."""
    from dem.liggghts.poses import column_entanglement, fit_poses

    frame = read_frame(vtu)
    if frame.n_bodies == 0:
        return float("nan")
    _, pos, quat, _ = fit_poses(frame.points, frame.atom_id, frame.body, tmpl)
    N = np.asarray(column_entanglement(shape, pos, quat).N)
    if inside_radius is not None:
        _, cen = frame.body_centroids()
        N = N[np.hypot(cen[:, 0], cen[:, 1]) < inside_radius]
    return float(N.mean()) if len(N) else float("nan")


def surface_share(vtu, column, height: float) -> float:
    """Share of the bodies whose centroid lies within w/2 of the column's free surface: the tube
    wall (radius ``column.tube_diameter / 2``) or the top at ``height`` (m)."""
    _, cen = read_frame(vtu).body_centroids()
    depth = np.minimum(column.tube_diameter / 2 - np.hypot(cen[:, 0], cen[:, 1]), height - cen[:, 2])
    return float(np.mean(depth < column.w / 2))


# ---------------------------------------------------------------- tables
def per_sim_second(wall_seconds: float, sim_seconds: float) -> float:
    """Core-seconds per simulated second (NaN for a run that simulated no time)."""
    return wall_seconds / sim_seconds if sim_seconds > 0 else float("nan")


def shortest_record(spec) -> float:
    """The shortest record (s of vibration) that ``spec`` asks for at any Gamma: the common window
    on which its collapses can be compared with another's."""
    lw, shape = spec.particles()[0]
    column = spec.column(lw, 0, shape)
    return min(spec.record(g, column) for g in spec.gammas)


def preparation_table(spec, root):
    """One row per finished preparation of ``spec`` in the store ``root`` (pandas DataFrame): the
    pour, the top-ups, the prepared height (mm) and aspect ratio, phi_f, <N>, the share of bodies
    at the surface, the shaking time, the cost (wall s over every attempt, and per simulated s)
    and ``run_dir`` (relative to the store)."""
    import pandas as pd

    rows = []
    for run in finished(spec, root, "prepare"):
        res, cs = run.result, run.column
        cost = run_cost_seconds(res)  # every attempt of a resumed preparation
        rows.append({
            "campaign": spec.name, "shape": run.shape, "lw": run.lw, "replica": run.replica, "seed": cs.seed,
            "tube_mm": 1e3 * cs.tube_diameter, "bodies": res["bodies"], "pour_count": res.get("bodies_inserted"),
            "topups": res.get("topups"), "column_height_mm": 1e3 * res["column_height"],
            "target_mm": 1e3 * res["column_height_target"], "height_ratio": res.get("height_ratio"),
            "aspect_ratio": res.get("aspect_ratio"), "height_ok": res.get("height_ok"), "phi_f": res["phi_f"],
            "N_mean_dem": res["N_mean_dem"],
            "surface_share": surface_share(run.path / "column.vtu", cs, res["column_height"]),
            "t_shaken": res.get("t_shaken"), "sim_seconds": res["sim_seconds"], "wall_seconds": cost,
            "core_s_per_sim_s": per_sim_second(cost, res["sim_seconds"]), "run_dir": run.run_dir,
        })
    return pd.DataFrame(rows)


#: the fitted quantities of a collapse that :func:`collapse_table` gives for each h(t) series
FIT_KEYS = ("tau", "tau_fit", "beta", "floor", "t50", "model", "tau_censored")


def collapse_row(run: FinishedRun, t_record: float | None = None) -> dict:
    """One finished collapse refitted on both h(t) series (``*_phase``: sampled once per period
    at the same phase, the experiment's; ``*_mean``: the period average), on the first
    ``t_record`` s of vibration when given: tau (None when censored), its fit and 95 % interval,
    beta, the floor, t50 and the model; the largest gap between the two series, h/h0 at the end
    (phase-sampled) and the cost."""
    res = run.result
    h, fit = load_collapse(run.path, "phase", t_record)
    _, fit_m = load_collapse(run.path, "mean", t_record)
    rec = {"shape": run.shape, "lw": run.lw, "replica": run.replica, "gamma": run.gamma,
           "t_record": fit["t_record"], "h0_mm": 1e3 * res["h0"], "bodies": res["bodies"]}
    for name, ft in (("phase", fit), ("mean", fit_m)):
        for key in FIT_KEYS:
            rec[f"{key}_{name}"] = ft[key]
        rec[f"tau_lo_{name}"], rec[f"tau_hi_{name}"] = (ft["tau_ci"] or [None, None])
    rec["max_phase_minus_mean"] = float(np.max(np.abs(h.h_phase_over_h0 - h.h_over_h0)))
    rec["h_end_phase"] = float(h.h_phase_over_h0.iloc[-1])
    rec["wall_seconds"] = run_cost_seconds(res)  # every attempt of a resumed run
    rec["core_s_per_sim_s"] = per_sim_second(rec["wall_seconds"], res["sim_seconds"])
    rec["run_dir"] = run.run_dir
    return rec


def collapse_table(spec, root, t_record: float | None = None):
    """One row per finished collapse of ``spec`` in ``root`` (pandas DataFrame,
    :func:`collapse_row`), with the campaign's name."""
    import pandas as pd

    return pd.DataFrame([{"campaign": spec.name, **collapse_row(run, t_record)}
                         for run in finished(spec, root, "collapse")])


def tidy_table(spec, root, t_record: float | None = None):
    """The tidy collapse table that the activation fits take (:func:`dem.campaign.collect_results`,
    phase-sampled, fitted on the first ``t_record`` s when given), with h/h0 at the end of the
    window (``h_end_over_h0``) and the cost per simulated second; empty without finished runs."""
    tidy = collect_results(spec, root, t_record)
    if tidy.empty:
        return tidy
    tidy["h_end_over_h0"] = tidy.h_end / tidy.h0
    tidy["core_s_per_sim_s"] = tidy.wall_seconds / tidy.sim_seconds
    return tidy

