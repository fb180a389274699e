"""Swarm localization: one entry point for the ``paper`` and ``joint`` estimators.

The estimator consumes only what :class:`~tetherswarm.interface.swarm_io.SwarmIO` provides
(the readings of :meth:`sense`) and the team's own belief (dead-reckoned from the executed
commands, or the previous estimate): never the simulator's truth (the information barrier of
docs/ARCHITECTURE.md).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from tetherswarm import registry
from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.types import Estimate, LocalizerParams
from tetherswarm.interface.swarm_io import Measurements
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import World


def localize(
    measurements: Measurements,
    prior: Belief,
    world: World,
    sensing: SensingModel,
    params: LocalizerParams | None = None,
    *,
    members: ArrayLike | None = None,
) -> Estimate:
    """Estimate the poses of the team from its readings and its prior belief (Appendix B).

    Parameters
    ----------
    measurements : Measurements
        Inter-member and member-landmark distance-bearing readings (eq. 7).
    prior : Belief
        Dead-reckoned poses ``X_GM (n, 3)`` [mm, rad] and covariances ``(n, 3, 3)``: the
        preliminary estimate of Appendix B.A.1 and the prior of the joint MAP problem. Prior
        standard deviations are floored at ``params.prior_floor`` [mm] and
        ``params.heading_floor`` [rad].
    world : World
        Known landmark positions and their variance scales.
    sensing : SensingModel
        Noise of the readings.
    params : LocalizerParams, optional
        ``method`` ``"paper"`` (:func:`~tetherswarm.estimation.paper.localize_paper`) or
        ``"joint"`` (:func:`~tetherswarm.estimation.joint.localize_joint`); ``robust`` for a
        Huber loss; ``divide_and_conquer`` for the sub-swarm scheme of paper IV.B.3
        (:func:`~tetherswarm.estimation.dac.localize_dac`).
    members : array_like of int, optional
        Members taking part (default all). Readings involving others are ignored and the
        others are returned unchanged with ``localized=False``. The home base (member 0)
        always takes part: it is known exactly at ``[0, 0, 0]``.

    Returns
    -------
    Estimate
        Poses, covariances, ``localized`` (members with a reading path to the home base or
        a landmark), the solver cost and iterations.
    """
    params = LocalizerParams() if params is None else params
    X = np.asarray(prior.X_GM)
    n = len(X)
    if X.shape != (n, 3) or np.asarray(prior.cov).shape != (n, 3, 3):
        raise ValueError(
            f"prior: expected X_GM (n, 3) and cov (n, 3, 3), got {X.shape} and "
            f"{np.asarray(prior.cov).shape}"
        )
    if params.divide_and_conquer:
        from tetherswarm.estimation.dac import localize_dac

        return localize_dac(measurements, prior, world, sensing, params, members)
    if params.method not in registry.names("estimator"):
        raise ValueError(registry.must_be("estimator", "LocalizerParams.method", params.method))
    estimator = registry.make("estimator", params.method)
    est: Estimate = estimator(measurements, prior, world, sensing, params, members)
    return est
