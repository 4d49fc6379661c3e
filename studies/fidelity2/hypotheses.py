"""Fidelity study II: each hypothesis against the study's protocol on the same packings.

Usage: python studies/fidelity2/hypotheses.py BASE.toml HYP.toml... [--root STORE] --out DIR

The hypothesis specs differ from BASE (the protocol, protocol.toml) only by ``[collapse_overrides]``:
their collapses restart BASE's preparations.  Each hypothesis collapse is paired with BASE's
collapse of the same fill at the same Gamma, whose h(t) is cut to the hypothesis's record (s of
vibration) and refitted, so that both fits see the same window.  Everything is the phase-sampled
series (h_phase, the experiment's).

Writes into DIR:
- hypotheses.csv: one row per pair: t50 (fitted curve; t50_data: the data's first crossing), tau, beta, floor, h/h0 at 1, 3 and 10 s, the creep per
  cycle after 2 s (h0 per 100 cycles), f t50 and f tau (cycles), the hypothesis's and BASE's;
- hypotheses_summary.csv: per hypothesis and Gamma, the pairs' mean t50 ratio and h(10 s) difference;
- hypotheses_delta.csv: per hypothesis and fill, Delta' from t50 at the lowest and highest Gamma;
- hypotheses_h_t.png: h/h0 against t, hypothesis against BASE; hypotheses_cycles.png: the
  frequencies against cycles f t and against t.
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
from postprocess.collapse import collapse_fit, collapse_series
from postprocess.figures import pyplot, save_png
from postprocess.reports import run_cost_seconds

SERIES = "h_phase_over_h0"
TIMES = (1.0, 3.0, 10.0)  # s of vibration at which h/h0 is tabled


def collapse_runs(spec: CampaignSpec, root: Path) -> dict:
    """{(replica, gamma): FinishedRun} of the spec's finished collapses."""
    return {(r.replica, r.gamma): r for r in finished(spec, root, "collapse")}


def measures(h: pd.DataFrame, f: float, t_record: float) -> dict:
    """Fit and read the phase-sampled h/h0 over [0, t_record] s of vibration (``f``: Hz)."""
    h = h[h.t <= t_record + 1e-9]
    fit = collapse_fit(h, "phase")
    y = h[SERIES].to_numpy()
    out = {"t50": fit["t50"], "t50_data": fit["t50_data"], "tau": fit["tau"], "tau_fit": fit["tau_fit"], "beta": fit["beta"],
           "floor": fit["floor"], "model": fit["model"], "t_record": fit["t_record"]}
    for t in TIMES:
        # h/h0 at t, or the level it was stopped at (< 0.25) when the run ended earlier
        out[f"h_{t:g}s"] = float(np.interp(t, h.t, y)) if t <= h.t.max() + 1e-9 else float(y[-1])
    late = h[(h.t >= 2.0)]
    if len(late) >= 5:  # creep per cycle after the first slump: a line through h/h0 against cycles
        slope = np.polyfit(late.t * f, late[SERIES], 1)[0]
        out["creep_per_100_cycles"] = float(100 * slope)
    else:
        out["creep_per_100_cycles"] = float("nan")
    out["f_t50"] = None if fit["t50"] is None else f * fit["t50"]
    out["f_tau"] = None if fit["tau"] is None else f * fit["tau"]
    return out


def pairs(base: CampaignSpec, hyps: list[CampaignSpec], root: Path) -> pd.DataFrame:
    base_runs = collapse_runs(base, root)
    rows = []
    for hyp in hyps:
        for (rep, g), run in sorted(collapse_runs(hyp, root).items()):
            if (rep, g) not in base_runs:
                continue
            res, b = run.result, base_runs[(rep, g)]
            h = collapse_series(run.path)
            t_rec = float(h.t.max())
            own = measures(h, res["f"], t_rec)
            ref = measures(collapse_series(b.path), b.result["f"], t_rec)
            cost = run_cost_seconds(res)
            row = {"hypothesis": hyp.name, "setting": ", ".join(f"{k}={v}" for k, v in res["collapse_set"].items()),
                   "replica": rep, "gamma": g, "f": res["f"], "stopped_early": res["stopped_early"],
                   "wall_seconds": cost, "core_s_per_sim_s": cost / res["sim_seconds"],
                   "run_dir": run.run_dir, "base_run_dir": b.run_dir, "run_path": str(run.path),
                   "base_run_path": str(b.path)}
            row.update(own)
            row.update({f"base_{k}": v for k, v in ref.items()})
            rows.append(row)
    return pd.DataFrame(rows)


def _fmt(v) -> str:
    return "—" if v is None or not np.isfinite(v) else f"{v:.2f}"


def summary(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (name, g), grp in table.groupby(["hypothesis", "gamma"]):
        ratio = [a / b for a, b in zip(grp.t50, grp.base_t50) if a is not None and b is not None
                 and np.isfinite(a) and np.isfinite(b)]
        rows.append({"hypothesis": name, "setting": grp.setting.iloc[0], "gamma": g, "fills": len(grp),
                     "t50": ", ".join(_fmt(v) for v in grp.t50),
                     "base_t50": ", ".join(_fmt(v) for v in grp.base_t50),
                     "t50_ratio_mean": float(np.mean(ratio)) if ratio else float("nan"),
                     "t50_data": ", ".join(_fmt(v) for v in grp.t50_data),
                     "base_t50_data": ", ".join(_fmt(v) for v in grp.base_t50_data),
                     "h_10s": ", ".join(f"{v:.3f}" for v in grp["h_10s"]),
                     "base_h_10s": ", ".join(f"{v:.3f}" for v in grp["base_h_10s"]),
                     "h_10s_minus_base_mean": float(np.mean(grp["h_10s"] - grp["base_h_10s"])),
                     "creep_per_100_cycles_mean": float(np.nanmean(grp.creep_per_100_cycles)),
                     "base_creep_per_100_cycles_mean": float(np.nanmean(grp.base_creep_per_100_cycles))})
    return pd.DataFrame(rows)


def two_point_delta(table: pd.DataFrame) -> pd.DataFrame:
    """Per hypothesis and fill, the slope of ln(f t50) against 1/Gamma between the lowest and the
    highest Gamma (Delta' from two points, fitted t50), the hypothesis's and BASE's on the same window."""
    rows = []
    for (name, rep), grp in table.groupby(["hypothesis", "replica"]):
        grp = grp.sort_values("gamma")
        if len(grp) < 2:
            continue
        lo, hi = grp.iloc[0], grp.iloc[-1]
        span = 1 / lo.gamma - 1 / hi.gamma
        row = {"hypothesis": name, "replica": rep, "gamma_low": lo.gamma, "gamma_high": hi.gamma}
        for prefix in ("", "base_"):
            a, b = lo[f"{prefix}t50"], hi[f"{prefix}t50"]
            ok = all(v is not None and np.isfinite(v) for v in (a, b))
            # f t50 at both ends: a frequency of its own scales both, so f cancels from the slope
            row[f"{prefix}delta_two_point"] = float(np.log(a / b) / span) if ok else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


def figure(table: pd.DataFrame, out: Path) -> None:
    """h/h0 against t per hypothesis (columns) and Gamma (rows): the hypothesis (solid, one
    colour per fill) and BASE on the same fill (dashed, the same colour); both phase-sampled."""
    plt = pyplot()

    names = list(dict.fromkeys(table.hypothesis))
    gammas = sorted(set(table.gamma))
    fig, axes = plt.subplots(len(gammas), len(names), figsize=(3.2 * len(names), 2.8 * len(gammas)),
                             sharey=True, squeeze=False)
    for j, name in enumerate(names):
        for i, g in enumerate(gammas):
            ax = axes[i, j]
            for _, r in table[(table.hypothesis == name) & (table.gamma == g)].iterrows():
                h, b = collapse_series(r.run_path), collapse_series(r.base_run_path)
                b = b[b.t <= h.t.max() + 1e-9]
                ax.plot(b.t, b[SERIES], "--", color=f"C{int(r.replica)}", lw=0.9, alpha=0.6,
                        label=f"fill {int(r.replica) + 1}: protocol (30 Hz, history, μ 0.5)")
                ax.plot(h.t, h[SERIES], "-", color=f"C{int(r.replica)}", lw=1.1,
                        label=f"fill {int(r.replica) + 1}: {r.setting}")
            ax.axhline(0.5, color="0.6", lw=0.6, ls="--")
            ax.set_ylim(0, 1.1)
            ax.set_title(f"{name}, Γ = {g:g}", fontsize=8)
            if i == len(gammas) - 1:
                ax.set_xlabel("t from the vibration start / s")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(frameon=False, fontsize=5.5)
        axes[0, 0].set_ylabel("h/h0 (phase-sampled)")
        axes[-1, 0].set_ylabel("h/h0 (phase-sampled)")
    fig.tight_layout()
    save_png(fig, out / "hypotheses_h_t.png", dpi=130)


def cycles_figure(table: pd.DataFrame, out: Path) -> None:
    """The frequency hypotheses: h/h0 against the number of cycles f t and against t, per Gamma,
    at every frequency (BASE's 30 Hz in grey).  Under the paper's law (f tau constant at fixed
    Gamma) the curves fall on one another against cycles; a creep set by time alone (the column
    slumping at the rate it can rearrange under its own weight) makes them meet against t."""
    plt = pyplot()

    freq = table[table.f != 30.0]
    if freq.empty:
        return
    gammas = sorted(set(freq.gamma))
    fig, axes = plt.subplots(2, len(gammas), figsize=(3.6 * len(gammas), 5.4), sharey=True, squeeze=False)
    colours = {f: f"C{k + 2}" for k, f in enumerate(sorted(set(freq.f)))}
    for j, g in enumerate(gammas):
        drawn = set()
        for _, r in freq[freq.gamma == g].iterrows():
            h, b = collapse_series(r.run_path), collapse_series(r.base_run_path)
            b = b[b.t <= h.t.max() + 1e-9]
            for i, scale in ((0, None), (1, 1.0)):
                ax = axes[i, j]
                xb = b.t * (30.0 if scale is None else 1.0)
                xh = h.t * (r.f if scale is None else 1.0)
                if (i, r.replica) not in drawn:
                    ax.plot(xb, b[SERIES], "-", color="0.65", lw=1.0,
                            label="30 Hz (protocol)" if not any(d[0] == i for d in drawn) else None)
                    drawn.add((i, r.replica))
                ax.plot(xh, h[SERIES], "-", color=colours[r.f], lw=1.1,
                        label=f"{r.f:g} Hz" if (i, r.f) not in drawn else None)
                drawn.add((i, r.f))
        for i, label in ((0, "cycles f t"), (1, "t from the vibration start / s")):
            ax = axes[i, j]
            ax.set_xscale("log")
            ax.axhline(0.5, color="0.6", lw=0.6, ls="--")
            ax.set_xlabel(label)
            ax.set_title(f"Γ = {g:g} (both fills)", fontsize=8)
            ax.legend(frameon=False, fontsize=6)
    for i in range(2):
        axes[i, 0].set_ylabel("h/h0 (phase-sampled)")
    fig.tight_layout()
    save_png(fig, out / "hypotheses_cycles.png", dpi=130)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base")
    ap.add_argument("hypotheses", nargs="+")
    ap.add_argument("--root", default=None)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    base = CampaignSpec.from_toml(args.base)
    hyps = [CampaignSpec.from_toml(p) for p in args.hypotheses]
    root = base.root(args.root)
    out = io.ensure_writable_dir(args.out, option="--out")
    table = pairs(base, hyps, root)
    if table.empty:
        print(json.dumps({"pairs": 0}))
        return 0
    io.write_csv(out / "hypotheses.csv", table.drop(columns=["run_path", "base_run_path"]))
    io.write_csv(out / "hypotheses_summary.csv", summary(table))
    io.write_csv(out / "hypotheses_delta.csv", two_point_delta(table))
    figure(table, out)
    cycles_figure(table, out)
    print(json.dumps({"pairs": len(table), "out": str(out)}))
    return 0


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(main, Path(__file__).name))
