"""Fig. 4 of the paper from the DEM at the experiment's protocol: Delta against l/w.

Usage: python studies/delta_lw/analyse.py [--root STORE] [--mc docs/mc/paper-default/table.csv] [--out docs/delta-lw]

Reads the finished runs of every spec in studies/delta_lw/ (lw_*.toml, one store) and writes into OUT:
- preparations.csv: one row per prepared column (bodies, top-ups, height and aspect ratio, phi_f, <N>,
  surface share, cost);
- collapses.csv: one row per collapse, fitted on the phase-sampled h over its whole record (tau, beta,
  the floor, t50 from the fitted curve and from the data's crossing, h at the end, cost);
- delta.csv: one row per l/w: Delta through the origin (the paper's fit of ln(f t50) = Delta / Gamma),
  the free-intercept Delta' from t50 and from tau, with 95 % intervals (censored runs as lower bounds),
  t50 at Gamma = 2, phi_f and <N>, and the Monte Carlo's phi_f, <N> and rho_ent at that l/w;
- fills.csv: Delta (delta) and Delta' (slope) per fill, with intervals (the bootstrap's groups);
- peak.csv: the maximum of each Delta against l/w, by the paper's estimator and by a bootstrap over fills
  of a quadratic's vertex, and the monotonic-trend test;
- competition.csv: t50 at each Gamma against <N> and phi_f across l/w (power laws with intervals);
- fig3b_lw0.4.png, fig4a.png, fig4b.png (with the inset), dem_vs_mc.png.
Every figure shows the phase-sampled h (the experiment's), names the preset and the fills.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from dem import io
from dem.campaign.spec import CampaignSpec
from dem.errors import InputError
from postprocess.campaign_data import preparation_table, tidy_table
from postprocess.figures import collapse_figure, pyplot, save_png
from postprocess.fits import power_law
from postprocess.reports import delta_maximum, fill_deltas, for_writing, read_mc_table, shape_table

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
#: the paper's maximum of Delta(l/w) (Fig. 4b) and the random contact model's peak of rho_ent
PAPER_PEAK, PAPER_PEAK_SD = 0.394, 0.045
SERIES = "phase-sampled h, protocol preset's settings (20 s preparation at Gamma = 2 to h0 = 1.4 w)"


def specs() -> list[CampaignSpec]:
    """The study's specs, by l/w."""
    out = [CampaignSpec.from_toml(p) for p in HERE.glob("lw_*.toml")]
    return sorted(out, key=lambda s: s.particles()[0][0])


def collect(root: Path) -> tuple[pd.DataFrame, pd.DataFrame, float]:
    """(preparations, collapses, f) of every spec's finished runs."""
    preps, colls, f = [], [], None
    for spec in specs():
        f = spec.f if f is None else f
        if spec.f != f:
            raise InputError(f"every spec must share f; {spec.name} has {spec.f:g} Hz against {f:g}")
        p = preparation_table(spec, root)
        c = tidy_table(spec, root)
        preps += [p] if len(p) else []
        colls += [c] if len(c) else []
    prep = pd.concat(preps, ignore_index=True) if preps else pd.DataFrame()
    coll = pd.concat(colls, ignore_index=True) if colls else pd.DataFrame()
    return prep, coll, f or 30.0


def mc_at(mc: pd.DataFrame | None, lw: float) -> dict:
    """The Monte Carlo's phi_f, <N> and rho_ent interpolated at ``lw``."""
    if mc is None:
        return {"phi_f_mc": np.nan, "N_mean_mc": np.nan, "rho_ent_mc": np.nan}
    return {f"{k}_mc": float(np.interp(lw, mc.lw, mc[c])) for k, c in
            (("phi_f", "phi_f_mean"), ("N_mean", "N_mean"), ("rho_ent", "rho_ent"))}


def delta_table(coll: pd.DataFrame, prep: pd.DataFrame, f: float, mc: pd.DataFrame | None) -> pd.DataFrame:
    """One row per l/w (the columns the study's delta.csv promises, then the rest)."""
    st = shape_table(coll, f)
    rows = []
    for _, r in st.iterrows():
        p = prep[np.isclose(prep.lw, r.lw)] if len(prep) else prep
        rows.append({
            "lw": r.lw, "fills": int(coll[np.isclose(coll.lw, r.lw)].replica.nunique()),
            "delta_origin": r.delta_t50, "delta_origin_lo": r.delta_t50_lo, "delta_origin_hi": r.delta_t50_hi,
            "delta_free_t50": r.slope_t50, "delta_free_t50_lo": r.slope_t50_lo, "delta_free_t50_hi": r.slope_t50_hi,
            "t50_g2": r.get("t50_mean_G2", np.nan), "phi_f": p.phi_f.mean() if len(p) else np.nan,
            "N_mean_dem": p.N_mean_dem.mean() if len(p) else np.nan,
            "delta_free_tau": r.slope_tau, "delta_free_tau_lo": r.slope_tau_lo, "delta_free_tau_hi": r.slope_tau_hi,
            "delta_tau_origin": r.delta_tau, "delta_tau_origin_lo": r.delta_tau_lo, "delta_tau_origin_hi": r.delta_tau_hi,
            **{k: r[k] for k in st.columns if k.startswith(("t50_", "tau_median_", "beta_median_", "floor_median_"))},
            "collapses": int(r.collapses), "censored_t50": int(r.censored_t50), **mc_at(mc, r.lw),
        })
    return pd.DataFrame(rows)


def peak_table(coll: pd.DataFrame, f: float) -> pd.DataFrame:
    """The maximum of Delta (origin) and of Delta' against l/w, two ways, and the trend test
    (:func:`postprocess.reports.delta_maximum`)."""
    rows = []
    for measure, name in (("delta", "delta_origin"), ("slope", "delta_free_t50")):
        try:
            found = delta_maximum(coll, f, measure=measure)
        except ValueError as exc:  # fewer than 3 l/w with a value
            rows.append({"measure": name, "method": "-", "note": str(exc)})
            continue
        for pk in (found["paper"], found["bootstrap"]):
            rows.append({"measure": name, "method": pk.method, "lw_max": pk.value, "lo": pk.ci_low, "hi": pk.ci_high,
                         "level": pk.level, "interior": pk.interior, "note": pk.note})
        tr = found["trend"]
        rows.append({"measure": name, "method": "linear trend over every fill", "slope": tr.slope.value,
                     "lo": tr.slope.ci_low, "hi": tr.slope.ci_high, "level": 0.95, "note": tr.direction})
    return pd.DataFrame(rows)


def competition_table(coll: pd.DataFrame, prep: pd.DataFrame) -> pd.DataFrame:
    """t50 against <N> and against phi_f across l/w, per Gamma: t50 = c x^k over every uncensored fill."""
    rows = []
    if coll.empty or prep.empty:
        return pd.DataFrame(rows)
    m = coll[~coll.t50_censored].merge(prep[["lw", "replica", "phi_f", "N_mean_dem"]], on=["lw", "replica"],
                                       suffixes=("", "_prep"))
    for g, gg in m.groupby("gamma"):
        for x in ("N_mean_dem_prep", "phi_f_prep"):
            if gg.lw.nunique() < 3:
                continue
            pl = power_law(gg[x].to_numpy(), gg.t50.to_numpy())
            if pl.exponent is None:
                continue
            rows.append({"gamma": g, "against": x.removesuffix("_prep"), "points": len(gg), "l/w": gg.lw.nunique(),
                         "k": pl.exponent.value, "k_lo": pl.exponent.ci_low, "k_hi": pl.exponent.ci_high})
    return pd.DataFrame(rows)


def fig4a(coll: pd.DataFrame, delta: pd.DataFrame, f: float, fills: int, out: Path) -> None:
    """ln(f t50) and ln(f tau) against 1/Gamma per l/w, offset vertically by 1 per l/w, with the fits."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(8, 4), sharex=True)
    x = np.linspace(1 / 3.2, 1 / 1.4, 50)
    for k, (lw, g) in enumerate(coll.groupby("lw")):
        c = f"C{k}"
        for ax, col, cens in ((axes[0], "t50", "t50_censored"), (axes[1], "tau_fit", "tau_censored")):
            y = np.log(f * g[col].to_numpy(float)) + k
            cz = g[cens].to_numpy(bool)
            ax.plot(1 / g.gamma[~cz], y[~cz], "o", color=c, ms=4, label=f"l/w = {lw:g} (+{k})")
            ax.plot(1 / g.gamma[cz], y[cz], "^", color=c, ms=5, mfc="none")
        row = delta[np.isclose(delta.lw, lw)]
        if len(row) and np.isfinite(row.delta_origin.iloc[0]):
            axes[0].plot(x, row.delta_origin.iloc[0] * x + k, "-", color=c, lw=0.8)
    axes[0].set_ylabel(r"$\ln(f\,t_{50})$ + offset")
    axes[1].set_ylabel(r"$\ln(f\,\tau)$ + offset")
    for ax in axes:
        ax.set_xlabel(r"$1/\Gamma$")
    axes[0].legend(fontsize=7, frameon=False)
    fig.suptitle(f"Fig. 4a: {SERIES}; up to {fills} fills per l/w\n"
                 "open triangles: censored (lower bounds); lines: the fit through the origin", fontsize=7)
    fig.tight_layout()
    save_png(fig, out)


def fig4b(delta: pd.DataFrame, peaks: pd.DataFrame, fills: int, out: Path) -> None:
    """Delta (origin) and Delta' against l/w with 95 % intervals, the located maximum and the paper's;
    inset: tau at Gamma = 2 against l/w."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    d = delta.sort_values("lw")
    for col, lab, mk in (("delta_origin", r"$\Delta$ (through the origin, the paper's fit)", "o"),
                         ("delta_free_t50", r"$\Delta'$ (free intercept)", "s")):
        lo, hi = d[f"{col}_lo"], d[f"{col}_hi"]
        ax.errorbar(d.lw, d[col], yerr=[d[col] - lo, hi - d[col]], fmt=mk, ms=5, capsize=3, label=lab)
    ax.axvspan(PAPER_PEAK - PAPER_PEAK_SD, PAPER_PEAK + PAPER_PEAK_SD, color="0.85", zorder=0,
               label=f"the paper's maximum, {PAPER_PEAK} ± {PAPER_PEAK_SD}")
    if len(peaks) and "lw_max" in peaks:
        boot = peaks[(peaks.measure == "delta_origin") & peaks.method.str.startswith("vertex")]
        if len(boot) and boot.interior.iloc[0]:
            b = boot.iloc[0]
            ax.axvline(b.lw_max, color="C0", ls="--", lw=0.8, label=f"DEM maximum {b.lw_max:.2f} [{b.lo:.2f}, {b.hi:.2f}]")
    ax.set_xlabel("l/w")
    ax.set_ylabel(r"$\Delta$")
    ax.legend(fontsize=7, frameon=False, loc="upper right")
    ax.set_title(f"Fig. 4b: {fills} fills per l/w at most; t50 of the phase-sampled h", fontsize=8)
    if "tau_median_G2" in d and d.tau_median_G2.notna().any():
        ins = ax.inset_axes([0.12, 0.12, 0.32, 0.3])
        ins.plot(d.lw, d.tau_median_G2, "o-", ms=3, color="C2")
        ins.set_xlabel("l/w", fontsize=6)
        ins.set_ylabel(r"$\tau(\Gamma=2)$ / s", fontsize=6)
        ins.tick_params(labelsize=6)
    fig.tight_layout()
    save_png(fig, out)


def dem_vs_mc(delta: pd.DataFrame, mc: pd.DataFrame | None, out: Path) -> None:
    """The DEM's Delta, Delta', t50 at Gamma = 2, phi_f and <N> beside the Monte Carlo's phi_f, <N>
    and rho_ent, as functions of l/w, each scaled to its own maximum."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    d = delta.sort_values("lw")
    for col, lab, st in (("delta_origin", r"DEM $\Delta$", "o-"), ("delta_free_t50", r"DEM $\Delta'$", "s-"),
                         ("t50_g2", r"DEM $t_{50}(\Gamma=2)$", "^-"), ("phi_f", r"DEM $\phi_f$", "v-"),
                         ("N_mean_dem", r"DEM $\langle N\rangle$", "D-")):
        y = d[col].to_numpy(float)
        if np.isfinite(y).any() and np.nanmax(np.abs(y)) > 0:
            ax.plot(d.lw, y / np.nanmax(y), st, ms=4, label=lab)
    if mc is not None:
        for col, lab, st in (("phi_f_mean", r"MC $\phi_f$", ":"), ("N_mean", r"MC $\langle N\rangle$", "--"),
                             ("rho_ent", r"MC $\rho_{ent}$", "-")):
            ax.plot(mc.lw, mc[col] / mc[col].max(), st, color="0.4", lw=1, label=lab)
    ax.axvline(PAPER_PEAK, color="0.6", lw=0.8, ls="-.", label=f"the paper's Delta maximum {PAPER_PEAK}")
    ax.set_xlabel("l/w")
    ax.set_ylabel("each scaled to its maximum")
    ax.legend(fontsize=6, frameon=False, ncol=2)
    ax.set_title("What the DEM's strength follows", fontsize=8)
    fig.tight_layout()
    save_png(fig, out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", required=True, help="the run store of the specs")
    ap.add_argument("--mc", default=str(REPO / "docs" / "mc" / "paper-default" / "table.csv"),
                    help="Monte Carlo sweep table.csv")
    ap.add_argument("--out", default=str(REPO / "docs" / "delta-lw"), help="output directory")
    args = ap.parse_args(argv)
    try:
        root = Path(args.root)
        if not root.is_dir():
            raise InputError(f"--root must be an existing run store, got {root}")
        mc = read_mc_table(args.mc) if args.mc else None
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        prep, coll, f = collect(root)
        if len(prep):
            io.write_csv(out / "preparations.csv", for_writing(prep))
        if coll.empty:
            print(f"{len(prep)} preparations, no finished collapse yet: {out}/preparations.csv")
            return 0
        io.write_csv(out / "collapses.csv", for_writing(coll))
        fills = fill_deltas(coll, f)
        io.write_csv(out / "fills.csv", fills)
        delta = delta_table(coll, prep, f, mc)
        io.write_csv(out / "delta.csv", delta)
        peaks = peak_table(coll, f)
        io.write_csv(out / "peak.csv", peaks)
        io.write_csv(out / "competition.csv", competition_table(coll, prep))
        n_fills = int(coll.groupby("lw").replica.nunique().max())
        at04 = coll[np.isclose(coll.lw, 0.4)]
        if len(at04):
            collapse_figure(sorted(Path(d) for d in at04.run_path), out / "fig3b_lw0.4.png",
                            title=f"Fig. 3b: l/w = 0.4, {at04.replica.nunique()} fills",
                            note=SERIES)
        fig4a(coll, delta, f, n_fills, out / "fig4a.png")
        fig4b(delta, peaks, n_fills, out / "fig4b.png")
        dem_vs_mc(delta, mc, out / "dem_vs_mc.png")
    except InputError as exc:
        print(f"analyse.py: error: {exc}", file=sys.stderr)
        return 2
    print(f"{len(prep)} preparations, {len(coll)} collapses over {coll.lw.nunique()} l/w: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
