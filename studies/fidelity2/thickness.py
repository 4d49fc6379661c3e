"""Fidelity study II: the wire thickness D/w. How the time to half height scales with the
entanglement count across wires, and whether the Gamma dependence changes.

Usage: python studies/fidelity2/thickness.py SPEC.toml SPEC.toml [...] [--root STORE] [--t-record S] --out DIR

Each spec is the study's protocol at one wire thickness (its own preparations); every collapse is
refitted on the phase-sampled series cut to a common record (``--t-record`` s of vibration, by
default the shortest record any spec asks for), at the Gammas that every spec has.

Writes into DIR:
- thickness_collapses.csv: every collapse on the common window, with its wire's D/w and its own
  fill's <N> (the DEM poses after the preparation);
- thickness.csv: per wire and Gamma, the fills, <N>, t50, tau, beta and the floor (mean and sd);
  and per wire, Delta' (free intercept) from t50 with its 95 % interval (postprocess.reports.activation);
- thickness_fit.csv: per Gamma, the power law t50 = c <N>^k fitted over every fill of every wire
  (least squares in logs), k with its 95 % interval; censored t50 are left out and counted; the
  same for the data's first crossing of 0.5 (``k_data``...);
- thickness.png: t50 against <N> (log-log) per Gamma with the fits, and Delta' against D/w.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from dem import io
from dem.campaign import CampaignSpec
from postprocess.campaign_data import shortest_record, tidy_table
from postprocess.figures import pyplot, save_png
from postprocess.fits import power_law
from postprocess.reports import activation, fill_stats, for_writing

MEASURES = ("N_mean_dem", "t50", "t50_data", "tau_fit", "beta", "floor")


def power_law_row(n, t) -> dict:
    """The power law t = c n^k (:func:`postprocess.fits.power_law`) as a row: k with its 95 %
    interval, c and the points used (NaN where there is no exponent)."""
    fit = power_law(n, t)
    k = fit.exponent
    return {"points": fit.points, "k": np.nan if k is None else k.value, "k_lo": np.nan if k is None else k.ci_low,
            "k_hi": np.nan if k is None else k.ci_high, "c": fit.prefactor}


def wire_table(tidy: pd.DataFrame) -> pd.DataFrame:
    """Per wire (column) and Gamma: fills, censored t50, and each measure's mean and sd over the
    fills (t50: the uncensored ones)."""
    rows = []
    for (name, g), at in tidy.groupby(["column", "gamma"], sort=False):
        rows.append({"column": name, "d_over_w": float(at.d_over_w.iloc[0]), "gamma": g, "fills": len(at),
                     "t50_censored": int(at.t50_censored.sum()), **fill_stats(at, MEASURES)})
    return pd.DataFrame(rows)


def figure(tidy: pd.DataFrame, fits: pd.DataFrame, act: pd.DataFrame, t_record: float, out: Path) -> None:
    plt = pyplot()
    from matplotlib import ticker

    gammas = sorted(set(tidy.gamma))
    fig, axes = plt.subplots(1, len(gammas) + 1, figsize=(3.4 * (len(gammas) + 1), 3.3))
    names = list(dict.fromkeys(tidy.column))
    colours = {name: f"C{i}" for i, name in enumerate(names)}
    for ax, g in zip(axes, gammas):
        at = tidy[tidy.gamma == g]
        for name, col in at.groupby("column", sort=False):
            done, cens = col[~col.t50_censored], col[col.t50_censored]
            label = f"D/w = 1/{1 / col.d_over_w.iloc[0]:.0f}"
            ax.plot(done.N_mean_dem, done.t50, "o", color=colours[name], label=label)
            if len(cens):
                ax.plot(cens.N_mean_dem, cens.t50, "^", mfc="none", color=colours[name], label=f"{label}, > record")
        fit = fits[fits.gamma == g].iloc[0]
        if np.isfinite(fit.k):
            n = np.geomspace(at.N_mean_dem.min() * 0.9, at.N_mean_dem.max() * 1.1, 20)
            ax.plot(n, fit.c * n ** fit.k, "-", color="0.5", lw=0.8,
                    label=f"t50 ∝ ⟨N⟩^k, k = {fit.k:.2f} [{fit.k_lo:.2f}, {fit.k_hi:.2f}]")
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):  # plain numbers on the log axes
            axis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}" if f"{v:g}"[0] in "2468" else ""))
        ax.set_title(f"Γ = {g:g}", fontsize=9)
        ax.set_xlabel("⟨N⟩ after the preparation (DEM poses)")
        ax.legend(frameon=False, fontsize=5.5)
    axes[0].set_ylabel(f"t50 / s (phase-sampled, first {t_record:g} s)")
    ax = axes[-1]
    for _, r in act.iterrows():
        ax.errorbar([r.d_over_w], [r.slope_t50], yerr=[[r.slope_t50 - r.slope_t50_lo], [r.slope_t50_hi - r.slope_t50]],
                    fmt="o", color=colours[r.column], capsize=3)
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("D/w")
    ax.set_ylabel("Δ′ from t50 (95 % interval)")
    ax.set_title("Γ dependence", fontsize=9)
    fig.tight_layout()
    save_png(fig, out / "thickness.png", dpi=130)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("specs", nargs="+")
    ap.add_argument("--root", default=None)
    ap.add_argument("--t-record", type=float, default=None, help="common record, s of vibration")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    specs = [CampaignSpec.from_toml(p) for p in args.specs]
    if len(specs) < 2:
        ap.error("give at least two specs (wires)")
    if len({s.f for s in specs}) != 1:
        ap.error(f"the specs must share f, got {sorted({s.f for s in specs})} Hz")
    if args.t_record is not None and not (np.isfinite(args.t_record) and args.t_record > 0):
        ap.error(f"argument --t-record: must be a number > 0 s, got {args.t_record:g}")
    root = specs[0].root(args.root)
    out = io.ensure_writable_dir(args.out, option="--out")
    t_record = args.t_record or min(shortest_record(s) for s in specs)
    parts = []
    for s in specs:
        tidy = tidy_table(s, root, t_record).rename(columns={"campaign": "column"})
        if tidy.empty:
            print(json.dumps({"note": f"{s.name} has no finished collapses yet"}))
            return 0
        lw, shape = s.particles()[0]
        parts.append(tidy.assign(d_over_w=s.column(lw, 0, shape).d_over_w))
    gammas = set.intersection(*(set(p.gamma) for p in parts))
    if not gammas:
        ap.error("the specs' finished collapses share no Gamma")
    tidy = pd.concat(parts, ignore_index=True)
    tidy = tidy[tidy.gamma.isin(gammas)].reset_index(drop=True)
    io.write_csv(out / "thickness_collapses.csv", for_writing(tidy))
    act = activation(tidy, specs[0].f, by="column")
    act["d_over_w"] = [float(tidy[tidy.column == c].d_over_w.iloc[0]) for c in act.column]
    table = wire_table(tidy).merge(act[["column", "slope_t50", "slope_t50_lo", "slope_t50_hi"]], on="column")
    io.write_csv(out / "thickness.csv", table)
    fits = []
    for g, at in tidy.groupby("gamma"):
        done = at[~at.t50_censored]
        data = {f"{k}_data": v for k, v in power_law_row(done.N_mean_dem, done.t50_data).items()}
        fits.append({"gamma": g, "censored_left_out": int(at.t50_censored.sum()),
                     **power_law_row(done.N_mean_dem, done.t50), **data})
    fits = pd.DataFrame(fits)
    io.write_csv(out / "thickness_fit.csv", fits)
    figure(tidy, fits, act, t_record, out)
    print(json.dumps({"collapses": len(tidy), "gammas": sorted(gammas), "t_record": t_record, "out": str(out)}))
    return 0


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(main, Path(__file__).name))
