"""The study scripts' own statistics, against closed forms (the scripts are not a package: loaded by path)."""
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

ROOT = Path(__file__).resolve().parent.parent


def load(relative):
    spec = importlib.util.spec_from_file_location(Path(relative).stem, ROOT / relative)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_welch_difference_interval_is_the_welch_satterthwaite_closed_form():
    welch = load("studies/shapes/dem_compare.py").welch
    a, b = np.array([9.71, 8.90, 9.29]), np.array([8.40, 8.43, 8.35, 8.38])
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    half = stats.t.ppf(0.975, df) * math.sqrt(va + vb)
    t = (a.mean() - b.mean()) / math.sqrt(va + vb)
    w = welch(a, b)
    assert w["diff"] == pytest.approx(a.mean() - b.mean(), rel=1e-12)
    assert (w["lo"], w["hi"]) == pytest.approx((w["diff"] - half, w["diff"] + half), rel=1e-9)
    assert w["p"] == pytest.approx(2 * stats.t.sf(abs(t), df), rel=1e-9)
    one = welch(a[:1], b)  # one value on a side: a difference, no interval
    assert one["diff"] == pytest.approx(a[0] - b.mean()) and math.isnan(one["lo"]) and math.isnan(one["p"])


def test_shape_labels_map_to_their_families():
    family = load("studies/shapes/dem_compare.py").family
    assert [family(x) for x in ("u", "c180k8", "bent105", "z")] == ["u", "c", "bent", "z"]
