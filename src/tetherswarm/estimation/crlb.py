"""Cramér-Rao bound of swarm localization: the physical limit the estimators are scored by.

For Gaussian readings ``z = h(X) + v`` and a Gaussian prior ``X ~ N(X̄, P)``, the Fisher
information at poses ``X`` is ``J_h(X)^T Σ^-1 J_h(X) + P^-1``; its inverse bounds the
covariance of any unbiased estimator (with the prior, the Bayesian bound of the MAP
problem). With the exact motion prior of the ``joint`` estimator (a member one command
from a Gaussian start: :class:`~tetherswarm.estimation.factors.MotionPrior`), ``P^-1`` is
replaced by the information of that prior, ``D^T D`` of the command's noise draws ``z(S,
X)`` and the start pose's Gaussian, at the true start and end poses, and the bound on ``X``
is a marginal of the inverse over both. ``J_h`` is the Jacobian of the noise-free model
``SensingModel.expected`` for the readings that exist (which pairs and landmarks were
measured); the home base is fixed and landmarks are at their known positions.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.factors import Layout, linearize, normal_equations
from tetherswarm.estimation.problem import prepare, split_priors
from tetherswarm.estimation.solver import DENSE_LIMIT, marginal_blocks
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.interface.swarm_io import Measurements
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import World

FloatArray = NDArray[np.float64]


def _information(
    X_GM: ArrayLike,
    measurements_pattern: Measurements,
    prior_cov: ArrayLike,
    world: World,
    sensing: SensingModel,
    params: LocalizerParams | None,
    *,
    dense: bool | None,
    prior: Belief | None = None,
    start_X_GM: ArrayLike | None = None,
) -> tuple[Any, Layout]:
    """Fisher information of the estimators' problem at ``X_GM`` and its variable layout.

    ``dense=None`` picks a dense matrix for small problems, sparse otherwise. ``prior``
    (optional) supplies the recorded commands of exact motion priors; the priors' means do
    not enter the information.
    """
    X = np.asarray(X_GM, dtype=float)
    n = len(X)
    params = LocalizerParams() if params is None else params
    prep = prepare(measurements_pattern, n, world, sensing, None)
    free = np.ones(n, dtype=bool)
    free[prep.home] = False
    fidx = np.flatnonzero(free)
    P = np.asarray(prior_cov, dtype=float)
    if prior is None:
        belief = Belief(X, P, np.zeros(n))
    else:
        belief = Belief(X, P, prior.moved, prior.trig, prior.last_move)
    S0 = None if start_X_GM is None else np.asarray(start_X_GM, dtype=float)
    pri, motion, S, _ = split_priors(belief, prep.part, fidx, S0, params)
    layout = Layout.create(
        free, np.zeros(len(prep.landmarks), dtype=bool), len(motion), ~motion.known
    )
    Q = world.p_GL[prep.landmarks] if len(prep.landmarks) else np.zeros((0, 2))
    r, rows, cols, vals, _ = linearize(X.copy(), Q, prep.graph, pri, layout, motion, S)
    use_dense = layout.n_var <= DENSE_LIMIT if dense is None else dense
    H, _ = normal_equations(r, rows, cols, vals, layout.n_var, np.ones(len(r)), use_dense)
    return H, layout


def crlb(
    X_GM: ArrayLike,
    measurements_pattern: Measurements,
    prior_cov: ArrayLike,
    world: World,
    sensing: SensingModel,
    *,
    params: LocalizerParams | None = None,
    prior: Belief | None = None,
    start_X_GM: ArrayLike | None = None,
) -> FloatArray:
    """Per-member Cramér-Rao bound ``(n, 3, 3)`` on the pose error.

    Parameters
    ----------
    X_GM : (n, 3) array_like
        Poses at which the bound is evaluated (the truth, for scoring) [mm, rad].
    measurements_pattern : Measurements
        Which readings exist (their values are not used, only who measured whom).
    prior_cov : (n, 3, 3) array_like
        Prior covariances, floored as the estimators floor them (``params``).
    world, sensing :
        Landmark positions and variance scales; reading noise.
    params : LocalizerParams, optional
        ``prior_floor``, ``heading_floor`` and ``motion_prior`` are used, so the bound is
        that of the problem the ``joint`` estimator solves.
    prior : Belief, optional
        The belief the estimators were given: with its recorded commands
        (:attr:`~tetherswarm.estimation.belief.Belief.last_move`) the bound is that of the
        exact motion priors; without, of the Gaussian priors ``prior_cov``.
    start_X_GM : (n, 3) array_like, optional
        True poses at the start of those commands (default: the start beliefs' means).

    Returns
    -------
    (n, 3, 3) ndarray
        Diagonal blocks of the inverse Fisher information; zero for the home base.
    """
    H, layout = _information(
        X_GM, measurements_pattern, prior_cov, world, sensing, params, dense=None,
        prior=prior, start_X_GM=start_X_GM,
    )  # fmt: skip
    return marginal_blocks(H, layout.pose_cols)
