"""The ONE expansion of a campaign spec into runs (dem.campaign.spec.expand), and everything that
uses it: the task list, status, `campaign task --index` and the sbatch arrays.  No LIGGGHTS."""
import subprocess

import pytest

from dem.campaign import CampaignSpec, campaign_status, expand, preparations, sbatch_script, slurm_arrays, task_list
from dem.errors import InputError
from dem.liggghts.rundirs import collapse_dir, prepare_dir

SPEC = """
name = "plan"
shapes = [0.3, 0.45, 0.6]
gammas = [2.0, 3.0, 1.5]
replicas = 2
seed = 5
t_collapse_at = {"1.5" = 7.0}
tube_removal = "lift"
[overrides]
t_collapse = 0.5
column_height = 0.005
tube_diameter = 0.018
plate_half_width = 0.04
"""


@pytest.fixture
def spec(tmp_path, monkeypatch):
    monkeypatch.delenv("DEM_TEMPLATES", raising=False)
    path = tmp_path / "plan.toml"
    path.write_text(SPEC)
    return CampaignSpec.from_toml(path)


def test_the_expansion_lists_every_run_once_in_task_order(spec):
    runs = expand(spec)
    n_prep, n_g = 3 * 2, 3
    assert len(runs) == n_prep * (1 + n_g) and [r.index for r in runs] == list(range(len(runs)))
    preps = runs[:n_prep]
    assert all(r.kind == "prepare" and r.prep == r.index for r in preps)
    assert [(r.lw, r.replica) for r in preps] == [(lw, k) for lw in (0.3, 0.45, 0.6) for k in (0, 1)]
    assert all(r.column.seed == 5 + r.replica and r.column.lw == r.lw for r in preps)
    for r in runs[n_prep:]:
        p = runs[r.prep]
        assert r.kind == "collapse" and p.kind == "prepare" and (p.lw, p.replica) == (r.lw, r.replica)
        assert spec.gammas[r.gamma_index] == r.gamma and r.tube_removal == "lift"
        # the record: t_collapse_at, else the column's own (the overrides' t_collapse)
        assert r.t_collapse == (7.0 if r.gamma == 1.5 else 0.5) == spec.record(r.gamma, r.column)
    # every (preparation, Gamma) once
    assert len({(r.prep, r.gamma) for r in runs[n_prep:]}) == n_prep * n_g
    groups = preparations(runs)
    assert [p.index for p, _ in groups] == list(range(n_prep))
    assert all([c.gamma for c in cs] == spec.gammas and {c.prep for c in cs} == {p.index} for p, cs in groups)
    # the task list is the expansion
    assert task_list(spec) == [r.describe() for r in runs]
    assert task_list(spec)[n_prep] == {"kind": "collapse", "lw": 0.3, "replica": 0, "gamma": 2.0}


def test_status_walks_the_expansion_with_the_store_names(spec, tmp_path):
    root = tmp_path / "runs"
    runs = expand(spec)
    rows = campaign_status(spec, root)
    assert len(rows) == len(runs) and all(r["state"] == "pending" for r in rows)
    expected = []
    for prep, collapses in preparations(runs):
        pd_ = prepare_dir(root, prep.column)
        expected.append(("prepare", prep.lw, prep.replica, None, str(pd_)))
        expected += [("collapse", c.lw, c.replica, c.gamma,
                      str(collapse_dir(pd_, c.gamma, c.t_collapse, tube_removal="lift"))) for c in collapses]
    assert [(r["kind"], r["lw"], r["replica"], r["gamma"], r["run_dir"]) for r in rows] == expected
    assert all(str(runs[r.index].run_dir(root)) in {row["run_dir"] for row in rows} for r in runs)


def test_the_sbatch_arrays_come_from_the_expansion(spec, tmp_path):
    runs = expand(spec)
    arrays = slurm_arrays(runs)
    assert [(kind, g) for kind, g, _ in arrays] == [("prepare", None), ("collapse", 2.0), ("collapse", 3.0),
                                                      ("collapse", 1.5)]
    preps = [r for r in runs if r.kind == "prepare"]
    assert arrays[0][2] == [r.index for r in preps]
    for k, (_, g, tasks) in enumerate(arrays[1:]):
        for i, t in enumerate(tasks):  # element i: the collapse of preparation i at this Gamma
            assert runs[t].kind == "collapse" and runs[t].prep == preps[i].index and runs[t].gamma == g
            assert runs[t].gamma_index == k
    # the script runs exactly those indices: each array body, executed by bash for every element
    # (with `echo` as the Python), prints the --index it would run
    script = sbatch_script(spec, tmp_path / "plan.toml", tmp_path / "runs", python="echo")
    bodies = [part.split("\n", 1)[1].rsplit("\nSLURM", 1)[0] for part in script.split("<<'SLURM'\n")[1:]]
    assert len(bodies) == len(arrays)
    for body, (_, _, tasks) in zip(bodies, arrays):
        assert f"#SBATCH --array=0-{len(preps) - 1}\n" in body
        ran = []
        for i in range(len(preps)):
            out = subprocess.run(["bash", "-c", body], env={"SLURM_ARRAY_TASK_ID": str(i), "PATH": "/usr/bin:/bin"},
                                 capture_output=True, text=True, check=True)
            ran.append(int(out.stdout.split("--index")[1]))
        assert ran == tasks
    assert sorted(t for _, _, tasks in arrays for t in tasks) == list(range(len(runs)))
    assert script.count("sbatch --dependency=aftercorr:${prep_id}") == 3


def test_a_task_index_outside_the_expansion_is_an_error(spec, tmp_path):
    from dem.campaign import run_task

    with pytest.raises(InputError, match=r"task index must be in \[0, 23\], got 24"):
        run_task(spec, tmp_path / "runs", 24)
    with pytest.raises(InputError, match="preparation not finished"):
        run_task(spec, tmp_path / "runs", 6)  # a collapse before its preparation
