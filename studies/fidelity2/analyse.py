"""Fidelity study II: tables and figures beyond `dem campaign compare`.

Usage: python studies/fidelity2/analyse.py SPEC.toml [--root STORE] --out DIR

The runs are read through postprocess.campaign_data; every table names a run by its directory
relative to the store.  Writes into DIR:
- preparations.csv: per preparation the pour, the top-ups, the prepared height and aspect ratio,
  phi_f, <N>, the share of clumps at the surface, the shaking time and the cost;
- preparation.png: phi(t), the centroid height and <N>(t) during the preparation (the DEM analogue
  of the paper's Fig. 2a), with logarithmic and saturating fits of <N>(t) in preparation_N_fits.csv;
- collapses.csv: every collapse fitted on both series (phase-sampled: the experiment's; period
  average: the second series), and collapse_N.png / collapse_N.csv: h/h0 and <N>/<N>_0 against t
  in each collapse (does <N> fall before h does?).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from dem import io
from dem.campaign import CampaignSpec
from postprocess.campaign_data import (collapse_table, finished, frame_times, mean_entanglement, preparation_table,
                                       template)
from postprocess.collapse import collapse_series
from postprocess.figures import pyplot, save_png


def preparations(spec: CampaignSpec, root: Path, out: Path) -> pd.DataFrame:
    """preparations.csv (:func:`~postprocess.campaign_data.preparation_table`) and the figure of
    each preparation's phi(t), centroid height and <N>(t)."""
    table = preparation_table(spec, root)
    io.write_csv(out / "preparations.csv", table)
    series = {}
    for run in finished(spec, root, "prepare"):
        s = pd.read_csv(run.path / "prep_series.csv") if (run.path / "prep_series.csv").exists() else None
        vib0 = run.result["vib_start_steps"][0] if run.result.get("vib_start_steps") else 0
        tmpl = template(run.path)
        N_t = [(t, mean_entanglement(p, run.column.shape, tmpl))
               for t, p in frame_times(run.path, "prep_frames/p_*.vtu", vib0, run.column.dt)]
        series[(run.lw, run.replica)] = (s, N_t)
    if series:
        preparation_figure(series, out)
    return table


def log_and_saturating_fits(t: np.ndarray, N: np.ndarray) -> dict:
    """<N>(t) over t > 0: N = a + b ln t against N = N_inf - dN exp(-t / tau_N), by AICc."""
    from scipy.optimize import curve_fit

    m = (t > 0) & np.isfinite(N)
    t, N = t[m], N[m]
    n = len(t)
    out = {"points": n}
    if n < 5:
        return out
    b, a = np.polyfit(np.log(t), N, 1)
    rss_log = float(np.sum((N - a - b * np.log(t)) ** 2))
    out.update({"log_a": a, "log_b": b, "rss_log": rss_log})
    try:
        p, _ = curve_fit(lambda x, ni, dn, tn: ni - dn * np.exp(-x / tn), t, N,
                         p0=(N.max(), N.max() - N.min(), max(t) / 5), maxfev=20000)
        rss_sat = float(np.sum((N - (p[0] - p[1] * np.exp(-t / p[2]))) ** 2))
        out.update({"sat_N_inf": p[0], "sat_dN": p[1], "sat_tau_N": p[2], "rss_sat": rss_sat})
    except RuntimeError:
        rss_sat = float("nan")

    def aicc(rss, k):
        return n * math.log(rss / n) + 2 * k + 2 * k * (k + 1) / max(1, n - k - 1)

    out["aicc_log"] = aicc(rss_log, 2)
    if np.isfinite(rss_sat):
        out["aicc_sat"] = aicc(rss_sat, 3)
    return out


def preparation_figure(series: dict, out: Path) -> None:
    plt = pyplot()

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.3))
    fits = []
    for k, ((lw, rep), (s, N_t)) in enumerate(sorted(series.items())):
        c = f"C{k}"
        lab = f"l/w {lw:g}, fill {rep + 1}"
        if s is not None:
            # samples once per period at the same phase alternate between two heights (the bed
            # bounces with period 2/f at Gamma = 2): shown as the mean of consecutive pairs
            shaken = s[s.t >= 0].rolling(2).mean().iloc[1::2]
            axes[0].plot(shaken.t, shaken.phi, "-", color=c, lw=1, label=lab)
            axes[1].plot(shaken.t, 1e3 * shaken.centroid_height, "-", color=c, lw=1, label=lab)
        if N_t:
            t, N = np.array(N_t).T
            axes[2].plot(t, N, "o-", color=c, ms=3, lw=0.8, label=lab)
            f = log_and_saturating_fits(t, N)
            fits.append({"lw": lw, "replica": rep, **f})
            if "log_b" in f:
                tt = np.geomspace(max(t[t > 0].min(), 0.1), t.max(), 50)
                axes[2].plot(tt, f["log_a"] + f["log_b"] * np.log(tt), ":", color=c, lw=1)
    axes[0].set_ylabel(r"$\phi$ = N $v_{clump}$ / ($\pi R^2$ 2 $h_c$)")
    axes[1].set_ylabel("centroid height $h_c$ / mm")
    axes[2].set_ylabel(r"$\langle N\rangle$ (DEM poses, MC kernel)")
    axes[2].set_xscale("symlog", linthresh=1.0)
    for ax in axes:
        ax.set_xlabel("t from the start of the shaking / s")
        ax.legend(frameon=False, fontsize=6)
    axes[0].set_title("packing fraction (Fig. 2a analogue; 2-period means)", fontsize=8)
    axes[1].set_title("jumps: top-ups", fontsize=8)
    axes[2].set_title("dotted: a + b ln t", fontsize=8)
    fig.tight_layout()
    save_png(fig, out / "preparation.png", dpi=130)
    io.write_csv(out / "preparation_N_fits.csv", pd.DataFrame(fits))


def collapses(spec: CampaignSpec, root: Path, out: Path, n_every: int = 1) -> pd.DataFrame:
    """collapses.csv (:func:`~postprocess.campaign_data.collapse_table`: both series) and, from
    every ``n_every``-th frame, h/h0 and <N> against t (collapse_N.csv, collapse_N.png)."""
    table = collapse_table(spec, root)
    io.write_csv(out / "collapses.csv", table)
    curves = []
    for run in finished(spec, root, "collapse"):
        h = collapse_series(run.path)
        tm = io.read_json(run.path / "timing.json")
        tmpl = template(run.path)
        for t, p in frame_times(run.path, "frames/f_*.vtu", tm["t0_step"], tm["dt"])[::n_every]:
            curves.append({"lw": run.lw, "replica": run.replica, "gamma": run.gamma, "t": t,
                           "N_mean": mean_entanglement(p, run.column.shape, tmpl),
                           "h_phase_over_h0": float(np.interp(t, h.t, h.h_phase_over_h0))})
    if curves:
        cur = pd.DataFrame(curves)
        io.write_csv(out / "collapse_N.csv", cur)
        collapse_N_figure(cur, out)
    return table


def collapse_N_figure(cur: pd.DataFrame, out: Path) -> None:
    plt = pyplot()

    gammas = sorted(cur.gamma.unique())
    fig, axes = plt.subplots(1, len(gammas), figsize=(3.3 * len(gammas), 3.2), sharey=True, squeeze=False)
    for j, g in enumerate(gammas):
        ax = axes[0, j]
        for k, ((lw, rep), c) in enumerate(cur[cur.gamma == g].groupby(["lw", "replica"])):
            c = c.sort_values("t")
            n0 = c.N_mean.iloc[0]
            ax.plot(c.t, c.h_phase_over_h0, "-", color=f"C{k}", lw=1, label=f"h/h0, fill {rep + 1}")
            ax.plot(c.t, c.N_mean / n0, "--", color=f"C{k}", lw=1, label=f"<N>/<N>0, fill {rep + 1}")
        ax.set_xscale("symlog", linthresh=1.0)
        ax.set_xlabel("t from the start of the vibration / s")
        ax.set_title(fr"$\Gamma$ = {g:g}")
    axes[0, 0].set_ylabel("h/h0 (phase-sampled), <N>/<N>0")
    axes[0, -1].legend(frameon=False, fontsize=6)
    fig.tight_layout()
    save_png(fig, out / "collapse_N.png", dpi=130)


def probes(folder: Path, out: Path) -> pd.DataFrame:
    """Fits of the shared probe series (h_s{seed}_g{Gamma}-rec{record}s[_tag].csv) on both series."""
    import re

    from postprocess.collapse import collapse_fit

    rows = []
    for p in sorted(folder.glob("h_*.csv")):
        m = re.match(r"h_(?:(?P<tag>[a-z0-9]+)_)?s(?P<seed>\d+)_g(?P<g>[\d.]+)-rec(?P<rec>\d+)s(?:_(?P<var>.+))?$", p.stem)
        if not m:
            continue
        h = pd.read_csv(p)
        rec = {"file": p.name, "variant": "_".join(x for x in (m["tag"], m["var"]) if x) or "quick, 20 s",
               "seed": int(m["seed"]), "gamma": float(m["g"]), "t_record": float(h.t.max())}
        for name in ("phase", "mean"):
            ft = collapse_fit(h, name)
            for key in ("tau_fit", "beta", "floor", "t50", "model", "tau_censored"):
                rec[f"{key}_{name}"] = ft[key]
        rows.append(rec)
    table = pd.DataFrame(rows)
    io.write_csv(out / "probes.csv", table)
    return table


def preparation_time_table(part1_csv: Path, coll: pd.DataFrame, probe_table: pd.DataFrame | None,
                           out: Path) -> pd.DataFrame:
    """Medians of tau, beta, floor and t50 per Gamma against the preparation: the first fidelity study's 0.3 s and
    5 s (period average, 2.33 s records, poured to the target height before the shaking), the
    20 s probes (phase and mean, no top-up) and this study's 20 s with top-ups (both series)."""
    rows = []
    p1 = pd.read_csv(part1_csv)
    for camp, t_prep in (("dt_0.2", 0.3), ("prep_5s", 5.0)):
        for g, grp in p1[p1.campaign == camp].groupby("gamma"):
            rows.append({"preparation": f"{t_prep:g} s (Part I)", "series": "mean", "gamma": g, "runs": len(grp),
                         "record_s": float(grp.sim_seconds.max()), "tau": grp.tau_fit.median(),
                         "beta": grp.beta.median(), "floor": grp.floor.median(),
                         "t50": grp.t50[~grp.t50_censored.astype(bool)].median(),
                         "t50_censored": int(grp.t50_censored.astype(bool).sum()),
                         "phi_f": grp.phi_f.median(), "N_mean_dem": grp.N_mean_dem.median()})
    sources = []
    if probe_table is not None and len(probe_table):
        pr = probe_table[probe_table.variant == "quick, 20 s"]
        pr = pr.loc[pr.groupby(["seed", "gamma"]).t_record.idxmax()]  # the longest record of each run
        sources.append(("20 s, no top-up (probes)", pr))
    if len(coll):
        sources.append(("20 s, topped up (this study)", coll))
    for label, tab in sources:
        for series in ("phase", "mean"):
            for g, grp in tab.groupby("gamma"):
                t50 = grp[f"t50_{series}"]
                rows.append({"preparation": label, "series": series, "gamma": g, "runs": len(grp),
                             "record_s": float(grp.t_record.max()), "tau": grp[f"tau_fit_{series}"].median(),
                             "beta": grp[f"beta_{series}"].median(), "floor": grp[f"floor_{series}"].median(),
                             "t50": t50.dropna().median() if t50.notna().any() else float("nan"),
                             "t50_censored": int(t50.isna().sum())})
    table = pd.DataFrame(rows)
    io.write_csv(out / "preparation_time.csv", table)
    return table


def h_figure(coll: pd.DataFrame, spec: CampaignSpec, root: Path, probe_dir: Path | None, out: Path) -> None:
    """h/h0 against t per Gamma: this study's runs (phase-sampled: solid; period average: dotted)
    and, in grey, the probes of the 20 s preparation poured to the height (phase-sampled)."""
    import re

    plt = pyplot()
    import matplotlib.ticker

    gammas = sorted(set(coll.gamma))
    fig, axes = plt.subplots(1, len(gammas), figsize=(3.6 * len(gammas), 3.3), sharey=True, squeeze=False)
    runs = {(r.replica, r.gamma): r.path for r in finished(spec, root, "collapse")}
    for j, g in enumerate(gammas):
        ax = axes[0, j]
        if probe_dir is not None:
            for p in sorted(probe_dir.glob(f"h_s*_g{g:.1f}-rec*s.csv")):
                if re.search(r"_(no_history|wide)", p.stem):
                    continue
                h = pd.read_csv(p)
                ax.plot(h.t, h.h_phase_over_h0, "-", color="0.7", lw=0.8)
        for (rep, gg), d in sorted(runs.items()):
            if gg != g:
                continue
            h = collapse_series(d)
            ax.plot(h.t, h.h_phase_over_h0, "-", color=f"C{rep}", lw=1.1, label=f"fill {rep + 1}, phase-sampled")
            ax.plot(h.t, h.h_over_h0, ":", color=f"C{rep}", lw=1.0, label=f"fill {rep + 1}, period average")
        ax.axhline(0.5, color="0.6", lw=0.6, ls="--")
        ax.set_xscale("log")
        ax.set_xlim(0.1, None)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_title(fr"$\Gamma$ = {g:g}")
        ax.set_xlabel("t from the start of the vibration / s")
    axes[0, 0].set_ylabel("h/h0")
    axes[0, 0].plot([], [], "-", color="0.7", label="probes: poured to height, phase-sampled")
    axes[0, 0].legend(frameon=False, fontsize=6)
    fig.tight_layout()
    save_png(fig, out / "h_t.png", dpi=130)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("--root", default=None)
    ap.add_argument("--out", required=True)
    ap.add_argument("--frame-step", type=int, default=1, help="use every k-th collapse frame for <N>(t)")
    ap.add_argument("--probes", default=None, help="a folder of probe h(t) series to fit beside (shared/probes/...)")
    ap.add_argument("--part1", default=None, help="the first fidelity study's collapses.csv of the preparation factor "
                                                  "(docs/dem-fidelity/preparation/collapses.csv)")
    args = ap.parse_args(argv)
    spec = CampaignSpec.from_toml(args.spec)
    root = spec.root(args.root)
    out = io.ensure_writable_dir(args.out, option="--out")
    prep = preparations(spec, root, out)
    coll = collapses(spec, root, out, args.frame_step)
    probe_table = probes(Path(args.probes), out) if args.probes else None
    if len(coll):
        h_figure(coll, spec, root, Path(args.probes) if args.probes else None, out)
    if args.part1:
        preparation_time_table(Path(args.part1), coll, probe_table, out)
    print(json.dumps({"preparations": len(prep), "collapses": len(coll), "out": str(out)}))
    return 0


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(main, Path(__file__).name))
