"""Least-squares fits with confidence intervals, the location of a maximum, and trends.

Every fit here is tested on synthetic data with known parameters.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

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


@dataclass(frozen=True)
class LinearFit:
    """y = intercept + slope x by ordinary least squares; both with Student-t intervals on
    n - 2 degrees of freedom.  ``residual_sd``: the residuals' standard deviation (n - 2)."""

    slope: Estimate
    intercept: Estimate
    n: int
    residual_sd: float


def linear_fit(x, y, level: float = 0.95) -> LinearFit:
    """Fit y = a + b x (finite pairs only); ValueError with fewer than 3 points or one x."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = len(x)
    if n < 3 or np.ptp(x) == 0:
        raise ValueError("linear_fit needs at least 3 points and two distinct x")
    res = stats.linregress(x, y)
    q = stats.t.ppf(0.5 + level / 2, n - 2)
    resid = y - res.intercept - res.slope * x
    return LinearFit(
        slope=Estimate(float(res.slope), float(res.stderr), float(res.slope - q * res.stderr),
                       float(res.slope + q * res.stderr), level, n),
        intercept=Estimate(float(res.intercept), float(res.intercept_stderr),
                           float(res.intercept - q * res.intercept_stderr),
                           float(res.intercept + q * res.intercept_stderr), level, n),
        n=n, residual_sd=float(np.sqrt(resid @ resid / (n - 2))))


@dataclass(frozen=True)
class PowerLaw:
    """y = prefactor x^exponent, fitted as ln y = ln prefactor + exponent ln x (:func:`linear_fit`)
    over the pairs with x, y > 0.  ``exponent`` is None (and ``prefactor`` NaN) with fewer than 3
    such points or a single x."""

    exponent: Estimate | None
    prefactor: float
    points: int


def power_law(x, y, level: float = 0.95) -> PowerLaw:
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    x, y = x[ok], y[ok]
    if len(x) < 3 or np.ptp(x) == 0:
        return PowerLaw(None, float("nan"), int(len(x)))
    fit = linear_fit(np.log(x), np.log(y), level)
    return PowerLaw(fit.slope, float(np.exp(fit.intercept.value)), fit.n)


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


@dataclass(frozen=True)
class Peak:
    """Where y(x) is largest.  ``value``: the x of the maximum (NaN when the method finds none);
    ``ci_low``, ``ci_high``: its interval at ``level`` (for :func:`paper_peak`, value -/+ one
    weighted standard deviation, ``level`` NaN); ``interior``: the maximum lies inside the data
    (not at an end, and for a quadratic, a concave one whose vertex lies within the points it was
    fitted to); ``note``: why not, or what the interval is; ``method``: how it was found."""

    value: float
    ci_low: float
    ci_high: float
    level: float
    interior: bool
    note: str
    method: str
    #: for :func:`bootstrap_peak`: the share of resamples in which no interior maximum was found
    resamples_without_maximum: float = float("nan")


def paper_peak(x, y, window: int = 1) -> Peak:
    """The paper's estimate of the maximum of Delta(l/w) ("a weighted average of points near the
    peak", Gravish et al. 2012, footnote to Fig. 4b): the mean of x over the largest y and
    ``window`` points on each side, weighted by their y (the height of each point; the paper
    names no weights, and 1/sigma^2 weights would measure how well each y is known, not how near
    it is to the top), with the weighted standard deviation as its spread (the paper's "standard
    deviation", 0.394 +/- 0.045): not a confidence interval.  ``x`` ascending; a largest y at
    either end is no interior maximum."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    i = int(np.nanargmax(y))
    lo, hi = max(0, i - window), min(len(x), i + window + 1)
    w = np.clip(y[lo:hi], 0, None)
    mean = float(np.sum(w * x[lo:hi]) / np.sum(w))
    sd = float(np.sqrt(np.sum(w * (x[lo:hi] - mean) ** 2) / np.sum(w)))
    interior = 0 < i < len(x) - 1
    note = ("mean -/+ one weighted standard deviation of the points used" if interior else
            f"the largest value is at the end of the data (x = {x[i]:g}): no interior maximum")
    return Peak(mean, mean - sd, mean + sd, float("nan"), interior, note,
                f"y-weighted mean of x over the maximum and {window} point(s) each side")


def _vertex(x, y, window: int) -> tuple[float, str]:
    """The arg-max of the least-squares parabola through the largest y and ``window`` points each
    side, and "" (or why there is none: NaN and the reason)."""
    i = int(np.nanargmax(y))
    lo, hi = max(0, i - window), min(len(x), i + window + 1)
    if hi - lo < 3:
        return float("nan"), "fewer than 3 points near the top"
    c2, c1, _ = np.polyfit(x[lo:hi], y[lo:hi], 2)
    if c2 >= 0:
        return float("nan"), "the quadratic near the top is convex (it has no maximum)"
    v = float(-c1 / (2 * c2))
    if not x[lo] <= v <= x[hi - 1]:
        return v, f"the quadratic's arg-max x = {v:.4g} lies outside the data it was fitted to [{x[lo]:g}, {x[hi - 1]:g}]"
    return v, ""


def bootstrap_peak(x, groups: Sequence[Sequence], statistic: Callable = np.mean, window: int = 2,
                   n_boot: int = 2000, seed: int = 0, level: float = 0.95) -> Peak:
    """The arg-max of y(x) from a quadratic fitted near the top, with a bootstrap over fills.

    ``x`` ascending; ``groups[k]``: the fills at ``x[k]`` (numbers, or anything ``statistic``
    reduces to the y of a point: by default their mean).  The estimate is the vertex of the
    least-squares parabola through the largest y and ``window`` points each side; each of the
    ``n_boot`` resamples (``seed``) draws every point's fills with replacement and finds its
    vertex the same way.  The interval is the central ``level`` of the resamples that have an
    interior maximum; ``resamples_without_maximum`` is the share that had none (a convex fit, or a
    vertex beyond the points fitted).  ``interior`` is False, and ``note`` says why, when the
    estimate itself has no interior maximum (then ``value`` is NaN for a convex fit, or the
    vertex outside the data).  With few fills the interval is narrow, as percentile bootstraps
    are: with 4 fills per point it covered a known peak in 85 % of 150 synthetic series at 95 %
    nominal (tests/test_fits.py)."""
    x = np.asarray(x, float)
    groups = [list(g) for g in groups]
    if len(groups) != len(x) or any(len(g) == 0 for g in groups):
        raise ValueError("bootstrap_peak needs one non-empty group of fills per x")
    y = np.array([statistic(g) for g in groups], float)
    value, why = _vertex(x, y, window)
    rng = np.random.default_rng(seed)
    boots = np.full(n_boot, np.nan)
    for b in range(n_boot):
        yb = np.array([statistic([g[j] for j in rng.integers(0, len(g), len(g))]) for g in groups], float)
        v, bad = _vertex(x, yb, window)
        boots[b] = np.nan if bad else v
    failed = float(np.mean(~np.isfinite(boots)))
    ok = boots[np.isfinite(boots)]
    lo, hi = (np.percentile(ok, [50 * (1 - level), 50 * (1 + level)]) if len(ok) else (np.nan, np.nan))
    note = why or (f"central {100 * level:g} % of {len(ok)} resamples with an interior maximum"
                   + (f"; {100 * failed:.0f} % had none" if failed else ""))
    return Peak(value, float(lo), float(hi), level, not why, note,
                f"vertex of the quadratic through the maximum and {window} point(s) each side; "
                f"bootstrap over fills ({n_boot} resamples, seed {seed})", failed)


@dataclass(frozen=True)
class Trend:
    """A straight line through y(x): its ``slope`` (:func:`linear_fit`, Student-t interval) and
    ``direction``, "increasing" or "decreasing" when the interval excludes 0, else "none"."""

    slope: Estimate
    direction: str


def trend(x, y, level: float = 0.95) -> Trend:
    """The monotonic-trend test of y against x (every fill a point)."""
    slope = linear_fit(x, y, level).slope
    direction = "increasing" if slope.ci_low > 0 else "decreasing" if slope.ci_high < 0 else "none"
    return Trend(slope, direction)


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
