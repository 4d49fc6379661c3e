"""Tables and Markdown reports of campaigns: the tidy collapse table, the per-shape
Arrhenius table, a campaign's report and a factor study's comparison.

These functions take plain data (finished collapse runs, tables, names); finding
the runs of a campaign in its store is :mod:`dem.campaign`'s job
(:func:`dem.campaign.write_report`, :func:`dem.campaign.compare_campaigns`).
"""
from __future__ import annotations

import math
from pathlib import Path

from dem import io
from dem.errors import InputError


def run_cost_seconds(record: dict) -> float:
    """The wall seconds a run cost over all its attempts (an interrupted run resumed from its
    checkpoint costs its attempts together): ``wall_seconds_total`` when the record has it; for a
    record from before attempts were timed, ``wall_seconds`` if the run was not resumed; else NaN
    (not known)."""
    value = record.get("wall_seconds_total") if "wall_seconds_total" in record else (
        None if record.get("resumed_from") else record.get("wall_seconds"))
    return math.nan if value is None else float(value)


def tidy_collapses(runs, campaign: str, t_record: float | None = None):
    """Tidy table, one row per finished collapse (pandas DataFrame).  ``runs``: finished collapse
    runs (:class:`dem.campaign.report.FinishedRun`: ``shape``, ``lw``, ``replica``, ``gamma``,
    ``result``, ``path`` and ``run_dir``, the directory relative to its store); ``campaign``:
    their campaign's name; ``t_record`` (s of vibration): fit every record cut there (a common
    window for campaigns whose records differ in length).

    The fit is recomputed from each run's ``h.csv`` with the current code (t
    from the start of the vibration), so a report never mixes fit versions.
    ``t50_censored``: the column had not fallen to half height by the end of
    its record (``t50`` is then that record's length, a lower bound). ``t50`` is read from the
    fitted curve; ``t50_data`` is the data's first crossing of 0.5.  ``run_dir`` names the run
    relative to its store (what a written table says); ``run_path`` is where it is now, for
    reading it back (:func:`for_writing` drops it).
    """
    import pandas as pd

    from .collapse import load_collapse

    rows = []
    for run in runs:
        res = run.result
        h, fit = load_collapse(run.path, t_record=t_record)
        censored = fit["t50"] is None
        rows.append({
            "campaign": campaign, "shape": run.shape, "lw": run.lw, "replica": run.replica,
            "gamma": run.gamma, "f": res["f"],
            "tau": fit["tau"], "tau_fit": fit["tau_fit"], "tau_censored": fit["tau_censored"],
            "tau_lower_bound": fit["tau_lower_bound"], "beta": fit["beta"], "floor": fit["floor"],
            "model": fit["model"], "t50": fit["t_record"] if censored else fit["t50"], "t50_censored": censored,
            "t50_data": math.nan if censored else fit["t50_data"],
            "collapsed": fit["collapsed"], "phi_f": res["phi_f"],
            "bodies": res["bodies"], "lost_bodies": res["lost_bodies"], "N_mean_dem": res["N_mean_dem"],
            "h0": res["h0"], "h_end": float(h.h_phase_over_h0.iloc[-1]) * res["h0"], "sim_seconds": res["sim_seconds"],
            "wall_seconds": run_cost_seconds(res),
            "run_dir": run.run_dir, "run_path": str(run.path),
        })
    return pd.DataFrame(rows)


def for_writing(table):
    """``table`` as it is written: without ``run_path`` (where the runs are on this machine);
    ``run_dir`` (relative to the store) names them."""
    return table.drop(columns=[c for c in ("run_path",) if c in table])


def fmt(v, p: int = 2) -> str:
    """A number for the Markdown tables: ``p`` decimals, or a dash when missing."""
    return "—" if v is None or not math.isfinite(v) else f"{v:.{p}f}"


def _fmt_ci(est) -> tuple:
    return (est.value, est.ci_low, est.ci_high) if est is not None else (float("nan"),) * 3



def shape_table(tidy, f: float):
    """Per l/w: Delta from tau (uncensored collapses) and from t50, with 95 % CIs; phi_f and <N>.

    ``delta_t50``: the paper's form ln(f t50) = Delta / Gamma fitted with the
    censored runs counted as lower bounds (Tobit); ``slope_t50``: the same with
    a free intercept, whose slope Delta' is the test of activation (an
    activated collapse has Delta' > 0 and of order Delta).
    """
    import numpy as np
    import pandas as pd

    from .collapse import fit_arrhenius, fit_arrhenius_censored

    out = []
    if "shape" not in tidy:
        tidy = tidy.assign(shape="u")
    for (shape, lw), g in tidy.groupby(["shape", "lw"]):
        per_rep = g.groupby("replica")
        row = {"shape": shape, "lw": lw, "collapses": len(g), "h0_mm": 1e3 * g.h0.mean() if "h0" in g else np.nan, "censored_tau": int(g.tau_censored.sum()),
               "censored_t50": int(g.t50_censored.sum()),
               "phi_f_mean": per_rep.phi_f.first().mean(), "phi_f_sd": per_rep.phi_f.first().std(ddof=1),
               "N_dem_mean": per_rep.N_mean_dem.first().mean(), "N_dem_sd": per_rep.N_mean_dem.first().std(ddof=1)}
        for gam, gg in g.groupby("gamma"):
            done = gg[~gg.t50_censored]
            row[f"t50_mean_G{gam:g}"] = done.t50.mean() if len(done) else np.nan
            row[f"t50_sd_G{gam:g}"] = done.t50.std(ddof=1) if len(done) > 1 else np.nan
            row[f"t50_censored_G{gam:g}"] = int(gg.t50_censored.sum())
            row[f"tau_median_G{gam:g}"] = gg.tau_fit.median()
            row[f"beta_median_G{gam:g}"] = gg.beta.median()
            row[f"floor_median_G{gam:g}"] = gg.floor.median() if gg.floor.notna().any() else np.nan
            if "h_end" in gg:
                row[f"h_end_mm_G{gam:g}"] = 1e3 * gg.h_end.mean()
        ok = g.dropna(subset=["tau"])
        ok = ok[ok.tau > 0]
        d = fit_arrhenius(ok.gamma.to_numpy(), ok.tau.to_numpy(), f)["delta"] \
            if len(ok) >= 2 and ok.gamma.nunique() >= 2 else None
        row["delta_tau"], row["delta_tau_lo"], row["delta_tau_hi"] = _fmt_ci(d)
        cf = fit_arrhenius_censored(g.gamma.to_numpy(), g.t50.to_numpy(), g.t50_censored.to_numpy(), f)
        row["delta_t50"], row["delta_t50_lo"], row["delta_t50_hi"] = _fmt_ci(cf["origin"] and cf["origin"]["delta"])
        row["slope_t50"], row["slope_t50_lo"], row["slope_t50_hi"] = _fmt_ci(cf["free"] and cf["free"]["delta"])
        row["intercept_t50"] = cf["free"]["intercept"].value if cf["free"] else np.nan
        row["sigma_t50"] = cf["free"]["sigma"] if cf["free"] else np.nan
        # the same for the fitted tau (either model), runs whose tau is censored as lower bounds
        t_rec = g.tau_lower_bound.where(g.tau_censored, g.tau_fit) if "tau_lower_bound" in g else g.tau_fit
        ct = fit_arrhenius_censored(g.gamma.to_numpy(), t_rec.to_numpy(float), g.tau_censored.to_numpy(bool), f)
        row["slope_tau"], row["slope_tau_lo"], row["slope_tau_hi"] = _fmt_ci(ct["free"] and ct["free"]["delta"])
        out.append(row)
    return pd.DataFrame(out)



#: The measures of a tidy collapse table that :func:`fill_stats` summarises by default.
FILL_MEASURES = ("t50", "tau_fit", "beta", "floor", "h_end_over_h0")


def fill_stats(rows, measures=FILL_MEASURES) -> dict:
    """``{measure}_mean`` and ``{measure}_sd`` over the fills in ``rows`` (a tidy collapse table's
    rows; the t50s: the uncensored fills only, a censored t50 being a lower bound)."""
    import numpy as np

    out = {}
    for m in measures:
        v = (rows[~rows.t50_censored.astype(bool)][m] if m.startswith("t50") else rows[m]).dropna().astype(float)
        out[f"{m}_mean"] = float(v.mean()) if len(v) else np.nan
        out[f"{m}_sd"] = float(v.std(ddof=1)) if len(v) > 1 else np.nan
    return out


def group_difference(tidy, a: str, b: str, by: str = "column", measures=FILL_MEASURES):
    """Per Gamma that group ``a`` has (``tidy[by] == a``): each group's fills, censored t50s and
    :func:`fill_stats`, and ``a`` minus ``b`` of each measure with Welch's 95 % interval and p
    (:func:`postprocess.fits.welch_difference`; t50: the uncensored fills only)."""
    import pandas as pd

    from .fits import welch_difference

    rows = []
    for g in sorted(set(tidy[tidy[by] == a].gamma)):
        at = tidy[tidy.gamma == g]
        row = {"gamma": g}
        for name in (a, b):
            group = at[at[by] == name]
            row[f"{name}_fills"] = len(group)
            row[f"{name}_t50_censored"] = int(group.t50_censored.sum())
            row.update({f"{name}_{k}": v for k, v in fill_stats(group, measures).items()})
        for m in measures:
            keep = ~at.t50_censored.astype(bool) if m.startswith("t50") else True
            w = welch_difference(*(at[(at[by] == name) & keep][m].dropna().astype(float) for name in (a, b)))
            row.update({f"{m}_diff": w["diff"], f"{m}_diff_lo": w["lo"], f"{m}_diff_hi": w["hi"], f"{m}_diff_p": w["p"]})
        rows.append(row)
    return pd.DataFrame(rows)


def shape_family(label: str) -> str:
    """The family of a run's shape label: "u", "c180k8" -> "c", "bent105" -> "bent", "z"."""
    import re

    return re.match(r"[a-z]+", label).group(0)


#: The activation fits that :func:`activation` keeps of each :func:`shape_table` row.
ACTIVATION_KEYS = ("collapses", "censored_t50", "slope_t50", "slope_t50_lo", "slope_t50_hi", "delta_t50",
                   "delta_t50_lo", "delta_t50_hi", "slope_tau", "slope_tau_lo", "slope_tau_hi")


def activation(tidy, f: float, by: str = "campaign"):
    """Per group of ``tidy`` (its column ``by``), :func:`shape_table`'s activation fits over all its
    collapses: Delta' from t50 (``slope_t50``, free intercept), Delta through the origin
    (``delta_t50``) and Delta' from the fitted tau (``slope_tau``), each with its 95 % interval;
    censored runs count as lower bounds.  One group per value of ``by`` (one l/w each)."""
    import pandas as pd

    rows = [{by: name, **shape_table(group, f).iloc[0][list(ACTIVATION_KEYS)].to_dict()}
            for name, group in tidy.groupby(by, sort=False)]
    return pd.DataFrame(rows)


def fill_deltas(tidy, f: float):
    """Per particle and fill (``shape``, ``lw``, ``replica``): Delta through the origin and the
    free-intercept Delta' from that fill's t50s across Gamma, with 95 % intervals (censored runs
    as lower bounds, :func:`postprocess.collapse.fit_arrhenius_censored`); NaN where the fill has
    too few uncensored collapses (Delta needs 2, Delta' 3, at 2 Gammas or more)."""
    import numpy as np
    import pandas as pd

    from .collapse import fit_arrhenius_censored

    if "shape" not in tidy:
        tidy = tidy.assign(shape="u")
    rows = []
    for (shape, lw, rep), g in tidy.groupby(["shape", "lw", "replica"]):
        fit = fit_arrhenius_censored(g.gamma.to_numpy(), g.t50.to_numpy(), g.t50_censored.to_numpy(bool), f)
        row = {"shape": shape, "lw": lw, "replica": rep, "collapses": len(g),
               "censored_t50": int(g.t50_censored.sum())}
        for key, est in (("delta", fit["origin"] and fit["origin"]["delta"]),
                         ("slope", fit["free"] and fit["free"]["delta"])):
            row[key], row[f"{key}_lo"], row[f"{key}_hi"] = (est.value, est.ci_low, est.ci_high) if est else (np.nan,) * 3
        rows.append(row)
    return pd.DataFrame(rows)


def delta_maximum(tidy, f: float, shape: str = "u", window: int = 1, n_boot: int = 2000, seed: int = 0,
                  measure: str = "delta") -> dict:
    """Where Delta(l/w) of one particle family is largest, and whether it rises or falls: over the
    tidy collapses of ``shape`` at several l/w,

    - ``paper``: :func:`postprocess.fits.paper_peak` of Delta (through the origin, every fill's
      collapses together: :func:`shape_table`) against l/w, over the maximum and ``window``
      neighbours each side;
    - ``bootstrap``: :func:`postprocess.fits.bootstrap_peak` of the fills' own Delta
      (:func:`fill_deltas`; the point at an l/w is their mean), a quadratic through the maximum
      and ``window + 1`` neighbours each side, ``n_boot`` resamples of the fills (``seed``);
    - ``trend``: :func:`postprocess.fits.trend` of the fills' Delta against l/w.

    ``measure``: "delta" (through the origin, the paper's) or "slope" (the free-intercept Delta').
    Returns ``{"paper": Peak, "bootstrap": Peak, "trend": Trend, "lw": [...]}``; l/w without a
    finite Delta are left out (ValueError with fewer than 3 left)."""
    import numpy as np

    from .fits import bootstrap_peak, paper_peak, trend

    if measure not in ("delta", "slope"):
        raise ValueError(f"measure must be 'delta' or 'slope', got {measure!r}")
    column = {"delta": "delta_t50", "slope": "slope_t50"}[measure]

    if "shape" not in tidy:
        tidy = tidy.assign(shape="u")
    tidy = tidy[tidy["shape"] == shape]
    per_lw = shape_table(tidy, f).dropna(subset=[column]).sort_values("lw")
    fills = fill_deltas(tidy, f).dropna(subset=[measure])
    lws = [lw for lw in per_lw.lw if (fills.lw == lw).any()]
    if len(lws) < 3:
        raise ValueError(f"delta_maximum needs Delta at 3 l/w or more, got {len(lws)}")
    per_lw = per_lw[per_lw.lw.isin(lws)]
    groups = [fills[fills.lw == lw][measure].to_list() for lw in lws]
    flat = fills[fills.lw.isin(lws)]
    return {"paper": paper_peak(per_lw.lw.to_numpy(), per_lw[column].to_numpy(), window),
            "bootstrap": bootstrap_peak(np.asarray(lws, float), groups, window=window + 1, n_boot=n_boot, seed=seed),
            "trend": trend(flat.lw.to_numpy(float), flat[measure].to_numpy(float)), "lw": lws}


#: The columns of a Monte Carlo sweep's table.csv that a report draws beside the DEM columns.
MC_COLUMNS = ("lw", "phi_f_mean", "N_mean")


def read_mc_table(path):
    """A Monte Carlo sweep's ``table.csv`` (``dem mc sweep``), checked: readable CSV with the
    :data:`MC_COLUMNS` as numbers; anything else is a one-line InputError naming ``--mc``."""
    import pandas as pd

    try:
        mc = pd.read_csv(path)
    except (OSError, ValueError, UnicodeDecodeError) as exc:  # pandas' parser errors are ValueErrors
        raise InputError(f"--mc {path}: not a readable CSV table ({type(exc).__name__}: {exc})") from None
    missing = [c for c in MC_COLUMNS if c not in mc]
    if missing or mc.empty:
        raise InputError(f"--mc {path}: not a Monte Carlo sweep's table.csv (needs the columns "
                         f"{', '.join(MC_COLUMNS)} and a row; missing {', '.join(missing) or 'rows'})")
    bad = [c for c in MC_COLUMNS if not pd.api.types.is_numeric_dtype(mc[c])]
    if bad:
        raise InputError(f"--mc {path}: the columns {', '.join(bad)} must be numbers")
    return mc


def write_report(rep, tidy, name: str, preset: str, f: float, gammas, replicas: int, mc_table=None) -> Path:
    """A campaign's report in the directory ``rep``: collapses.parquet/.csv (``tidy``, from
    :func:`tidy_collapses`), shapes.csv (:func:`shape_table`), figures and index.md.  ``name``,
    ``preset``, ``f``, ``gammas``, ``replicas``: the campaign's, for the text; ``mc_table``: a
    Monte Carlo sweep's table.csv to show beside the DEM columns."""

    from dem.theory import PAPER

    from . import figures
    from .fits import paper_peak

    rep = Path(rep)
    mc = read_mc_table(mc_table) if mc_table is not None else None  # before anything is rewritten
    io.write_with(rep / "collapses.parquet", lambda tmp: for_writing(tidy).to_parquet(tmp, index=False))
    io.write_csv(rep / "collapses.csv", for_writing(tidy))
    shapes = shape_table(tidy, f)
    io.write_csv(rep / "shapes.csv", shapes)
    figs = []
    if "shape" not in tidy:
        tidy = tidy.assign(shape="u")
    for shape, lw in sorted(set(zip(tidy["shape"], tidy.lw))):
        sel = (tidy["shape"] == shape) & (tidy.lw == lw)
        dirs = [Path(d) for d in tidy[sel & (tidy.replica == tidy[sel].replica.min())].run_path]
        tag = "" if shape == "u" else f"{shape}_"
        figs.append(figures.collapse_figure(dirs, rep / f"fig3b_{tag}lw{lw:.3f}.png",
                                            title=f"{'' if shape == 'u' else shape + ', '}l/w = {lw:g}, "
                                                  f"replica {tidy[sel].replica.min()} (Fig. 3b)"))
    figs += figures.campaign_figures(rep, tidy, shapes, mc)
    peak = None
    ok = shapes.dropna(subset=["delta_t50"])
    if len(ok) >= 3:
        peak = paper_peak(ok.lw.to_numpy(), ok.delta_t50.to_numpy(), window=1)
    p0, dp = PAPER["peak_lw_experiment"]
    lines = [f"# Campaign {name}", "",
             f"{len(tidy)} collapses ({int(tidy.tau_censored.sum())} with τ censored, "
             f"{int(tidy.t50_censored.sum())} still above half height at the end), preset `{preset}`, "
             f"f = {f:g} Hz, Γ = {', '.join(f'{g:g}' for g in gammas)}, {replicas} replica(s).", "",
             "| l/w | Δ from τ, 95 % CI | Δ from t50, 95 % CI | free-intercept slope Δ′ (t50), 95 % CI | φ_f | ⟨N⟩ DEM |",
             "|---|---|---|---|---|---|"]
    for _, r in shapes.iterrows():
        lines.append(f"| {'' if r['shape'] == 'u' else r['shape'] + ', '}{r.lw:g} | {fmt(r.delta_tau)} [{fmt(r.delta_tau_lo)}, {fmt(r.delta_tau_hi)}] | "
                     f"{fmt(r.delta_t50)} [{fmt(r.delta_t50_lo)}, {fmt(r.delta_t50_hi)}] | "
                     f"{fmt(r.slope_t50)} [{fmt(r.slope_t50_lo)}, {fmt(r.slope_t50_hi)}] | "
                     f"{r.phi_f_mean:.3f} | {fmt(r.N_dem_mean)} |")
    lines += ["", "t from the start of the vibration; Δ from t50 counts runs still above half height as lower "
              "bounds (censored maximum likelihood); Δ′ is the slope with a free intercept, the test of activation.",
              "", f"Paper: Δ of order 10, maximal at l/w = {p0:g} ± {dp:g} (experiment); τ from seconds to ~1000 s "
              "for Γ = 1.2–2.5.",
              "This campaign: peak of Δ (from t50, weighted average near the maximum) at "
              + (f"l/w = {peak.value:.3f} ± {peak.value - peak.ci_low:.3f}" + ("." if peak.interior else f" ({peak.note}).")
                 if peak else "— (fewer than 3 shapes)."), "",
              "Figures:", ""] + [f"- ![{p.stem}]({p.name})" for p in figs]
    io.write_text(rep / "index.md", "\n".join(lines) + "\n")
    return rep


def write_study(out, campaigns: list[dict]) -> Path:
    """A factor study: campaigns that differ in one setting, side by side, in the directory ``out``.

    ``campaigns``: one dict per campaign, ``name``, ``settings`` (what sets it apart, one
    line), ``store``, ``f``, ``tidy`` (its :func:`tidy_collapses`; empty: not run yet) and
    ``prep_wall`` ({l/w: wall seconds of each finished preparation}).  Writes
    ``collapses.csv`` (every collapse, with its campaign), ``study.csv`` (one row per
    campaign and l/w: t50 per Gamma, Delta, the free-intercept slope Delta' with 95 % CIs,
    phi_f, <N>, and the cost in core-seconds), ``arrhenius.png``, ``collapse_curves.png``
    and ``index.md``.
    """
    import numpy as np
    import pandas as pd

    from . import figures

    out = Path(out)
    tidies, rows, missing = [], [], []
    for camp in campaigns:
        tidy = camp["tidy"]
        if tidy.empty:
            missing.append(camp["name"])
            continue
        tidies.append(tidy)
        table = shape_table(tidy, camp["f"])
        for _, r in table.iterrows():
            g = tidy[tidy.lw == r.lw]
            prep_wall = camp["prep_wall"].get(r.lw, [])
            rows.append({"campaign": camp["name"], "settings": camp["settings"], **r.to_dict(),
                         # NaN when a run's cost is not known (a resumed run of an older version)
                         "prep_core_s": float(pd.Series(prep_wall, dtype=float).mean(skipna=False)) if prep_wall else np.nan,
                         "collapse_core_s": float(g.wall_seconds.mean(skipna=False)),
                         "core_s_per_sim_s": float((g.wall_seconds / g.sim_seconds).mean(skipna=False))})
    if not tidies:
        raise InputError(f"no finished collapses in any of {', '.join(missing)} (run them first)")
    tidy = pd.concat(tidies, ignore_index=True)
    study = pd.DataFrame(rows)
    io.write_csv(out / "collapses.csv", for_writing(tidy))
    io.write_csv(out / "study.csv", study)
    figs = figures.study_figures(out, tidy, study)
    gammas = sorted(tidy.gamma.unique())
    head = ("| campaign | settings | l/w | " + " | ".join(f"t50 at Γ={g:g} / s" for g in gammas)
            + " | Δ (origin) | Δ′ (free slope) | φ_f | ⟨N⟩ | core-s per sim-s |")
    lines = [f"# Study: {', '.join(c['name'] for c in campaigns)}", "",
             f"{len(tidy)} collapses; every campaign's runs are in its store ({', '.join(sorted({str(c['store']) for c in campaigns}))}).", "",
             "t50: mean ± sd over the runs that fell to half height; (k>) = k runs still above half height at the "
             "end of the record (lower bounds, counted as such in the fits). 95 % profile-likelihood CIs. "
             "An activated collapse has Δ′ > 0 of the size of Δ; Δ′ ≈ 0 means t50 does not depend on Γ.", "",
             head, "|" + "---|" * (head.count("|") - 1)]
    for _, r in study.iterrows():
        cells = []
        for g in gammas:
            m, sd, nc = r.get(f"t50_mean_G{g:g}"), r.get(f"t50_sd_G{g:g}"), r.get(f"t50_censored_G{g:g}")
            c = f"{fmt(m)} ± {fmt(sd)}" if m is not None and np.isfinite(m) else "—"
            if nc is not None and np.isfinite(nc) and nc > 0:
                c += f" ({int(nc)}>)"
            cells.append(c)
        lines.append(f"| {r.campaign} | {r.settings} | {r.lw:g} | " + " | ".join(cells)
                     + f" | {fmt(r.delta_t50)} [{fmt(r.delta_t50_lo)}, {fmt(r.delta_t50_hi)}]"
                     + f" | {fmt(r.slope_t50)} [{fmt(r.slope_t50_lo)}, {fmt(r.slope_t50_hi)}]"
                     + f" | {fmt(r.phi_f_mean, 3)} | {fmt(r.N_dem_mean)} | {fmt(r.core_s_per_sim_s, 0)} |")
    head = ("| campaign | l/w | " + " | ".join(f"τ, β, floor at Γ={g:g}" for g in gammas)
            + " | Δ′ from τ (free slope) | collapses (τ censored) | h0 → h at the end / mm, per Γ |")
    lines += ["", "The fitted stretched exponential (medians over replicas; floor: the AICc-preferred model's "
              "h/h0 plateau, — where the plain model won); h0 is the centroid height of the free-standing column "
              "when the vibration starts (after the tube has gone), h at the end the same at the end of the record:", "", head, "|" + "---|" * (head.count("|") - 1)]
    for _, r in study.iterrows():
        cells = [f"{fmt(r.get(f'tau_median_G{g:g}'))} s, {fmt(r.get(f'beta_median_G{g:g}'))}, "
                 f"{fmt(r.get(f'floor_median_G{g:g}'))}" for g in gammas]
        lines.append(f"| {r.campaign} | {r.lw:g} | " + " | ".join(cells)
                     + f" | {fmt(r.slope_tau)} [{fmt(r.slope_tau_lo)}, {fmt(r.slope_tau_hi)}]"
                     + f" | {int(r.collapses)} ({int(r.censored_tau)}) | {fmt(r.h0_mm)} → "
                     + ", ".join(fmt(r.get(f"h_end_mm_G{g:g}")) for g in gammas) + " |")
    if missing:
        lines += ["", f"Not run yet (no finished collapses): {', '.join(missing)}."]
    lines += ["", "Figures:", ""] + [f"- ![{p.stem}]({p.name})" for p in figs]
    io.write_text(out / "index.md", "\n".join(lines) + "\n")
    return out
