"""The shape study (Monte Carlo): which planar bent rod entangles best by the random contact model?

Four families, 3 replicas each, the paper's packing algorithm as written (translations
only; the defaults of ``dem mc sweep``), seed 2012, 2,000,000 excluded-volume samples per
member:

* ``u`` and ``z`` over l/w = 0-1.3 in steps of 0.036 (37 points): one ``run_sweep`` each,
  with the library's own fits (C, alpha, the peak of rho_ent) and figures.  The u sweep has
  exactly the spec of docs/mc/paper-default, so it reproduces that table.
* ``bent``, theta = 45-135 deg in steps of 15, at l/w = 0.4: one single-l/w ``run_sweep`` per
  angle.
* ``c``, opening angle (the angle the arc subtends at its centre, ``--arc-angle``) 90-300 deg
  in steps of 30, 8 segments, at l/w = 0.4, i.e. the u's total centre-line length at l/w = 0.4
  (W (1 + 2 * 0.4) = 25.2 D): one single-l/w ``run_sweep`` per angle.

For bent and c this script fits, over the family's packings, C (phi_f = C v_p / v_e) and alpha
(<N> = (4C/alpha) v_p A / (pi v_e D^2), A the entangling area) with the functions dem.sweep uses
(postprocess.fits.fit_proportional, reciprocal_scale; dem.theory with area=), and locates the
peak of rho_ent over the angle: of the theory curve (v_p A / v_e^2, v_e smoothed by a weighted
cubic in the angle, parametric bootstrap of v_e) and of the measured rho_ent (vertex of the
least-squares parabola through the maximum and two neighbours each side, bootstrap over
replicas), as dem.sweep._peaks does over l/w.

    python studies/shapes/mc_shapes.py run      --out /tmp/shapes-study     # the sweeps (resumable)
    python studies/shapes/mc_shapes.py analyse  --out /tmp/shapes-study --docs docs/shapes

Entanglement: j's centre line crosses i's internal region (the polygon closed by i's centre
line and its end-to-end chord, even-odd rule), docs/monte-carlo.md.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from dem import theory
from dem.geometry import family_shape, shape_spec
from dem.sweep import SweepSpec, lw_key, parse_lw, run_sweep
from postprocess import fits
from postprocess.figures import (plot_entanglements, plot_excluded_volume, plot_packing_fraction, plot_pn, pyplot,
                                 save_png)

SEED = 2012
SAMPLES = 2_000_000
REPLICAS = 3
D, W = 1.0, 14.0
#: the defaults of ``dem mc sweep`` (= docs/mc/paper-default/fits.json's spec)
PACKING = {"periodic": True, "max_fail": 10000, "rotate": 0.0, "block": 50, "tol": 0.01, "max_sweeps": 200000}
#: packing variants: the paper's algorithm as written (default), and with rotation moves (docs/mc/rotate)
VARIANTS = {"paper": PACKING, "rotate": {**PACKING, "rotate": 0.05}}
LW_GRID = "0:1.3:0.036"
LW_FIXED = 0.4
BENT_ANGLES = [45, 60, 75, 90, 105, 120, 135]
C_ANGLES = [90, 120, 150, 180, 210, 240, 270, 300]
BOOTSTRAP = 400

#: angle families: (name, parameter key of shape_spec, angles, label)
ANGLE_FAMILIES = {
    "bent": ("angle", BENT_ANGLES, r"arm-backbone angle $\theta$ / deg"),
    "c": ("arc_angle", C_ANGLES, r"opening angle $\Theta$ (subtended by the arc) / deg"),
}


def member_spec(family: str, angle=None) -> dict:
    if family == "u":
        return {}
    if family == "z":
        return shape_spec("z")
    key = ANGLE_FAMILIES[family][0]
    return shape_spec(family, **{key: float(angle)})


def member_dir(out: Path, family: str, angle=None) -> Path:
    if family in ("u", "z"):
        return out / family
    return out / family / f"{ANGLE_FAMILIES[family][0]}_{int(angle):03d}"


# ------------------------------------------------------------------ run
def run(out: Path, families, jobs: int, progress: bool, packing: dict = PACKING) -> None:
    out.mkdir(parents=True, exist_ok=True)
    tpath = out / "timings.json"
    timings = json.loads(tpath.read_text()) if tpath.exists() else {}
    for fam in families:
        members = [None] if fam in ("u", "z") else ANGLE_FAMILIES[fam][1]
        lws = parse_lw(LW_GRID) if fam in ("u", "z") else [LW_FIXED]
        t0 = time.perf_counter()
        ran = 0
        for a in members:
            spec = SweepSpec(lws=lws, replicas=REPLICAS, samples=SAMPLES, seed=SEED, D=D, W=W,
                             packing=dict(packing), shape=member_spec(fam, a))
            res = run_sweep(spec, member_dir(out, fam, a), jobs=jobs, progress=progress)
            ran += res["timing"]["tasks_run"]
            print(f"{fam} {a if a is not None else ''}: {res['timing']['tasks_run']} tasks run, "
                  f"{res['timing']['tasks_reused']} reused, {res['timing']['wall_seconds']:.1f} s", flush=True)
        wall = time.perf_counter() - t0
        if ran:  # keep the timing of the run that computed the points
            timings[fam] = {"wall_seconds": wall, "tasks_run": ran, "jobs": jobs}
        tpath.write_text(json.dumps(timings, indent=1))


# ------------------------------------------------------------- analysis
def _sweep_dict(spec: SweepSpec) -> dict:
    """The normalised spec dict that run_sweep tags its points with."""
    from dataclasses import asdict

    sd = asdict(spec)
    sd["packing"] = dict(spec.packing)
    if not sd.get("shape"):
        sd.pop("shape", None)
    return json.loads(json.dumps(sd))


def load_member(out: Path, family: str, angle=None, packing: dict = PACKING) -> tuple[dict, list[dict]]:
    """The excluded-volume record(s) and packings of one member, only those made with this study's spec
    (dem.sweep.load_if_valid with the sweep's own parameter tags)."""
    from dem.sweep import ev_params, load_if_valid, pack_params

    lws = parse_lw(LW_GRID) if family in ("u", "z") else [LW_FIXED]
    spec = SweepSpec(lws=lws, replicas=REPLICAS, samples=SAMPLES, seed=SEED, D=D, W=W, packing=dict(packing),
                     shape=member_spec(family, angle))
    sd = _sweep_dict(spec)
    points = member_dir(out, family, angle) / "points"
    ev, packs = {}, []
    for lw in lws:
        rec = load_if_valid(points / f"ev_{lw_key(lw):07d}.json", ev_params(lw, sd))
        if rec is None:
            raise SystemExit(f"missing excluded volume {family} {angle} lw={lw}: run the sweeps first")
        ev[lw] = rec
        for r in range(REPLICAS):
            rec = load_if_valid(points / f"pack_{lw_key(lw):07d}_r{r}.json", pack_params(lw, r, sd))
            if rec is None:
                raise SystemExit(f"missing packing {family} {angle} lw={lw} r={r}: run the sweeps first")
            packs.append(rec)
    return ev, packs


def _hist(packs) -> dict[int, int]:
    h: dict[int, int] = {}
    for p in packs:
        for k, c in p["N_hist"].items():
            h[int(k)] = h.get(int(k), 0) + c
    return h


def _sd(a):
    a = np.asarray(a, float)
    return float(a.std(ddof=1)) if len(a) > 1 else float("nan")


def angle_family(out: Path, family: str, rng, packing: dict = PACKING) -> dict:
    """Table, P(N), C, alpha and the rho_ent peaks of an angle family at fixed l/w."""
    key, angles, _ = ANGLE_FAMILIES[family]
    rows, hists, xs, ys, ys_bulk, xn, yn = [], {}, [], [], [], [], []
    per_rep = {}
    for a in angles:
        ev, packs = load_member(out, family, a, packing)
        e = ev[LW_FIXED]
        shape = family_shape(LW_FIXED, D, W, member_spec(family, a))
        v_p, v_e, A = e["v_p"], e["v_e"], e["area"]
        X = float(theory.entanglement_factor(v_p, v_e, 0.0, W, D, area=A))
        phi = np.array([p["phi_f"] for p in packs])
        N = np.array([p["N_mean"] for p in packs])
        ent = N * phi / v_p
        per_rep[a] = ent
        hists[a] = _hist(packs)
        for p in packs:
            xs.append(v_p / v_e)
            ys.append(p["phi_f"])
            ys_bulk.append(p["phi_bulk"])
            if X > 0:
                xn.append(X)
                yn.append(p["N_mean"])
        rows.append({
            key: float(a), "lw": LW_FIXED, "length": float(shape.segment_lengths.sum()), "v_p": v_p, "v_e": v_e,
            "v_e_stderr": e["v_e_stderr"], "area": A, "internal_area": shape.internal_area,
            "replicas": len(packs), "n_particles_mean": float(np.mean([p["n_particles"] for p in packs])),
            "phi_f_mean": float(phi.mean()), "phi_f_sd": _sd(phi),
            "phi_bulk_mean": float(np.mean([p["phi_bulk"] for p in packs])),
            "phi_bulk_sd": _sd([p["phi_bulk"] for p in packs]),
            "N_mean": float(N.mean()), "N_sd": _sd(N),
            "N_sym_mean": float(np.mean([p["N_sym_mean"] for p in packs])),
            "rho": float(phi.mean()) / v_p, "rho_ent": float(ent.mean()), "rho_ent_sd": _sd(ent), "X": X,
            "converged_fraction": float(np.mean([p["converged"] for p in packs])),
            "seconds_packing_mean": float(np.mean([p["seconds"] for p in packs])),
        })
    table = pd.DataFrame(rows)
    C = fits.fit_proportional(xs, ys)
    C_bulk = fits.fit_proportional(xs, ys_bulk)
    k = fits.fit_proportional(xn, yn)
    alpha = fits.reciprocal_scale(C, k)
    table["phi_theory"] = theory.packing_fraction(C.value, table.v_p, table.v_e)
    table["rho_theory"] = theory.number_density(C.value, table.v_e)
    table["N_theory"] = theory.mean_entanglements(C.value, alpha.value, table.v_p, table.v_e, 0.0, W, D, area=table.area)
    table["rho_ent_theory"] = theory.entanglement_density(C.value, alpha.value, table.v_p, table.v_e, 0.0, W, D,
                                                          area=table.area)
    res = {"family": family, "key": key, "table": table, "hist": hists,
           "fits": {"C": C.as_dict(), "C_bulk": C_bulk.as_dict(), "k": k.as_dict(), "alpha": alpha.as_dict()}}
    res["fits"].update(_angle_peaks(family, table, per_rep, C, alpha, rng))
    return res


def _angle_peaks(family, table, per_rep, C, alpha, rng) -> dict:
    """Peak of rho_ent over the angle: the theory curve and the measured points (cf. dem.sweep._peaks)."""
    key = ANGLE_FAMILIES[family][0]
    ang, v_e, se = (table[c].to_numpy() for c in (key, "v_e", "v_e_stderr"))
    grid = np.arange(ang.min(), ang.max() + 0.5, 1.0)
    shapes = [family_shape(LW_FIXED, D, W, member_spec(family, g)) for g in grid]
    vp_grid = np.array([s.volume for s in shapes])
    area_grid = np.array([s.entangling_area() for s in shapes])
    # v_e over the angle: the lowest-degree weighted polynomial with chi2/dof < 2 (at most 4)
    for degree in (2, 3, 4):
        coef = fits.smooth_polynomial(ang, v_e, se, degree=degree)
        chi2 = float((((v_e - np.polyval(coef, ang)) / se) ** 2).sum() / max(1, len(ang) - degree - 1))
        if chi2 < 2.0:
            break

    def theory_peak(v):
        c = fits.smooth_polynomial(ang, v, se, degree=degree)
        shape = vp_grid * area_grid / np.polyval(c, grid) ** 2
        return float(grid[np.argmax(shape)]), float(shape.max()), c

    best, smax, coef = theory_peak(v_e)
    boots = [theory_peak(v_e + se * rng.standard_normal(len(v_e)))[0] for _ in range(BOOTSTRAP)]
    lo95, hi95 = np.percentile(boots, [2.5, 97.5])
    pref = 4 * C.value**2 / (np.pi * alpha.value)
    out = {"peak_theory": {
        "value": best, "stderr": float(np.std(boots, ddof=1)), "ci_low": float(lo95), "ci_high": float(hi95),
        "level": 0.95, "at_edge": bool(best in (grid[0], grid[-1])),
        "rho_ent_max": float(pref * smax),
        "method": f"argmax over a 1-degree grid of v_p A / v_e^2 (exact v_p and A; v_e smoothed by a weighted "
                  f"polynomial of degree {degree} in the angle, chi2/dof = {chi2:.2f}); parametric bootstrap of v_e",
        "v_e_poly": coef.tolist(), "v_e_poly_chi2_per_dof": chi2,
        "curve": {"angle": grid.tolist(), "rho_ent": (pref * vp_grid * area_grid / np.polyval(coef, grid) ** 2).tolist()},
    }}
    data = [per_rep[a] for a in ang]
    means = [d.mean() for d in data]
    best = fits.peak_location(ang, means, window=2)
    boots = [fits.peak_location(ang, [rng.choice(d, size=len(d), replace=True).mean() for d in data], window=2)
             for _ in range(BOOTSTRAP)]
    med, lo, hi = fits.percentile_interval(boots)
    _, lo95, hi95 = fits.percentile_interval(boots, level=0.95)
    i = int(np.argmax(means))
    out["peak_measured"] = {
        "value": best, "stderr": 0.5 * (hi - lo), "ci_low": lo95, "ci_high": hi95, "level": 0.95,
        "bootstrap_median": med, "bootstrap_68": [lo, hi],
        "bootstrap_failed": float(np.mean(~np.isfinite(np.asarray(boots, float)))),
        "argmax_member": float(ang[i]), "argmax_at_edge": bool(i in (0, len(ang) - 1)),
        "method": "vertex of the least-squares parabola through the maximum of the measured rho_ent and two "
                  "neighbours each side (fits.peak_location, window=2); stderr = half the central 68% of a "
                  f"bootstrap over replicas ({BOOTSTRAP} resamples; NaN when the vertex leaves the window)"}
    return out


def lw_family(out: Path, family: str, packing: dict = PACKING) -> dict:
    """The library's sweep results of u or z, with the per-replica spread of rho_ent added."""
    d = member_dir(out, family)
    table = pd.read_csv(d / "table.csv")
    fj = json.loads((d / "fits.json").read_text())
    ev, packs = load_member(out, family, None, packing)
    sd = {}
    for lw in table.lw:
        reps = [p for p in packs if abs(p["lw"] - lw) < 1e-12]
        sd[lw] = _sd([p["N_mean"] * p["phi_f"] / p["v_p"] for p in reps])
    table["rho_ent_sd"] = [sd[lw] for lw in table.lw]
    pn = pd.read_csv(d / "pn.csv")
    hist = {lw: dict(zip(g.N.astype(int), g["count"].astype(int))) for lw, g in pn.groupby("lw")}
    f = fj["fits"]
    # the theory curve's maximum, at its peak, with v_e from the sweep's smoothing cubic
    pk = f["peak_lw_theory"]["value"]
    shape = family_shape(pk, D, W, member_spec(family))
    A = theory.convex_area(pk * W, W, D) if family == "u" else shape.entangling_area()
    v_e = np.polyval(f["peak_lw_theory"]["v_e_cubic"], pk)
    f["peak_lw_theory"]["rho_ent_max"] = float(4 * f["C"]["value"] ** 2 / (np.pi * f["alpha"]["value"])
                                               * shape.volume * A / v_e**2)
    return {"family": family, "key": "lw", "table": table, "hist": hist, "fits": f}


def best_member(res: dict) -> dict:
    t = res["table"]
    i = int(t.rho_ent.idxmax())
    row = t.loc[i]
    n = int(row.replicas)
    return {"family": res["family"], "parameter": res["key"], "best": float(row[res["key"]]),
            "lw": float(row.lw), "rho_ent": float(row.rho_ent), "rho_ent_sd": float(row.rho_ent_sd),
            "rho_ent_se": float(row.rho_ent_sd) / np.sqrt(n), "replicas": n,
            "phi_f": float(row.phi_f_mean), "phi_f_sd": float(row.phi_f_sd),
            "N_mean": float(row.N_mean), "N_sd": float(row.N_sd), "v_p": float(row.v_p), "v_e": float(row.v_e),
            "rho_ent_theory_at_best": float(row.rho_ent_theory)}


def fits_row(res: dict) -> dict:
    f = res["fits"]
    pt = f.get("peak_theory") or f.get("peak_lw_theory")
    pm = f.get("peak_measured") or f.get("peak_lw_measured")
    row = {"family": res["family"], "parameter": res["key"], "members": len(res["table"]),
           "packings": int(res["table"].replicas.sum())}
    for name, e in (("C", f["C"]), ("C_bulk", f["C_bulk"]), ("alpha", f["alpha"])):
        row.update({name: e["value"], f"{name}_lo": e["ci_low"], f"{name}_hi": e["ci_high"]})
    row.update({"peak_theory": pt["value"], "peak_theory_se": pt["stderr"], "peak_theory_lo": pt["ci_low"],
                "peak_theory_hi": pt["ci_high"], "rho_ent_theory_max": pt["rho_ent_max"],
                "peak_measured": pm["value"], "peak_measured_se": pm["stderr"], "peak_measured_lo": pm["ci_low"],
                "peak_measured_hi": pm["ci_high"],
                "peak_measured_bootstrap_failed": pm.get("bootstrap_failed", float("nan"))})
    return row


# -------------------------------------------------------------- figures
def angle_figures(res: dict, ref_u: dict, docs: Path, tag: str = "") -> list[Path]:
    """The five figures of a sweep (Figs. 2b, its inset, 5a-c) against the family's angle."""
    plt = pyplot()
    fam, key = res["family"], res["key"]
    t, f = res["table"], res["fits"]
    x = t[key].to_numpy()
    xlabel = ANGLE_FAMILIES[fam][2]
    what = {"bent": f"bent u, l/w = {LW_FIXED}", "c": f"c (8 segments, rod {t.length.iloc[0]:.1f} D)"}[fam] + tag
    d = docs / fam
    paths = []

    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    plot_excluded_volume(ax, x, t.v_e, t.v_e_stderr, xlabel)
    ax.plot(f["peak_theory"]["curve"]["angle"],
            np.polyval(f["peak_theory"]["v_e_poly"], f["peak_theory"]["curve"]["angle"]), "k-", lw=0.8,
            label="weighted polynomial")
    ax.set_title(f"Fig. 2b inset: {what}", fontsize=8)
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    paths.append(d / "fig2b_inset_excluded_volume.png")
    save_png(fig, paths[-1])

    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    plot_packing_fraction(ax, x, t, xlabel)
    C = f["C"]
    ax.plot(x, t.phi_theory, "k-", label=f"RCM, C = {C['value']:.2f} [{C['ci_low']:.2f}, {C['ci_high']:.2f}]")
    ax.set_title(f"Fig. 2b: {what}", fontsize=8)
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    paths.append(d / "fig2b_packing_fraction.png")
    save_png(fig, paths[-1])

    fig, ax = plt.subplots(figsize=(4.5, 5))
    plot_pn(ax, {a: res["hist"][a] for a in x}, label=lambda a: f"{a:g}°", ms=2, fontsize=6)
    ax.set_ylabel("P(N) (shifted; the angle increases downward)")
    ax.set_title(f"Fig. 5a: {what}", fontsize=8)
    fig.tight_layout()
    paths.append(d / "fig5a_PN.png")
    save_png(fig, paths[-1])

    fig, ax = plt.subplots(figsize=(4.5, 4.0))
    a = f["alpha"]
    ax2 = plot_entanglements(ax, x, t, fr"theory, $\alpha$ = {a['value']:.2f} [{a['ci_low']:.2f}, {a['ci_high']:.2f}]",
                             xlabel)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    fig.legend(h1 + h2, l1 + l2, frameon=False, fontsize=7, loc="lower center", ncol=2)
    ax.set_title(f"Fig. 5b: {what}", fontsize=8)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    paths.append(d / "fig5b_N_rho.png")
    save_png(fig, paths[-1])

    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    ax.errorbar(x, t.rho_ent, yerr=t.rho_ent_sd, fmt="o", ms=4, mfc="white", label=r"$\rho_{ent}$ measured (± sd)")
    cv = f["peak_theory"]["curve"]
    ax.plot(cv["angle"], cv["rho_ent"], "k-", lw=1, label="theory (C, α of this family)")
    pt, pm = f["peak_theory"], f["peak_measured"]
    ax.axvline(pt["value"], color="k", ls="--", lw=1, label=f"theory peak {pt['value']:.0f}°")
    if np.isfinite(pm["value"]):
        ax.axvline(pm["value"], color="C0", ls="--", lw=1, label=f"measured peak {pm['value']:.0f}°")
    ax.axhline(ref_u["rho_ent"], color="C3", ls=":", lw=1, label=f"u at l/w = {LW_FIXED} (bent 90°)")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(r"$\rho_{ent}$ / $D^{-3}$")
    ax.set_title(f"Fig. 5c: {what}", fontsize=8)
    ax.legend(frameon=False, fontsize=6, loc="best")
    fig.tight_layout()
    paths.append(d / "fig5c_rho_ent.png")
    save_png(fig, paths[-1])
    return paths


def u_vs_z_figure(u: dict, z: dict, docs: Path) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(9, 7))
    for res, col, mk in ((u, "C0", "o"), (z, "C1", "s")):
        t, f, name = res["table"], res["fits"], res["family"]
        C, a = f["C"], f["alpha"]
        ax = axes[0, 0]
        ax.errorbar(t.lw, t.phi_f_mean, yerr=t.phi_f_sd, fmt=mk, ms=3, mfc="white", color=col, label=f"{name}")
        ax.plot(t.lw, t.phi_theory, "-", color=col, lw=1,
                label=f"{name}: C = {C['value']:.2f} [{C['ci_low']:.2f}, {C['ci_high']:.2f}]")
        ax = axes[0, 1]
        ax.errorbar(t.lw, t.N_mean, yerr=t.N_sd, fmt=mk, ms=3, mfc="white", color=col, label=f"{name}")
        ax.plot(t.lw, t.N_theory, "-", color=col, lw=1,
                label=fr"{name}: $\alpha$ = {a['value']:.2f} [{a['ci_low']:.2f}, {a['ci_high']:.2f}]")
        ax = axes[1, 0]
        ax.errorbar(t.lw, t.rho_ent, yerr=t.rho_ent_sd, fmt=mk, ms=3, mfc="white", color=col, label=f"{name} measured")
        ax.plot(t.lw, t.rho_ent_theory, "-", color=col, lw=1, label=f"{name} theory")
        pt, pm = f["peak_lw_theory"], f["peak_lw_measured"]
        ax.axvline(pt["value"], color=col, ls="--", lw=0.8)
        if pm["value"] is not None and np.isfinite(pm["value"]):
            ax.axvline(pm["value"], color=col, ls=":", lw=0.8)
        ax = axes[1, 1]
        for lw, ls in ((0.396, "-"), (0.72, "--"), (1.08, ":")):
            h = res["hist"][min(res["hist"], key=lambda v: abs(v - lw))]
            n = np.arange(0, max(h) + 1)
            c = np.array([h.get(int(i), 0) for i in n], float)
            ax.plot(n, c / c.sum(), ls, color=col, lw=1, label=f"{name}, l/w = {lw:g}")
    axes[0, 0].set_ylabel(r"$\phi_f$")
    axes[0, 0].set_title(r"(Fig. 2b) $\phi_f$; lines: C $v_p/v_e$", fontsize=9)
    axes[0, 1].set_ylabel(r"$\langle N\rangle$")
    axes[0, 1].set_title(r"(Fig. 5b) $\langle N\rangle$; lines: (4C/α) $v_p A/(\pi v_e D^2)$", fontsize=9)
    axes[1, 0].set_ylabel(r"$\rho_{ent}$ / $D^{-3}$")
    axes[1, 0].set_title("(Fig. 5c) entanglement density; dashed: theory peak, dotted: measured", fontsize=8)
    axes[1, 1].set_xlabel("N")
    axes[1, 1].set_ylabel("P(N)")
    axes[1, 1].set_title("(Fig. 5a) P(N) at three l/w", fontsize=9)
    for ax in axes.flat[:3]:
        ax.set_xlabel("l/w")
    for ax in axes.flat:
        ax.legend(frameon=False, fontsize=7)
    fig.suptitle("u against z (translation-only packings, 3 replicas, seed 2012)", fontsize=10)
    fig.tight_layout()
    path = docs / "u_vs_z.png"
    save_png(fig, path)
    return path


#: one colour per family in the summary figures
FAMILY_COLOURS = {"u": "C0", "z": "C1", "bent": "C2", "c": "C3"}


def summary_figure(best: list[dict], ref_u: dict, docs: Path, tag: str = "") -> Path:
    plt = pyplot()
    labels = {"u": "u (best l/w)", "z": "z (best l/w)", "bent": f"bent (best θ,\nl/w = {LW_FIXED})",
              "c": f"c (best Θ,\nrod of u at {LW_FIXED})"}
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.8))
    xs = np.arange(len(best))
    for j, (q, sdq, lab) in enumerate((("rho_ent", "rho_ent_sd", r"$\rho_{ent}$ / $D^{-3}$"),
                                       ("phi_f", "phi_f_sd", r"$\phi_f$"), ("N_mean", "N_sd", r"$\langle N\rangle$"))):
        ax = axes[j]
        vals = [b[q] for b in best]
        ax.bar(xs, vals, yerr=[b[sdq] for b in best], color=[FAMILY_COLOURS[b["family"]] for b in best], alpha=0.75,
               capsize=3)
        if q == "rho_ent":
            ax.plot(xs, [b["rho_ent_theory_at_best"] for b in best], "kD", mfc="white", ms=5,
                    label="theory at that member")
        ax.axhline(ref_u[q], color="C3", ls=":", lw=1.2, label=f"u at l/w = {LW_FIXED}")
        ax.set_xticks(xs)
        ax.set_xticklabels([labels[b["family"]] + "\n" + _member_label(b) for b in best], fontsize=7)
        ax.set_ylabel(lab)
        ax.set_ylim(0, 1.3 * max(max(vals), ref_u[q]))
        ax.legend(frameon=False, fontsize=7, loc="upper left", ncol=2)
    axes[0].set_title("Best entanglement density per family (± sd, 3 replicas)" + tag, fontsize=7)
    axes[1].set_title(r"its $\phi_f$", fontsize=9)
    axes[2].set_title(r"its $\langle N\rangle$", fontsize=9)
    fig.tight_layout()
    path = docs / "summary_best_rho_ent.png"
    save_png(fig, path)
    return path


def _member_label(b: dict) -> str:
    if b["parameter"] == "lw":
        return f"l/w = {b['best']:g}"
    return f"{'θ' if b['family'] == 'bent' else 'Θ'} = {b['best']:g}°"


def members_figure(docs: Path) -> Path:
    """The centre lines and internal regions of the members (with the entangling area's margin D)."""
    plt = pyplot()
    rows = [("bent", a) for a in BENT_ANGLES] + [("c", a) for a in C_ANGLES] + [("z", None), ("u", None)]
    fig, axes = plt.subplots(2, 9, figsize=(14, 4.4))
    for ax in axes.flat:
        ax.set_axis_off()
    for k, (fam, a) in enumerate(rows):
        ax = axes.flat[k]
        s = family_shape(LW_FIXED, D, W, member_spec(fam, a))
        poly = s.internal_polygon()
        ax.fill(poly[:, 0], poly[:, 1], color="0.85")
        for seg in s.segments:
            ax.plot(seg[:, 0], seg[:, 1], "k-", lw=2.2, solid_capstyle="round")
        ax.set_aspect("equal")
        ax.set_xlim(-10, 10)
        ax.set_ylim(-9, 11)
        name = {"bent": f"bent θ = {a}°", "c": f"c Θ = {a}°", "z": "z", "u": "u"}[fam]
        ax.set_title(f"{name}\nA = {s.entangling_area():.1f} D²", fontsize=7)
    fig.suptitle(f"Members at l/w = {LW_FIXED} (rod length 25.2 D; grey: the internal region, chord-closed)",
                 fontsize=9)
    fig.tight_layout()
    path = docs / "members.png"
    save_png(fig, path)
    return path


# ---------------------------------------------------------------- driver
def _write_csv(df: pd.DataFrame, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(path, index=False, float_format="%.6g")


def analyse(out: Path, docs: Path, families, packing: dict = PACKING) -> None:
    docs.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(SEED)
    tag = "" if packing["rotate"] == 0 else f", rotation {packing['rotate']:g} rad"
    results = {}
    for fam in families:
        results[fam] = lw_family(out, fam, packing) if fam in ("u", "z") else angle_family(out, fam, rng, packing)
    ref = None
    if "bent" in results:  # the u at l/w = 0.4 is the bent family's 90 degrees
        t = results["bent"]["table"]
        r = t[t.angle == 90].iloc[0]
        ref = {"rho_ent": float(r.rho_ent), "rho_ent_sd": float(r.rho_ent_sd), "phi_f": float(r.phi_f_mean),
               "N_mean": float(r.N_mean)}
    for fam, res in results.items():
        t = res["table"].copy()
        if fam in ("bent", "c"):
            angle_figures(res, ref, docs, tag)
            hist_rows = [{res["key"]: a, "N": n, "count": c} for a, h in res["hist"].items() for n, c in sorted(h.items())]
            _write_csv(pd.DataFrame(hist_rows), docs / fam / "pn.csv")
        elif fam == "z":  # the library's figures of the z sweep (the u's are docs/mc/paper-default/)
            for png in sorted(member_dir(out, fam).glob("*.png")):
                (docs / fam).mkdir(parents=True, exist_ok=True)
                shutil.copyfile(png, docs / fam / png.name)
            shutil.copyfile(member_dir(out, fam) / "pn.csv", docs / fam / "pn.csv")
        if fam != "u":
            _write_csv(t, docs / fam / "table.csv")
    if "u" in results and "z" in results:
        u_vs_z_figure(results["u"], results["z"], docs)
    fits_table = pd.DataFrame([fits_row(r) for r in results.values()])
    _write_csv(fits_table, docs / "fits.csv")
    best = [best_member(results[f]) for f in ("u", "z", "bent", "c") if f in results]
    _write_csv(pd.DataFrame(best), docs / "best.csv")
    if ref is not None:
        summary_figure(best, ref, docs, tag)
    if not tag:
        members_figure(docs)
    # everything the doc quotes, in one place for the record (not committed: JSON)
    record = {f: {k: v for k, v in r["fits"].items()} for f, r in results.items()}
    for f in record.values():
        for v in f.values():
            if isinstance(v, dict):
                v.pop("curve", None)
    (out / "analysis.json").write_text(json.dumps({"fits": record, "best": best, "ref_u_lw04": ref}, indent=1,
                                                  default=float))
    with pd.option_context("display.width", 200, "display.max_columns", 40):
        print(fits_table.to_string(index=False))
        print(pd.DataFrame(best).to_string(index=False))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("command", choices=["run", "analyse"])
    p.add_argument("--out", type=Path, default=Path("/tmp/shapes-study"), help="sweep outputs (points/, ...)")
    p.add_argument("--docs", type=Path, default=Path("docs/shapes"), help="tidy tables and figures")
    p.add_argument("--families", default="bent,c,z,u")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--variant", choices=sorted(VARIANTS), default="paper",
                   help="packing algorithm: the paper's as written (default) or with rotation moves of 0.05 rad")
    a = p.parse_args(argv)
    fams = [f for f in a.families.split(",") if f]
    packing = VARIANTS[a.variant]
    if a.command == "run":
        run(a.out, fams, a.jobs, not a.no_progress, packing)
    else:
        analyse(a.out, a.docs, fams, packing)
    return 0


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(main, Path(__file__).name))
