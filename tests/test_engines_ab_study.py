"""The engines' A/B study script (studies/engines/ab.py): its LIGGGHTS twins, its pairing of the two
engines' collapses, and its refusals."""
import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd

from dem.campaign.spec import expand

SCRIPT = Path(__file__).resolve().parent.parent / "studies" / "engines" / "ab.py"


def study():
    spec = importlib.util.spec_from_file_location("engines_ab", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_ab_spec_collapses_its_twins_preparations_in_mujoco(tmp_path):
    ab = study()
    specs = ab.specs()
    assert {s.name for s in specs} >= {"ab_lw_1.0", "ab_lw_1.0_spheres", "ab_lw_1.0_noslip0"}
    for spec in specs:
        twin = ab.twin(spec)
        assert spec.engine == "mujoco" and twin.engine == "liggghts" and not twin.collapse_overrides
        runs, twins = expand(spec), expand(twin)
        assert [r.prep_dir(tmp_path) for r in runs if r.kind == "prepare"] == \
               [r.prep_dir(tmp_path) for r in twins if r.kind == "prepare"]
        assert all(r.run_dir(tmp_path).name.startswith("collapse-mujoco-") for r in runs if r.kind == "collapse")
        assert all(r.run_dir(tmp_path).name.startswith("collapse-g") for r in twins if r.kind == "collapse")


def test_pairs_put_each_mujoco_collapse_beside_the_liggghts_one_of_its_fill_and_gamma():
    ab = study()
    rows = []
    for engine, campaign in (("liggghts", "x-liggghts"), ("mujoco", "x")):
        for rep in (0, 1):
            for g in (1.5, 3.0):
                t50 = (10 if engine == "mujoco" else 1) * (rep + 1) * g
                rows.append({"engine": engine, "campaign": campaign, "lw": 1.0, "replica": rep, "gamma": g,
                             "t50": t50, "tau_fit": t50 / 2})
    coll = pd.DataFrame(rows)
    coll = coll[~((coll.engine == "mujoco") & (coll.replica == 1) & (coll.gamma == 3.0))]  # not run yet
    pairs = ab.pairs(coll)
    assert len(pairs) == 3
    assert np.allclose(pairs.t50_mujoco, 10 * pairs.t50_liggghts)
    assert np.allclose(pairs.t50_liggghts, (pairs.replica + 1) * pairs.gamma)


def test_a_missing_store_is_refused_in_one_line(tmp_path, capsys):
    ab = study()
    assert ab.main(["--root", str(tmp_path / "nowhere"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--root" in err[0]
    assert not (tmp_path / "out").exists()
