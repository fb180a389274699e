"""SE(2) helpers.

A pose ``X_AB`` is a ``(3,)`` array ``[x, y, theta]``: the position of frame B's origin in
frame A [mm] and B's orientation in A [rad]. Many poses stack as ``(n, 3)``. Points are rows,
``(n, 2)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Wrap angles to ``[-pi, pi)``.

    >>> float(wrap_angle(3 * np.pi / 2))
    -1.5707963267948966
    """
    a = np.asarray(angle, dtype=float)
    inside = (a >= -np.pi) & (a < np.pi)
    if inside.all():  # the common case, on every hot path: nothing to wrap
        return a.copy()[()]
    w = (a + np.pi) % (2.0 * np.pi) - np.pi
    # Angles already in range are returned unchanged (so wrapping is exactly idempotent), and
    # ``(a + pi) % 2pi`` rounds up to ``2pi`` for ``a`` just below ``-pi``: fold that to ``-pi``.
    w = np.where(inside, a, w)
    w = np.where(w >= np.pi, w - 2.0 * np.pi, w)
    return w[()]


def rot2(theta: float) -> FloatArray:
    """Rotation matrix ``R_AB`` of a frame rotated by ``theta`` [rad].

    >>> np.allclose(rot2(np.pi / 2) @ [1.0, 0.0], [0.0, 1.0])
    True
    """
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def transform_points(X_AB: ArrayLike, p_B: ArrayLike) -> FloatArray:
    """Express points given in frame B in frame A: ``p_A = R_AB p_B + t_AB``.

    Parameters
    ----------
    X_AB : (3,) array_like
        Pose of B in A.
    p_B : (n, 2) or (2,) array_like
        Points in B [mm].

    Returns
    -------
    (n, 2) or (2,) ndarray
        The same points in A [mm].

    >>> transform_points([1.0, 2.0, np.pi / 2], [[1.0, 0.0]]).round(12).tolist()
    [[1.0, 3.0]]
    """
    X = np.asarray(X_AB, dtype=float)
    p = np.asarray(p_B, dtype=float)
    return p @ rot2(X[2]).T + X[:2]


def compose(X_AB: ArrayLike, X_BC: ArrayLike) -> FloatArray:
    """Compose poses: ``X_AC = X_AB * X_BC``. Broadcasts over leading dimensions of ``X_BC``."""
    a = np.asarray(X_AB, dtype=float)
    b = np.asarray(X_BC, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, wrap_angle(a[..., 2] + b[..., 2])], axis=-1)


def invert(X_AB: ArrayLike) -> FloatArray:
    """Invert a pose: ``X_BA = X_AB^-1``.

    >>> np.allclose(compose([1.0, 2.0, 0.3], invert([1.0, 2.0, 0.3])), 0.0)
    True
    """
    a = np.asarray(X_AB, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -(c * a[..., 0] + s * a[..., 1])
    y = -(-s * a[..., 0] + c * a[..., 1])
    return np.stack([x, y, wrap_angle(-a[..., 2])], axis=-1)


def relative_range_bearing(X_GA: ArrayLike, p_GB: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Distance [mm] and bearing [rad] of points ``p_GB`` seen from observers ``X_GA``.

    The bearing is measured in the observer's body frame, counter-clockwise from its heading,
    wrapped to ``[-pi, pi)``. Shapes broadcast: ``X_GA (n, 3)`` with ``p_GB (n, 2)``.

    >>> d, b = relative_range_bearing([0.0, 0.0, np.pi / 2], [3.0, 0.0])
    >>> float(d), round(float(b), 12)
    (3.0, -1.570796326795)
    """
    X = np.asarray(X_GA, dtype=float)
    p = np.asarray(p_GB, dtype=float)
    dx = p[..., 0] - X[..., 0]
    dy = p[..., 1] - X[..., 1]
    return np.hypot(dx, dy), wrap_angle(np.arctan2(dy, dx) - X[..., 2])
