"""Run a campaign on an HPC cluster through dask-jobqueue (pip install dask-jobqueue).

    python examples/slurm_cluster.py examples/paper.toml runs/paper

Each SLURM job is one Dask worker with one core, i.e. one LIGGGHTS run at a
time; the cluster scales between 0 and MAX_JOBS jobs as work is queued.  For
PBS/Torque use ``dask_jobqueue.PBSCluster`` with the same arguments.  On a
cluster without Dask, ``dem campaign sbatch SPEC`` writes plain job arrays.
"""
from __future__ import annotations

import sys

MAX_JOBS = 64


def main(spec_path: str, root: str) -> int:
    from dask_jobqueue import SLURMCluster
    from distributed import Client

    from dem.campaign import CampaignSpec, format_status, campaign_status, run_campaign

    spec = CampaignSpec.from_toml(spec_path)
    cluster = SLURMCluster(
        cores=1, processes=1, memory="2GB", walltime="24:00:00",
        job_extra_directives=["--cpus-per-task=1"],  # add e.g. "--partition=compute" here
    )
    cluster.adapt(minimum_jobs=0, maximum_jobs=MAX_JOBS)
    with Client(cluster) as client:
        records = run_campaign(spec, root, client)
    cluster.close()
    print(format_status(campaign_status(spec, root)))
    return int(any(r["status"] == "failed" for r in records))


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
