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


def test_the_paper_peak_is_the_y_weighted_mean_near_the_maximum():
    x = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7])
    y = np.array([1.0, 2.0, 5.0, 6.0, 5.0, 2.0, 1.0])
    pk = fits.paper_peak(x, y, window=1)
    sd = np.sqrt((5 * 0.01 + 5 * 0.01) / 16)
    assert pk.value == pytest.approx(0.4) and pk.interior
    assert (pk.ci_low, pk.ci_high) == pytest.approx((0.4 - sd, 0.4 + sd))
    # a peak between grid points: pulled towards the higher neighbour, as a weighted mean is
    y = 10 - 25 * (x - 0.37) ** 2
    pk = fits.paper_peak(x, y, window=1)
    assert pk.value == pytest.approx(np.sum(y[2:5] * x[2:5]) / np.sum(y[2:5])) and 0.3 < pk.value < 0.4
    edge = fits.paper_peak(x, 2 * x + 1, window=1)  # a monotonic series has no interior maximum
    assert not edge.interior and "end of the data" in edge.note


def _fills(rng, x, peak, n=4, sd=0.4):
    return [list(10 - 25 * (xi - peak) ** 2 + rng.normal(0, sd, n)) for xi in x]


def test_the_bootstrap_peak_finds_a_known_maximum_and_covers_it():
    x = np.round(np.arange(0.1, 0.75, 0.1), 3)
    exact = fits.bootstrap_peak(x, [[10 - 25 * (xi - 0.37) ** 2] * 3 for xi in x], n_boot=50)
    assert exact.value == pytest.approx(0.37, abs=1e-9) and exact.interior  # a parabola: its own vertex
    assert exact.ci_low == pytest.approx(0.37) and exact.ci_high == pytest.approx(0.37)  # no spread, no width
    covered = 0
    for seed in range(60):
        pk = fits.bootstrap_peak(x, _fills(np.random.default_rng(seed), x, 0.37), n_boot=200, seed=seed)
        assert pk.interior and pk.ci_low <= pk.value <= pk.ci_high and pk.ci_high - pk.ci_low < 0.2
        covered += pk.ci_low <= 0.37 <= pk.ci_high
    # a percentile bootstrap over 4 fills is narrow (its resamples vary by about 3/4 of the fills'
    # variance): 85 % of 150 seeds covered at 95 % nominal; a broken interval would cover few
    assert 0.75 <= covered / 60 <= 1.0
    again = fits.bootstrap_peak(x, _fills(np.random.default_rng(1), x, 0.37), n_boot=200, seed=1)
    assert again == fits.bootstrap_peak(x, _fills(np.random.default_rng(1), x, 0.37), n_boot=200, seed=1)


def test_the_bootstrap_peak_says_when_there_is_no_interior_maximum():
    x = np.round(np.arange(0.1, 0.75, 0.1), 3)
    rng = np.random.default_rng(3)
    rising = fits.bootstrap_peak(x, [list(3 * xi + rng.normal(0, 0.05, 4)) for xi in x], n_boot=100)
    assert not rising.interior and ("outside the data" in rising.note or "convex" in rising.note)
    assert rising.resamples_without_maximum > 0.5
    # the largest point inside, but between two dips: the parabola through the top five opens upwards
    valley = fits.bootstrap_peak(x, [[v] for v in (0.0, 5.0, 1.0, 5.1, 1.0, 5.0, 0.0)], n_boot=20)
    assert not valley.interior and "convex" in valley.note and np.isnan(valley.value)
    with pytest.raises(ValueError, match="one non-empty group"):
        fits.bootstrap_peak(x, [[1.0]] * 3)


def test_the_trend_test_tells_a_monotonic_series_from_a_peaked_one():
    x = np.repeat(np.round(np.arange(0.1, 0.75, 0.1), 3), 3)
    rng = np.random.default_rng(5)
    up = fits.trend(x, 1.0 + 4.0 * x + rng.normal(0, 0.1, x.size))
    assert up.direction == "increasing" and up.slope.ci_low < 4.0 < up.slope.ci_high
    assert fits.trend(x, 1.0 - 4.0 * x + rng.normal(0, 0.1, x.size)).direction == "decreasing"
    flat = fits.trend(x, 10 - 25 * (x - 0.4) ** 2 + rng.normal(0, 0.1, x.size))  # symmetric about the middle
    assert flat.direction == "none" and flat.slope.ci_low < 0 < flat.slope.ci_high


def test_linear_fit_recovers_a_known_line_and_its_intervals_cover_it():
    x = np.linspace(0.0, 1.0, 6)
    exact = fits.linear_fit(x, 1.5 + 2.0 * x)
    assert exact.slope.value == pytest.approx(2.0) and exact.intercept.value == pytest.approx(1.5)
    assert exact.n == 6 and exact.residual_sd == pytest.approx(0, abs=1e-12)
    slope = intercept = normal = 0
    seeds = 2000
    for seed in range(seeds):
        fit = fits.linear_fit(x, 1.5 + 2.0 * x + np.random.default_rng(seed).normal(0, 0.3, x.size))
        slope += fit.slope.ci_low <= 2.0 <= fit.slope.ci_high
        intercept += fit.intercept.ci_low <= 1.5 <= fit.intercept.ci_high
        normal += abs(fit.slope.value - 2.0) <= 1.96 * fit.slope.stderr
    band = 3 * math.sqrt(0.95 * 0.05 / seeds)  # three binomial standard errors
    assert abs(slope / seeds - 0.95) < band and abs(intercept / seeds - 0.95) < band
    assert normal / seeds < 0.95 - band  # with 4 degrees of freedom a normal quantile would not do
    with pytest.raises(ValueError, match="at least 3 points"):
        fits.linear_fit([1.0, 2.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="two distinct x"):
        fits.linear_fit([1.0, 1.0, 1.0], [1.0, 2.0, 3.0])


def test_the_power_law_recovers_a_known_exponent():
    rng = np.random.default_rng(4)
    n = np.repeat([4.4, 8.4, 16.2], 4)
    t = 0.3 * n ** 1.25 * np.exp(rng.normal(0.0, 0.05, n.size))
    fit = fits.power_law(n, t)
    k = fit.exponent
    assert fit.points == 12 and k.ci_low < 1.25 < k.ci_high and k.ci_high - k.ci_low < 0.2
    assert abs(fit.prefactor - 0.3) < 0.05
    exact = fits.power_law(n, 2.0 * n ** -0.5)
    assert math.isclose(exact.exponent.value, -0.5, abs_tol=1e-12) and math.isclose(exact.prefactor, 2.0, rel_tol=1e-12)
    assert fits.power_law([5.0, 5.0, 5.0], [1.0, 2.0, 3.0]).exponent is None  # one x: no exponent
    assert fits.power_law([4.0, 8.0], [1.0, 2.0]).exponent is None  # two points: no interval
    assert fits.power_law([4.0, 8.0, 16.0, -1.0, np.nan], [1.0, 2.0, 4.0, 1.0, 1.0]).points == 3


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
