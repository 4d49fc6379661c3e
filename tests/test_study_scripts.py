"""The study scripts are thin callers of the package: their helpers are tested through the package
API (postprocess.reports, postprocess.campaign_data); here, what a script does with bad input."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from postprocess.reports import group_difference, shape_family

ROOT = Path(__file__).resolve().parent.parent


def test_shape_labels_map_to_their_families():
    assert [shape_family(x) for x in ("u", "c180k8", "bent105", "z")] == ["u", "c", "bent", "z"]


def test_a_group_difference_leaves_censored_t50_out_of_the_means_and_differences():
    import pandas as pd

    from postprocess.fits import welch_difference

    rows = []
    for column, t50s in (("big", [(2.0, False), (3.0, False), (10.0, True)]), ("small", [(1.0, False), (1.5, False)])):
        for rep, (t50, censored) in enumerate(t50s):
            rows.append({"column": column, "replica": rep, "gamma": 1.5, "t50": t50, "t50_censored": censored,
                         "tau_fit": t50 / 2, "beta": 0.7, "floor": 0.3, "h_end_over_h0": 0.4 + 0.01 * rep})
    rows.append({**rows[-1], "gamma": 3.0})  # the small column alone at a Gamma: not a row of the table
    table = group_difference(pd.DataFrame(rows), "big", "small", by="column")
    assert list(table.gamma) == [1.5]
    row = table.iloc[0]
    assert row.big_t50_censored == 1 and row.big_t50_mean == pytest.approx(2.5) and row.small_t50_mean == pytest.approx(1.25)
    w = welch_difference([2.0, 3.0], [1.0, 1.5])
    assert (row.t50_diff, row.t50_diff_lo, row.t50_diff_hi) == pytest.approx((w["diff"], w["lo"], w["hi"]))
    # tau is not censored with t50: all three big fills count
    assert row.big_tau_fit_mean == pytest.approx(np.mean([1.0, 1.5, 5.0])) and row.big_fills == 3
    assert math.isnan(row.beta_diff_p)  # identical betas: no spread, no p


@pytest.mark.parametrize("script, args", [
    ("studies/fidelity2/columns.py", ["missing.toml", "missing2.toml", "--out", "o"]),
    ("studies/fidelity2/analyse.py", ["missing.toml", "--out", "o"]),
    ("studies/fidelity2/hypotheses.py", ["missing.toml", "missing2.toml", "--out", "o"]),
    ("studies/fidelity/creep.py", ["missing.toml"]),
    ("studies/fidelity2/thickness.py", ["missing.toml", "missing2.toml", "--out", "o"]),
    ("studies/fidelity2/creep.py", ["missing.toml", "--out", "o"]),
])
def test_a_study_script_given_a_missing_spec_says_so_in_one_line(script, args, tmp_path):
    import subprocess

    out = subprocess.run([sys.executable, str(ROOT / script), *args], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 2, out.stderr
    assert out.stderr == f"{Path(script).name}: error: campaign spec missing.toml: no such file\n"
    assert list(tmp_path.iterdir()) == []


def test_the_shape_comparison_given_no_report_says_so_in_one_line(tmp_path):
    import subprocess

    out = subprocess.run([sys.executable, str(ROOT / "studies/shapes/dem_compare.py"), "nowhere", "--mc", "m",
                          "--out", "o"], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 2, out.stderr
    assert out.stderr == "dem_compare.py: error: report nowhere: no collapses.csv (write it with `dem campaign report`)\n"
    assert list(tmp_path.iterdir()) == []
