"""Tabulate the factor study's collapses (studies/dem_factors_quick.sh) as Markdown and CSV.

    python studies/summarise_factors.py runs/factors docs/dem-factors
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

DEFAULTS = {"youngs": 1e7, "friction": 0.5, "wall_friction": 0.5, "tube_friction": 0.5, "spacing": 1.0}


def label(spec: dict) -> str:
    parts = []
    mat = spec["material"]
    for key in ("youngs", "friction", "wall_friction", "tube_friction"):
        if mat[key] != DEFAULTS[key]:
            parts.append(f"{key}={mat[key]:g}")
    if spec["spacing"] != DEFAULTS["spacing"]:
        parts.append(f"spacing={spec['spacing']:g} D")
    return ", ".join(parts) or "baseline"


def main(root: str, out: str) -> None:
    from dem.store import RunDir
    from postprocess.collapse import fit_arrhenius
    from postprocess.reports import run_cost_seconds

    rows = []
    for prep in sorted(Path(root).glob("prep-*")):
        p = RunDir(prep).result("column.restart")  # finished preparations only, their outputs checked
        if p is None:
            continue
        spec = RunDir(prep).params()["spec"]
        for c in sorted(prep.glob("collapse-*/result.json")):
            r = RunDir(c.parent).result("h.csv")
            if r is None:
                continue
            rows.append({
                "setting": label(spec), "gamma": r["gamma"], "t50": r["t50"], "tau": r["tau"],
                "tau_fit": r["tau_fit"], "beta": r["beta"], "floor": r["floor"], "model": r["model"],
                "censored": r["tau_censored"], "h_end": None, "bodies": p["bodies"], "phi_f": p["phi_f"],
                "phi_vp": p["phi_f"] * p["v_p"] / p["v_clump"], "h0_mm": 1e3 * p["column_height"],
                "N_dem": p["N_mean_dem"], "prep_wall_s": run_cost_seconds(p), "collapse_wall_s": run_cost_seconds(r),
                "sim_s": r["sim_seconds"], "stopped_early": r.get("stopped_early"),
            })
            h = pd.read_csv(c.parent / "h.csv")
            rows[-1]["h_end"] = float(h.h_over_h0.iloc[-1])
    table = pd.DataFrame(rows)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "collapses.csv", index=False, float_format="%.6g")
    lines = ["| setting | Γ | t50 / s | τ / s (fit) | β | floor | model | h/h0 at end | bodies | h0 / mm | φ_f (clump mass) "
             "| φ with v_p | ⟨N⟩ DEM | wall s (prep, collapse) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    fmt = lambda v, f=".2f": "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:{f}}"
    for _, r in table.iterrows():
        tau = fmt(r.tau_fit) + (" (censored)" if r.censored else "")
        lines.append(f"| {r.setting} | {r.gamma:g} | {fmt(r.t50)} | {tau} | {fmt(r.beta)} | {fmt(r.floor)} | "
                     f"{r.model} | {fmt(r.h_end)} | {r.bodies} | {r.h0_mm:.1f} | {fmt(r.phi_f, '.3f')} | "
                     f"{fmt(r.phi_vp, '.3f')} | {fmt(r.N_dem)} | "
                     f"{r.prep_wall_s:.0f}, {r.collapse_wall_s:.0f} |")
    lines += ["", "| setting | apparent Δ from t50, ln(f t50) = Δ/Γ, 95 % CI | free intercept: slope Δ' | "
              "t50(Γ=2)/t50(Γ=3) |", "|---|---|---|---|"]
    for setting, g in table.groupby("setting", sort=False):
        ok = g.dropna(subset=["t50"])
        d = free = "—"
        if len(ok) >= 2:
            arr = fit_arrhenius(ok.gamma, ok.t50, 30.0)
            fit = arr["delta"]
            d = f"{fit.value:.2f} [{fit.ci_low:.2f}, {fit.ci_high:.2f}] (n = {len(ok)})"
            if "free" in arr:
                s = arr["free"]["delta"]
                free = f"{s.value:.2f} [{s.ci_low:.2f}, {s.ci_high:.2f}]"
            else:
                x = 1 / ok.gamma.to_numpy()
                y = np.log(30.0 * ok.t50.to_numpy())
                free = f"{(y[1] - y[0]) / (x[1] - x[0]):.2f} (two points)"
        t2 = ok[ok.gamma == 2.0].t50
        t3 = ok[ok.gamma == 3.0].t50
        ratio = f"{t2.iloc[0] / t3.iloc[0]:.2f}" if len(t2) and len(t3) else "—"
        lines.append(f"| {setting} | {d} | {free} | {ratio} |")
    (out / "collapses.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(lambda: main(*sys.argv[1:3]) or 0, Path(__file__).name))
