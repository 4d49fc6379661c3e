"""The engines' A/B: the same LIGGGHTS-prepared columns collapsed in LIGGGHTS and in MuJoCo.

Usage: python studies/engines/ab.py [--root STORE] [--out docs/dem-engines/ab]

Every spec studies/engines/ab_*.toml collapses in MuJoCo the preparations of its LIGGGHTS twin (the
same spec with ``engine = "liggghts"`` and no collapse overrides: the Delta(l/w) campaign's runs at
that l/w).  Writes into OUT:
- collapses.csv: every finished collapse of both engines, once (phase-sampled h, refitted), with its engine
  and, for MuJoCo, the shares of contacts at the Coulomb limit and the overlaps at import;
- pairs.csv: one row per fill and Gamma that both engines collapsed: t50, tau, beta, the floor, h at
  the end of the record and h0, LIGGGHTS beside MuJoCo;
- activation.csv: per campaign, Delta through the origin and the free-intercept Delta' (from t50 and
  from tau) with 95 % intervals, censored runs as lower bounds;
- h_curves.png: h/h0 against t, one panel per Gamma, both engines, one line per fill.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from dem import io
from dem.campaign.spec import CampaignSpec
from dem.errors import InputError
from postprocess.campaign_data import finished, tidy_table
from postprocess.collapse import load_collapse
from postprocess.figures import pyplot, save_png
from postprocess.reports import activation, for_writing

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
#: the fitted quantities put side by side in pairs.csv
PAIRED = ("t50", "t50_censored", "t50_data", "tau_fit", "beta", "floor", "h_end_over_h0", "h0", "sim_seconds",
          "core_s_per_sim_s")


def twin(spec: CampaignSpec) -> CampaignSpec:
    """The LIGGGHTS campaign whose preparations (and collapses) a MuJoCo spec's are set against."""
    return replace(spec, name=f"{spec.name}-liggghts", engine="liggghts", engine_settings={}, collapse_overrides={})


def specs() -> list[CampaignSpec]:
    """The A/B specs (MuJoCo), by name."""
    return sorted((CampaignSpec.from_toml(p) for p in HERE.glob("ab_*.toml")), key=lambda s: s.name)


def mujoco_fields(spec: CampaignSpec, root: Path) -> pd.DataFrame:
    """Per finished MuJoCo collapse: the Coulomb-limit shares (when recorded) and the overlaps at import."""
    rows = []
    for run in finished(spec, root, "collapse"):
        res = run.result
        row = {"campaign": spec.name, "replica": run.replica, "gamma": run.gamma}
        imp = (res.get("overlaps") or {}).get("import", {}).get("staple", {})
        row["overlap_import_max_over_r"] = imp.get("max_over_r", np.nan)
        row["overlap_import_median_over_r"] = imp.get("median_over_r", np.nan)
        row["h0_over_prep"] = res["h0"] / res["h0_prep"] if res.get("h0_prep") else np.nan
        for kind, share in (res.get("coulomb") or {}).items():
            row[f"coulomb_{kind}_at_limit"] = share.get("at_limit_share", np.nan)
            row[f"coulomb_{kind}_above_limit"] = share.get("above_limit_share", np.nan)
        rows.append(row)
    return pd.DataFrame(rows)


def collect(root: Path) -> tuple[pd.DataFrame, float]:
    """(every finished collapse of both engines, f)."""
    tables, seen, f = [], set(), None
    for spec in specs():
        f = spec.f if f is None else f
        for camp in (twin(spec), spec):
            if camp.name in seen:
                continue
            seen.add(camp.name)
            t = tidy_table(camp, root)
            if len(t):
                t = t.assign(engine=camp.engine, settings=camp.settings())
                if camp.engine == "mujoco":
                    extra = mujoco_fields(camp, root)
                    t = t.merge(extra, on=["campaign", "replica", "gamma"], how="left")
                tables.append(t)
    if not tables:
        raise InputError(f"{root}: no finished collapses of the A/B specs (run studies/engines/ab_*.toml first)")
    return pd.concat(tables, ignore_index=True), f or 30.0


def pairs(coll: pd.DataFrame) -> pd.DataFrame:
    """LIGGGHTS beside MuJoCo, per MuJoCo campaign, l/w, fill and Gamma that both collapsed."""
    ligg = coll[coll.engine == "liggghts"]
    rows = []
    for _, m in coll[coll.engine == "mujoco"].iterrows():
        l = ligg[np.isclose(ligg.lw, m.lw) & (ligg.replica == m.replica) & np.isclose(ligg.gamma, m.gamma)]
        if l.empty:
            continue
        l = l.iloc[0]
        row = {"campaign": m.campaign, "lw": m.lw, "replica": m.replica, "gamma": m.gamma}
        for key in PAIRED:
            if key in coll:
                row[f"{key}_liggghts"], row[f"{key}_mujoco"] = l[key], m[key]
        rows.append(row)
    return pd.DataFrame(rows)


def curves_figure(coll: pd.DataFrame, out: Path) -> Path:
    """h/h0 against t, one panel per Gamma: LIGGGHTS and each MuJoCo campaign, a line per fill."""
    plt = pyplot()
    gammas = sorted(coll.gamma.unique())
    fig, axes = plt.subplots(1, len(gammas), figsize=(4.2 * len(gammas), 3.6), sharey=True, squeeze=False)
    runs = coll.drop_duplicates("run_dir").assign(
        label=lambda t: np.where(t.engine == "liggghts", "LIGGGHTS", t.campaign))  # the twins share their runs
    colours = {name: f"C{k}" for k, name in enumerate(dict.fromkeys(runs.label))}
    for ax, g in zip(axes[0], gammas):
        for _, r in runs[np.isclose(runs.gamma, g)].iterrows():
            h, _ = load_collapse(r.run_path, "phase")
            ax.plot(h.t, h.h_phase_over_h0, color=colours[r.label], ls=("-", "--", ":")[int(r.replica) % 3], lw=1.2,
                    label=f"{r.label}, fill {int(r.replica) + 1}")
        ax.axhline(0.5, color="0.6", lw=0.6)
        ax.set_title(f"Γ = {g:g}")
        ax.set_xlabel("t / s")
    axes[0][0].set_ylabel("h / h0 (phase-sampled)")
    axes[0][-1].legend(fontsize=7, loc="upper right")
    fig.suptitle(f"The same LIGGGHTS-prepared columns (l/w = {', '.join(f'{x:g}' for x in sorted(coll.lw.unique()))}), "
                 "collapsed in LIGGGHTS and in MuJoCo", fontsize=10)
    fig.tight_layout()
    return save_png(fig, out / "h_curves.png")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=str(REPO / "runs" / "delta_lw"), help="the run store (default runs/delta_lw)")
    ap.add_argument("--out", default=str(REPO / "docs" / "dem-engines" / "ab"), help="output directory")
    args = ap.parse_args(argv)
    try:
        root = Path(args.root)
        if not root.is_dir():
            raise InputError(f"--root {root}: no such store")
        coll, f = collect(root)
        out = io.ensure_writable_dir(args.out, option="--out")
        io.write_csv(out / "collapses.csv", for_writing(coll.drop_duplicates("run_dir")))  # each run once
        io.write_csv(out / "pairs.csv", pairs(coll))
        act = activation(coll, f, by="campaign")
        io.write_csv(out / "activation.csv", act.merge(coll.groupby("campaign", sort=False).engine.first().reset_index()))
        curves_figure(coll, out)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{coll.run_dir.nunique()} collapses -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
