"""The packing algorithm's interpretations, side by side.

The paper leaves room for interpretation: the insertion-box height, the
steady-state rule, what "average pile height" means, and whether moves may
rotate.  This study runs each documented variant at a few l/w and tabulates
phi_f (both pile-height definitions), the bulk-slab fraction and <N>.
"""
from __future__ import annotations

import json

import numpy as np
import pandas as pd

from . import checks, io
from .sweep import execute, load_if_valid, lw_key, pack_params, pack_task

#: (name, description, packing options).  The first is the paper as written.
VARIANTS = [
    ("paper", "as written: translations of D/10 downwards, 52 D cube, tol 0.01 D per 50 sweeps", {}),
    ("strict", "stricter steady state: tol 0.001 D per 200 sweeps", {"block": 200, "tol": 0.001}),
    ("tall", "taller insertion box: 104 D", {"height": 104.0}),
    ("walls", "hard lateral walls instead of periodic boundaries", {"periodic": False}),
    ("rotate", "moves also rotate, up to 0.05 rad about a random axis", {"rotate": 0.05}),
    ("rotate-strict", "rotation moves and the stricter steady state",
     {"rotate": 0.05, "block": 200, "tol": 0.001}),
]


def run_variants(out, lws=(0.144, 0.34, 0.72), replicas: int = 2, seed: int = 0, jobs: int | None = None,
                 progress: bool = True) -> pd.DataFrame:
    """Run (or resume) every variant at every l/w; returns the table."""
    seed, jobs, replicas = checks.seed(seed), checks.jobs(jobs), checks.count("replicas", replicas, maximum=1000)
    out = io.ensure_writable_dir(out)
    points = io.ensure_writable_dir(out / "points")
    tasks, done = [], []
    for name, _, opts in VARIANTS:
        spec = json.loads(json.dumps({"D": 1.0, "W": 14.0, "seed": seed, "packing": opts}))
        for lw in lws:
            for r in range(replicas):
                path = points / f"{name}_{lw_key(lw):07d}_r{r}.json"
                rec = load_if_valid(path, pack_params(lw, r, spec))
                if rec:
                    done.append((name, rec))
                else:
                    tasks.append((_named_pack_task, (name, lw, r, spec, str(path))))
    done += execute(tasks, jobs, progress, reused=len(done), desc="mc variants")
    rows = []
    for name, desc, _ in VARIANTS:
        for lw in lws:
            recs = [rec for n, rec in done if n == name and rec["lw"] == lw]
            row = {"variant": name, "lw": lw, "replicas": len(recs), "description": desc}
            for key in ("n_particles", "phi_f", "phi_f_surface", "phi_bulk", "N_mean", "sweeps", "seconds"):
                vals = np.array([rec[key] for rec in recs], float)
                row[key] = float(vals.mean())
                row[key + "_sd"] = float(vals.std(ddof=1)) if len(vals) > 1 else float("nan")
            row["converged"] = all(rec["converged"] for rec in recs)
            rows.append(row)
    table = pd.DataFrame(rows)
    io.write_csv(out / "variants.csv", table)
    io.write_text(out / "variants.md", markdown_table(table))
    return table


def _named_pack_task(name, lw, replica, spec, path):
    return name, pack_task(lw, replica, spec, path)


def markdown_table(table: pd.DataFrame) -> str:
    """The variants table as Markdown (mean ± sd over replicas)."""
    lines = ["| variant | l/w | N particles | phi_f (2<z>) | phi_f (surface) | phi bulk | <N> | sweeps | s/packing |",
             "|---|---|---|---|---|---|---|---|---|"]
    for _, r in table.iterrows():
        def pm(k, fmt=".4f"):
            sd = r[k + "_sd"]
            return f"{r[k]:{fmt}} ± {sd:{fmt}}" if np.isfinite(sd) else f"{r[k]:{fmt}}"
        lines.append(f"| {r.variant} | {r.lw:g} | {pm('n_particles', '.0f')} | {pm('phi_f')} | {pm('phi_f_surface')} | "
                     f"{pm('phi_bulk')} | {pm('N_mean', '.2f')} | {r.sweeps:.0f} | {r.seconds:.1f} |")
    legend = ["", "Variants:", ""] + [f"- **{n}**: {d}" for n, d, _ in VARIANTS]
    return "\n".join(lines + legend) + "\n"
