"""Joint MAP localization of the whole team (the ``joint`` estimator).

One nonlinear least-squares problem over the poses ``(x, y, theta)`` of all participating
members in G:

``min  1/2 sum_i |W_i (X_i - X̄_i)|^2 + 1/2 sum_m ((h_m(X) - z_m) / sigma_m)^2``

where ``X̄_i`` is the dead-reckoned prior (``W_i^T W_i = P_i^-1``, the full 3x3 covariance,
floored, centred at the belief's mean), and the measurements are every inter-member and
member-landmark distance and bearing (eqs. 7-9); the home base is fixed at ``[0, 0, 0]`` and
landmarks at their known positions. Two refinements of the prior term (both on by default):

- a member that made one command since its belief was Gaussian is weighed exactly, in noise
  space (:class:`~tetherswarm.estimation.factors.MotionPrior`): its start pose ``S_i`` is an
  extra unknown with the start belief's Gaussian, and the command contributes
  ``|z(S_i, X_i)|^2``, the three standard-normal draws that lead from ``S_i`` to ``X_i``
  (:func:`~tetherswarm.models.motion.command_noise`);
- the members localized together last keep their *joint* information
  (:class:`~tetherswarm.estimation.factors.JointPrior`, from ``Estimate.info``), so the next
  prior knows how their errors are correlated.

The factors are built by :mod:`tetherswarm.estimation.problem` and
:mod:`tetherswarm.estimation.factors`, solved by :func:`tetherswarm.estimation.solver.solve`;
marginal covariances are :func:`tetherswarm.estimation.solver.marginal_blocks`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.factors import (
    GaussPrior,
    Graph,
    JointPrior,
    Layout,
    MotionPrior,
    huber_weights,
    linearize,
    motion_residuals,
    normal_equations,
    robust_cost,
)
from tetherswarm.estimation.problem import (
    Prepared,
    anchored,
    floor_cov,
    participants,
    pose_information,
    prepare,
    split_priors,
)
from tetherswarm.estimation.solver import (
    DENSE_LIMIT,
    BandSystem,
    Solution,
    factor_solve,
    marginal_blocks,
    solve,
)
from tetherswarm.estimation.types import Estimate, LocalizerParams
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.swarm_io import HOME, Measurements
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import World

__all__ = [
    "DENSE_LIMIT",
    "FIX_LIMIT",
    "BandSystem",
    "GaussPrior",
    "Graph",
    "JointPrior",
    "Layout",
    "MotionPrior",
    "Prepared",
    "Solution",
    "anchored",
    "factor_solve",
    "floor_cov",
    "huber_weights",
    "linearize",
    "localize_joint",
    "marginal_blocks",
    "motion_residuals",
    "normal_equations",
    "participants",
    "pose_information",
    "prepare",
    "robust_cost",
    "solve",
    "split_priors",
]

#: Largest team (free poses) whose joint information an estimate carries to the next prior
#: (``Estimate.info``, a dense ``3f x 3f`` matrix); larger teams keep marginals only.
FIX_LIMIT = 100

# The names these had when they lived here, for code written against them (other branches);
# new code imports the public names from factors, solver and problem.
_motion_residuals = motion_residuals
_huber_weights = huber_weights
_cost = robust_cost
_normal_equations = normal_equations
_factor_solve = factor_solve
_BandSystem = BandSystem


def localize_joint(
    measurements: Measurements,
    prior: Belief,
    world: World,
    sensing: SensingModel,
    params: LocalizerParams,
    members: ArrayLike | None = None,
    X_start: ArrayLike | None = None,
) -> Estimate:
    """Joint MAP estimate of all participating poses; see the module docstring.

    Members with no measurement path to the home base or a landmark still get their MAP
    pose given their prior and the readings among them, but are flagged
    ``localized=False``. Non-participants are returned unchanged. ``X_start (n, 3)``:
    where the solver starts (default the prior's poses); the problem is the same.
    """
    n = len(prior.X_GM)
    prep = prepare(measurements, n, world, sensing, members)
    part = prep.part
    m = len(part)
    free = np.ones(m, dtype=bool)
    if prep.home >= 0:
        free[prep.home] = False
    X0 = (prior.X_GM if X_start is None else np.asarray(X_start, dtype=float))[part].copy()
    if prep.home >= 0:
        X0[prep.home] = 0.0
    fidx = np.flatnonzero(free)
    pri, motion, _, joint = split_priors(prior, part, fidx, None, params, use_fix=params.fix_prior)
    in_joint = np.zeros(len(motion), dtype=bool)
    in_joint[joint.start_idx[joint.start_idx >= 0]] = True
    layout = Layout.create(
        free, np.zeros(len(prep.landmarks), dtype=bool), len(motion), ~motion.known, ~in_joint
    )
    Q = world.p_GL[prep.landmarks] if len(prep.landmarks) else np.zeros((0, 2))
    sol = solve(
        X0,
        Q,
        prep.graph,
        pri,
        layout,
        max_iterations=params.max_iterations,
        huber_threshold=params.huber_threshold if params.robust else None,
        motion=motion,
        joint=joint,
    )
    blocks = marginal_blocks(sol.info, layout.pose_cols)
    info_members, info = None, None
    if params.fix_prior and 0 < len(fidx) <= FIX_LIMIT:
        info_members = part[fidx]
        info = pose_information(sol.info, layout, fidx)
    X = prior.X_GM.copy()
    cov = prior.cov.copy()
    X[part] = sol.X
    cov[part] = blocks
    loc = np.zeros(n, dtype=bool)
    loc[part] = anchored(prep)
    if prep.home >= 0:
        X[HOME] = 0.0
        cov[HOME] = 0.0
    X[:, 2] = wrap_angle(X[:, 2])
    return Estimate(X, cov, loc, sol.cost, sol.iterations, info_members, info)

