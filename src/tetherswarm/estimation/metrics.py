"""Error metrics of the paper: eqs. (6), (17)-(20).

Every error is a mean Euclidean distance over the swarm robots of one configuration, so
the functions take ``(n_R, 2)`` position arrays (``(n_R, 3)`` poses are accepted; the
heading column is ignored).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def _positions(p: ArrayLike, name: str) -> FloatArray:
    a = np.asarray(p, dtype=float)
    if a.ndim == 1:
        a = a[None]
    if a.ndim != 2 or a.shape[1] not in (2, 3):
        raise ValueError(f"{name}: expected shape (n, 2) or (n, 3), got {a.shape}")
    return a[:, :2]


def _mean_distance(a: ArrayLike, b: ArrayLike, names: tuple[str, str]) -> float:
    pa = _positions(a, names[0])
    pb = _positions(b, names[1])
    if pa.shape != pb.shape:
        raise ValueError(f"{names[0]} and {names[1]}: shapes differ, {pa.shape} vs {pb.shape}")
    if len(pa) == 0:
        raise ValueError(f"{names[0]}: no members")
    return float(np.mean(np.hypot(*(pa - pb).T)))


def localization_error(p_true: ArrayLike, p_est: ArrayLike) -> float:
    """Localization error ``e_l``, eq. (6): mean distance between true and estimated positions.

    Parameters
    ----------
    p_true, p_est : (n_R, 2) array_like
        True and estimated robot positions in G [mm].

    Returns
    -------
    float
        ``(1/n_R) sum_k |x_true_k - x_est_k|`` [mm].

    >>> localization_error([[0.0, 0.0], [1.0, 1.0]], [[3.0, 4.0], [1.0, 1.0]])
    2.5
    """
    return _mean_distance(p_true, p_est, ("p_true", "p_est"))


def motion_error(p_true: ArrayLike, p_des: ArrayLike) -> float:
    """Swarm-motion error ``e_m``, eq. (17): mean distance between true and desired positions.

    >>> motion_error([[3.0, 4.0]], [[0.0, 0.0]])
    5.0
    """
    return _mean_distance(p_true, p_des, ("p_true", "p_des"))


def estimated_motion_error(p_est: ArrayLike, p_des: ArrayLike) -> float:
    """Estimated swarm-motion error ``ê_m``, eq. (18): estimated vs desired positions.

    The controller's stopping criterion (Algorithm 1); it never needs the truth.

    >>> estimated_motion_error([[0.0, 2.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]])
    1.0
    """
    return _mean_distance(p_est, p_des, ("p_est", "p_des"))


def mean_travel(p_prev: ArrayLike, p_now: ArrayLike) -> float:
    """Mean travelled distance ``m̄_i``, eq. (20), between true positions at C_{i-1} and C_i.

    >>> mean_travel([[0.0, 0.0], [0.0, 0.0]], [[0.0, 2.0], [0.0, 4.0]])
    3.0
    """
    return _mean_distance(p_now, p_prev, ("p_now", "p_prev"))


def motion_performance(
    e_m: Sequence[float] | ArrayLike, mean_travel: Sequence[float] | ArrayLike
) -> float:
    """Swarm-motion performance ``p_m``, eq. (19): total motion error per total travel.

    Parameters
    ----------
    e_m : (n_C,) sequence of float
        Motion errors ``e_mi`` of configurations 1..n_C, eq. (17) [mm].
    mean_travel : (n_C,) sequence of float
        Mean travelled distances ``m̄_i``, eq. (20) [mm].

    >>> motion_performance([1.0, 3.0], [100.0, 100.0])
    0.02
    """
    e = np.asarray(e_m, dtype=float).reshape(-1)
    m = np.asarray(mean_travel, dtype=float).reshape(-1)
    if e.shape != m.shape:
        raise ValueError(f"e_m and mean_travel: lengths differ, {len(e)} vs {len(m)}")
    total = float(m.sum())
    if not total > 0.0:
        raise ValueError("mean_travel: the swarm did not travel (sum must be > 0)")
    return float(e.sum() / total)
