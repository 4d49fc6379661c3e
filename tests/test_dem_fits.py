import math

import numpy as np
import pytest
from scipy import stats

from postprocess.collapse import fit_arrhenius, fit_collapse, stretched_exponential, time_to_fraction


def test_stretched_exponential_recovered_with_intervals(rng):
    t = np.linspace(0, 20, 200)
    covered_tau = covered_beta = 0
    for _ in range(100):
        y = stretched_exponential(t, 4.0, 0.7) + rng.normal(scale=0.01, size=t.size)
        fit = fit_collapse(t, y)
        covered_tau += fit["tau"].ci_low <= 4.0 <= fit["tau"].ci_high
        covered_beta += fit["beta"].ci_low <= 0.7 <= fit["beta"].ci_high
        assert fit["collapsed"] and not fit["tau_censored"]
    assert covered_tau >= 88 and covered_beta >= 88
    assert fit["t50"] == pytest.approx(4.0 * math.log(2) ** (1 / 0.7), rel=0.05)


def test_floor_model_is_chosen_when_the_pile_stops(rng):
    t = np.linspace(0, 10, 150)
    y = 0.35 + 0.65 * stretched_exponential(t, 1.5, 0.9) + rng.normal(scale=0.005, size=t.size)
    fit = fit_collapse(t, y)
    assert fit["model"] == "floor"
    assert fit["floor"].ci_low < 0.35 < fit["floor"].ci_high
    assert fit["tau"].ci_low < 1.5 < fit["tau"].ci_high
    plain = fit_collapse(t, stretched_exponential(t, 1.5, 0.9) + rng.normal(scale=0.005, size=t.size))
    assert plain["model"] == "stretched"


def test_a_column_that_has_not_collapsed_is_censored(rng):
    t = np.linspace(0, 2, 60)
    y = stretched_exponential(t, 30.0, 0.8) + rng.normal(scale=0.003, size=t.size)
    fit = fit_collapse(t, y)
    assert not fit["collapsed"] and fit["t50"] is None
    assert fit["tau_censored"] and fit["tau_lower_bound"] == pytest.approx(2.0)


def test_time_to_fraction_interpolates():
    assert time_to_fraction([0, 1, 2], [1.0, 0.6, 0.4], 0.5) == pytest.approx(1.5)
    assert time_to_fraction([0, 1], [1.0, 0.9], 0.5) is None


def test_arrhenius_recovers_delta(rng):
    f = 30.0
    gammas = np.repeat([1.2, 1.5, 1.7, 2.0, 2.2, 2.5], 4)
    tau = np.exp(10.0 / gammas) / f * np.exp(rng.normal(scale=0.1, size=gammas.size))
    fit = fit_arrhenius(gammas, tau, f)
    assert fit["delta"].ci_low < 10.0 < fit["delta"].ci_high
    assert fit["delta"].halfwidth < 0.3
    free = fit["free"]
    assert free["intercept"].ci_low < 0 < free["intercept"].ci_high


def _tobit_sample(rng, a, delta, sigma, f, t_max, gammas, reps):
    g = np.repeat(gammas, reps)
    t = np.exp(a + delta / g + sigma * rng.standard_normal(len(g))) / f
    cens = t > t_max
    return g, np.where(cens, t_max, t), cens


def test_arrhenius_censored_without_censoring_is_least_squares():
    from postprocess.collapse import fit_arrhenius_censored

    rng = np.random.default_rng(4)
    g, t, c = _tobit_sample(rng, 1.0, 3.0, 0.2, 30.0, np.inf, [1.5, 2.0, 3.0], 4)
    fit = fit_arrhenius_censored(g, t, c, 30.0)
    ols = stats.linregress(1 / g, np.log(30 * t))
    assert fit["n_censored"] == 0
    assert fit["free"]["delta"].value == pytest.approx(ols.slope, rel=1e-4)
    assert fit["free"]["intercept"].value == pytest.approx(ols.intercept, abs=1e-4)
    half = stats.t.ppf(0.975, len(g) - 2) * ols.stderr  # the exact Student-t interval
    assert fit["free"]["delta"].ci_low == pytest.approx(ols.slope - half, rel=1e-3)
    assert fit["free"]["delta"].ci_high == pytest.approx(ols.slope + half, rel=1e-3)
    # through the origin: the ML slope is the least-squares one
    x, y = 1 / g, np.log(30 * t)
    assert fit["origin"]["delta"].value == pytest.approx(np.sum(x * y) / np.sum(x * x), rel=1e-4)


@pytest.mark.slow
def test_arrhenius_censored_recovers_known_parameters_with_coverage():
    """Synthetic activated data, censored at 2 s like a short DEM record: the
    95 % profile interval of Delta' covers the truth in ~95 % of trials, while
    dropping censored runs biases the slope low."""
    from postprocess.collapse import fit_arrhenius_censored

    rng = np.random.default_rng(11)
    a, delta, sigma, f, t_max = -1.0, 8.0, 0.3, 30.0, 2.0
    hits, est, naive = 0, [], []
    trials = 200
    for _ in range(trials):
        g, t, c = _tobit_sample(rng, a, delta, sigma, f, t_max, [1.5, 2.0, 2.5, 3.0], 3)
        fit = fit_arrhenius_censored(g, t, c, f)
        d = fit["free"]["delta"]
        hits += d.ci_low <= delta <= d.ci_high
        est.append(d.value)
        ok = ~c
        naive.append(stats.linregress(1 / g[ok], np.log(f * t[ok])).slope)
    assert 0.90 <= hits / trials <= 0.99
    assert abs(np.median(est) - delta) < 0.25
    assert np.median(naive) < delta - 0.4  # what dropping the censored runs would report (~20 % censored)


def test_arrhenius_censored_refuses_unconstrained_data():
    from postprocess.collapse import fit_arrhenius_censored

    fit = fit_arrhenius_censored([1.5, 2.0, 3.0], [2.0, 2.0, 0.5], [True, True, False], 30.0)
    assert fit["free"] is None and fit["origin"] is None and fit["n_censored"] == 2


def test_collapse_fit_fits_the_phase_sampled_series_unless_told_otherwise(rng):
    import pandas as pd

    from dem.errors import InputError
    from postprocess.collapse import collapse_fit

    t = np.linspace(0, 20, 600)
    noise = rng.normal(scale=0.005, size=(2, t.size))
    h = pd.DataFrame({"t": t, "h_phase_over_h0": stretched_exponential(t, 6.0, 0.8) + noise[0],
                      "h_over_h0": stretched_exponential(t, 3.0, 0.8) + noise[1]})
    phase, mean = collapse_fit(h), collapse_fit(h, "mean")
    assert phase["series"] == "phase" and mean["series"] == "mean"
    assert phase["tau_ci"][0] < 6.0 < phase["tau_ci"][1]
    assert mean["tau_ci"][0] < 3.0 < mean["tau_ci"][1]
    with pytest.raises(InputError, match="series must be one of phase, mean"):
        collapse_fit(h, "median")


def test_a_cut_record_is_fitted_on_its_window_only(rng, tmp_path):
    """load_collapse(t_record=T) fits h(t <= T): a record whose column stands for 10 s and then
    falls gives a censored t50 when cut at 10 s, and the whole record's t50 when not cut."""
    import json

    import pandas as pd

    from dem.errors import InputError
    from postprocess.collapse import collapse_fit, load_collapse

    t = np.linspace(0, 20, 801)
    y = np.where(t < 10, 1.0 - 0.01 * t, 0.9 * stretched_exponential(t - 10, 2.0, 1.0)) + rng.normal(scale=0.003, size=t.size)
    pd.DataFrame({"t": t, "h_phase_over_h0": y, "h_over_h0": y}).to_csv(tmp_path / "h.csv", index=False)
    (tmp_path / "result.json").write_text(json.dumps({"f": 30.0}))
    h_cut, cut = load_collapse(tmp_path, t_record=10.0)
    h_all, whole = load_collapse(tmp_path)
    assert h_cut.t.max() <= 10.0 and len(h_all) == 801
    assert cut["t50"] is None and cut["t_record"] == pytest.approx(10.0, abs=0.03)
    assert 10.5 < whole["t50"] < 12.0
    assert cut["tau_fit"] == collapse_fit(h_all[h_all.t <= 10.0])["tau_fit"]
    with pytest.raises(InputError, match="t_record must be a finite number > 0"):
        load_collapse(tmp_path, t_record=0.0)


def test_creep_rates_recover_known_rates_per_cycle_and_bound_an_unfinished_band():
    """A piecewise-linear h(t) with known slopes, sampled once per period at 30 Hz: the rate in each
    band is the slope per cycle; a band the record enters but does not leave is an upper bound."""
    from postprocess.collapse import creep_rates

    f = 30.0
    t = np.arange(0, 20, 1 / f)
    # -0.005 h0 per cycle down to 0.85, then -0.002 per cycle, stopping at 0.70
    k1 = (1 - 0.85) / 0.005  # cycles
    y = np.where(t * f < k1, 1 - 0.005 * t * f, 0.85 - 0.002 * (t * f - k1))
    y = np.maximum(y, 0.70) + np.where(np.arange(len(t)) % 2, 0.001, 0.0)  # period-2 wobble above the trend
    rows = {r["band"]: r for r in creep_rates(t, y, f)}
    assert set(rows) == {"0.95-0.85", "0.85-0.75", "0.75-0.65"}
    assert rows["0.95-0.85"]["rate_per_100_cycles"] == pytest.approx(0.5, rel=0.05)
    assert rows["0.85-0.75"]["rate_per_100_cycles"] == pytest.approx(0.2, rel=0.05)
    last = rows["0.75-0.65"]
    # entered at cycle 80 (0.85 - 0.002 (80 - 30) = 0.75), never left: the bound is 0.10 h0 over the
    # 519 cycles from there to the record's last sample (cycle 599)
    assert last["censored"] and last["cycles"] == pytest.approx(519, rel=1e-6)
    assert last["rate_per_100_cycles"] == pytest.approx(100 * 0.10 / 519, rel=1e-6)
    assert not rows["0.95-0.85"]["censored"]
    assert creep_rates(t, np.ones_like(t), f) == []  # a column that never slumps has no bands
