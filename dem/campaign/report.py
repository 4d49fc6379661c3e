"""A campaign's results: its finished runs, read from the store through
:meth:`dem.store.RunDir.result`, and handed to :mod:`postprocess.reports` (tables, figures,
Markdown)."""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from .. import io
from ..errors import InputError
from ..store import RunDir
from .spec import CampaignSpec, expand

KINDS = ("prepare", "collapse")


@dataclass(frozen=True)
class FinishedRun:
    """One finished run of a campaign spec.

    ``kind``: "prepare" or "collapse"; ``shape``: the particle family's label ("u", "z", ...);
    ``lw``, ``replica`` (the fill) and ``gamma`` (a collapse's; None for a preparation) as the
    spec expands them; ``column``: the ColumnSpec of its preparation; ``root``: the store;
    ``path``: the run directory as it is now; ``result``: its result record, whose outputs
    were checked (:meth:`RunDir.result`).
    """

    kind: str
    shape: str
    lw: float
    replica: int
    gamma: float | None
    column: object = field(repr=False)
    root: Path = field(repr=False)
    path: Path = field(repr=False)
    result: dict = field(repr=False)

    @property
    def run_dir(self) -> str:
        """The run directory relative to its store ("prep-.../collapse-..."): what tables name,
        so that a table says the same wherever the store lies."""
        return Path(os.path.relpath(self.path, self.root)).as_posix()

    @property
    def prep_path(self) -> Path:
        """The preparation's directory (a preparation's own)."""
        return self.path if self.kind == "prepare" else self.path.parent


def finished(spec: CampaignSpec, root, kind: str) -> list[FinishedRun]:
    """The finished runs of ``kind`` ("prepare" or "collapse") of ``spec`` in the store ``root``,
    in the spec's task order (:func:`~dem.campaign.spec.expand`).  A run counts when its result
    record holds (:meth:`RunDir.result` with the outputs its stage needs: a preparation's restart,
    a LIGGGHTS collapse's h.csv and timing.json, a MuJoCo collapse's h.csv and engine.json); the
    others are left out."""
    if kind not in KINDS:
        raise InputError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    root = Path(root)
    out, prep_dirs = [], {}
    for run in expand(spec):
        if run.kind != kind:
            continue
        prep_dir = prep_dirs.setdefault(run.prep, run.prep_dir(root))
        path = run.run_dir(root, prep_dir)
        result = RunDir(path).result(*run.record.required)
        if result is not None:
            out.append(FinishedRun(kind, run.shape, run.lw, run.replica, run.gamma, run.column, root, path, result))
    return out


def collect_results(spec: CampaignSpec, root, t_record: float | None = None):
    """Tidy table, one row per finished collapse of the campaign (pandas DataFrame;
    :func:`postprocess.reports.tidy_collapses`: every fit recomputed from the runs' h.csv, on
    the first ``t_record`` s of vibration when given)."""
    from postprocess.reports import tidy_collapses

    return tidy_collapses(finished(spec, root, "collapse"), spec.name, t_record=t_record)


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
            for prep in finished(spec, root, "prepare"):
                prep_wall.setdefault(prep.lw, []).append(reports.run_cost_seconds(prep.result))
        campaigns.append({"name": spec.name, "settings": spec.settings(), "store": root, "f": spec.f, "tidy": tidy,
                          "prep_wall": prep_wall})
    if all(c["tidy"].empty for c in campaigns):  # refused before --out is made
        raise InputError(f"no finished collapses in any of {', '.join(c['name'] for c in campaigns)} (run them first)")
    out = io.ensure_writable_dir(out, option="--out")
    return reports.write_study(out, campaigns)
