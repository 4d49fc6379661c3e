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
from scipy import optimize, stats

from .fits import Estimate, fit_proportional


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


def _estimate(value, se, dof, level=0.95):
    q = stats.t.ppf(0.5 + level / 2, max(dof, 1))
    return Estimate(float(value), float(se), float(value - q * se), float(value + q * se), level, dof)


def fit_collapse(t, y, level: float = 0.95) -> dict:
    """Fit both models to h/h0 = y(t) (t measured from the end of the ramp).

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
        res = stats.linregress(x, y)
        dof = len(x) - 2
        out["free"] = {
            "delta": _estimate(res.slope, res.stderr, dof, level),
            "intercept": _estimate(res.intercept, res.intercept_stderr, dof, level),
        }
    return out
