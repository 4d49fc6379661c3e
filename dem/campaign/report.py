"""A campaign's results: its finished collapses gathered from the store and handed to
:mod:`postprocess.reports` (tables, figures, Markdown)."""
from __future__ import annotations

from pathlib import Path

from .. import io
from ..errors import InputError
from .driver import campaign_status
from .spec import CampaignSpec


def collect_results(spec: CampaignSpec, root):
    """Tidy table, one row per finished collapse of the campaign (pandas DataFrame;
    :func:`postprocess.reports.collapse_table`: every fit recomputed from the runs' h.csv)."""
    from postprocess.reports import collapse_table

    done = [row for row in campaign_status(spec, root) if row["kind"] == "collapse" and row["state"] == "done"]
    return collapse_table(done, spec.name)


def write_report(spec: CampaignSpec, root, mc_table=None) -> Path:
    """``root/report/`` (``root/report-NAME/`` in a store named otherwise, which
    other campaigns may share): collapses.parquet/.csv, shapes.csv, figures and index.md
    (:func:`postprocess.reports.write_report`)."""
    from postprocess import reports

    root = Path(root)
    if mc_table is not None and not Path(mc_table).is_file():
        raise InputError(f"mc: {mc_table}: no such file (a Monte Carlo sweep's table.csv)")
    if mc_table is not None:
        reports.read_mc_table(mc_table)  # a table that is not a sweep's is refused before anything is written
    tidy = collect_results(spec, root)
    if tidy.empty:
        raise InputError(f"{root}: no finished collapses to report (run the campaign first)")
    # campaigns sharing a store each get their own report
    rep = io.ensure_writable_dir(root / ("report" if root.name == spec.name else f"report-{spec.name}"),
                                 option="report directory")
    return reports.write_report(rep, tidy, spec.name, spec.preset, spec.f, spec.gammas, spec.replicas, mc_table)


def compare_campaigns(specs: list[CampaignSpec], out, roots: list | None = None) -> Path:
    """A factor study: campaigns that differ in one setting, side by side, in ``out/``
    (:func:`postprocess.reports.write_study`); ``roots``: their stores (default each spec's)."""
    from postprocess import reports

    out = Path(out)
    if (out / "index.md").exists() and not (out / "study.csv").exists():  # a campaign's report, not a study's
        raise InputError(f"--out {out}: holds a campaign report (index.md without study.csv); give another directory")
    roots = roots or [None] * len(specs)
    campaigns = []
    for spec, root in zip(specs, roots):
        root = spec.root(root)
        tidy = collect_results(spec, root)
        prep_wall: dict = {}
        if not tidy.empty:
            for row in campaign_status(spec, root):
                if row["kind"] == "prepare" and row["state"] == "done":
                    wall = reports.run_cost_seconds(io.read_json(Path(row["run_dir"]) / "result.json"))
                    prep_wall.setdefault(row["lw"], []).append(wall)
        campaigns.append({"name": spec.name, "settings": spec.settings(), "store": root, "f": spec.f, "tidy": tidy,
                          "prep_wall": prep_wall})
    if all(c["tidy"].empty for c in campaigns):  # refused before --out is made
        raise InputError(f"no finished collapses in any of {', '.join(c['name'] for c in campaigns)} (run them first)")
    out = io.ensure_writable_dir(out, option="--out")
    return reports.write_study(out, campaigns)
