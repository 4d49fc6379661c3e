"""Fidelity study II, contact level: statistics of the contact records of collapse runs.

Usage: python studies/fidelity2/contacts.py RUN_DIR... --out DIR

Each RUN_DIR is a collapse run made with a contact record (`dem column collapse
--contact-windows ... --contact-every N`, or `--tube-removal kept` for the continued in-tube
preparation).  Per run and window: the share of sphere contacts and of body-body contacts at
the Coulomb limit, the handover rate, the impact overlaps delta/r; into DIR/contacts.csv (with
--series also h/h0 and <N> at every frame, DIR/contacts_series.csv), with
figures contacts_overlap.png (the distribution of the impact overlaps) and contacts_windows.png
(the shares and rates against the window's time).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from dem import io
from dem.liggghts.specs import spec_of_record
from dem.store import RunDir
from postprocess.campaign_data import frame_times, mean_entanglement, template
from postprocess.collapse import collapse_series
from postprocess.contacts import ContactStatistics, contact_files, read_contact_dump
from postprocess.figures import pyplot, save_png


def prepared_spec(run_dir: Path):
    """The ColumnSpec of a collapse run's preparation (its params.json)."""
    return spec_of_record(io.read_json(run_dir.parent / "params.json")["spec"])


def run_label(params: dict, prep) -> str:
    """E.g. "Γ = 2, in tube (continued preparation), after 0.3 s of shaking" (``prep``: the
    preparation's ColumnSpec)."""
    kind = "in tube (continued preparation)" if params["tube_removal"] == "kept" else "free-standing"
    return f"Γ = {params['gamma']:g}, {kind}, after {prep.t_prep:g} s of shaking"


def analyse_run(run_dir: Path):
    params = io.read_json(run_dir / "params.json")
    prep = prepared_spec(run_dir)
    label = run_label(params, prep)
    tm = io.read_json(run_dir / "timing.json")
    mat = prep.material
    radius = prep.section_thickness * prep.D / 2
    every = int(params["contacts"]["every"])
    files = contact_files(run_dir)
    steps = np.array([int(p.stem.split("_")[-1]) for p in files])
    t = (steps - tm["t0_step"]) * tm["dt"]
    rows, overlaps = [], []
    for start, length in params["contacts"]["windows"]:
        sel = [f for f, tt in zip(files, t) if start - 1e-9 <= tt <= start + length + 1e-9]
        if not sel:
            continue
        cs = ContactStatistics(mat.friction, radius, mat.youngs, mat.poisson, every, tm["dt"]).compute(
            read_contact_dump(f) for f in sel)
        rows.append({"run": run_dir.name, "label": label, "gamma": params["gamma"],
                     "tube": params["tube_removal"], "window_start": start, "window_length": length,
                     "friction": mat.friction, "youngs": mat.youngs, **cs.summary()})
        overlaps.append((label, start, cs.impact_overlap))
    return rows, overlaps


def figures(table: pd.DataFrame, overlaps, out: Path) -> None:
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(5, 3.5))
    bins = np.geomspace(1e-4, 0.5, 50)
    for k, label in enumerate(dict.fromkeys(lab for lab, _, _ in overlaps)):
        vals = np.concatenate([v for lab, _, v in overlaps if lab == label])
        ax.hist(vals, bins=bins, histtype="step", density=True, color=f"C{k}",
                label=f"{label}: median {np.median(vals):.3f}, p99 {np.percentile(vals, 99):.3f}")
    ax.set_xscale("log")
    ax.set_xlabel(r"largest overlap of a sphere contact, $\delta/r$")
    ax.set_ylabel("density")
    ax.legend(frameon=False, fontsize=6)
    fig.tight_layout()
    save_png(fig, out / "contacts_overlap.png", dpi=130)

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    for k, (label, g) in enumerate(table.groupby("label", sort=False)):
        x = g.window_start + g.window_length / 2
        axes[0].plot(x, g.coulomb_fraction_bodies, "o-", color=f"C{k}", label=label)
        axes[0].plot(x, g.coulomb_fraction, "s:", color=f"C{k}", ms=3)
        axes[1].plot(x, g.handover_rate_per_s, "o-", color=f"C{k}", label=label)
        axes[2].plot(x, g.impact_overlap_p99, "o-", color=f"C{k}", label=label)
    axes[0].set_ylabel("share at the Coulomb limit\n(o bodies, s sphere contacts)")
    axes[1].set_ylabel("handovers per s of body contact")
    axes[2].set_ylabel(r"99th percentile of impact $\delta/r$")
    for ax in axes:
        ax.set_xlabel("t from the start of the vibration / s")
    axes[0].legend(frameon=False, fontsize=6)
    fig.tight_layout()
    save_png(fig, out / "contacts_windows.png", dpi=130)


def frame_series(run_dir: Path) -> pd.DataFrame:
    """h/h0 (phase-sampled) and <N> (pose fit, then the Monte Carlo kernel) at each frame of a
    run, against t from the start of its vibration: for a kept tube, the preparation going on."""
    tm = io.read_json(run_dir / "timing.json")
    prep = prepared_spec(run_dir)
    label = run_label(io.read_json(run_dir / "params.json"), prep)
    N_prepared = RunDir(run_dir.parent).result().get("N_mean_dem")
    h = collapse_series(run_dir)
    shape, tmpl = prep.shape, template(run_dir)
    rows = [{"run": run_dir.name, "label": label, "t": t,
             "h_phase_over_h0": float(np.interp(t, h.t, h.h_phase_over_h0)),
             "N_mean": mean_entanglement(vtu, shape, tmpl), "N_prepared": N_prepared}
            for t, vtu in frame_times(run_dir, "frames/f_*.vtu", tm["t0_step"], tm["dt"])]
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dirs", nargs="+")
    ap.add_argument("--out", required=True)
    ap.add_argument("--series", action="store_true",
                    help="also h/h0 and <N> at every frame of each run (contacts_series.csv)")
    args = ap.parse_args(argv)
    out = io.ensure_writable_dir(args.out, option="--out")
    rows, overlaps = [], []
    for d in args.run_dirs:
        r, o = analyse_run(Path(d))
        rows += r
        overlaps += o
    table = pd.DataFrame(rows)
    io.write_csv(out / "contacts.csv", table)
    figures(table, overlaps, out)
    if args.series:
        io.write_csv(out / "contacts_series.csv", pd.concat([frame_series(Path(d)) for d in args.run_dirs]))
    print(json.dumps({"windows": len(table), "out": str(out)}))
    return 0


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(main, Path(__file__).name))
