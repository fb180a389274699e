"""Statistics of the studies: the one mean and confidence interval of the project.

Every interval a study reports comes from this module.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

#: Confidence level of every interval the studies report (the paper's 99 %).
CONFIDENCE = 0.99


def mean_ci(
    samples: ArrayLike, level: float = CONFIDENCE
) -> tuple[float, float | None, float | None, float | None]:
    """Sample mean, sample standard deviation and Student-t interval of the mean.

    Parameters
    ----------
    samples : (n,) array_like
        Independent observations; NaNs are an error.
    level : float
        Confidence level in (0, 1) (the paper uses 99 %).

    Returns
    -------
    mean, std, lo, hi : float
        ``std`` uses ``ddof=1``; ``[lo, hi] = mean -/+ t_{(1+level)/2, n-1} std / sqrt(n)``.
        ``std``, ``lo`` and ``hi`` are None when ``n < 2``.

    >>> m, s, lo, hi = mean_ci([1.0, 2.0, 3.0], level=0.95)
    >>> m, s, round(lo, 4), round(hi, 4)
    (2.0, 1.0, -0.4841, 4.4841)
    """
    from scipy.stats import t as student_t

    x = np.asarray(samples, dtype=float).reshape(-1)
    n = len(x)
    if n == 0:
        raise ValueError("mean_ci: no samples")
    if np.any(np.isnan(x)):
        raise ValueError("mean_ci: samples contain NaN")
    if not 0.0 < level < 1.0:
        raise ValueError(f"mean_ci: level must be in (0, 1), got {level}")
    mean = float(np.mean(x))
    if n < 2:
        return mean, None, None, None
    std = float(np.std(x, ddof=1))
    half = float(student_t.ppf(0.5 * (1.0 + level), n - 1)) * std / math.sqrt(n)
    return mean, std, mean - half, mean + half


# --- intervals that respect their metric's range ---------------------------------------------
#: Metrics whose values are fractions in [0, 1] (flags are fractions of 0 / 1 values).
FRACTIONS = frozenset(
    [
        "tether_connected",
        "connectivity_fraction",
        "failed",
        "success",
        "aborted",
        "connected",
        "localized",
    ]
)

#: Metrics whose values are real numbers of any sign: the ``inchworm`` study's ``slope`` of the
#: error against the distance travelled (a bounded error can have a slightly negative one).
SIGNED: frozenset[str] = frozenset({"slope"})

#: Interval methods by range: what ``summary.json`` records in each row's ``interval``.
METHODS = {"fraction": "wilson", "nonnegative": "log-t", "real": "t"}


def metric_range(metric: str) -> str:
    """``"fraction"`` ([0, 1]), ``"real"`` or ``"nonnegative"`` (every other metric).

    Errors, distances, bounds, counts, ``p_m``: every metric of the built-in studies that is
    not a fraction is a non-negative number; a study with a signed metric lists it in
    :data:`SIGNED`.
    """
    if metric in FRACTIONS:
        return "fraction"
    if metric in SIGNED:
        return "real"
    return "nonnegative"


def wilson_interval(mean: float, n: int, level: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a proportion ``mean`` of ``n`` observations in [0, 1].

    Exact for 0 / 1 values. For values anywhere in [0, 1] it stays valid (conservatively):
    the variance of such a value is at most ``mean (1 - mean)``, the 0 / 1 case's.

    >>> lo, hi = wilson_interval(1.0, 20, level=0.95)
    >>> round(lo, 4), hi
    (0.8389, 1.0)
    """
    from scipy.stats import norm

    z = float(norm.ppf(0.5 * (1.0 + level)))
    p = min(1.0, max(0.0, float(mean)))
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / denominator
    # The interval holds p exactly (at p = 0 or 1 rounding would leave it by 1e-16).
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def log_t_interval(
    mean: float, std: float, n: int, level: float = CONFIDENCE
) -> tuple[float, float]:
    """Student-t interval of a positive mean on the log scale (delta method).

    ``mean * exp(-/+ t_{(1+level)/2, n-1} * std / (mean * sqrt(n)))``: never below 0, and
    longer above the mean than below it, as the sampling distribution of a mean of skewed
    non-negative values is. A mean of 0 (every value 0) gives ``[0, 0]``.

    >>> lo, hi = log_t_interval(2.0, 1.0, 3, level=0.95)
    >>> round(lo, 4), round(hi, 4)
    (0.5776, 6.9255)
    """
    from scipy.stats import t as student_t

    if mean <= 0.0:
        return 0.0, 0.0
    h = float(student_t.ppf(0.5 * (1.0 + level), n - 1)) * std / (mean * math.sqrt(n))
    return mean * math.exp(-h), mean * math.exp(h)


def metric_interval(
    samples: ArrayLike, metric: str, level: float = CONFIDENCE
) -> tuple[float, float | None, float | None, float | None, str]:
    """Mean, std and the interval of the mean that respects ``metric``'s range.

    Returns ``(mean, std, lo, hi, method)``: ``method`` is ``"wilson"`` for a fraction
    (:func:`wilson_interval`), ``"log-t"`` for a non-negative metric (:func:`log_t_interval`),
    ``"t"`` (Student t, :func:`mean_ci`) for a signed one. ``std``, ``lo`` and ``hi`` are
    None for fewer than 2 samples.

    A metric not listed as a fraction or signed is taken as non-negative while its values are;
    one with a negative value gets the Student-t interval (``"t"``).

    Raises
    ------
    ValueError
        A fraction outside [0, 1].
    """
    kind = metric_range(metric)
    mean, std, lo, hi = mean_ci(samples, level)
    x = np.asarray(samples, dtype=float)
    if kind == "fraction" and (np.any(x < 0.0) or np.any(x > 1.0)):
        raise ValueError(f"{metric}: a fraction outside [0, 1] ({x.min()}..{x.max()})")
    if kind == "nonnegative" and np.any(x < 0.0):
        kind = "real"  # a metric with negative values is signed (one a study did not list)
    if std is None:
        return mean, std, lo, hi, METHODS[kind]
    if kind == "fraction":
        lo, hi = wilson_interval(mean, len(x), level)
    elif kind == "nonnegative":
        lo, hi = log_t_interval(mean, std, len(x), level)
    return mean, std, lo, hi, METHODS[kind]
