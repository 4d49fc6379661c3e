"""The shape study's DEM half against its Monte Carlo half.

Usage: python studies/shapes/dem_compare.py REPORT_DIR --mc docs/shapes --out DIR

REPORT_DIR is ``dem campaign report studies/shapes/dem_shapes.toml``'s output (its collapses.csv);
``--mc`` the Monte Carlo study's docs folder, whose {bent,c,z}/table.csv hold each family's sweep: each
DEM member is looked up there at its own parameter (the u at l/w 0.4 is the bent sweep's 90 degrees).
Writes into DIR:

- compare.csv: per family, the DEM column (fills, bodies, phi_f, <N>_DEM after the preparation; t50,
  tau, beta and floor at each Gamma, mean and sd over fills; the difference of <N>_DEM and of each t50
  from the u's with Welch's 95 % interval and p) beside the random contact model's rho_ent
  and <N> of the as-poured packing, each also as a ratio to the u, and the rank of each family by each
  measure (1 = the best entangler: the largest rho_ent, <N> or t50);
- compare.png: t50 at each Gamma and <N>_DEM against the Monte Carlo rho_ent, one point per fill.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from dem import io
from dem.errors import InputError
from postprocess.figures import pyplot, save_png
from postprocess.fits import welch_difference
from postprocess.reports import shape_family


def mc_members(collapses: pd.DataFrame, mc_dir: Path) -> pd.DataFrame:
    """The Monte Carlo sweep's row (rho_ent, its sd over replicas and se, <N>, phi_f) at each DEM member:
    u at l/w -> bent at 90 degrees and that l/w; bent<angle>; c<arc angle> (at the c sweep's own rod
    length, the u's at l/w 0.4); z at l/w (nearest grid point, within 0.01)."""
    rows = []
    for label, lw in sorted(set(zip(collapses["shape"], collapses.lw))):
        fam = shape_family(label)
        number = re.match(r"[a-z]+([0-9.]+)?", label).group(1)
        if fam in ("u", "bent"):
            t = pd.read_csv(mc_dir / "bent" / "table.csv")
            t = t[(t.angle == (90.0 if fam == "u" else float(number))) & np.isclose(t.lw, lw)]
            member = "l/w = %g" % lw if fam == "u" else f"angle = {float(number):g}, l/w = {lw:g}"
        elif fam == "c":
            t = pd.read_csv(mc_dir / "c" / "table.csv")
            t = t[t.arc_angle == float(number)]
            member = f"arc angle = {float(number):g}"
        elif fam == "z":
            t = pd.read_csv(mc_dir / "z" / "table.csv")
            t = t[np.abs(t.lw - lw) < 0.01]
            member = f"l/w = {lw:g}"
        else:
            continue
        if len(t) != 1:
            raise SystemExit(f"dem_compare: no single Monte Carlo row for the DEM member {label} (l/w {lw:g})")
        r = t.iloc[0]
        rows.append({"family": fam, "mc_member": member, "mc_rho_ent": r.rho_ent, "mc_rho_ent_sd": r.rho_ent_sd,
                     "mc_rho_ent_se": r.rho_ent_sd / np.sqrt(r.replicas), "mc_N": r.N_mean, "mc_phi_f": r.phi_f_mean})
    return pd.DataFrame(rows)


def samples(grp: pd.DataFrame) -> dict:
    """A family's per-run values of each DEM measure: ``N_dem`` per fill, ``t50_G<g>`` per collapse."""
    out = {"N_dem": grp.drop_duplicates("replica").N_mean_dem.to_numpy()}
    for g, at in grp.groupby("gamma"):
        out[f"t50_G{g:g}"] = at.t50.to_numpy()
    return out


def compare(collapses: pd.DataFrame, mc: pd.DataFrame) -> pd.DataFrame:
    """Per family (``collapses`` with its ``family`` column): the DEM column beside ``mc``'s members,
    and each DEM measure's difference from the u's (``<measure>_minus_u``, Welch 95 % interval ``_lo``,
    ``_hi`` and ``_p``)."""
    rows = []
    u_samples = samples(collapses[collapses.family == "u"]) if (collapses.family == "u").any() else {}
    for fam, grp in collapses.groupby("family"):
        fills = grp.drop_duplicates("replica")
        row = {"family": fam, "dem_shape": grp["shape"].iloc[0], "lw": float(grp.lw.iloc[0]),
               "fills": len(fills), "bodies": ", ".join(str(int(b)) for b in fills.bodies),
               "phi_f": fills.phi_f.mean(), "phi_f_sd": fills.phi_f.std(ddof=1),
               "N_dem": fills.N_mean_dem.mean(), "N_dem_sd": fills.N_mean_dem.std(ddof=1)}
        for g, at in grp.groupby("gamma"):
            key = f"G{g:g}"
            row.update({f"t50_{key}": at.t50.mean(), f"t50_sd_{key}": at.t50.std(ddof=1),
                        f"t50_censored_{key}": int(at.t50_censored.sum()),
                        f"tau_median_{key}": at.tau.median(), f"beta_median_{key}": at.beta.median(),
                        f"floor_median_{key}": at.floor.median(), f"collapsed_{key}": int(at.collapsed.sum()),
                        f"runs_{key}": len(at)})
        if fam != "u":
            for key, values in samples(grp).items():
                if key in u_samples:
                    w = welch_difference(values, u_samples[key])
                    row.update({f"{key}_minus_u": w["diff"], f"{key}_minus_u_lo": w["lo"],
                                f"{key}_minus_u_hi": w["hi"], f"{key}_minus_u_p": w["p"]})
        m = mc[mc.family == fam]
        if len(m):
            row.update(m.iloc[0].drop("family").to_dict())
        rows.append(row)
    out = pd.DataFrame(rows)
    u = out[out.family == "u"]
    measures = ["mc_rho_ent", "mc_N", "N_dem"] + [c for c in out.columns if re.fullmatch(r"t50_G[0-9.]+", c)]
    for col in measures:
        if col not in out:
            continue
        if len(u):
            out[f"{col}_over_u"] = out[col] / float(u[col].iloc[0])
        out[f"rank_{col}"] = out[col].rank(ascending=False, method="min")
    return out


def figure(collapses: pd.DataFrame, mc: pd.DataFrame, out: Path) -> None:
    plt = pyplot()

    rho = dict(zip(mc.family, mc.mc_rho_ent))
    gammas = sorted(set(collapses.gamma))
    fig, axes = plt.subplots(1, len(gammas) + 1, figsize=(3.4 * (len(gammas) + 1), 3.1))
    for k, fam in enumerate(sorted(set(collapses.family))):
        grp = collapses[collapses.family == fam]
        x = rho.get(fam, np.nan)
        for ax, g in zip(axes, gammas):
            at = grp[grp.gamma == g]
            ax.plot(np.full(len(at), x), at.t50, "o", color=f"C{k}", ms=5, label=fam)
        fills = grp.drop_duplicates("replica")
        axes[-1].plot(np.full(len(fills), x), fills.N_mean_dem, "s", color=f"C{k}", ms=5, label=fam)
    for ax, g in zip(axes, gammas):
        ax.set_ylabel(f"DEM t50 at Γ = {g:g} / s (phase-sampled)")
    axes[-1].set_ylabel("DEM ⟨N⟩ after the 20 s preparation")
    for ax in axes:
        ax.set_xlabel("Monte Carlo ρ_ent at the member / D⁻³")
    axes[-1].legend(frameon=False, fontsize=7)
    fig.tight_layout()
    save_png(fig, out / "compare.png", dpi=130)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report")
    ap.add_argument("--mc", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    table_path = Path(args.report) / "collapses.csv"
    if not table_path.is_file():
        raise InputError(f"report {args.report}: no collapses.csv (write it with `dem campaign report`)")
    collapses = pd.read_csv(table_path)
    collapses = collapses.assign(family=collapses["shape"].map(shape_family))
    mc = mc_members(collapses, Path(args.mc))
    out = io.ensure_writable_dir(args.out, option="--out")
    table = compare(collapses, mc)
    io.write_csv(out / "compare.csv", table)
    figure(collapses, mc, out)
    print(json.dumps({"families": len(table), "out": str(out)}))
    return 0


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(main, Path(__file__).name))
