"""How the collapse fit depends on the end of the fit window.

Refits every finished collapse of the given campaigns (from their h.csv, no
LIGGGHTS) on windows that end at 1.0, 1.5, 2.0 s and the full record, and
prints the medians of tau, beta, the floor and t50 per window as a Markdown
table.  Usage: python studies/fidelity/fit_window.py SPEC.toml ... > table.md
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from dem.campaign import CampaignSpec, collect_results
from postprocess.collapse import collapse_fit, load_collapse


def main(paths: list[str]) -> None:
    rows = []
    for path in paths:
        spec = CampaignSpec.from_toml(path)
        for _, run in collect_results(spec, spec.root()).iterrows():
            h, _ = load_collapse(run.run_path)
            for end in (1.0, 1.5, 2.0, np.inf):
                fit = collapse_fit(h[h.t <= end])
                rows.append({"campaign": spec.name, "gamma": run.gamma, "window": end, "model": fit["model"],
                             "tau": fit["tau_fit"], "beta": fit["beta"], "floor": fit["floor"], "t50": fit["t50"]})
    t = pd.DataFrame(rows)
    print("| campaign | Γ | window end / s | runs | floor model chosen | τ / s | β | floor | t50 / s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (c, g, w), gg in t.groupby(["campaign", "gamma", "window"]):
        floor = gg.floor.dropna()
        print(f"| {c} | {g:g} | {'full' if np.isinf(w) else f'{w:g}'} | {len(gg)} | {int((gg.model == 'floor').sum())} | "
              f"{gg.tau.median():.2f} | {gg.beta.median():.2f} | "
              f"{floor.median():.2f} | {gg.t50.dropna().median():.2f} |" if len(floor) else
              f"| {c} | {g:g} | {'full' if np.isinf(w) else f'{w:g}'} | {len(gg)} | 0 | {gg.tau.median():.2f} | "
              f"{gg.beta.median():.2f} | — | {gg.t50.dropna().median():.2f} |")


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(lambda: main(sys.argv[1:]) or 0, Path(__file__).name))
