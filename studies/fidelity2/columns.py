"""Fidelity study II, item 2: the experiment's column against the quick column at the same settings.

Usage: python studies/fidelity2/columns.py BIG.toml SMALL.toml [--root STORE] [--t-record S] --out DIR

The two specs share item 1's protocol (20 s preparation at Gamma 2 to the target height, the quick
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
from analyse import surface_share

from dem import io
from dem.campaign import CampaignSpec, campaign_status
from postprocess.figures import pyplot, save_png
from postprocess.fits import welch_difference
from postprocess.reports import collapse_table, run_cost_seconds, shape_table

MEASURES = ("t50", "tau_fit", "beta", "floor", "h_end_over_h0")


def common_record(spec: CampaignSpec) -> float:
    """The shortest record (s of vibration) that ``spec`` asks for at any Gamma."""
    lw, shape = spec.particles()[0]
    column = spec.column(lw, 0, shape)
    return min(spec.record(g, column) for g in spec.gammas)


def preparation_rows(spec: CampaignSpec, root: Path) -> list[dict]:
    """One row per finished preparation of ``spec``."""
    rows = []
    for row in campaign_status(spec, root):
        if row["kind"] != "prepare" or row["state"] != "done":
            continue
        d = Path(row["run_dir"])
        res = io.read_json(d / "result.json")
        cs = spec.column(row["lw"], row["replica"])
        rows.append({
            "column": spec.name, "replica": row["replica"], "seed": cs.seed,
            "tube_mm": 1e3 * cs.tube_diameter, "bodies": res["bodies"], "topups": res.get("topups"),
            "column_height_mm": 1e3 * res["column_height"], "target_mm": 1e3 * res["column_height_target"],
            "aspect_ratio": res.get("aspect_ratio"), "phi_f": res["phi_f"], "N_mean_dem": res["N_mean_dem"],
            "surface_share": surface_share(d / "column.vtu", cs, res["column_height"]),
            "sim_seconds": res["sim_seconds"], "wall_seconds": run_cost_seconds(res),
        })
    return rows


def collapses(spec: CampaignSpec, root: Path, t_record: float) -> pd.DataFrame:
    """:func:`collapse_table` of ``spec``'s finished collapses, fitted on [0, t_record] s."""
    done = [r for r in campaign_status(spec, root) if r["kind"] == "collapse" and r["state"] == "done"]
    if not done:
        return pd.DataFrame()
    tidy = collapse_table(done, spec.name, t_record=t_record)
    tidy["h_end_over_h0"] = tidy.h_end / tidy.h0
    tidy["core_s_per_sim_s"] = tidy.wall_seconds / tidy.sim_seconds
    return tidy.rename(columns={"campaign": "column"})


def fill_stats(rows: pd.DataFrame, measures=MEASURES) -> dict:
    """``{measure}_mean`` and ``{measure}_sd`` over the fills in ``rows`` (the t50s: the
    uncensored fills only)."""
    out = {}
    for m in measures:
        v = (rows[~rows.t50_censored][m] if m.startswith("t50") else rows[m]).dropna().astype(float)
        out[f"{m}_mean"] = float(v.mean()) if len(v) else np.nan
        out[f"{m}_sd"] = float(v.std(ddof=1)) if len(v) > 1 else np.nan
    return out


def summary(tidy: pd.DataFrame, big: str, small: str) -> pd.DataFrame:
    """Per Gamma of the big column, each column's mean and sd over its fills of each measure
    (t50: the uncensored runs only, and how many are censored), and the big column minus the small
    with Welch's 95 % interval."""
    rows = []
    for g in sorted(set(tidy[tidy.column == big].gamma)):
        at = tidy[tidy.gamma == g]
        row = {"gamma": g}
        for name in (big, small):
            col = at[at.column == name]
            row[f"{name}_fills"] = len(col)
            row[f"{name}_t50_censored"] = int(col.t50_censored.sum())
            row.update({f"{name}_{k}": v for k, v in fill_stats(col).items()})
        for m in MEASURES:
            a = at[(at.column == big) & ~(at.t50_censored if m == "t50" else False)][m].dropna().astype(float)
            b = at[(at.column == small) & ~(at.t50_censored if m == "t50" else False)][m].dropna().astype(float)
            w = welch_difference(a, b)
            row.update({f"{m}_diff": w["diff"], f"{m}_diff_lo": w["lo"], f"{m}_diff_hi": w["hi"], f"{m}_diff_p": w["p"]})
        rows.append(row)
    return pd.DataFrame(rows)


def activation(tidy: pd.DataFrame, f: float) -> pd.DataFrame:
    """Per column, :func:`shape_table`'s activation fits on the common window: Delta' from t50
    (``slope_t50``, free intercept), Delta through the origin (``delta_t50``) and Delta' from the
    fitted tau (``slope_tau``), each with its 95 % interval; censored runs count as lower bounds."""
    keep = ["collapses", "censored_t50", "slope_t50", "slope_t50_lo", "slope_t50_hi", "delta_t50",
            "delta_t50_lo", "delta_t50_hi", "slope_tau", "slope_tau_lo", "slope_tau_hi"]
    rows = [{"column": name, **shape_table(col, f).iloc[0][keep].to_dict()} for name, col in tidy.groupby("column", sort=False)]
    return pd.DataFrame(rows)


def figure(tidy: pd.DataFrame, big: str, small: str, t_record: float, out: Path) -> None:
    """h/h0 (phase-sampled) against t at each Gamma of the big column: the big column solid, the
    small dashed, one colour per fill; the records are shown whole, the fits' window is shaded."""
    plt = pyplot()

    from postprocess.collapse import collapse_series

    gammas = sorted(set(tidy[tidy.column == big].gamma))  # where the two can be compared
    fig, axes = plt.subplots(1, len(gammas), figsize=(max(4.8, 3.4 * len(gammas)), 3.2), sharey=True, squeeze=False)
    for ax, g in zip(axes[0], gammas):
        for _, r in tidy[tidy.gamma == g].sort_values(["column", "replica"]).iterrows():
            h = collapse_series(r.run_dir)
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
    t_record = args.t_record or min(common_record(s) for s in (big, small))
    io.write_csv(out / "columns_preparations.csv",
                 pd.DataFrame(preparation_rows(big, root) + preparation_rows(small, root)))
    tidy = pd.concat([collapses(s, root, t_record) for s in (big, small)], ignore_index=True)
    if tidy.empty or set(tidy.column) != {big.name, small.name}:
        print(json.dumps({"collapses": len(tidy), "note": "both columns need finished collapses"}))
        return 0
    io.write_csv(out / "columns_collapses.csv", tidy.drop(columns=["run_dir"]))
    io.write_csv(out / "columns.csv", summary(tidy, big.name, small.name))
    common = tidy[tidy.gamma.isin(set(tidy[tidy.column == big.name].gamma))]  # the same Gammas for both fits
    io.write_csv(out / "columns_activation.csv", activation(common, big.f))
    figure(tidy, big.name, small.name, t_record, out)
    print(json.dumps({"collapses": len(tidy), "t_record": t_record, "out": str(out)}))
    return 0


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(main, Path(__file__).name))
