"""Data types of swarm localization, shared by the estimators and the controller."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LocalizerParams:
    """Parameters of swarm localization.

    Parameters
    ----------
    method : {"paper", "joint"}
        Appendix B's estimator (preliminary estimate, topology, superimposition, weighted
        average) or one joint sparse MAP problem over all member poses.
    robust : bool
        Use a robust (Huber) loss on measurement residuals (outlier faults).
    huber_threshold : float
        Residual, in standard deviations, beyond which the Huber loss is linear.
    prior_floor : float
        Standard deviation floor ``epsilon`` [mm] of a member's prior position, so members
        that did not move are not taken as exactly known (the home base is exact).
    max_iterations : int
        Iteration cap of the nonlinear solvers.
    """

    method: Literal["paper", "joint"] = "paper"
    robust: bool = False
    huber_threshold: float = 3.0
    prior_floor: float = 0.5
    max_iterations: int = 50


@dataclass(frozen=True, eq=False)
class Estimate:
    """Result of a localization.

    Parameters
    ----------
    X_GM : (n, 3) ndarray
        Estimated poses of all members [mm, rad].
    cov : (n, 3, 3) ndarray
        Their (marginal) covariances.
    localized : (n,) bool ndarray
        Members linked by measurements to a fixed reference (home base or a landmark);
        the others kept their prior.
    cost : float
        Final value of the estimator's objective (half the sum of squared whitened residuals).
    iterations : int
        Solver iterations used.
    """

    X_GM: FloatArray
    cov: FloatArray
    localized: NDArray[np.bool_]
    cost: float
    iterations: int
