"""Campaigns: sweeps of l/w x Gamma x replicas over the DEM run store.

A campaign spec is a TOML file::

    name = "quick"
    preset = "quick"            # column preset (dem.liggghts.presets.PRESETS)
    shapes = [0.15, 0.4, 1.0]   # l/w values, or {start = 0.1, stop = 0.7, step = 0.2}
    gammas = [2.0, 3.0]
    f = 30.0
    replicas = 3                # replica r is prepared with seed = seed + r
    seed = 1
    t_collapse = 1.0            # optional: seconds of record (preset default otherwise)
    t_collapse_at = {"1.5" = 40.0}  # optional: records of their own at some Gamma, s
    tube_removal = "instant"    # optional: "instant" (default) or "lift" (the tube rises at 5 cm/s)
    store = "runs/study"        # optional: run store (default runs/<name>); campaigns that share a store
                                # share every identical run (same parameters, same hash)
    [overrides]                 # optional: any column parameter, e.g. youngs = 1e8, friction = 0.3
    friction = 0.5
    [collapse_overrides]        # optional: the collapses' own f, friction, tangential, ... (not the
    tangential = "no_history"   # preparations': a hypothesis tested on the same prepared packings)

Each (l/w, replica) has one preparation, shared by its collapses at every
Gamma.  The runs live in the ordinary run store (``prep-*/collapse-*``), so a
campaign resumes wherever it stopped: finished runs are skipped, and a run
without its ``result.json`` (killed half-way) is redone.

The package, by concern, around ONE expansion of a spec into runs
(:func:`~dem.campaign.spec.expand`), which the driver, ``status``, the task
list and ``sbatch`` all use:

- :mod:`.spec`: :class:`CampaignSpec` (the TOML file), :class:`Run` and :func:`expand`;
- :mod:`.tasks`: what a worker runs (one stage under :class:`dem.store.RunDir`);
- :mod:`.driver`: :func:`run_campaign` on a Dask client, :func:`campaign_status`;
- :mod:`.slurm`: the task list, ``campaign task --index``, the sbatch script;
- :mod:`.report`: the finished runs handed to :mod:`postprocess.reports`.
"""
from __future__ import annotations

from ..liggghts.specs import TUBE_REMOVALS
from ..store import HEARTBEAT, LOCK, STALE_AFTER, RunDir, error_message
from .driver import campaign_status, format_status, run_campaign
from .report import collect_results, compare_campaigns, write_report
from .slurm import run_task, sbatch_script, slurm_arrays, task_list, task_run
from .spec import SPEC_KEYS, CampaignSpec, Run, expand, preparations
from .tasks import collapse_task, make_spec, prepare_task, run_here, spec_json


def shape_table(tidy, f: float):
    """Per l/w: Delta from tau and t50 with 95 % CIs, phi_f and <N> (:func:`postprocess.reports.shape_table`)."""
    from postprocess.reports import shape_table as table

    return table(tidy, f)


# The names of the former single module, kept for its callers (the tests among them).
_spec_json = spec_json
_make_spec = make_spec


def _state(run_dir) -> dict:
    return RunDir(run_dir).state()


def _mark_running(run_dir, since: float | None = None) -> float:
    return RunDir(run_dir).mark_running(since)


def _finish(run_dir, error=None, running: bool = True) -> str | None:
    return error_message(error) if run_dir is None else RunDir(run_dir).end(error, running)


def _run_locked(run_dir, work) -> tuple[str, str | None]:
    """:meth:`RunDir.run` with this module's HEARTBEAT (which a caller may change)."""
    return RunDir(run_dir).run(work, heartbeat=HEARTBEAT)


def _wait_unlocked(run_dir) -> None:
    RunDir(run_dir).wait_unlocked()


__all__ = ["CampaignSpec", "Run", "expand", "preparations", "run_campaign", "campaign_status", "format_status",
           "collect_results", "write_report", "compare_campaigns", "shape_table", "task_list", "task_run", "run_task",
           "sbatch_script", "slurm_arrays", "prepare_task", "collapse_task", "run_here", "spec_json", "make_spec",
           "RunDir", "HEARTBEAT", "STALE_AFTER", "LOCK", "SPEC_KEYS", "TUBE_REMOVALS"]
