"""The Monte Carlo study over l/w: excluded volume, packings, entanglement, theory fits.

Every (l/w, replica) packing and every l/w excluded-volume estimate is one
task whose result is written atomically to ``OUT/points/``, tagged with the
parameters that produced it.  A rerun reuses each point whose recorded
parameters match and computes only the rest, so an interrupted sweep resumes
where it stopped.  Tasks run in parallel worker processes.
"""
from __future__ import annotations

import json
import math
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from . import checks, io, theory
from .errors import InputError
from .store import param_hash
from .geometry import LW_MIN_NONZERO, LW_RANGE, family_shape, lw_allowed

#: Most l/w values a sweep may have (a campaign spec's ranges have the same limit).
MAX_LW_VALUES = 10_000

#: Most packings in one sweep (l/w values x replicas): ~a day of packing on two cores at the
#: paper's settings; more is a cluster's job, split over sweeps.
MAX_PACKINGS = 100_000


def parse_lw(text: str, option: str = "lw") -> list[float]:
    """``start:stop:step`` (stop included when on the grid) or ``a,b,c``: 1 to
    :data:`MAX_LW_VALUES` distinct values (distinct as :func:`lw_key`, which names their files).
    ``option`` names the parameter in the errors (the command line's ``--lw``)."""
    n = None
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) != 3 or not all(math.isfinite(p) for p in parts):
                raise ValueError
            start, stop, step = parts
            if not (step > 0 and stop >= start):
                raise ValueError
            ratio = (stop - start) / step
            n = math.floor(ratio + 1e-9) + 1 if ratio < 1e15 else ratio  # (too many)
        else:
            values = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise InputError(f"{option} must be START:STOP:STEP with STEP > 0 or a comma list, got {text!r}") from None
    if n is not None:  # a range: counted before it is expanded
        if n > MAX_LW_VALUES:
            got = str(n) if isinstance(n, int) else f"{n:.4g}"
            raise InputError(f"{option} START:STOP:STEP must give 1 to {MAX_LW_VALUES} values, got {got} "
                             f"from {text!r}")
        values = [round(start + k * step, 10) for k in range(n)]
    elif len(values) > MAX_LW_VALUES:
        raise InputError(f"{option} must have 1 to {MAX_LW_VALUES} values, got {len(values)}")
    if not values or not all(lw_allowed(v) for v in values):
        raise InputError(f"{option} values must be {LW_RANGE[0]:g} or in [{LW_MIN_NONZERO:g}, {LW_RANGE[1]:g}], "
                         f"got {text!r}")
    seen: dict[int, float] = {}  # lw_key -> value
    for v in values:
        key = lw_key(v)
        if key in seen:
            if seen[key] == v:
                raise InputError(f"{option} values must be distinct, got {v:g} more than once in {text!r}")
            raise InputError(f"{option} values must differ in the first 6 decimals (l/w names the result files "
                             f"in steps of 1e-06), got {seen[key]:.10g} and {v:.10g}")
        seen[key] = v
    return values


def lw_key(lw: float) -> int:
    """Integer key of an l/w value, for file names and random streams."""
    return int(round(lw * 1_000_000))


@dataclass
class SweepSpec:
    """What a sweep computes.  Lengths in units of D."""

    lws: list[float]
    replicas: int = 3
    samples: int = 2_000_000
    seed: int = 0
    D: float = 1.0
    W: float = 14.0
    packing: dict = field(default_factory=dict)
    #: shape family (:func:`dem.geometry.shape_spec`); empty: the u
    shape: dict = field(default_factory=dict)

    def validate(self) -> None:
        for lw in self.lws:
            family_shape(lw, self.D, self.W, self.shape)  # raises InputError with the parameter's name
        checks.count("replicas", self.replicas, maximum=max(1, MAX_PACKINGS // max(1, len(self.lws))))
        checks.count("samples", self.samples)
        checks.seed(self.seed)


# ----------------------------------------------------------------- tasks
def ev_task(lw: float, spec: dict, path: str) -> dict:
    from .excluded_volume import ExcludedVolume

    shape = family_shape(lw, spec["D"], spec["W"], spec.get("shape"))
    ev = ExcludedVolume(shape).compute(samples=spec["samples"], seed=spec["seed"], key=(lw_key(lw), 0))
    record = {
        "kind": "excluded_volume", "lw": lw, "params": ev_params(lw, spec),
        "v_p": shape.volume, "v_e": ev.v_e, "v_e_stderr": ev.v_e_stderr, "samples": ev.samples,
        "seconds": ev.seconds,
    }
    if spec.get("shape"):  # other shapes: the entangling area of the random contact model
        record["area"] = shape.entangling_area()
    io.write_json(path, record)
    return record


def pack_task(lw: float, replica: int, spec: dict, path: str) -> dict:
    from .study import pack_study

    shape = family_shape(lw, spec["D"], spec["W"], spec.get("shape"))
    res = pack_study(shape, seed=spec["seed"], key=(lw_key(lw), 1, replica), **spec["packing"])
    s = res["summary"]
    record = {"kind": "packing", "lw": lw, "replica": replica, "params": pack_params(lw, replica, spec)}
    record.update({k: s[k] for k in (
        "n_particles", "phi_f", "phi_f_surface", "phi_bulk", "pile_height", "N_mean", "N_sym_mean",
        "N_hist", "trial_moves", "accepted_moves", "converged", "sweeps", "seconds", "v_p")})
    io.write_json(path, record)
    return record


def ev_params(lw, spec):
    p = {"lw": lw, "D": spec["D"], "W": spec["W"], "samples": spec["samples"], "seed": spec["seed"]}
    return {**p, "shape": spec["shape"]} if spec.get("shape") else p  # the u's points stay as they were


def pack_params(lw, replica, spec):
    p = {"lw": lw, "replica": replica, "D": spec["D"], "W": spec["W"], "seed": spec["seed"],
         "packing": spec["packing"]}
    return {**p, "shape": spec["shape"]} if spec.get("shape") else p


def load_if_valid(path: Path, params: dict):
    """The point recorded at ``path`` when it was made with ``params``, else None.

    A sweep's points keep their own store beside the DEM's run directories (:class:`dem.store.RunDir`),
    on purpose: a point takes seconds, is fixed by its seed, is computed by one process pool of one
    driver and is one atomically written JSON record, so the run directory's lock, heartbeat, attempt
    history and output checks (made for hours-long LIGGGHTS runs that several drivers or SLURM jobs
    may own) would be bookkeeping for nothing.  What the two share is the identity rule: parameters
    are compared as :func:`dem.store.param_hash` normalises them (1 and 1.0 are the same value)."""
    try:
        record = io.read_json(path)
    except (OSError, ValueError):
        return None
    recorded = record.get("params") if isinstance(record, dict) else None
    if not isinstance(recorded, dict):
        return None
    return record if param_hash(recorded) == param_hash(params) else None


# ----------------------------------------------------------------- driver
def run_sweep(spec: SweepSpec, out, jobs: int | None = None, progress: bool = True) -> dict:
    """Run (or resume) the sweep into ``out``; returns the aggregated results."""
    spec.validate()
    out = io.ensure_writable_dir(out)
    points = io.ensure_writable_dir(out / "points")
    jobs = checks.jobs(jobs)
    sd = asdict(spec)
    sd["packing"] = dict(spec.packing)
    if not sd.get("shape"):
        sd.pop("shape", None)  # the u: fits.json's spec as it always was
    # a JSON round trip normalises the parameters (tuples, numpy scalars)
    sd = json.loads(json.dumps(sd, default=io._json_default))

    tasks, done = [], []
    for lw in spec.lws:
        path = points / f"ev_{lw_key(lw):07d}.json"
        rec = load_if_valid(path, ev_params(lw, sd))
        (done.append(rec) if rec else tasks.append((ev_task, (lw, sd, str(path)))))
        for r in range(spec.replicas):
            path = points / f"pack_{lw_key(lw):07d}_r{r}.json"
            rec = load_if_valid(path, pack_params(lw, r, sd))
            (done.append(rec) if rec else tasks.append((pack_task, (lw, r, sd, str(path)))))
    # packings first, smallest l/w (most particles) first: the longest tasks start early
    tasks.sort(key=lambda t: (t[0] is not pack_task, t[1][0]))
    t0 = time.perf_counter()
    reused = len(done)
    if tasks:
        done += execute(tasks, jobs, progress, reused=reused, desc="mc sweep")
    wall = time.perf_counter() - t0
    results = aggregate(done, spec)
    results["timing"] = {"tasks_run": len(tasks), "tasks_reused": reused, "wall_seconds": wall,
                         "jobs": jobs}
    write_results(out, results, sd)
    return results


def execute(tasks, jobs: int, progress: bool = True, reused: int = 0, desc: str = "tasks") -> list:
    """Run ``tasks`` (a list of (function, args)) on ``jobs`` worker processes.

    Each task writes its own result file, so whatever finished before an
    interruption is kept.  Returns the task results in completion order.
    """
    from tqdm import tqdm

    bar = tqdm(total=len(tasks) + reused, initial=reused, desc=desc, unit="task", disable=not progress,
               dynamic_ncols=True)
    out = []
    try:
        if jobs == 1:
            for fn, args in tasks:
                out.append(fn(*args))
                bar.update()
            return out
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            pending = {pool.submit(fn, *args) for fn, args in tasks}
            try:
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in finished:
                        out.append(f.result())
                        bar.update()
            except BaseException:
                for f in pending:
                    f.cancel()
                raise
    finally:
        bar.close()
    return out


# -------------------------------------------------------------- analysis
def aggregate(records: list[dict], spec: SweepSpec, bootstrap: int = 400) -> dict:
    """Per-l/w table, P(N), theory fits (C, alpha, peak) with intervals."""
    from postprocess import fits

    # a fixed order, so that float sums (and files) do not depend on completion order
    records = sorted(records, key=lambda r: (r["kind"], r["lw"], r.get("replica", -1)))
    ev = {r["lw"]: r for r in records if r["kind"] == "excluded_volume"}
    packs = [r for r in records if r["kind"] == "packing"]
    D, W = spec.D, spec.W
    rows = []
    hists = {}
    for lw in sorted(ev):
        reps = sorted((p for p in packs if p["lw"] == lw), key=lambda p: p["replica"])
        phi = np.array([p["phi_f"] for p in reps])
        bulk = np.array([p["phi_bulk"] for p in reps])
        N = np.array([p["N_mean"] for p in reps])
        Nsym = np.array([p["N_sym_mean"] for p in reps])
        nump = np.array([p["n_particles"] for p in reps])
        e = ev[lw]
        v_p, v_e = e["v_p"], e["v_e"]
        h: dict[int, int] = {}
        for p in reps:
            for k, c in p["N_hist"].items():
                h[int(k)] = h.get(int(k), 0) + c
        hists[lw] = h
        sd = (lambda a: float(a.std(ddof=1)) if len(a) > 1 else float("nan"))
        rows.append({
            "lw": lw, "l": lw * W, "v_p": v_p, "v_e": v_e, "v_e_stderr": e["v_e_stderr"],
            "replicas": len(reps), "n_particles_mean": float(nump.mean()),
            "phi_f_mean": float(phi.mean()), "phi_f_sd": sd(phi),
            "phi_bulk_mean": float(bulk.mean()), "phi_bulk_sd": sd(bulk),
            "N_mean": float(N.mean()), "N_sd": sd(N), "N_sym_mean": float(Nsym.mean()),
            "rho": float(phi.mean()) / v_p, "rho_ent": float((N * phi).mean()) / v_p,
            "X": float(theory.entanglement_factor(v_p, v_e, lw * W, W, D, e.get("area"))),
            "converged_fraction": float(np.mean([p["converged"] for p in reps])),
        })
    table = pd.DataFrame(rows)
    if any("area" in e for e in ev.values()):  # shapes other than the u: their entangling area
        table["area"] = [ev[lw]["area"] for lw in table.lw]
    fitted: dict = {}
    if len(table) >= 2:
        xs, ys, xn, yn = [], [], [], []
        for p in packs:
            if p["lw"] in ev:
                e = ev[p["lw"]]
                xs.append(e["v_p"] / e["v_e"])
                ys.append(p["phi_f"])
                X = float(theory.entanglement_factor(e["v_p"], e["v_e"], p["lw"] * W, W, D, e.get("area")))
                if X > 0:
                    xn.append(X)
                    yn.append(p["N_mean"])
        C = fits.fit_proportional(xs, ys)
        fitted["C"] = C.as_dict()
        C_bulk = fits.fit_proportional(xs, [p["phi_bulk"] for p in packs if p["lw"] in ev])
        fitted["C_bulk"] = C_bulk.as_dict()
        if len(xn) >= 2:
            k = fits.fit_proportional(xn, yn)
            alpha = fits.reciprocal_scale(C, k)
            fitted["alpha"] = alpha.as_dict()
            table["N_theory"] = theory.mean_entanglements(C.value, alpha.value, table.v_p, table.v_e, table.l, W, D,
                                                          table.get("area"))
            table["rho_ent_theory"] = theory.entanglement_density(
                C.value, alpha.value, table.v_p, table.v_e, table.l, W, D, table.get("area"))
        table["phi_theory"] = theory.packing_fraction(C.value, table.v_p, table.v_e)
        table["rho_theory"] = theory.number_density(C.value, table.v_e)
        fitted.update(_peaks(table, packs, W, D, bootstrap, spec.seed, area=_area_function(spec)))
    return {"table": table, "hist": hists, "fits": fitted}


#: The measured peak gets a bootstrap interval only with at least this many replicas at every l/w.
MIN_REPLICAS_FOR_INTERVAL = 3


def _area_function(spec):
    """Entangling area as a function of l/w for a sweep of another shape (None: the u's formula)."""
    if not getattr(spec, "shape", None):
        return None

    def exact(lw):
        try:
            return family_shape(float(lw), spec.D, spec.W, spec.shape).entangling_area()
        except InputError:  # a member that overlaps itself: no entangling area
            return 0.0

    def area(grid, every=10):
        # exact at every 10th grid point (a few ms each), monotone cubic in between:
        # the area is smooth in l/w; the interpolation error (z, bent 60/120, c 180:
        # < 4e-6 relative wherever the area exceeds 5 % of its maximum) moves the
        # argmax by far less than one grid step
        from scipy.interpolate import PchipInterpolator

        grid = np.asarray(grid, float)
        if len(grid) <= 2 * every:
            return np.array([exact(g) for g in grid])
        nodes = np.unique(np.append(grid[::every], grid[-1]))
        return PchipInterpolator(nodes, [exact(g) for g in nodes])(grid)

    return area


def _peaks(table, packs, W, D, bootstrap, seed, area=None):
    """Peak l/w of rho_ent: of the theory curve (v_e smoothed by a cubic) and of the data."""
    from postprocess import fits

    rng = np.random.default_rng(seed)
    out = {}
    lw, v_e, se, v_p = (table[c].to_numpy() for c in ("lw", "v_e", "v_e_stderr", "v_p"))
    # the peak lies where l > D; a cubic describes v_e there (below, short arms bend it)
    m = lw * W >= D
    if m.sum() >= 6:
        grid = np.linspace(lw[m].min(), lw[m].max(), 2001)
        vp_grid = np.interp(grid, lw, v_p)  # v_p is exactly linear in l for l >= D/2
        area_grid = theory.convex_area(grid * W, W, D) if area is None else area(grid)

        def theory_peak(v):
            coef = fits.smooth_polynomial(lw[m], v, se[m], degree=3)
            shape = vp_grid * area_grid / np.polyval(coef, grid) ** 2
            return float(grid[np.argmax(shape)]), coef

        best, coef = theory_peak(v_e[m])
        chi2 = float((((v_e[m] - np.polyval(coef, lw[m])) / se[m]) ** 2).sum() / (m.sum() - 4))
        boots = [theory_peak(v_e[m] + se[m] * rng.standard_normal(m.sum()))[0] for _ in range(bootstrap)]
        sd = float(np.std(boots, ddof=1))
        lo95, hi95 = np.percentile(boots, [2.5, 97.5])
        out["peak_lw_theory"] = {"value": best, "stderr": sd, "ci_low": float(lo95), "ci_high": float(hi95),
                                 "level": 0.95,
                                 "method": "argmax of v_p (l-D)(w-2D)/v_e^2, v_e smoothed by a weighted cubic over "
                                           "l >= D; stderr by parametric bootstrap of v_e",
                                 "v_e_cubic": coef.tolist(), "v_e_cubic_chi2_per_dof": chi2}
    by_lw = {}
    for p in packs:
        by_lw.setdefault(p["lw"], []).append(p["N_mean"] * p["phi_f"] / p["v_p"])
    lws = np.array(sorted(by_lw))
    if len(lws) >= 3:
        data = [np.array(by_lw[v]) for v in lws]
        best = fits.peak_location(lws, [d.mean() for d in data])
        fewest = min(len(d) for d in data)
        if fewest < MIN_REPLICAS_FOR_INTERVAL:  # a bootstrap of 1 or 2 values per point understates the error
            out["peak_lw_measured"] = {
                "value": best, "stderr": None, "ci_low": None, "ci_high": None, "level": None,
                "replicas_min": fewest,
                "method": "vertex of the least-squares parabola through the maximum of the measured rho_ent and "
                          f"five neighbours each side; no interval: {fewest} replica(s) at some l/w, a bootstrap "
                          f"over replicas needs at least {MIN_REPLICAS_FOR_INTERVAL}"}
            return out
        boots = []
        for _ in range(bootstrap):
            means = [rng.choice(d, size=len(d), replace=True).mean() for d in data]
            boots.append(fits.peak_location(lws, means))
        med, lo, hi = fits.percentile_interval(boots)
        _, lo95, hi95 = fits.percentile_interval(boots, level=0.95)
        out["peak_lw_measured"] = {"value": best, "stderr": 0.5 * (hi - lo), "ci_low": lo95, "ci_high": hi95,
                                   "level": 0.95, "bootstrap_median": med, "replicas_min": fewest,
                                   "bootstrap_68": [lo, hi],
                                   "bootstrap_failed": float(np.mean(~np.isfinite(np.asarray(boots, float)))),
                                   "method": "vertex of the least-squares parabola through the maximum of the "
                                             "measured rho_ent and five neighbours each side; stderr = half the "
                                             "central 68% of a bootstrap over replicas"}
    return out


def write_results(out: Path, results: dict, spec: dict) -> None:
    """table.csv, pn.csv, fits.json and the figures."""
    from postprocess import figures

    table = results["table"]
    io.write_csv(out / "table.csv", table)
    hist_rows = [{"lw": lw, "N": n, "count": c} for lw, h in results["hist"].items() for n, c in sorted(h.items())]
    io.write_csv(out / "pn.csv", pd.DataFrame(hist_rows, columns=["lw", "N", "count"]))
    paper = {k: {"value": v[0], "uncertainty": v[1]} for k, v in theory.PAPER.items()}
    io.write_json(out / "fits.json", {"fits": results["fits"], "paper": paper, "spec": spec,
                                      "software": io.provenance()})
    if len(table) >= 2:
        figures.sweep_figures(out, table, results["hist"], results["fits"], spec)
