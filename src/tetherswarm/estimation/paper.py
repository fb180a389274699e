"""The paper's swarm localization (Appendix B), with DESIGN.md's resolutions.

1. **Preliminary estimate** ``Ĉ_u`` (B.A.1): the dead-reckoned prior, i.e. the commanded
   poses, with uncertainty ``λ_u`` growing with the commands (the prior covariance from
   :func:`~tetherswarm.estimation.belief.propagate`, floored at ``prior_floor``; the home
   base ``~0``).
2. **Topology** ``T̂_Mp, T̂_Lp`` (B.A.2): weighted nonlinear least squares over the member
   poses and the sensed landmarks' positions in a local frame ``C`` from the distance-bearing
   readings only; the gauge is one member fixed at ``[0, 0, 0]`` (the home base when it is in
   the component, else the member with the smallest prior uncertainty). Local uncertainties
   ``λ_p`` are the marginal covariances relative to the gauge.
3. **Superimposition** (B.B): the pose ``X_GC`` of the local frame by closed-form weighted
   2-D Procrustes (rotation and translation, no scale) of the local member positions onto
   ``Ĉ_u`` and of the local landmark positions onto the known map, weights ``1 / (λ_u + λ_p)``
   (so the home base and landmarks dominate).
4. **Final** (B.B): the inverse-uncertainty weighted average of each member's preliminary
   and superimposed positions; headings are the local headings (mutual bearings,
   ``phi_j = phi_i + b_ij - b_ji + pi``) rotated into G (a member that observes nothing
   keeps its preliminary heading).

Every connected component of the reading graph is handled on its own; components without
the home base or a landmark are only superimposed on their preliminary estimate and flagged
``localized=False``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse as sp
from scipy.sparse.csgraph import connected_components

from tetherswarm.control.interfaces import HOME, Measurements
from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.joint import (
    GaussPrior,
    Graph,
    Layout,
    Prepared,
    floor_cov,
    marginal_blocks,
    prepare,
    solve,
)
from tetherswarm.estimation.types import Estimate, LocalizerParams
from tetherswarm.geometry.se2 import compose, invert, rot2, transform_points, wrap_angle
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import World

FloatArray = NDArray[np.float64]

#: Per-coordinate variance [mm^2] standing in for "exactly known" (home base, map).
EXACT_VARIANCE = 1e-8
#: Relative information of the regulariser of the local topology (see ``local_topology``).
WEAK_PRIOR = 1e-6


def weighted_procrustes(
    p_A: ArrayLike, p_B: ArrayLike, weights: ArrayLike
) -> tuple[float, FloatArray, float, float]:
    """Rigid 2-D transform ``p_B ≈ R(phi) p_A + t`` minimising ``sum w |R a + t - b|^2``.

    Closed form: ``t`` from the weighted centroids, ``phi = atan2(sum w (a x b), sum w a.b)``
    over the centred points.

    Parameters
    ----------
    p_A, p_B : (k, 2) array_like
        Corresponding points [mm].
    weights : (k,) array_like
        Non-negative weights (inverse per-coordinate variances [1/mm^2]).

    Returns
    -------
    phi : float
        Rotation [rad].
    t : (2,) ndarray
        Translation [mm].
    var_t : float
        Per-coordinate variance of the translation, ``1 / sum w`` [mm^2].
    var_phi : float
        Variance of the rotation, ``1 / sum w |a - ā|^2`` [rad^2] (``inf`` if the points
        coincide).

    >>> a = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    >>> b = transform_points([3.0, -1.0, 0.5], a)
    >>> phi, t, _, _ = weighted_procrustes(a, b, [1.0, 2.0, 3.0])
    >>> round(phi, 9), t.round(9).tolist()
    (0.5, [3.0, -1.0])
    """
    a = np.asarray(p_A, dtype=float).reshape(-1, 2)
    b = np.asarray(p_B, dtype=float).reshape(-1, 2)
    w = np.asarray(weights, dtype=float).reshape(-1)
    sw = float(w.sum())
    abar = (w @ a) / sw
    bbar = (w @ b) / sw
    ac = a - abar
    bc = b - bbar
    cross = float(w @ (ac[:, 0] * bc[:, 1] - ac[:, 1] * bc[:, 0]))
    dot = float(w @ (ac[:, 0] * bc[:, 0] + ac[:, 1] * bc[:, 1]))
    phi = float(np.arctan2(cross, dot))
    t = bbar - rot2(phi) @ abar
    spread = float(w @ (ac * ac).sum(axis=1))
    var_phi = 1.0 / spread if spread > 0.0 else float("inf")
    return phi, t, 1.0 / sw, var_phi


def local_topology(
    graph: Graph,
    X_init: FloatArray,
    Q_init: FloatArray,
    gauge: int,
    lam_u: FloatArray,
    params: LocalizerParams,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float, int]:
    """Measurement-only topology in the gauge member's frame (Appendix B.A.2).

    ``X_init (m, 3)``, ``Q_init (k, 2)`` are a starting point in the local frame; the gauge
    pose is fixed at ``[0, 0, 0]``. A regulariser of relative information ``WEAK_PRIOR``
    pulls the other poses toward ``X_init`` (the preliminary estimate seen from the gauge)
    with variance ``lam_u / WEAK_PRIOR``: it changes the optimum by a negligible amount but
    keeps directions that no reading constrains (a member that never observes has no
    heading information) finite, with a correspondingly huge local variance.

    Returns
    -------
    X_C (m, 3), Q_C (k, 2), cov_X (m, 3, 3), cov_Q (k, 2, 2), cost, iterations
    """
    m, k = len(X_init), len(Q_init)
    free = np.ones(m, dtype=bool)
    free[gauge] = False
    others = np.flatnonzero(free)
    P = np.zeros((len(others), 3, 3))
    P[:, 0, 0] = P[:, 1, 1] = lam_u[others, 0] / WEAK_PRIOR
    P[:, 2, 2] = lam_u[others, 1] / WEAK_PRIOR
    pri = GaussPrior.from_cov(others, X_init[others], P)
    layout = Layout.create(free, np.ones(k, dtype=bool))
    sol = solve(
        X_init,
        Q_init,
        graph,
        pri,
        layout,
        max_iterations=params.max_iterations,
        huber_threshold=params.huber_threshold if params.robust else None,
    )
    cov_X = marginal_blocks(sol.info, layout.pose_cols)
    cov_Q = marginal_blocks(sol.info, layout.point_cols)
    return sol.X, sol.Q, cov_X, cov_Q, sol.cost, sol.iterations


def _components(prep: Prepared) -> tuple[int, NDArray[np.int64]]:
    m, k = len(prep.part), len(prep.landmarks)
    g = prep.graph
    A = sp.coo_matrix((np.ones(len(g)), (g.obs, g.tgt)), shape=(m + k, m + k))
    n_comp, labels = connected_components(A, directed=False)
    return int(n_comp), labels


def localize_paper(
    measurements: Measurements,
    prior: Belief,
    world: World,
    sensing: SensingModel,
    params: LocalizerParams,
    members: ArrayLike | None = None,
) -> Estimate:
    """Appendix B estimate of all participating members; see the module docstring.

    Returns
    -------
    Estimate
        ``cov`` is ``diag(λ, λ, var_theta)`` per member, ``λ`` the per-coordinate variance
        of the fused position; ``cost`` the summed topology cost.
    """
    n = len(prior.X_GM)
    prep = prepare(measurements, n, world, sensing, members)
    part, m, nl = prep.part, len(prep.part), len(prep.landmarks)
    Xu = prior.X_GM[part].copy()
    Pu = floor_cov(prior.cov[part], params)
    lam_u = np.stack(
        [0.5 * (Pu[:, 0, 0] + Pu[:, 1, 1]), Pu[:, 2, 2]], axis=1
    )  # per-coordinate position variance, heading variance
    if prep.home >= 0:
        Xu[prep.home] = 0.0
        lam_u[prep.home] = EXACT_VARIANCE
    p_map = world.p_GL[prep.landmarks] if nl else np.zeros((0, 2))

    X_out = Xu.copy()
    lam_out = lam_u.copy()
    loc = np.zeros(m, dtype=bool)
    total_cost, total_it = 0.0, 0
    n_comp, labels = _components(prep)
    g = prep.graph
    for c in range(n_comp):
        poses = np.flatnonzero(labels[:m] == c)
        pts = np.flatnonzero(labels[m:] == c)
        if len(poses) == 0 or (len(poses) == 1 and len(pts) == 0):
            continue  # an isolated member keeps its preliminary estimate
        has_home = prep.home >= 0 and prep.home in poses
        if has_home:
            gauge = prep.home
        else:
            gauge = int(poses[np.argmin(lam_u[poses, 0])])
        # Re-index the component's readings.
        pose_local = np.full(m, -1, dtype=np.int64)
        pose_local[poses] = np.arange(len(poses))
        pt_local = np.full(max(nl, 1), -1, dtype=np.int64)
        pt_local[pts] = np.arange(len(pts))
        sel = pose_local[g.obs] >= 0
        tq = g.tgt[sel]
        is_pt = tq >= m
        tgt = np.where(is_pt, len(poses) + pt_local[np.where(is_pt, tq - m, 0)],
                       pose_local[np.where(is_pt, 0, tq)])  # fmt: skip
        sub = Graph(pose_local[g.obs[sel]], tgt, g.distance[sel], g.bearing[sel],
                    g.sigma_d[sel], g.sigma_b[sel])  # fmt: skip
        X_Gg = Xu[gauge]
        X_gG = invert(X_Gg)
        X_init = compose(X_gG, Xu[poses])
        Q_init = transform_points(X_gG, p_map[pts]) if len(pts) else np.zeros((0, 2))
        gl = int(pose_local[gauge])
        X_C, Q_C, cov_X, cov_Q, cost, it = local_topology(
            sub, X_init, Q_init, gl, lam_u[poses], params
        )
        total_cost += cost
        total_it += it
        lam_p = 0.5 * (cov_X[:, 0, 0] + cov_X[:, 1, 1])
        lam_pq = 0.5 * (cov_Q[:, 0, 0] + cov_Q[:, 1, 1])
        # Superimposition onto the preliminary estimate and the landmark map (B.B).
        src = np.vstack([X_C[:, :2], Q_C])
        dst = np.vstack([Xu[poses, :2], p_map[pts]])
        var = np.concatenate([lam_u[poses, 0] + lam_p, lam_pq + 0.0])
        w = 1.0 / np.maximum(var, EXACT_VARIANCE)
        phi, t, var_t, var_phi = weighted_procrustes(src, dst, w)
        R = rot2(phi)
        p_s = X_C[:, :2] @ R.T + t
        abar = (w @ src) / w.sum()
        r2 = ((X_C[:, :2] - abar) ** 2).sum(axis=1)
        lam_s = lam_p + var_t + var_phi * r2
        th_s = wrap_angle(X_C[:, 2] + phi)
        lam_ths = cov_X[:, 2, 2] + var_phi
        # Final: inverse-uncertainty weighted average with the preliminary estimate.
        wu = 1.0 / lam_u[poses, 0]
        ws = 1.0 / np.maximum(lam_s, EXACT_VARIANCE)
        p_f = (wu[:, None] * Xu[poses, :2] + ws[:, None] * p_s) / (wu + ws)[:, None]
        # Headings: the local ones rotated into G (mutual bearings); a member that observes
        # nothing has no heading reading and keeps its preliminary heading.
        observes = np.zeros(len(poses), dtype=bool)
        observes[sub.obs] = True
        th_f = np.where(observes, th_s, Xu[poses, 2])
        lam_th = np.where(observes, lam_ths, lam_u[poses, 1])
        X_out[poses, :2] = p_f
        X_out[poses, 2] = th_f
        lam_out[poses, 0] = 1.0 / (wu + ws)
        lam_out[poses, 1] = lam_th
        loc[poses] = has_home or len(pts) > 0

    X = prior.X_GM.copy()
    cov = prior.cov.copy()
    X[part] = X_out
    C = np.zeros((m, 3, 3))
    C[:, 0, 0] = C[:, 1, 1] = lam_out[:, 0]
    C[:, 2, 2] = lam_out[:, 1]
    cov[part] = C
    localized = np.zeros(n, dtype=bool)
    localized[part] = loc
    if prep.home >= 0:
        X[HOME] = 0.0
        cov[HOME] = 0.0
        localized[HOME] = True
    X[:, 2] = wrap_angle(X[:, 2])
    return Estimate(X, cov, localized, total_cost, total_it)
