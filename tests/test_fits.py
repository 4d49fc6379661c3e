import math

import numpy as np
import pytest
from scipy import stats

from dem.geometry import u_particle
from dem.sweep import SweepSpec, aggregate
from postprocess import fits


def test_proportional_fit_recovers_slope_and_covers_it(rng):
    x = np.linspace(0.01, 0.05, 30)
    covered = 0
    for _ in range(400):
        y = 8.0 * x + rng.normal(scale=0.005, size=x.size)
        est = fits.fit_proportional(x, y)
        covered += est.ci_low <= 8.0 <= est.ci_high
    assert 0.92 <= covered / 400 <= 0.98
    est = fits.fit_proportional(x, 8.0 * x)
    assert est.value == pytest.approx(8.0, rel=1e-12) and est.stderr < 1e-9


def test_reciprocal_scale_recovers_alpha(rng):
    C = fits.fit_proportional([1, 2, 3], [8.7, 17.4, 26.1])
    X = np.linspace(0.1, 1.0, 25)
    k_true = 4 * 8.7 / 2.6
    k = fits.fit_proportional(X, k_true * X + rng.normal(scale=0.05, size=X.size))
    a = fits.reciprocal_scale(C, k)
    assert a.ci_low < 2.6 < a.ci_high
    assert a.halfwidth < 0.05


def test_peak_location_of_a_sampled_curve():
    x = np.arange(0, 1.3, 0.036)
    y = np.exp(-((x - 0.41) / 0.3) ** 2)
    assert fits.peak_location(x, y) == pytest.approx(0.41, abs=0.005)
    assert fits.quadratic_peak([0, 1, 2], [0, 1, 0]) == pytest.approx(1.0)
    assert np.isnan(fits.quadratic_peak([0, 1, 2], [1, 0, 1]))


def synthetic_records(C, alpha, lws, replicas, rng, noise=0.002):
    """Sweep records whose phi and <N> obey the random contact model exactly, plus noise."""
    recs = []
    for lw in lws:
        s = u_particle(lw)
        # a smooth synthetic v_e(l/w), not the real one: the fit must not care
        v_e = 400.0 + 900.0 * lw + 500.0 * lw**2
        recs.append({"kind": "excluded_volume", "lw": lw, "v_p": s.volume, "v_e": v_e, "v_e_stderr": 1.0})
        for r in range(replicas):
            phi = C * s.volume / v_e * (1 + noise * rng.standard_normal())
            # the paper's <N> = (4C/alpha) v_p (l - D)(w - 2D) / (pi v_e D^2), written out (D = 1, w = 14)
            X = s.volume * max(lw * 14 - 1, 0.0) * 12 / (np.pi * v_e)
            N = 4 * C / alpha * X * (1 + noise * rng.standard_normal())
            recs.append({"kind": "packing", "lw": lw, "replica": r, "phi_f": phi, "phi_bulk": phi, "N_mean": N,
                         "N_sym_mean": 2 * N, "n_particles": 100, "N_hist": {"0": 100}, "converged": True,
                         "v_p": s.volume})
    return recs


def test_aggregate_recovers_C_alpha_and_the_theory_peak(rng):
    lws = [round(0.036 * k, 3) for k in range(37)]
    recs = synthetic_records(8.0, 2.5, lws, 3, rng)
    res = aggregate(recs, SweepSpec(lws=lws), bootstrap=50)
    f = res["fits"]
    assert f["C"]["ci_low"] < 8.0 < f["C"]["ci_high"]
    assert f["alpha"]["ci_low"] < 2.5 < f["alpha"]["ci_high"]
    # the theory peak of v_p (l-D)(w-2D) / v_e^2 on a fine grid
    grid = np.linspace(0, 1.296, 20001)
    vp = np.array([u_particle(g).volume for g in grid[::100]])
    vp = np.interp(grid, grid[::100], vp)
    curve = vp * np.clip(grid * 14 - 1, 0, None) * 12 / (400 + 900 * grid + 500 * grid**2) ** 2
    assert f["peak_lw_theory"]["value"] == pytest.approx(grid[np.argmax(curve)], abs=0.003)
    assert f["peak_lw_measured"]["value"] == pytest.approx(grid[np.argmax(curve)], abs=0.03)
    table = res["table"]
    assert np.allclose(table.phi_theory, table.phi_f_mean, rtol=0.01)


def test_weighted_peak_is_the_weighted_mean_near_the_maximum():
    x = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7])
    y = np.array([1.0, 2.0, 5.0, 6.0, 5.0, 2.0, 1.0])
    mean, sd = fits.weighted_peak(x, y, window=1)
    assert mean == pytest.approx(0.4)
    assert sd == pytest.approx(np.sqrt((5 * 0.01 + 5 * 0.01) / 16))


def test_the_measured_peak_has_no_interval_with_fewer_than_3_replicas(rng):
    """Two replicas per point: a bootstrap over them understates the error, so none is given."""
    lws = [round(0.108 * k, 3) for k in range(13)]
    for replicas, has_interval in ((2, False), (3, True)):
        f = aggregate(synthetic_records(8.0, 2.5, lws, replicas, rng, noise=0.02), SweepSpec(lws=lws),
                      bootstrap=50)["fits"]["peak_lw_measured"]
        assert np.isfinite(f["value"]) and f["replicas_min"] == replicas
        assert (f["stderr"] is not None) == has_interval and (f["ci_low"] is not None) == has_interval
        if not has_interval:
            assert "no interval" in f["method"] and f["ci_high"] is None


def test_welch_difference_interval_is_the_welch_satterthwaite_closed_form():
    a, b = np.array([9.71, 8.90, 9.29]), np.array([8.40, 8.43, 8.35, 8.38])
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    half = stats.t.ppf(0.975, df) * math.sqrt(va + vb)
    t = (a.mean() - b.mean()) / math.sqrt(va + vb)
    w = fits.welch_difference(a, b)
    assert w["diff"] == pytest.approx(a.mean() - b.mean(), rel=1e-12)
    assert (w["lo"], w["hi"]) == pytest.approx((w["diff"] - half, w["diff"] + half), rel=1e-9)
    assert w["p"] == pytest.approx(2 * stats.t.sf(abs(t), df), rel=1e-9)
    one = fits.welch_difference(a[:1], b)  # one value on a side: a difference, no interval
    assert one["diff"] == pytest.approx(a[0] - b.mean()) and math.isnan(one["lo"]) and math.isnan(one["p"])
    flat = fits.welch_difference([0.7, 0.7], [0.7, 0.7, 0.7])  # no spread on either side: no interval
    assert flat["diff"] == pytest.approx(0, abs=1e-12) and math.isnan(flat["lo"]) and math.isnan(flat["hi"]) and math.isnan(flat["p"])
