"""The tasks of a campaign, as a worker (Dask or a SLURM array element) runs them.

A task runs one stage (:mod:`dem.liggghts.preparation`, :mod:`dem.liggghts.collapse`) in its run directory under
:meth:`dem.store.RunDir.run` (the lock for the whole run, a heartbeat, every
failure a record) and returns a small record: ``status`` done, failed (with
``error``) or elsewhere (another driver on a shared store runs it).  Tasks are
quiet: no progress bars in campaigns.
"""
from __future__ import annotations

import json

from ..store import RunDir, error_message


def spec_json(cs) -> str:
    """A ColumnSpec as the JSON a task is submitted with."""
    params = {k: v for k, v in cs.normalised().items() if k not in ("lw", "seed", "preset", "shape_spec")}
    return json.dumps({"lw": cs.lw, "seed": cs.seed, "preset": cs.preset, "shape": cs.shape_spec, "params": params},
                      sort_keys=True)


def make_spec(text: str):
    """The ColumnSpec of :func:`spec_json`'s text."""
    from ..liggghts.specs import column_spec

    d = json.loads(text)
    return column_spec(d["lw"], d["seed"], d["preset"], shape=d.get("shape"), **d["params"])


def _failed(stage, run: RunDir | None, error) -> tuple[RunDir | None, str | None]:
    """A failure before the run could start (a bad spec, or a damaged params.json): recorded in
    the run's directory when it exists (found from the stage's identity if ``run`` is not
    known yet), with nothing to unlock."""
    if run is None and stage is not None:
        try:
            at = RunDir.at(*stage.location())
            run = at if at.path.is_dir() else None
        except Exception:  # the identity itself is what failed
            run = None
    return run, (error_message(error) if run is None else run.end(error, running=False))


def run_stage(stage) -> tuple[str, RunDir | None, str | None]:
    """(status, run directory, error) of one stage run by a task: a finished run is taken as it
    stands (without the binary or the lock); else the stage is computed under
    :meth:`RunDir.run` (status done, failed or elsewhere)."""
    run = None
    try:
        run = stage.run_dir()
        if stage.finished(run) is not None:
            return "done", run, None
        status, error = run.run(lambda: stage.compute(run))
    except Exception as exc:  # before the run could start: a bad spec or record
        run, error = _failed(stage, run, exc)
        status = "failed"
    return status, run, error


def prepare_task(spec_json: str, root: str) -> dict:
    """Prepare one column (runs on a worker).  Failures of any kind are records:
    ``status`` is done, failed (with ``error``) or elsewhere (another driver runs it)."""
    from ..liggghts.preparation import Preparation

    try:
        stage = Preparation(make_spec(spec_json), root)
    except Exception as exc:  # a bad spec: there is no directory to record it in
        return {"status": "failed", "run_dir": None, "error": error_message(exc), "spec": spec_json}
    status, run, error = run_stage(stage)
    return {"status": status, "run_dir": None if run is None else str(run.path), "error": error,
            "spec": spec_json}


def collapse_task(prep: dict, gamma: float, t_collapse: float | None, tube_removal: str = "instant",
                  collapse_set: dict | None = None, engine_options=None) -> dict:
    """Collapse a prepared column at gamma (runs on a worker); a record like :func:`prepare_task`'s
    (``prep``: the preparation task's record; ``collapse_set``: the collapse's own settings;
    ``engine_options``: a :class:`~dem.mujoco.collapse.MujocoOptions` to collapse it in MuJoCo,
    None for LIGGGHTS).  A preparation run elsewhere is waited for, and its result used."""
    from ..liggghts.results import PreparationResult

    rec = {"gamma": gamma, "prep_dir": prep["run_dir"], "run_dir": None}
    try:
        prep_run = RunDir(prep["run_dir"]) if prep["run_dir"] else None
        if prep["status"] == "elsewhere":
            prep_run.wait_unlocked()
            if PreparationResult.load(prep_run.path) is None:
                failed = prep_run.failure() or {}
                return {**rec, "status": "failed", "error": "preparation did not finish elsewhere"
                        + (f": {failed['error']}" if failed.get("error") else "")}
        elif prep["status"] != "done":
            return {**rec, "status": "failed", "error": f"preparation failed: {prep['error']}"}
        stage = collapse_stage(prep_run.path, make_spec(prep["spec"]), gamma, t_collapse, tube_removal, collapse_set,
                               engine_options)
    except Exception as exc:
        return {**rec, "status": "failed", "error": error_message(exc)}
    status, run, error = run_stage(stage)
    return {**rec, "status": status, "error": error, "run_dir": None if run is None else str(run.path)}


def collapse_stage(prep_dir, spec, gamma: float, t_collapse: float | None, tube_removal: str = "instant",
                   collapse_set: dict | None = None, engine_options=None):
    """The collapse stage of a campaign's run: LIGGGHTS's (``engine_options`` None) or MuJoCo's."""
    if engine_options is None:
        from ..liggghts.collapse import Collapse

        return Collapse(prep_dir, spec, gamma, t_collapse, tube_removal=tube_removal, collapse_set=collapse_set)
    from ..mujoco.collapse import MujocoCollapse

    o = engine_options
    return MujocoCollapse(prep_dir, spec, gamma, t_collapse, collapse_set=collapse_set, settings=o.settings,
                          t_settle=o.t_settle, relax_steps=o.relax_steps)


def run_here(run, root) -> dict:
    """Run one :class:`~dem.campaign.spec.Run` of a campaign here, at once (a SLURM array
    element): a collapse needs its preparation finished; a run that another driver holds is
    waited for, then its result taken (or it is retried)."""
    from ..errors import InputError

    prep = RunDir(run.prep_dir(root))
    if run.kind == "prepare":
        task = lambda: prepare_task(spec_json(run.column), str(root))  # noqa: E731
    else:
        from ..liggghts.results import PreparationResult

        if PreparationResult.load(prep.path) is None:
            raise InputError(f"{prep.path}: preparation not finished; run its array task first")
        task = lambda: collapse_task({"status": "done", "run_dir": str(prep.path),  # noqa: E731
                                      "spec": spec_json(run.column)}, run.gamma, run.t_collapse, run.tube_removal,
                                     run.collapse_set, run.engine_options)
    rec = task()
    if rec["status"] == "elsewhere":  # another driver runs it: wait for it, then take its result (or retry)
        RunDir(rec["run_dir"]).wait_unlocked()
        rec = task()
    return rec
