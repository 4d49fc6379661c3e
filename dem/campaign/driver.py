"""Running a campaign on Dask, and its status.

Execution uses a ``dask.distributed`` client passed in by the caller (the
command line makes a LocalCluster with one single-threaded worker process per
core, or connects to ``--scheduler``).  Preparations go first; each collapse
depends on its preparation's future.  Both the driver and ``status`` walk the
one expansion of the spec (:func:`dem.campaign.spec.expand`).
"""
from __future__ import annotations

import time
from pathlib import Path

from .. import io
from ..liggghts.checkpoint import checkpoint_note
from ..store import STATES, RunDir, error_message
from .spec import CampaignSpec, expand, preparations
from .tasks import collapse_task, prepare_task, spec_json


def run_campaign(spec: CampaignSpec, root, client, progress: bool = True) -> list[dict]:
    """Submit every preparation, then every collapse depending on it; wait for all.

    ``client``: a ``dask.distributed.Client``.  Returns the task records.  Failures are
    records (``status`` failed, with ``error``); Ctrl-C cancels what is left and propagates.
    """
    from distributed import as_completed
    from tqdm import tqdm

    from ..store import param_hash

    root = io.ensure_writable_dir(root, option="campaign directory")
    futures, where = [], {}
    stamp = f"{time.time_ns():x}"  # keys unique per submission: the scheduler must not reuse old results
    for prep, collapses in preparations(expand(spec)):
        token = param_hash({"root": str(Path(root).resolve()), "spec": prep.column.normalised()})[:10]
        lw, r = prep.lw, prep.replica
        pf = client.submit(prepare_task, spec_json(prep.column), str(root), key=f"prep-lw{lw:g}-r{r}-{token}-{stamp}")
        futures.append(pf)
        prep_dir = prep.prep_dir(root)
        where[pf.key] = (prep_dir, None)
        for run in collapses:
            cf = client.submit(collapse_task, pf, run.gamma, run.t_collapse, run.tube_removal,
                               run.collapse_set, run.engine_options,
                               key=f"collapse-{run.engine}-lw{lw:g}-r{r}-g{run.gamma:g}-{token}-{stamp}")
            futures.append(cf)
            where[cf.key] = (run.run_dir(root, prep_dir), run.gamma)
    records = []
    bar = tqdm(total=len(futures), desc=f"campaign {spec.name}", unit="run", disable=not progress,
               dynamic_ncols=True)
    counts = {"failed": 0, "elsewhere": 0}
    try:
        for fut in as_completed(futures):
            try:
                rec = fut.result()
            except Exception as exc:  # the task itself died (KilledWorker: its worker was killed, ran
                rec = lost_task(*where[fut.key], exc)  # out of memory, ...): a record, and the rest go on
            records.append(rec)
            if rec["status"] in counts:
                counts[rec["status"]] += 1
            bar.set_postfix({k: v for k, v in counts.items() if v or k == "failed"})
            bar.update()
    except BaseException:
        client.cancel(futures)
        raise
    finally:
        bar.close()
    return records


def lost_task(run_dir: Path, gamma: float | None, error: Exception) -> dict:
    """The record of a task that raised instead of returning one (its worker died under it, or
    the scheduler gave up on it).  The failure is written into its run directory when that
    exists and no process holds it (the dead worker's lock is gone with it)."""
    run = RunDir(run_dir)
    message = f"the task was lost: {error_message(error)}"
    if run.path.is_dir():
        with run.lock() as held:
            if held:
                run.end(message)
    rec = {"status": "failed", "run_dir": str(run_dir), "error": message}
    return rec if gamma is None else {**rec, "gamma": gamma}


def campaign_status(spec: CampaignSpec, root) -> list[dict]:
    """One row per run of the campaign, each preparation followed by its collapses: done,
    failed (with the reason), running, stale or pending (:meth:`RunDir.state`)."""
    root = Path(root)
    rows = []
    for prep, collapses in preparations(expand(spec)):
        prep_dir = prep.prep_dir(root)
        prep_state = RunDir(prep_dir).state()
        if prep_state["state"] != "done" and (note := checkpoint_note(prep_dir)):  # where a rerun resumes
            prep_state = {**prep_state, "reason": "; ".join(filter(None, (prep_state["reason"], note)))}
        rows.append({"kind": "prepare", "shape": prep.shape, "lw": prep.lw, "replica": prep.replica, "gamma": None,
                     **prep_state})
        for run in collapses:
            d = run.run_dir(root, prep_dir)
            state = RunDir(d).state()
            if prep_state["state"] == "failed" and state["state"] == "pending":
                state = {"state": "failed", "reason": "its preparation failed", "run_dir": str(d)}
            elif state["state"] != "done" and (note := run_checkpoint_note(run, d)):  # where a rerun resumes
                state = {**state, "reason": "; ".join(filter(None, (state["reason"], note)))}
            rows.append({"kind": "collapse", "shape": run.shape, "lw": run.lw, "replica": run.replica,
                         "gamma": run.gamma, **state})
    return rows


def run_checkpoint_note(run, run_dir) -> str:
    """Where a collapse resumes from, as its engine's checkpoints say ("" when it holds none)."""
    if run.engine == "mujoco":
        from ..mujoco.checkpoint import checkpoint_note as mujoco_note

        return mujoco_note(run_dir)
    return checkpoint_note(run_dir)


def format_status(rows: list[dict]) -> str:
    counts = {s: sum(r["state"] == s for r in rows) for s in STATES}
    shapes = any(r.get("shape", "u") != "u" for r in rows)  # a shape column only when there are other shapes
    lines = [f"{'kind':9s} " + (f"{'shape':>14s} " if shapes else "") + f"{'l/w':>6s} {'rep':>3s} {'gamma':>6s}  "
             f"{'state':8s} reason"]
    for r in rows:
        g = "" if r["gamma"] is None else f"{r['gamma']:g}"
        sh = f"{r.get('shape', 'u'):>14s} " if shapes else ""
        lines.append(f"{r['kind']:9s} {sh}{r['lw']:6.3f} {r['replica']:3d} {g:>6s}  {r['state']:8s} {r['reason']}")
    lines.append(", ".join(f"{v} {k}" for k, v in counts.items()) + f" of {len(rows)} runs")
    return "\n".join(lines)
