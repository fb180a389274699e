"""Data types of swarm localization, shared by the estimators and the controller."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from tetherswarm import registry

if TYPE_CHECKING:
    from tetherswarm.estimation.integrity import IntegrityReport

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LocalizerParams:
    """Parameters of swarm localization.

    Parameters
    ----------
    method : str
        A registered estimator (:mod:`tetherswarm.registry`, kind ``"estimator"``): ``"paper"``,
        Appendix B's estimator (preliminary estimate, topology, superimposition, weighted
        average), or ``"joint"``, one joint sparse MAP problem over all member poses.
    robust : bool
        Use a robust (Huber) loss on measurement residuals (outlier faults).
    huber_threshold : float
        Residual, in standard deviations, beyond which the Huber loss is linear.
    prior_floor : float
        Standard deviation floor ``epsilon`` [mm] of a member's prior position, so members
        that did not move are not taken as exactly known (the home base is exact).
    max_iterations : int
        Iteration cap of the nonlinear solvers.
    heading_floor : float
        Standard deviation floor [rad] of a member's prior heading, the analogue of
        ``prior_floor`` (default 0.5 degree): a member that has not moved since an exact or
        estimated fix keeps a small, non-zero heading uncertainty.
    motion_prior : {"exact", "gaussian"}
        How the ``joint`` estimator weighs the dead-reckoned prior of a member that made one
        command since its last fix: ``"exact"``, through the command's three noise draws
        (the start pose an extra unknown; the curved dead-reckoning error kept), or
        ``"gaussian"``, by the exact second moments of its end pose only. Members with
        several commands since their fix always get the Gaussian.
    fix_prior : bool
        ``joint`` only: carry the estimate's joint information (cross terms between
        members) into the next localization's prior (``Estimate.info``, kept by
        ``Belief.replace``); ``False``: each member's 3x3 marginal only, which makes the
        tether's common error look far better known than it is after a few fixes.
    divide_and_conquer : int
        Target sub-swarm size of the divide-and-conquer localization of paper IV.B.3
        (spatial sub-swarms localized locally, their leaders combining them); ``0``: off,
        the whole team is one problem.
    """

    method: str = "paper"
    robust: bool = False
    huber_threshold: float = 3.0
    prior_floor: float = 0.5
    max_iterations: int = 50
    heading_floor: float = 0.008726646259971648  # 0.5 deg
    divide_and_conquer: int = 0
    motion_prior: Literal["exact", "gaussian"] = "exact"
    fix_prior: bool = True

    def __post_init__(self) -> None:
        if self.method not in registry.names("estimator"):
            raise ValueError(
                registry.must_be("estimator", "LocalizerParams.method", self.method)
            )
        if self.motion_prior not in ("exact", "gaussian"):
            raise ValueError(
                "LocalizerParams.motion_prior: must be 'exact' or 'gaussian', "
                f"got {self.motion_prior!r}"
            )
        for name in ("prior_floor", "heading_floor", "huber_threshold"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"LocalizerParams.{name}: must be > 0, got {getattr(self, name)}")
        if self.max_iterations < 1:
            raise ValueError("LocalizerParams.max_iterations: must be >= 1")
        if self.divide_and_conquer < 0 or self.divide_and_conquer == 1:
            raise ValueError(
                "LocalizerParams.divide_and_conquer: must be 0 (off) or a sub-swarm size >= 2, "
                f"got {self.divide_and_conquer}"
            )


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
    info_members, info : (p,) int ndarray and (3p, 3p) ndarray, optional
        The joint information of the estimated poses of members ``info_members`` (member by
        member, ``x, y, theta``), cross terms included: the ``joint`` estimator's, for teams
        small enough to keep it dense (:data:`~tetherswarm.estimation.joint.FIX_LIMIT`).
        ``Belief.replace`` keeps it, so the next localization's prior is joint, not member
        by member. None from the other estimators.
    integrity : IntegrityReport, optional
        The consistency test of this solution against its readings and prior
        (:func:`~tetherswarm.estimation.integrity.check`), when it was made.
    """

    X_GM: FloatArray
    cov: FloatArray
    localized: NDArray[np.bool_]
    cost: float
    iterations: int
    info_members: NDArray[np.int64] | None = None
    info: FloatArray | None = None
    integrity: IntegrityReport | None = None
