"""The slow stage after the slump: the creep rate -d(h/h0)/dt per run.

For every finished collapse of the given campaigns (from h.csv, no LIGGGHTS):
the least-squares slope of h/h0 against t over a late window (1.5-2.33 s,
and 4-8.33 s where the record is that long), then the Arrhenius slope of
ln(rate) against 1/Gamma (rate ~ exp(-Delta_creep / Gamma)) with a 95 % t
interval, over all Gamma and over Gamma >= 1.2.  Markdown on stdout.
Usage: python studies/fidelity/creep.py SPEC.toml ...
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from dem.campaign import CampaignSpec, collect_results
from postprocess.collapse import load_collapse
from postprocess.fits import linear_fit

WINDOWS = ((1.5, 2.33), (4.0, 8.33))


def creep_rate(h, lo: float, hi: float) -> float | None:
    m = (h.t >= lo) & (h.t <= hi)
    if m.sum() < 10 or h.t.max() < hi - 0.05:
        return None
    return float(-np.polyfit(h.t[m], h.h_over_h0[m], 1)[0])


def main(paths: list[str]) -> None:
    gam, rate = [], []
    print("| campaign | Γ | replica | creep 1.5–2.33 s / (h0/s) | creep 4–8.33 s / (h0/s) |")
    print("|---|---|---|---|---|")
    for path in paths:
        spec = CampaignSpec.from_toml(path)
        for _, run in collect_results(spec, spec.root()).sort_values(["gamma", "replica"]).iterrows():
            h, _ = load_collapse(run.run_path)
            r = [creep_rate(h, lo, hi) for lo, hi in WINDOWS]
            print(f"| {spec.name} | {run.gamma:g} | {run.replica} | "
                  + " | ".join("—" if v is None else f"{v:.4f}" for v in r) + " |")
            if r[0] is not None and r[0] > 0:
                gam.append(run.gamma)
                rate.append(r[0])
    g, y = np.array(gam), np.log(rate)
    for sel, label in ((g > 0, "all Γ"), (g >= 1.2, "Γ ≥ 1.2")):
        if sel.sum() >= 3 and len(np.unique(g[sel])) >= 2:
            slope = linear_fit(1 / g[sel], y[sel]).slope
            print(f"\nΔ_creep ({label}, 1.5–2.33 s, {sel.sum()} runs): {-slope.value:.2f} "
                  f"[{-slope.ci_high:.2f}, {-slope.ci_low:.2f}]")


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(lambda: main(sys.argv[1:]) or 0, Path(__file__).name))
