"""Fidelity study II: the experiment's column against the quick column at the same settings.

Usage: python studies/fidelity2/columns.py BIG.toml SMALL.toml [--root STORE] [--t-record S] --out DIR

The two specs share the study's protocol (20 s preparation at Gamma 2 to the target height, the quick
preset's material and time step) and differ by the column's size.  Every collapse is refitted on the
phase-sampled series (the experiment's) cut to a common record: ``--t-record`` s of vibration, by
default the shortest record either spec asks for, so that both columns' fits see the same window.

Writes into DIR:
- columns_preparations.csv: per column and fill: bodies, prepared height and aspect ratio, phi_f,
  <N>, the share of clumps at the surface, and the cost;
- columns_collapses.csv: every collapse on the common window: t50 (censored: the record length, a
  lower bound), tau, beta, the floor, h/h0 at the end of the window, and the cost;
- columns.csv: per Gamma, each column's mean and sd over its fills, and the big column minus the
  small one with Welch's 95 % interval;
- columns_activation.csv: per column, over the Gammas the big column has, Delta' (free intercept)
  and Delta (through the origin) from t50, and Delta' from tau, with 95 % intervals, censored runs
  counted as lower bounds;
- columns_h_t.png: h/h0 (phase-sampled) against t at each Gamma, both columns, every fill.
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
from postprocess.campaign_data import preparation_table, shortest_record, tidy_table
from postprocess.collapse import collapse_series
from postprocess.figures import pyplot, save_png
from postprocess.reports import activation, for_writing, group_difference

#: what columns_preparations.csv keeps of each preparation
PREPARATION_COLUMNS = ["column", "replica", "seed", "tube_mm", "bodies", "topups", "column_height_mm", "target_mm",
                       "aspect_ratio", "phi_f", "N_mean_dem", "surface_share", "sim_seconds", "wall_seconds",
                       "run_dir"]


def preparations(spec: CampaignSpec, root: Path) -> pd.DataFrame:
    table = preparation_table(spec, root)
    return table.rename(columns={"campaign": "column"})[PREPARATION_COLUMNS] if len(table) else table


def collapses(spec: CampaignSpec, root: Path, t_record: float) -> pd.DataFrame:
    """The tidy table of ``spec``'s finished collapses, fitted on [0, t_record] s."""
    return tidy_table(spec, root, t_record).rename(columns={"campaign": "column"})


def figure(tidy: pd.DataFrame, big: str, small: str, t_record: float, out: Path) -> None:
    """h/h0 (phase-sampled) against t at each Gamma of the big column: the big column solid, the
    small dashed, one colour per fill; the records are shown whole, the fits' window is shaded."""
    plt = pyplot()

    gammas = sorted(set(tidy[tidy.column == big].gamma))  # where the two can be compared
    fig, axes = plt.subplots(1, len(gammas), figsize=(max(4.8, 3.4 * len(gammas)), 3.2), sharey=True, squeeze=False)
    for ax, g in zip(axes[0], gammas):
        for _, r in tidy[tidy.gamma == g].sort_values(["column", "replica"]).iterrows():
            h = collapse_series(r.run_path)
            ls = "-" if r.column == big else "--"
            ax.plot(h.t, h.h_phase_over_h0, ls, color=f"C{int(r.replica)}", lw=1.0,
                    label=f"{r.column}, fill {int(r.replica) + 1} ({int(r.bodies)} bodies)")
        ax.axvspan(0, t_record, color="0.93", zorder=0)
        ax.axhline(0.5, color="0.6", lw=0.6, ls="--")
        ax.set_ylim(0, 1.1)
        ax.set_title(f"Γ = {g:g}", fontsize=9)
        ax.set_xlabel("t from the vibration start / s")
        ax.legend(frameon=False, fontsize=5.5)
    axes[0, 0].set_ylabel("h/h0 (phase-sampled)")
    fig.tight_layout()
    save_png(fig, out / "columns_h_t.png", dpi=130)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("big")
    ap.add_argument("small")
    ap.add_argument("--root", default=None)
    ap.add_argument("--t-record", type=float, default=None, help="common record, s of vibration")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    big, small = CampaignSpec.from_toml(args.big), CampaignSpec.from_toml(args.small)
    if big.f != small.f:
        ap.error(f"the two specs must share f, got {big.f:g} and {small.f:g} Hz")
    root = big.root(args.root)
    out = io.ensure_writable_dir(args.out, option="--out")
    if args.t_record is not None and not (np.isfinite(args.t_record) and args.t_record > 0):
        ap.error(f"argument --t-record: must be a number > 0 s, got {args.t_record:g}")
    t_record = args.t_record or min(shortest_record(s) for s in (big, small))
    io.write_csv(out / "columns_preparations.csv",
                 pd.concat([preparations(big, root), preparations(small, root)], ignore_index=True))
    tidy = pd.concat([collapses(s, root, t_record) for s in (big, small)], ignore_index=True)
    if tidy.empty or set(tidy.column) != {big.name, small.name}:
        print(json.dumps({"collapses": len(tidy), "note": "both columns need finished collapses"}))
        return 0
    io.write_csv(out / "columns_collapses.csv", for_writing(tidy))
    io.write_csv(out / "columns.csv", group_difference(tidy, big.name, small.name, by="column"))
    common = tidy[tidy.gamma.isin(set(tidy[tidy.column == big.name].gamma))]  # the same Gammas for both fits
    io.write_csv(out / "columns_activation.csv", activation(common, big.f, by="column"))
    figure(tidy, big.name, small.name, t_record, out)
    print(json.dumps({"collapses": len(tidy), "t_record": t_record, "out": str(out)}))
    return 0


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(main, Path(__file__).name))
