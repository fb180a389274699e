"""Distance-and-bearing sensing, eqs. (7)-(9).

``expected`` is the noise-free measurement model ``h``; ``sample`` adds the noise. Planners,
the Cramér-Rao bound and tests use ``expected``; only the simulator uses ``sample``.
:func:`range_bearing_jacobian` is ``h`` with its Jacobian, whitened by the noise, from which
the estimators build their range-bearing factors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tetherswarm.geometry.se2 import relative_range_bearing, wrap_angle

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SensingModel:
    """Range-limited, line-of-sight distance and bearing sensing.

    Parameters
    ----------
    sensing_range : float
        ``z_max`` [mm].
    var_distance : float
        ``sigma_int^2`` for distance [mm^2] (paper V: 2).
    var_bearing_deg2 : float
        ``sigma_int^2`` for bearing [deg^2] (paper V: 2).
    dropout : float
        Probability that a measurement that exists is not delivered (fault model).
    outlier_fraction : float
        Probability that a delivered measurement is an outlier (fault model).
    outlier_scale : float
        Outliers have ``outlier_scale`` times the nominal standard deviation.
    """

    sensing_range: float = 200.0
    var_distance: float = 2.0
    var_bearing_deg2: float = 2.0
    dropout: float = 0.0
    outlier_fraction: float = 0.0
    outlier_scale: float = 30.0

    def __post_init__(self) -> None:
        if not self.sensing_range > 0.0:
            raise ValueError(f"SensingModel.sensing_range: must be > 0, got {self.sensing_range}")
        for name in ("var_distance", "var_bearing_deg2"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"SensingModel.{name}: must be >= 0")
        for name in ("dropout", "outlier_fraction"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"SensingModel.{name}: must be in [0, 1)")

    @property
    def sigma_distance(self) -> float:
        """Distance noise standard deviation [mm]."""
        return float(np.sqrt(self.var_distance))

    @property
    def sigma_bearing(self) -> float:
        """Bearing noise standard deviation [rad].

        >>> round(SensingModel().sigma_bearing, 6)
        0.024683
        """
        return float(np.deg2rad(np.sqrt(self.var_bearing_deg2)))

    def sigmas(self, variance_scale: ArrayLike = 1.0) -> tuple[FloatArray, FloatArray]:
        """``(sigma_d, sigma_b)`` for measurements whose variance is scaled (landmarks)."""
        k = np.sqrt(np.asarray(variance_scale, dtype=float))
        return self.sigma_distance * k, self.sigma_bearing * k

    def expected(self, X_GA: ArrayLike, p_GB: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Exact ``(distance [mm], bearing [rad])`` of ``p_GB`` seen from poses ``X_GA``."""
        return relative_range_bearing(X_GA, p_GB)

    def sample(
        self,
        X_GA: ArrayLike,
        p_GB: ArrayLike,
        *,
        rng: np.random.Generator,
        variance_scale: ArrayLike = 1.0,
    ) -> tuple[FloatArray, FloatArray]:
        """Noisy ``(distance, bearing)``: eqs. (8)-(9), plus outliers if configured."""
        d, b = self.expected(X_GA, p_GB)
        d = np.atleast_1d(d)
        b = np.atleast_1d(b)
        sd, sb = self.sigmas(variance_scale)
        sd = np.broadcast_to(sd, d.shape)
        sb = np.broadcast_to(sb, b.shape)
        zd = rng.standard_normal(d.shape)
        zb = rng.standard_normal(b.shape)
        if self.outlier_fraction > 0.0:
            out = rng.random(d.shape) < self.outlier_fraction
            zd = np.where(out, zd * self.outlier_scale, zd)
            zb = np.where(out, zb * self.outlier_scale, zb)
        return np.maximum(d + sd * zd, 0.0), wrap_angle(b + sb * zb)

    def sample_distance(self, d_true: ArrayLike, *, rng: np.random.Generator) -> FloatArray:
        """Noisy distances of pairs at true distances ``d_true`` [mm] (inter-member noise).

        Draws exactly what :meth:`sample` draws for the same pairs (its bearing noise too), so
        ``sample_distance(d, rng=g)`` equals ``sample(X_GA, p_GB, rng=g)[0]`` for ``d`` the
        true distances, and leaves ``g`` in the same state: for guards that read only the
        distance at every instant of a move.

        >>> X, p = np.array([[0.0, 0.0, 0.3]]), np.array([[3.0, 4.0]])
        >>> a = SensingModel().sample(X, p, rng=np.random.default_rng(1))[0]
        >>> b = SensingModel().sample_distance([5.0], rng=np.random.default_rng(1))
        >>> bool(np.array_equal(a, b))
        True
        """
        d = np.atleast_1d(np.asarray(d_true, dtype=float))
        zd = rng.standard_normal(d.shape)
        rng.standard_normal(d.shape)  # the bearing noise sample() draws
        if self.outlier_fraction > 0.0:
            out = rng.random(d.shape) < self.outlier_fraction
            zd = np.where(out, zd * self.outlier_scale, zd)
        return np.maximum(d + self.sigma_distance * zd, 0.0)


def range_bearing_jacobian(
    X_GA: ArrayLike,
    p_GB: ArrayLike,
    *,
    sigma_distance: ArrayLike = 1.0,
    sigma_bearing: ArrayLike = 1.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return the model ``h`` of eq. (7) and its Jacobian, each row divided by its noise sigma.

    Parameters
    ----------
    X_GA : (k, 3) array_like
        Observer poses [mm, rad].
    p_GB : (k, 2) array_like
        Observed points [mm].
    sigma_distance, sigma_bearing : float or (k,) array_like
        Noise standard deviations [mm], [rad] that whiten the Jacobian (1: the plain one).

    Returns
    -------
    distance : (k,) ndarray
        ``|p_GB - p_GA|`` [mm], floored at ``1e-6`` so the Jacobian stays finite.
    bearing : (k,) ndarray
        ``atan2(dy, dx) - theta_A`` [rad], *not* wrapped: a residual wraps its difference.
    H : (k, 2, 5) ndarray
        ``d(distance / sigma_distance)`` (row 0) and ``d(bearing / sigma_bearing)`` (row 1)
        with respect to ``(x_A, y_A, theta_A, x_B, y_B)``.

    >>> d, b, H = range_bearing_jacobian([[0.0, 0.0, 0.0]], [[3.0, 4.0]])
    >>> float(d[0]), H[0].round(2).tolist()
    (5.0, [[-0.6, -0.8, 0.0, 0.6, 0.8], [0.16, -0.12, -1.0, -0.16, 0.12]])
    """
    X = np.asarray(X_GA, dtype=float).reshape(-1, 3)
    p = np.asarray(p_GB, dtype=float).reshape(-1, 2)
    dx = p[:, 0] - X[:, 0]
    dy = p[:, 1] - X[:, 1]
    rho2 = np.maximum(dx * dx + dy * dy, 1e-12)
    rho = np.sqrt(rho2)
    sd = np.broadcast_to(np.asarray(sigma_distance, dtype=float), rho.shape)
    sb = np.broadcast_to(np.asarray(sigma_bearing, dtype=float), rho.shape)
    fd = 1.0 / (rho * sd)
    fb = 1.0 / (rho2 * sb)
    H = np.zeros((len(rho), 2, 5))
    H[:, 0, 0], H[:, 0, 1], H[:, 0, 3], H[:, 0, 4] = -dx * fd, -dy * fd, dx * fd, dy * fd
    H[:, 1, 0], H[:, 1, 1], H[:, 1, 2] = dy * fb, -dx * fb, -1.0 / sb
    H[:, 1, 3], H[:, 1, 4] = -dy * fb, dx * fb
    return rho, np.arctan2(dy, dx) - X[:, 2], H
