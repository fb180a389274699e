"""Cramér-Rao bound of swarm localization: the physical limit the estimators are scored by.

For Gaussian readings ``z = h(X) + v`` and a Gaussian prior ``X ~ N(X̄, P)``, the Fisher
information at poses ``X`` is ``J_h(X)^T Σ^-1 J_h(X) + P^-1``; its inverse bounds the
covariance of any unbiased estimator (with the prior, the Bayesian bound of the MAP
problem). ``J_h`` is the Jacobian of the noise-free model ``SensingModel.expected`` for the
readings that exist (which pairs and landmarks were measured); the home base is fixed and
landmarks are at their known positions.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tetherswarm.control.interfaces import Measurements
from tetherswarm.estimation.joint import (
    GaussPrior,
    Layout,
    _normal_equations,
    floor_cov,
    linearize,
    marginal_blocks,
    prepare,
)
from tetherswarm.estimation.types import LocalizerParams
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
) -> tuple[Any, Layout]:
    """Fisher information of the estimators' problem at ``X_GM`` and its variable layout.

    ``dense=None`` picks a dense matrix for small problems, sparse otherwise.
    """
    X = np.asarray(X_GM, dtype=float)
    n = len(X)
    params = LocalizerParams() if params is None else params
    prep = prepare(measurements_pattern, n, world, sensing, None)
    free = np.ones(n, dtype=bool)
    free[prep.home] = False
    fidx = np.flatnonzero(free)
    pri = GaussPrior.from_cov(fidx, X[fidx], floor_cov(np.asarray(prior_cov)[fidx], params))
    layout = Layout.create(free, np.zeros(len(prep.landmarks), dtype=bool))
    Q = world.p_GL[prep.landmarks] if len(prep.landmarks) else np.zeros((0, 2))
    r, rows, cols, vals, _ = linearize(X.copy(), Q, prep.graph, pri, layout)
    use_dense = layout.n_var <= 240 if dense is None else dense
    H, _ = _normal_equations(r, rows, cols, vals, layout.n_var, np.ones(len(r)), use_dense)
    return H, layout


def fisher_information(
    X_GM: ArrayLike,
    measurements_pattern: Measurements,
    prior_cov: ArrayLike,
    world: World,
    sensing: SensingModel,
    *,
    params: LocalizerParams | None = None,
) -> FloatArray:
    """Fisher information ``(3(n-1), 3(n-1))`` over the poses of members ``1..n-1``."""
    H, _ = _information(
        X_GM, measurements_pattern, prior_cov, world, sensing, params, dense=True
    )
    return np.asarray(H)


def crlb(
    X_GM: ArrayLike,
    measurements_pattern: Measurements,
    prior_cov: ArrayLike,
    world: World,
    sensing: SensingModel,
    *,
    params: LocalizerParams | None = None,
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
        Only ``prior_floor`` and ``heading_floor`` are used, so the bound is that of the
        problem the estimators solve.

    Returns
    -------
    (n, 3, 3) ndarray
        Diagonal blocks of the inverse Fisher information; zero for the home base.
    """
    H, layout = _information(
        X_GM, measurements_pattern, prior_cov, world, sensing, params, dense=None
    )
    return marginal_blocks(H, layout.pose_cols)
