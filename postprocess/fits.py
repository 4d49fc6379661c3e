"""Least-squares fits with confidence intervals, and peak location.

Every fit here is tested on synthetic data with known parameters.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class Estimate:
    """A fitted value with its standard error and a confidence interval."""

    value: float
    stderr: float
    ci_low: float
    ci_high: float
    level: float = 0.95
    n: int = 0

    @property
    def halfwidth(self) -> float:
        return 0.5 * (self.ci_high - self.ci_low)

    def as_dict(self) -> dict:
        return {
            "value": self.value, "stderr": self.stderr, "ci_low": self.ci_low,
            "ci_high": self.ci_high, "level": self.level, "n": self.n,
        }


def welch_difference(a, b, level: float = 0.95) -> dict:
    """Mean of ``a`` minus mean of ``b`` with Welch's interval at ``level`` and the two-sided p
    (unequal variances, Welch-Satterthwaite degrees of freedom); ``lo``, ``hi`` and ``p`` are NaN
    with fewer than 2 values on a side, or no spread on either."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 2 or len(b) < 2 or np.ptp(a) == np.ptp(b) == 0:
        return {"diff": float(np.mean(a) - np.mean(b)) if len(a) and len(b) else float("nan"),
                "lo": float("nan"), "hi": float("nan"), "p": float("nan")}
    res = stats.ttest_ind(a, b, equal_var=False)
    ci = res.confidence_interval(level)
    return {"diff": float(np.mean(a) - np.mean(b)), "lo": float(ci.low), "hi": float(ci.high),
            "p": float(res.pvalue)}


def fit_proportional(x, y, level: float = 0.95) -> Estimate:
    """Fit y = k x through the origin by ordinary least squares.

    The interval uses Student's t with n - 1 degrees of freedom.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = len(x)
    if n < 2 or not np.any(x != 0):
        raise ValueError("fit_proportional needs at least two points with x != 0")
    sxx = float(x @ x)
    k = float(x @ y) / sxx
    resid = y - k * x
    s2 = float(resid @ resid) / (n - 1)
    se = np.sqrt(s2 / sxx)
    t = stats.t.ppf(0.5 + level / 2, n - 1)
    return Estimate(k, float(se), k - t * se, k + t * se, level, n)


def reciprocal_scale(numerator: Estimate, slope: Estimate, level: float = 0.95) -> Estimate:
    """alpha = 4 C / k from estimates of C and k, by the delta method."""
    a = 4.0 * numerator.value / slope.value
    rel = np.hypot(numerator.stderr / numerator.value, slope.stderr / slope.value)
    se = abs(a) * rel
    dof = max(1, min(numerator.n, slope.n) - 1)
    t = stats.t.ppf(0.5 + level / 2, dof)
    return Estimate(a, float(se), a - t * se, a + t * se, level, min(numerator.n, slope.n))


def quadratic_peak(x, y) -> float:
    """Abscissa of the vertex of the least-squares parabola through (x, y)."""
    c2, c1, _ = np.polyfit(np.asarray(x, float), np.asarray(y, float), 2)
    if c2 >= 0:
        return float("nan")
    return float(-c1 / (2 * c2))


def peak_location(x, y, window: int = 5) -> float:
    """Peak of sampled data: the vertex of the least-squares parabola through
    the maximum and ``window`` neighbours on each side; NaN when the parabola
    opens upwards or its vertex falls outside the window."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    i = int(np.nanargmax(y))
    lo, hi = max(0, i - window), min(len(x), i + window + 1)
    if hi - lo < 3:
        return float(x[i])
    v = quadratic_peak(x[lo:hi], y[lo:hi])
    return v if x[lo] <= v <= x[hi - 1] else float("nan")


def weighted_peak(x, y, window: int = 2) -> tuple[float, float]:
    """The paper's footnote estimate of a peak: the y-weighted mean of x over the
    maximum and ``window`` points each side, and the weighted standard deviation."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    i = int(np.nanargmax(y))
    lo, hi = max(0, i - window), min(len(x), i + window + 1)
    w = np.clip(y[lo:hi], 0, None)
    mean = float(np.sum(w * x[lo:hi]) / np.sum(w))
    sd = float(np.sqrt(np.sum(w * (x[lo:hi] - mean) ** 2) / np.sum(w)))
    return mean, sd


def percentile_interval(samples, level: float = 0.68) -> tuple[float, float, float]:
    """Median and central interval of bootstrap samples, ignoring NaN."""
    s = np.asarray(samples, float)
    s = s[np.isfinite(s)]
    if len(s) == 0:
        return float("nan"), float("nan"), float("nan")
    lo, med, hi = np.percentile(s, [50 * (1 - level), 50, 50 * (1 + level)])
    return float(med), float(lo), float(hi)


def smooth_polynomial(x, y, sigma=None, degree: int = 3):
    """Weighted polynomial fit; returns numpy's coefficient array (highest first)."""
    w = None if sigma is None else 1.0 / np.asarray(sigma, float)
    return np.polyfit(np.asarray(x, float), np.asarray(y, float), degree, w=w)
