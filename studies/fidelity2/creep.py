"""Fidelity study II (ratcheting): the creep per cycle against Gamma and f, at matched heights.

Usage: python studies/fidelity2/creep.py SPEC.toml... [--root STORE] --out DIR

A thermally activated slump (the paper's law, tau = f^-1 exp(Delta/Gamma)) creeps per cycle at a rate
that falls as exp(-Delta/Gamma) and, at fixed Gamma, does not depend on f.  A ratchet of the tangential
springs (McNamara, Garcia-Rojo & Herrmann, PRE 77, 031304, 2008) advances by a similar step every
cycle: its rate per cycle depends on Gamma only weakly.  To compare columns at the same structure, the
rate is read between matched heights: for each band (h_hi, h_lo) of h/h0, the number of cycles between
the first passages of the phase-sampled h(t) (h_phase) below h_hi and below h_lo,
rate = (h_hi - h_lo) / cycles, in h0 per 100 cycles (postprocess.collapse.creep_rates).  A band the record does not reach is left out
(the rate is then below (h_hi - h_lo) over the cycles the record has, reported as an upper bound).

Writes into DIR:
- creep.csv: one row per run and band (campaign, fill, Gamma, f, setting, cycles, rate, censored);
- creep_fits.csv: per campaign, frequency and band, the slope of ln(rate) against 1/Gamma with its 95 %
  interval (Delta_rate: Delta' measured from the creep rate; 0 for a pure ratchet);
- creep.png: rate per 100 cycles against 1/Gamma (log), one panel per band.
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
from postprocess.campaign_data import finished
from postprocess.collapse import CREEP_BANDS, collapse_series, creep_band, creep_rates
from postprocess.figures import pyplot, save_png
from postprocess.fits import linear_fit

SERIES = "h_phase_over_h0"


def runs_table(specs: list[CampaignSpec], root_arg) -> pd.DataFrame:
    rows, seen = [], set()
    for spec in specs:
        for run in finished(spec, spec.root(root_arg), "collapse"):
            if run.path in seen:  # a run two specs share counts once
                continue
            seen.add(run.path)
            res = run.result
            h = collapse_series(run.path)
            setting = ", ".join(f"{k}={v}" for k, v in (res.get("collapse_set") or {}).items()) or "protocol"
            for b in creep_rates(h.t.to_numpy(), h[SERIES].to_numpy(), res["f"]):
                rows.append({"campaign": spec.name, "setting": setting, "fill": run.replica + 1,
                             "gamma": run.gamma, "f": res["f"], **b})
    return pd.DataFrame(rows)


def fits(table: pd.DataFrame) -> pd.DataFrame:
    """ln(rate) = a - Delta_rate / Gamma per setting, f and band (uncensored rates; >= 2 Gammas, >= 3 runs),
    and the ratio of the geometric-mean rates at the lowest and the highest Gamma."""
    rows = []
    table = table[~table.censored].assign(log_rate=lambda t: np.log(t.rate_per_100_cycles))
    for (setting, f, band), grp in table.groupby(["setting", "f", "band"]):
        if grp.gamma.nunique() < 2 or len(grp) < 3:
            continue
        slope = linear_fit(1 / grp.gamma, grp.log_rate).slope
        by_gamma = grp.groupby("gamma").log_rate.mean()
        rows.append({"setting": setting, "f": f, "band": band, "runs": len(grp),
                     "gammas": ", ".join(f"{g:g}" for g in by_gamma.index),
                     "delta_rate": -slope.value, "delta_rate_lo": -slope.ci_high, "delta_rate_hi": -slope.ci_low,
                     "rate_ratio_lowest_to_highest_gamma": float(np.exp(by_gamma.iloc[0] - by_gamma.iloc[-1]))})
    return pd.DataFrame(rows)


def frequency_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per Gamma, band and frequency: the geometric-mean rate per 100 cycles (uncensored runs of
    the protocol's contact law, i.e. settings that change only f)."""
    t = table[~table.censored & table.setting.str.fullmatch(r"protocol|f=[0-9.]+")]
    out = (t.groupby(["gamma", "band", "f"]).rate_per_100_cycles
           .agg(runs="size", rate_geomean=lambda v: float(np.exp(np.log(v).mean()))).reset_index())
    return out


def figure(table: pd.DataFrame, out: Path) -> None:
    plt = pyplot()

    bands = [creep_band(hi, lo) for hi, lo in CREEP_BANDS]
    fig, axes = plt.subplots(1, len(bands), figsize=(3.6 * len(bands), 3.2), sharey=True)
    keys = list(dict.fromkeys(zip(table.setting, table.f)))
    for ax, band in zip(axes, bands):
        for k, (setting, f) in enumerate(keys):
            grp = table[(table.band == band) & (table.setting == setting) & (table.f == f)]
            if grp.empty:
                continue
            ok, cen = grp[~grp.censored], grp[grp.censored]
            ax.plot(1 / ok.gamma, ok.rate_per_100_cycles, "o", color=f"C{k}", ms=4,
                    label=f"{setting}" if setting != "protocol" else "protocol (30 Hz)")
            ax.plot(1 / cen.gamma, cen.rate_per_100_cycles, "v", color=f"C{k}", ms=4, mfc="none")
        ax.set_yscale("log")
        ax.set_xlabel("1/Γ")
        ax.set_title(f"h/h0 from {band.replace('-', ' to ')}", fontsize=8)
    axes[0].set_ylabel("creep rate / h0 per 100 cycles\n(phase-sampled; ▽ upper bound)")
    axes[-1].legend(frameon=False, fontsize=6)
    fig.tight_layout()
    save_png(fig, out / "creep.png", dpi=130)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("specs", nargs="+")
    ap.add_argument("--root", default=None)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    specs = [CampaignSpec.from_toml(p) for p in args.specs]
    out = io.ensure_writable_dir(args.out, option="--out")
    table = runs_table(specs, args.root)
    if table.empty:
        print(json.dumps({"runs": 0}))
        return 0
    io.write_csv(out / "creep.csv", table)
    io.write_csv(out / "creep_fits.csv", fits(table))
    io.write_csv(out / "creep_frequency.csv", frequency_table(table))
    figure(table, out)
    print(json.dumps({"rows": len(table), "out": str(out)}))
    return 0


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(main, Path(__file__).name))
