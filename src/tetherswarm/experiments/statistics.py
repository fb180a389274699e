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
