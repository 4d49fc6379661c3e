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

from .driver import campaign_status, format_status, run_campaign
from .report import collect_results, compare_campaigns, finished, write_report
from .slurm import run_task, sbatch_script, slurm_arrays, task_list, task_run
from .spec import SPEC_KEYS, CampaignSpec, Run, expand, preparations
from .tasks import collapse_task, make_spec, prepare_task, run_here, spec_json

__all__ = ["CampaignSpec", "Run", "expand", "preparations", "run_campaign", "campaign_status", "format_status",
           "collect_results", "finished", "write_report", "compare_campaigns", "task_list", "task_run", "run_task",
           "sbatch_script", "slurm_arrays", "prepare_task", "collapse_task", "run_here", "spec_json", "make_spec",
           "SPEC_KEYS"]
