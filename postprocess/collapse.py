"""Fits of column collapse curves h(t)/h0 and of the Arrhenius law in Gamma.

* stretched exponential: h/h0 = exp(-(t/tau)^beta)
* with a floor:          h/h0 = c + (1 - c) exp(-(t/tau)^beta)

The model is chosen by the corrected Akaike criterion (AICc); 95 % intervals
come from the covariance of the least-squares fit and Student's t.  A curve
that has not fallen to 1/e (for the plain model) by the end of the record is
censored: tau is then only bounded below by the record's length.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import optimize, special, stats

from .fits import Estimate, fit_proportional, linear_fit


def stretched_exponential(t, tau, beta):
    return np.exp(-np.power(np.clip(t, 0, None) / tau, beta))


def stretched_exponential_floor(t, tau, beta, c):
    return c + (1.0 - c) * stretched_exponential(t, tau, beta)


def time_to_fraction(t, y, level: float = 0.5) -> float | None:
    """First time y falls to ``level`` (linear interpolation), or None if never."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    below = np.flatnonzero(y <= level)
    if len(below) == 0:
        return None
    k = below[0]
    if k == 0:
        return float(t[0])
    t0, t1, y0, y1 = t[k - 1], t[k], y[k - 1], y[k]
    return float(t0 + (level - y0) * (t1 - t0) / (y1 - y0)) if y1 != y0 else float(t1)


#: h/h0 bands between which :func:`creep_rates` reads the creep (the first slump, then deeper)
CREEP_BANDS = ((0.95, 0.85), (0.85, 0.75), (0.75, 0.65))


def creep_band(hi: float, lo: float) -> str:
    """The name of a band of h/h0 in :func:`creep_rates`'s rows: "0.95-0.85"."""
    return f"{hi:.2f}-{lo:.2f}"


def creep_rates(t, y, f: float, bands=CREEP_BANDS) -> list[dict]:
    """The creep per cycle between matched heights: for each band (hi, lo) of h/h0 that ``y`` enters,
    the cycles f (t_lo - t_hi) between its first passages below hi and below lo (:func:`time_to_fraction`;
    t in s, f in Hz) and the rate (hi - lo) / cycles in h0 per 100 cycles.  A band entered but not left
    by the end of the record gives an upper bound on the rate (``censored``)."""
    t = np.asarray(t, float)
    rows = []
    for hi, lo in bands:
        t_hi, t_lo = time_to_fraction(t, y, hi), time_to_fraction(t, y, lo)
        if t_hi is None:
            continue
        censored = t_lo is None
        cycles = f * ((float(t[-1]) if censored else t_lo) - t_hi)
        if cycles <= 0:
            continue
        rows.append({"band": creep_band(hi, lo), "h_hi": hi, "h_lo": lo, "cycles": cycles,
                     "rate_per_100_cycles": 100 * (hi - lo) / cycles, "censored": censored})
    return rows


def _estimate(value, se, dof, level=0.95):
    q = stats.t.ppf(0.5 + level / 2, max(dof, 1))
    return Estimate(float(value), float(se), float(value - q * se), float(value + q * se), level, dof)


def fit_collapse(t, y, level: float = 0.95) -> dict:
    """Fit both models to h/h0 = y(t) (t measured from the start of the vibration, the ramp included).

    Returns the chosen model's tau, beta (and floor) with intervals, both
    models' AICc, t50 (from the fitted curve; ``t50_data``: the first crossing
    of the data) and whether the column fell to half height within the record.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    ok = np.isfinite(t) & np.isfinite(y) & (t >= 0)
    t, y = t[ok], y[ok]
    n = len(t)
    if n < 5:
        raise ValueError("fit_collapse needs at least 5 samples")
    t50 = time_to_fraction(t, y, 0.5)
    tmax = float(t.max())
    guess_tau = time_to_fraction(t, y, 1 / math.e) or 2 * tmax
    fits = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optimize.OptimizeWarning)
        for name, fn, p0, bounds in (
            ("stretched", stretched_exponential, [guess_tau, 0.8], ([1e-6, 0.05], [1e6, 5.0])),
            ("floor", stretched_exponential_floor, [guess_tau, 0.8, 0.2], ([1e-6, 0.05, 0.0], [1e6, 5.0, 0.95])),
        ):
            try:
                p, cov = optimize.curve_fit(fn, t, y, p0=p0, bounds=bounds, maxfev=20000)
            except (RuntimeError, ValueError):
                continue
            rss = float(np.sum((y - fn(t, *p)) ** 2))
            k = len(p) + 1  # + the noise variance
            aicc = n * math.log(max(rss, 1e-300) / n) + 2 * k + 2 * k * (k + 1) / max(n - k - 1, 1)
            se = np.sqrt(np.clip(np.diag(cov), 0, None)) if np.all(np.isfinite(cov)) else np.full(len(p), np.nan)
            fits[name] = {"params": p, "se": se, "aicc": aicc, "rss": rss}
    if not fits:
        raise ValueError("neither collapse model could be fitted")
    model = min(fits, key=lambda m: fits[m]["aicc"])
    f = fits[model]
    dof = n - len(f["params"])
    tau = _estimate(f["params"][0], f["se"][0], dof, level)
    beta = _estimate(f["params"][1], f["se"][1], dof, level)
    floor = _estimate(f["params"][2], f["se"][2], dof, level) if model == "floor" else None
    threshold = 1 / math.e if model == "stretched" else floor.value + (1 - floor.value) / math.e
    reached = time_to_fraction(t, y, threshold) is not None
    # t50 from the fitted curve (the first crossing of noisy data comes early),
    # only when the data themselves fell to 0.5 within the record
    t50_model = None
    if t50 is not None:
        c = floor.value if floor is not None else 0.0
        if c < 0.5:
            t50_model = float(tau.value * (-math.log((0.5 - c) / (1 - c))) ** (1 / beta.value))
    return {
        "model": model,
        "tau": tau, "beta": beta, "floor": floor,
        "t50": t50_model if t50_model is not None else t50,
        "t50_data": t50,
        "collapsed": t50 is not None,
        "tau_censored": not reached,
        "tau_lower_bound": None if reached else tmax,
        "aicc": {m: fits[m]["aicc"] for m in fits},
        "t_max": tmax,
        "n": n,
    }


def fit_arrhenius(gamma, tau, f: float, level: float = 0.95) -> dict:
    """tau = f^-1 exp(Delta / Gamma): one-parameter fit of ln(f tau) = Delta / Gamma,
    and a free-intercept check ln(f tau) = a + Delta' / Gamma.

    ``gamma`` and ``tau`` are per collapse (replicas as separate points).
    """
    g = np.asarray(gamma, float)
    y = np.log(f * np.asarray(tau, float))
    x = 1.0 / g
    one = fit_proportional(x, y, level)
    out = {"delta": one, "n": len(x)}
    if len(np.unique(x)) >= 3:
        free = linear_fit(x, y, level)
        out["free"] = {"delta": free.slope, "intercept": free.intercept}
    return out


def fit_arrhenius_censored(gamma, t, censored, f: float, level: float = 0.95) -> dict:
    """Activation from collapse times that may be right-censored.

    ln(f t) = a + Delta' / Gamma + e,  e ~ Normal(0, sigma^2), fitted by maximum
    likelihood (a Tobit model): an uncensored run contributes its density, a
    censored one (t is then the record length, and the true time is longer)
    the probability of exceeding it.  Also the paper's form with a = 0.  The
    intervals come from the profile likelihood, with the small-sample threshold
    (n/2) ln(1 + t^2/dof) that makes them the exact Student-t intervals when
    nothing is censored (dof = uncensored runs - parameters).

    Returns ``{"free": {"delta", "intercept", "sigma"}, "origin": {"delta", "sigma"},
    "n", "n_censored"}`` with :class:`Estimate` values (``se`` = half the
    interval / z), or ``None`` entries where the data cannot constrain them
    (fewer than 2 Gamma values, or every run censored).
    """
    g = np.asarray(gamma, float)
    y = np.log(f * np.asarray(t, float))
    c = np.asarray(censored, bool)
    x = 1.0 / g
    n, nc = len(x), int(c.sum())
    out = {"free": None, "origin": None, "n": n, "n_censored": nc}
    if n - nc < 2 or len(np.unique(x)) < 2:
        return out
    z = stats.norm.ppf(0.5 + level / 2)
    half_log_2pi = 0.5 * math.log(2 * math.pi)

    def nll(theta, free):
        a, slope, log_s = (theta if free else (0.0, theta[0], theta[1]))
        r = (y - a - slope * x) / math.exp(log_s)
        ru = r[~c]
        return float(np.sum(0.5 * ru * ru + half_log_2pi + log_s) - np.sum(special.log_ndtr(-r[c])))

    def fit(free, fixed=None):
        """Minimise; ``fixed`` = (index, value) holds one parameter."""
        lin = stats.linregress(x, y) if free else None
        start = [lin.intercept, lin.slope, math.log(max(np.std(y), 0.05))] if free else \
            [float(np.sum(x * y) / np.sum(x * x)), math.log(max(np.std(y), 0.05))]
        if fixed is None:
            r = optimize.minimize(nll, start, args=(free,), method="BFGS")
            r = optimize.minimize(nll, r.x, args=(free,), method="Nelder-Mead",
                                  options={"xatol": 1e-8, "fatol": 1e-10, "maxiter": 20000})
            return r.x, r.fun
        k, v = fixed
        rest = [s for i, s in enumerate(start) if i != k]

        def sub(th):
            full = list(th)
            full.insert(k, v)
            return nll(full, free)
        r = optimize.minimize(sub, rest, method="BFGS")
        return r.x, r.fun

    def profile_interval(free, k, best, best_nll):
        """Where the profile NLL rises by q either side of best[k]."""
        def excess(v):
            return fit(free, (k, v))[1] - best_nll - q
        lo = hi = None
        for sign in (-1, 1):
            step = max(abs(best[k]) * 0.1, 0.5)
            v = best[k]
            for _ in range(60):
                nv = v + sign * step
                if excess(nv) > 0:
                    root = optimize.brentq(excess, min(v, nv), max(v, nv), xtol=1e-6)
                    if sign < 0:
                        lo = root
                    else:
                        hi = root
                    break
                v, step = nv, step * 1.6
        return lo, hi

    def estimate(value, lo, hi):
        lo_v = -math.inf if lo is None else lo
        hi_v = math.inf if hi is None else hi
        se = (hi_v - lo_v) / (2 * z) if lo is not None and hi is not None else math.inf
        return Estimate(float(value), float(se), float(lo_v), float(hi_v), level, n - nc)

    for free, key, names in ((True, "free", ("intercept", "delta")), (False, "origin", ("delta",))):
        dof = n - nc - (3 if free else 2) + 1  # the regression's dof (sigma not counted)
        if dof < 1:
            continue
        tq = stats.t.ppf(0.5 + level / 2, dof)
        q = 0.5 * (n - nc) * math.log1p(tq * tq / dof)
        best, best_nll = fit(free)
        res = {}
        for k, name in enumerate(names):
            lo, hi = profile_interval(free, k, best, best_nll)
            res[name] = estimate(best[k], lo, hi)
        res["sigma"] = float(math.exp(best[-1]))
        out[key] = res
    return out


# ------------------------------------------------------------- collapse runs
#: The two h(t) series of a collapse run (columns of h.csv): "phase", sampled once per period at
#: the same phase (the plate at its rest position, moving up), as the experiment's camera was
#: triggered; "mean", the average over each period.
SERIES = {"phase": "h_phase_over_h0", "mean": "h_over_h0"}


def collapse_fit(series, which: str = "phase") -> dict:
    """Fit of h/h0 against t (s from the start of the vibration, the ramp
    included, as in the experiment) as JSON-ready numbers.  ``series`` is the
    ``h.csv`` table of a collapse run (columns t, h_phase_over_h0, h_over_h0);
    ``which``: the series fitted, "phase" (the experiment's) or "mean"."""
    from dem.errors import InputError

    if which not in SERIES:
        raise InputError(f"series must be one of {', '.join(SERIES)}, got {which!r}")
    t, y = series["t"].to_numpy(), series[SERIES[which]].to_numpy()
    keep = t >= 0
    fit = fit_collapse(t[keep], y[keep])
    return {
        # a column that has not fallen to 1/e by the end only bounds tau from below
        "tau": None if fit["tau_censored"] else fit["tau"].value,
        "tau_ci": None if fit["tau_censored"] else [fit["tau"].ci_low, fit["tau"].ci_high],
        "tau_fit": fit["tau"].value,
        "beta": fit["beta"].value, "beta_ci": [fit["beta"].ci_low, fit["beta"].ci_high],
        "floor": None if fit["floor"] is None else fit["floor"].value,
        "floor_ci": None if fit["floor"] is None else [fit["floor"].ci_low, fit["floor"].ci_high],
        "t50": fit["t50"], "t50_data": fit["t50_data"], "model": fit["model"], "collapsed": fit["collapsed"],
        "tau_censored": fit["tau_censored"], "tau_lower_bound": fit["tau_lower_bound"], "aicc": fit["aicc"],
        "t_record": fit["t_max"], "time_origin": "vibration start", "series": which,
    }


def collapse_series(run_dir):
    """A finished collapse run's ``h.csv`` with t in s from the start of the
    vibration.  Runs written before the time origin moved there (their t started
    at the end of the ramp) are shifted back by their ramp."""
    from pathlib import Path

    import pandas as pd

    from dem import io

    run_dir = Path(run_dir)
    series = pd.read_csv(run_dir / "h.csv")
    if io.read_json(run_dir / "result.json").get("t_from_ramp_end"):
        series["t"] = series["t"] + io.read_json(run_dir / "timing.json")["ramp"]
    return series


def load_collapse(run_dir, which: str = "phase", t_record: float | None = None):
    """``(h, fit)``: :func:`collapse_series`, refitted with the current code (no LIGGGHTS);
    ``which``: the series fitted (see :data:`SERIES`); ``t_record`` (s of vibration): cut the
    series there first, so that runs with records of different length are fitted on the same
    window (``h`` is the cut series)."""
    series = collapse_series(run_dir)
    if t_record is not None:
        from dem.checks import positive

        series = series[series.t <= positive("t_record", t_record) + 1e-9].reset_index(drop=True)
    return series, collapse_fit(series, which)
