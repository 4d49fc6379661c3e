"""SLURM without Dask: the campaign as job arrays of ``dem campaign task SPEC --index K``.

The arrays come from the one expansion of the spec (:func:`dem.campaign.spec.expand`):
one array of preparations (element i runs preparation i), then one array per Gamma
whose element i runs the collapse of preparation i at that Gamma, and starts when
preparation i has succeeded (``--dependency=aftercorr``).  The task index each
element runs is looked up in the expansion (:func:`slurm_arrays`), not computed by
a formula that would have to match it.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .spec import CampaignSpec, Run, expand


def task_list(spec: CampaignSpec) -> list[dict]:
    """Every run of the campaign as a self-contained task, in task-index order (preparations
    first): kind, lw, replica (and gamma)."""
    return [run.describe() for run in expand(spec)]


def slurm_arrays(runs: list[Run]) -> list[tuple[str, float | None, list[int]]]:
    """The job arrays: ``(kind, gamma, indices)``, where element i of the array runs task
    ``indices[i]``; first the preparations, then one array per Gamma, whose element i is the
    collapse of preparation i."""
    preps = [run for run in runs if run.kind == "prepare"]
    position = {run.index: i for i, run in enumerate(preps)}
    arrays = [("prepare", None, [run.index for run in preps])]
    gammas = sorted({(run.gamma_index, run.gamma) for run in runs if run.kind == "collapse"})
    for k, g in gammas:
        element = [None] * len(preps)
        for run in runs:
            if run.kind == "collapse" and run.gamma_index == k:
                element[position[run.prep]] = run.index
        assert None not in element, "every preparation has a collapse at every Gamma"
        arrays.append(("collapse", g, element))
    return arrays


def task_run(spec: CampaignSpec, index: int) -> Run:
    """The run of task ``index`` (InputError, naming the allowed range, outside the expansion)."""
    runs = expand(spec)
    if not 0 <= index < len(runs):
        raise InputError(f"task index must be in [0, {len(runs) - 1}], got {index}")
    return runs[index]


def run_task(spec: CampaignSpec, root, index: int) -> dict:
    """Run task ``index`` of the campaign here (one SLURM array element)."""
    from .tasks import run_here

    return run_here(task_run(spec, index), root)


def sbatch_script(spec: CampaignSpec, spec_path, root, partition: str | None = None, time_limit: str = "24:00:00",
                  python: str | None = None) -> str:
    """SLURM submission: one job array of preparations, then, per Gamma, an array of
    collapses whose element i starts when preparation i has succeeded (aftercorr)."""
    import shlex
    import sys

    arrays = slurm_arrays(expand(spec))
    (_, _, prep_tasks), collapse_arrays = arrays[0], arrays[1:]
    n_prep, n_g = len(prep_tasks), len(collapse_arrays)
    exe = shlex.quote(python or sys.executable)
    spec_q, root_q = shlex.quote(str(Path(spec_path).resolve())), shlex.quote(str(Path(root).resolve()))
    part = f"#SBATCH --partition={partition}\n" if partition else ""
    header = (f"#SBATCH --array=0-{n_prep - 1}\n#SBATCH --ntasks=1\n#SBATCH --cpus-per-task=1\n"
              f"#SBATCH --time={time_limit}\n{part}#SBATCH --output={root_q}/slurm/%x-%A_%a.out\n")
    run = f"{exe} -m dem.cli campaign task {spec_q} --root {root_q} --index"

    def body(tasks: list[int]) -> str:
        # element i runs task tasks[i] (from the campaign's expansion)
        return f'tasks=({" ".join(map(str, tasks))})\n{run} "${{tasks[$SLURM_ARRAY_TASK_ID]}}"'

    out = [f"""#!/bin/bash
# Submit campaign {spec.name!r}: {n_prep} preparations (one array), then {n_prep * n_g} collapses
# ({n_g} arrays, one per Gamma); collapse i of each array starts when preparation i has succeeded
# (aftercorr). One run per array task, one core each. Resumable: finished runs are skipped, so
# resubmitting after a failure redoes only what is missing.
set -euo pipefail
mkdir -p {root_q}/slurm
prep_id=$(sbatch --parsable <<'SLURM'
#!/bin/bash
#SBATCH --job-name={spec.name}-prep
{header}{body(prep_tasks)}
SLURM
)"""]
    for _, g, tasks in collapse_arrays:
        out.append(f"""sbatch --dependency=aftercorr:${{prep_id}} <<'SLURM'
#!/bin/bash
#SBATCH --job-name={spec.name}-g{g:g}
{header}{body(tasks)}
SLURM""")
    out.append('echo "submitted preparations as job ${prep_id}, and the collapses after them"')
    return "\n".join(out) + "\n"
