"""The analysis layer: a campaign's finished runs read through RunDir.result() (a store made by the
stand-in LIGGGHTS binary, tests/fake_liggghts.py), the tables the studies write (run directories
relative to the store), what a dump says, and the Delta(l/w) fits on synthetic collapses."""
import shutil
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

import fake_liggghts
from campaign_specs import write_spec
from dem.campaign import CampaignSpec, run_task, task_list
from dem.errors import InputError
from postprocess import campaign_data as data
from postprocess.reports import delta_maximum, fill_deltas, for_writing


@pytest.fixture
def store(tmp_path, fake):
    spec = CampaignSpec.from_toml(write_spec(tmp_path, "data"))
    root = tmp_path / "runs"
    for i in range(len(task_list(spec))):
        assert run_task(spec, root, i)["status"] == "done"
    return spec, root


def test_the_finished_runs_of_a_spec_are_read_through_their_result(store):
    spec, root = store
    preps, collapses = data.finished(spec, root, "prepare"), data.finished(spec, root, "collapse")
    assert [(r.lw, r.replica) for r in preps] == [(0.3, 0), (0.6, 0)]
    assert [(r.lw, r.gamma) for r in collapses] == [(0.3, 2.0), (0.3, 3.0), (0.6, 2.0), (0.6, 3.0)]
    run = collapses[0]
    assert run.path.parent == preps[0].path and run.prep_path == preps[0].path
    assert run.run_dir == f"{preps[0].path.name}/{run.path.name}" and run.result["gamma"] == 2.0
    assert run.column.lw == 0.3 and run.column.seed == spec.seed
    (run.path / "h.csv").unlink()  # an output it needs is gone: not finished, whatever result.json says
    (preps[1].path / "column.restart").unlink()
    assert [(r.lw, r.gamma) for r in data.finished(spec, root, "collapse")] == [(0.3, 3.0), (0.6, 2.0), (0.6, 3.0)]
    assert [r.lw for r in data.finished(spec, root, "prepare")] == [0.3]
    with pytest.raises(InputError, match="kind must be one of prepare, collapse"):
        data.finished(spec, root, "collapses")


def test_the_tables_name_runs_relative_to_their_store_wherever_it_lies(store, tmp_path):
    spec, root = store
    preps, colls, tidy = data.preparation_table(spec, root), data.collapse_table(spec, root), data.tidy_table(spec, root)
    assert len(preps) == 2 and len(colls) == 4 and len(tidy) == 4
    assert all((root / d).is_dir() and not d.startswith("/") for d in (*preps.run_dir, *colls.run_dir, *tidy.run_dir))
    assert {"tau_phase", "tau_mean", "t50_phase", "t50_mean", "max_phase_minus_mean"} <= set(colls.columns)
    assert ((preps.surface_share >= 0) & (preps.surface_share <= 1)).all() and (preps.bodies == 6).all()
    assert list(tidy.run_path) == [str(root / d) for d in tidy.run_dir]
    assert "run_path" not in for_writing(tidy) and "run_dir" in for_writing(tidy)
    moved = tmp_path / "elsewhere" / "store"
    shutil.copytree(root, moved)
    shutil.rmtree(root)
    again = data.tidy_table(spec, moved)
    assert list(again.run_dir) == list(tidy.run_dir) and list(data.preparation_table(spec, moved).run_dir) == list(preps.run_dir)
    assert all(p.startswith(str(moved)) for p in again.run_path)
    assert data.shortest_record(spec) == pytest.approx(0.1333)


def test_surface_share_counts_the_bodies_within_half_a_w_of_the_wall_or_the_top(tmp_path):
    column = SimpleNamespace(tube_diameter=0.02, w=0.002)
    centroids = [(0.0095, 0, 0.005), (0, -0.0092, 0.004), (0, 0, 0.0195), (0, 0, 0.005), (0.003, 0.003, 0.01)]
    points, body = [], []
    for b, (x, y, z) in enumerate(centroids):  # two spheres per body, centred on its centroid
        points += [(x, y, z - 1e-4), (x, y, z + 1e-4)]
        body += [b + 1, b + 1]
    fake_liggghts._vtu(tmp_path / "f.vtu", points, [1e-4] * len(points), list(range(1, len(points) + 1)), body)
    assert data.surface_share(tmp_path / "f.vtu", column, height=0.02) == pytest.approx(3 / 5)
    assert data.surface_share(tmp_path / "f.vtu", column, height=0.03) == pytest.approx(2 / 5)


def test_mean_entanglement_of_a_dump_is_that_of_its_exact_poses(store):
    from dem.liggghts.poses import column_entanglement

    spec, root = store
    prep = data.finished(spec, root, "prepare")[1]  # the stand-in's column: translated copies of the clump
    shape, D = prep.column.shape, prep.column.D
    pos = np.array([(0.0, 0.0, D * (1 + 1.5 * b)) for b in range(fake_liggghts.N_BODIES)])
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(pos), 1))
    exact = float(np.mean(column_entanglement(shape, pos, quat).N))
    tmpl = data.template(prep.path)
    assert data.mean_entanglement(prep.path / "column.vtu", shape, tmpl) == pytest.approx(exact)
    assert np.isnan(data.mean_entanglement(prep.path / "column.vtu", shape, tmpl, inside_radius=0.0))


def synthetic_tidy(delta_of_lw, rng, lws=(0.15, 0.25, 0.4, 0.55, 0.7), fills=3, gammas=(1.5, 2.0, 2.5, 3.0),
                   f=30.0, noise=0.05):
    """A tidy collapse table whose t50 = f^-1 exp(Delta(l/w) / Gamma), lognormal noise, none censored."""
    rows = []
    for lw in lws:
        for rep in range(fills):
            for g in gammas:
                t50 = np.exp(delta_of_lw(lw) / g) / f * np.exp(rng.normal(0, noise))
                rows.append({"shape": "u", "lw": lw, "replica": rep, "gamma": g, "t50": t50, "t50_censored": False,
                             "tau": t50, "tau_fit": t50, "tau_censored": False, "tau_lower_bound": None, "beta": 1.0,
                             "floor": None, "phi_f": 0.2, "N_mean_dem": 4.0})
    return pd.DataFrame(rows)


def test_delta_per_fill_and_its_maximum_over_lw_are_recovered_from_synthetic_collapses():
    peaked = lambda lw: 10.0 - 40.0 * (lw - 0.4) ** 2  # noqa: E731
    tidy = synthetic_tidy(peaked, np.random.default_rng(7))
    per_fill = fill_deltas(tidy, 30.0)
    assert len(per_fill) == 15 and (per_fill.collapses == 4).all()
    covered = np.mean([lo < peaked(lw) < hi for lw, lo, hi in zip(per_fill.lw, per_fill.delta_lo, per_fill.delta_hi)])
    assert covered >= 0.8 and np.allclose(per_fill.delta, [peaked(lw) for lw in per_fill.lw], atol=1.0)
    best = delta_maximum(tidy, 30.0, n_boot=300, seed=1)
    paper, boot = best["paper"], best["bootstrap"]
    assert paper.interior and 0.3 < paper.value < 0.5
    # the coverage of the bootstrap's interval is tested in test_fits.py; here: the pieces fit together
    assert boot.interior and boot.ci_low <= boot.value <= boot.ci_high and abs(boot.value - 0.4) < 0.02
    assert best["trend"].direction == "none" and best["lw"] == [0.15, 0.25, 0.4, 0.55, 0.7]
    rising = delta_maximum(synthetic_tidy(lambda lw: 4.0 + 8.0 * lw, np.random.default_rng(8)), 30.0, n_boot=200)
    assert rising["trend"].direction == "increasing"
    assert rising["trend"].slope.ci_low < 8.0 < rising["trend"].slope.ci_high
    assert not rising["paper"].interior and not rising["bootstrap"].interior
