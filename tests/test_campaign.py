"""Campaigns on a real dask.distributed LocalCluster with the real LIGGGHTS binary."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from campaign_specs import write_spec
from dem.campaign import CampaignSpec, campaign_status, run_campaign

pytestmark = pytest.mark.liggghts

@pytest.fixture(scope="module")
def client():
    if shutil.which("liggghts") is None:
        pytest.skip("liggghts is not installed (make test installs it)")
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      host="127.0.0.1") as cluster, Client(cluster) as c:
        yield c


def test_campaign_runs_resumes_and_reports(tmp_path, client):
    spec = CampaignSpec.from_toml(write_spec(tmp_path))
    root = tmp_path / "runs"
    records = run_campaign(spec, root, client, progress=False)
    assert len(records) == 6 and all(r["status"] == "done" for r in records)
    rows = campaign_status(spec, root)
    assert [r["state"] for r in rows] == ["done"] * 6
    results = sorted(root.glob("prep-*/collapse-*/result.json"))
    stamps = [p.stat().st_mtime_ns for p in results]
    again = run_campaign(spec, root, client, progress=False)
    assert all(r["status"] == "done" for r in again)
    assert [p.stat().st_mtime_ns for p in results] == stamps  # nothing recomputed
    # a run killed half-way (no result.json) is redone, and only it
    victim = results[0]
    victim.unlink()
    assert sum(r["state"] == "pending" for r in campaign_status(spec, root)) == 1
    run_campaign(spec, root, client, progress=False)
    assert victim.exists()
    assert [p.stat().st_mtime_ns for p in results[1:]] == stamps[1:]
    # the report: tidy tables and figures
    import pandas as pd

    from dem.campaign import write_report

    rep = write_report(spec, root, Path(__file__).parent.parent / "docs" / "mc" / "paper-default" / "table.csv")
    tidy = pd.read_parquet(rep / "collapses.parquet")
    assert len(tidy) == 4 and {"t50", "model", "tau", "beta"} <= set(tidy.columns)
    assert pd.read_csv(rep / "collapses.csv").shape == tidy.shape
    for png in ("fig4a_arrhenius", "fig4b_delta", "phi_f_dem_vs_mc", "N_dem_vs_mc", "fig3b_lw0.300"):
        assert (rep / f"{png}.png").stat().st_size > 5000
    assert "Paper: Δ of order 10" in (rep / "index.md").read_text()
    # a store moved elsewhere stays valid, and new runs land in the new place
    moved = tmp_path / "moved"
    shutil.copytree(root, moved)
    shutil.rmtree(next(moved.glob("prep-*/collapse-*")))
    before = sorted(p.relative_to(root) for p in root.rglob("result.json"))
    run_campaign(spec, moved, client, progress=False)
    assert sorted(p.relative_to(moved) for p in moved.rglob("result.json")) == before
    assert sorted(p.relative_to(root) for p in root.rglob("result.json")) == before
    # a factor study over campaigns (here the same one twice, from two stores)
    from dem.campaign import compare_campaigns

    study = compare_campaigns([spec, spec], tmp_path / "study", roots=[root, moved])
    table = pd.read_csv(study / "study.csv")
    assert len(table) == 2 * len(spec.shapes) and {"slope_t50", "delta_t50", "core_s_per_sim_s"} <= set(table.columns)
    assert (study / "arrhenius.png").stat().st_size > 5000 and "Δ′" in (study / "index.md").read_text()


def test_sbatch_script_runs_every_task_through_a_fake_slurm(tmp_path):
    """A stand-in ``sbatch`` records each array script; running the arrays in order
    (preparations, then the collapses) must finish the whole campaign."""
    import os
    import re

    spec_path = write_spec(tmp_path, "slurm")
    root = tmp_path / "runs"
    out = subprocess.run([sys.executable, "-m", "dem.cli", "campaign", "sbatch", str(spec_path), "--root", str(root)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "sbatch").write_text('#!/bin/bash\nn=$(ls "$FAKE_SLURM" | grep -c "sh$")\ncat > "$FAKE_SLURM/job$n.sh"\n'
                                 'echo "$@" > "$FAKE_SLURM/job$n.args"\necho $((1000 + n))\n')
    (fake / "sbatch").chmod(0o755)
    jobs = tmp_path / "jobs"
    jobs.mkdir()
    env = {**os.environ, "PATH": f"{fake}:{os.environ['PATH']}", "FAKE_SLURM": str(jobs)}
    sub = subprocess.run(["bash", str(root / "submit.sh")], capture_output=True, text=True, env=env, timeout=60)
    assert sub.returncode == 0, sub.stderr
    scripts = sorted(jobs.glob("job*.sh"))
    assert len(scripts) == 1 + 2  # the preparations, then one array per Gamma
    assert "aftercorr:1000" in (jobs / "job1.args").read_text()
    for script in scripts:
        lo, hi = map(int, re.search(r"--array=(\d+)-(\d+)", script.read_text()).groups())
        for i in range(lo, hi + 1):
            run = subprocess.run(["bash", str(script)], env={**env, "SLURM_ARRAY_TASK_ID": str(i)},
                                 capture_output=True, text=True, timeout=300)
            assert run.returncode == 0, run.stderr
    spec = CampaignSpec.from_toml(spec_path)
    assert [r["state"] for r in campaign_status(spec, root)] == ["done"] * 6
