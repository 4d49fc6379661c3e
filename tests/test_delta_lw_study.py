"""The Delta(l/w) study's analysis on synthetic collapses with a known activation law: t50 = f^-1
exp(Delta(l/w) / Gamma) exactly, Delta(l/w) a parabola with its maximum at l/w = 0.5 (and a monotonic
one), so that every number the study reports has a known right answer."""
import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "studies" / "delta_lw" / "analyse.py"
F = 30.0
LWS = (0.15, 0.25, 0.4, 0.55, 0.7, 1.0)
GAMMAS = (1.5, 2.0, 3.0)


def study():
    spec = importlib.util.spec_from_file_location("delta_lw_analyse", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def synthetic(delta_of, fills=3, noise=0.05, seed=0):
    """(collapses, preparations): ln(f t50) = Delta(l/w)/Gamma + a fill's own offset + noise."""
    rng = np.random.default_rng(seed)
    coll, prep = [], []
    for lw in LWS:
        for rep in range(fills):
            offset = rng.normal(0, noise)
            for g in GAMMAS:
                t50 = np.exp(delta_of(lw) / g + offset + rng.normal(0, noise)) / F
                coll.append({"shape": "u", "lw": lw, "replica": rep, "gamma": g, "t50": t50, "t50_censored": False,
                             "tau": t50 / 1.2, "tau_fit": t50 / 1.2, "tau_censored": False, "tau_lower_bound": np.nan,
                             "beta": 0.8, "floor": 0.3, "phi_f": 0.3 - 0.15 * lw, "N_mean_dem": 2 + 18 * lw,
                             "h0": 0.0164, "h_end": 0.005})
            prep.append({"lw": lw, "replica": rep, "phi_f": 0.3 - 0.15 * lw, "N_mean_dem": 2 + 18 * lw})
    return pd.DataFrame(coll), pd.DataFrame(prep)


def test_the_known_activation_and_its_interior_maximum_are_recovered():
    mod = study()
    law = lambda lw: 10.0 - 20.0 * (lw - 0.5) ** 2  # noqa: E731  the maximum, 10, at l/w = 0.5
    coll, prep = synthetic(law)
    delta = mod.delta_table(coll, prep, F, None)
    assert list(delta.lw) == list(LWS) and (delta.fills == 3).all()
    for _, r in delta.iterrows():
        assert r.delta_free_t50_lo < law(r.lw) < r.delta_free_t50_hi
        assert r.delta_origin == pytest.approx(law(r.lw), abs=0.5)
    assert delta.N_mean_dem.is_monotonic_increasing and delta.phi_f.is_monotonic_decreasing
    peaks = mod.peak_table(coll, F)
    boot = peaks[(peaks.measure == "delta_origin") & peaks.method.str.startswith("vertex")].iloc[0]
    # the law is exactly quadratic, so the fills' noise moves the vertex by little: a narrow interval at 0.5
    assert boot.interior and boot.lo <= boot.lw_max <= boot.hi and boot.lw_max == pytest.approx(0.5, abs=0.02)
    assert 0.45 < boot.lo and boot.hi < 0.55
    paper = peaks[(peaks.measure == "delta_origin") & peaks.method.str.startswith("y-weighted")].iloc[0]
    assert paper.interior and paper.lw_max == pytest.approx(0.5, abs=0.1)


def test_a_monotonic_activation_has_no_interior_maximum_and_a_significant_trend():
    mod = study()
    coll, prep = synthetic(lambda lw: 3.0 + 6.0 * lw)
    peaks = mod.peak_table(coll, F)
    at = peaks[peaks.measure == "delta_origin"]
    assert not at[at.method.str.startswith("y-weighted")].interior.iloc[0]
    tr = at[at.method.str.startswith("linear trend")].iloc[0]
    assert tr.note == "increasing" and tr.lo < 6.0 < tr.hi


def test_the_competition_fit_recovers_a_known_power_law():
    mod = study()
    coll, prep = synthetic(lambda lw: 0.0, noise=0.0)
    n = 2 + 18 * coll.lw
    coll["t50"] = 0.2 * n ** 0.8  # t50 = c <N>^k, k = 0.8 at every Gamma
    comp = mod.competition_table(coll, prep)
    row = comp[(comp.against == "N_mean_dem") & (comp.gamma == 2.0)].iloc[0]
    assert row.k == pytest.approx(0.8, rel=1e-6)
