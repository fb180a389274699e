"""The paper's swarm localization (Appendix B), with our resolutions of what it leaves open.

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
   (so the home base and landmarks dominate), **and of the local headings onto the
   preliminary headings** (see below).
4. **Final** (B.B): the weighted average of each member's preliminary and superimposed
   poses. Headings are the local headings (mutual bearings, ``phi_j = phi_i + b_ij - b_ji +
   pi``) rotated into G; a member that observes nothing has no heading reading and keeps its
   preliminary heading (its superimposed heading has a huge variance).

What differs from a literal reading of Appendix B, and why (measured on the Appendix A
set-up, ``tests/estimation/test_appendix_a.py``):

- *Heading correspondences in the rotation.* Matching positions alone ignores that the
  home-base static sensor has an exactly known heading, and the members' prior headings;
  the rotation then rests on the dead-reckoned positions, which the calibrated turn noise
  makes poor (the estimator was ~20x the Cramér-Rao bound). The closed form stays: the
  rotation maximises ``sum_i w_i b_i . R a_i + sum_h w_h cos(theta - (theta_u,h - psi_h))``
  (``a, b`` the centred local and target positions, ``psi_h`` local and ``theta_u,h``
  preliminary headings, ``w_h = 1 / (var theta_u,h + var psi_h)``), so
  ``theta = atan2(B + sum w_h sin Δ_h, A + sum w_h cos Δ_h)`` with ``A, B`` the Procrustes
  dot and cross sums. With the home base in the component its heading (exact) fixes it.
- *Honest covariances.* The reported covariance is the first-order propagation of every
  error source through the pipeline: the local topology's full NLS covariance (members,
  landmark points; the correlations along a chain matter), the preliminary poses' covariances,
  and hence the superimposition's rotation and translation errors, which are common to all
  members (:func:`_propagate`). The paper's ``λ = 1 / (1 / λ_u + 1 / λ_s)`` ignores the
  latter and was overconfident.
- *Matrix weights in the average.* The weighted average uses the full 3x3 covariances and
  the correlation between the preliminary and the superimposed pose (the prior enters the
  superimposition), i.e. the best linear combination of the two (Bar-Shalom and Campo), of
  which the paper's inverse-variance average is the isotropic, uncorrelated case.

What remains of the gap to the joint estimator is the structure of Appendix B, not the
superimposition: with the home base in the component the local frame *is* G (the gauge is
the home base, whose pose is exact), and a generalized least-squares superimposition with
the topology's full covariance returns the same transform (tried: the Appendix A MSE
was unchanged to three digits).
The final average is per member, so it cannot use the correlations of the topology's
errors: many good priors could correct a common rotation of the topology about the home
base (accumulated bearing errors), which only a joint fusion does. Hence the paper
estimator is close to the joint one where priors are poor against the readings (the
calibrated dead reckoning of Appendix A: MSE ~1.1x joint's) and falls behind where many
members have priors of a few millimetres (Appendix A at 0.05x noise: ~3x the bound; a
100-member grid with 15 mm priors: ~4x joint's RMS error). A positions-only rotation (the
paper's) does better there by accident: it rotates the topology about the home base onto
the priors, a shape correction that costs 20x on Appendix A.

Every connected component of the reading graph is handled on its own; components without
the home base or a landmark are only superimposed on their preliminary estimate and flagged
``localized=False``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse as sp
from scipy.sparse.csgraph import connected_components

from tetherswarm.estimation.belief import AT_FIX, ONE_COMMAND, Belief, schur_keep
from tetherswarm.estimation.factors import GaussPrior, Graph, Layout
from tetherswarm.estimation.joint import FIX_LIMIT
from tetherswarm.estimation.problem import Prepared, floor_cov, prepare
from tetherswarm.estimation.solver import factor_solve, marginal_blocks, solve
from tetherswarm.estimation.types import Estimate, LocalizerParams
from tetherswarm.geometry.se2 import compose, invert, rot2, transform_points, wrap_angle
from tetherswarm.interface.swarm_io import HOME, Measurements
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import World

FloatArray = NDArray[np.float64]

#: Per-coordinate variance [mm^2, rad^2] standing in for "exactly known" (home base, map).
EXACT_VARIANCE = 1e-8
#: Relative information of the regulariser of the local topology (see ``local_topology``).
WEAK_PRIOR = 1e-6

_PERP = np.array([[0.0, -1.0], [1.0, 0.0]])  # d rot2(phi) / d phi = rot2(phi) @ _PERP


@dataclass(frozen=True)
class Superimposition:
    """Closed-form weighted superimposition ``b ≈ R(phi) a + t`` (:func:`superimpose`).

    ``abar, bbar`` are the weighted centroids, ``total`` the sum of the position weights,
    ``norm`` the length of the rotation's (cos, sin) sum (its curvature at the optimum,
    i.e. the rotation's information if the inputs were independent [1/rad^2]).
    """

    phi: float
    t: FloatArray
    abar: FloatArray
    bbar: FloatArray
    total: float
    norm: float


def superimpose(
    p_A: ArrayLike,
    p_B: ArrayLike,
    weights: ArrayLike,
    heading_offsets: ArrayLike = (),
    heading_weights: ArrayLike = (),
) -> Superimposition:
    """Rigid 2-D transform ``p_B ≈ R(phi) p_A + t`` with optional heading correspondences.

    Minimises ``sum_i w_i |R a_i + t - b_i|^2 + 2 sum_h w_h (1 - cos(phi - Δ_h))`` (the
    heading term is ``sum_h w_h (phi - Δ_h)^2`` to second order): ``t`` from the weighted
    centroids, ``phi = atan2(B + sum w_h sin Δ_h, A + sum w_h cos Δ_h)`` with
    ``A = sum w (a . b)``, ``B = sum w (a x b)`` over the centred points.

    Parameters
    ----------
    p_A, p_B : (k, 2) array_like
        Corresponding points [mm].
    weights : (k,) array_like
        Non-negative weights (inverse per-coordinate variances [1/mm^2]); positive sum.
    heading_offsets : (h,) array_like
        ``Δ_h``: rotation each heading correspondence asks for (target heading minus
        source heading) [rad].
    heading_weights : (h,) array_like
        Their weights (inverse variances [1/rad^2]).
    """
    a = np.asarray(p_A, dtype=float).reshape(-1, 2)
    b = np.asarray(p_B, dtype=float).reshape(-1, 2)
    w = np.asarray(weights, dtype=float).reshape(-1)
    dh = np.asarray(heading_offsets, dtype=float).reshape(-1)
    wh = np.asarray(heading_weights, dtype=float).reshape(-1)
    sw = float(w.sum())
    abar = (w @ a) / sw
    bbar = (w @ b) / sw
    ac = a - abar
    bc = b - bbar
    cos_sum = float(w @ (ac[:, 0] * bc[:, 0] + ac[:, 1] * bc[:, 1]) + wh @ np.cos(dh))
    sin_sum = float(w @ (ac[:, 0] * bc[:, 1] - ac[:, 1] * bc[:, 0]) + wh @ np.sin(dh))
    phi = float(np.arctan2(sin_sum, cos_sum))
    t = bbar - rot2(phi) @ abar
    return Superimposition(phi, t, abar, bbar, sw, float(np.hypot(cos_sum, sin_sum)))


def weighted_procrustes(
    p_A: ArrayLike, p_B: ArrayLike, weights: ArrayLike
) -> tuple[float, FloatArray, float, float]:
    """Rigid 2-D transform ``p_B ≈ R(phi) p_A + t`` minimising ``sum w |R a + t - b|^2``.

    Closed form: ``t`` from the weighted centroids, ``phi = atan2(sum w (a x b), sum w a.b)``
    over the centred points (:func:`superimpose` without heading correspondences).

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
    s = superimpose(p_A, p_B, weights)
    a = np.asarray(p_A, dtype=float).reshape(-1, 2)
    w = np.asarray(weights, dtype=float).reshape(-1)
    spread = float(w @ ((a - s.abar) ** 2).sum(axis=1))
    var_phi = 1.0 / spread if spread > 0.0 else float("inf")
    return s.phi, s.t, 1.0 / s.total, var_phi


@dataclass(frozen=True, eq=False)
class LocalTopology:
    """Result of :func:`local_topology` (local frame of the gauge member).

    ``X (m, 3)``, ``Q (k, 2)`` poses and points; ``cov_X (m, 3, 3)``, ``cov_Q (k, 2, 2)``
    their marginal covariances; ``info`` the NLS information matrix over the unknowns laid
    out by ``layout`` (the gauge is fixed); ``cost`` and ``iterations`` of the solver.
    """

    X: FloatArray
    Q: FloatArray
    cov_X: FloatArray
    cov_Q: FloatArray
    info: FloatArray | sp.csc_matrix
    layout: Layout
    cost: float
    iterations: int


def local_topology(
    graph: Graph,
    X_init: FloatArray,
    Q_init: FloatArray,
    gauge: int,
    lam_u: FloatArray,
    params: LocalizerParams,
) -> LocalTopology:
    """Measurement-only topology in the gauge member's frame (Appendix B.A.2).

    ``X_init (m, 3)``, ``Q_init (k, 2)`` are a starting point in the local frame; the gauge
    pose is fixed at ``[0, 0, 0]``. A regulariser of relative information ``WEAK_PRIOR``
    pulls the other poses toward ``X_init`` (the preliminary estimate seen from the gauge)
    with variance ``lam_u / WEAK_PRIOR``: it changes the optimum by a negligible amount but
    keeps directions that no reading constrains (a member that never observes has no
    heading information) finite, with a correspondingly huge local variance.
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
    return LocalTopology(
        sol.X, sol.Q, cov_X, cov_Q, sol.info, layout, sol.cost, sol.iterations
    )


def _linear_maps(
    topo: LocalTopology,
    sup: Superimposition,
    src: FloatArray,
    dst: FloatArray,
    w: FloatArray,
    offsets: FloatArray,
    wh: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """First-order maps of the errors into the superimposed poses (see :func:`_propagate`).

    Returns ``G (5, n_var)`` and ``Gu (m, 5, 3)``, the rows of ``γ = (δphi, δā, δb̄)`` in
    the local-topology unknowns and in each preliminary pose, ``S (3, 3)`` and
    ``T (m, 3, 5)``: member ``j``'s superimposed error is ``S δx_j + T_j γ``.
    """
    m = len(topo.X)
    layout = topo.layout
    phi = sup.phi
    R = rot2(phi)
    c, s = np.cos(phi), np.sin(phi)
    ac = src - sup.abar
    bc = dst - sup.bbar
    # d phi / d a_i and d phi / d b_i (before the weight and the 1 / norm).
    gA = c * np.column_stack([bc[:, 1], -bc[:, 0]]) - s * bc
    gB = c * np.column_stack([-ac[:, 1], ac[:, 0]]) - s * ac
    ch = wh * np.cos(phi - offsets) / sup.norm
    G = np.zeros((5, layout.n_var))
    cols_p = np.vstack([layout.pose_cols[:, :2], layout.point_cols])  # (m + k, 2)
    ok = cols_p >= 0
    np.add.at(G[0], cols_p[ok], ((w[:, None] * gA) / sup.norm)[ok])
    np.add.at(G[1], cols_p[:, 0][ok[:, 0]], (w / sup.total)[ok[:, 0]])
    np.add.at(G[2], cols_p[:, 1][ok[:, 1]], (w / sup.total)[ok[:, 1]])
    ch_cols = layout.pose_cols[:, 2]
    okh = ch_cols >= 0
    np.add.at(G[0], ch_cols[okh], -ch[okh])
    Gu = np.zeros((m, 5, 3))
    Gu[:, 0, :2] = w[:m, None] * gB[:m] / sup.norm
    Gu[:, 0, 2] = ch
    Gu[:, 3, 0] = Gu[:, 4, 1] = w[:m] / sup.total
    S = np.eye(3)
    S[:2, :2] = R
    T = np.zeros((m, 3, 5))
    T[:, :2, 0] = (R @ _PERP @ ac[:m].T).T
    T[:, 2, 0] = 1.0
    T[:, :2, 1:3] = -R
    T[:, :2, 3:5] = np.eye(2)
    return G, Gu, S, T


def _propagate(
    topo: LocalTopology,
    sup: Superimposition,
    src: FloatArray,
    dst: FloatArray,
    w: FloatArray,
    offsets: FloatArray,
    wh: FloatArray,
    Pu: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """First-order covariances of the superimposed poses and their cross-covariances.

    The cross-covariances are with the preliminary poses. The superimposed pose of member
    ``j`` is ``p_s = b̄ + R (a_j - ā)``, ``theta_s = psi_j + phi``. Its error is
    ``S δx_j + T_j γ``: ``δx_j`` the member's local-topology error (covariance blocks of
    ``topo.info^-1``), ``γ = (δphi, δā, δb̄)`` the errors of the five superimposition
    parameters, linear in every local-topology error (rows ``G_C``) and in every
    preliminary pose error (``G_u``; landmarks and the home base are exact). The local
    topology uses the readings only, so its errors are independent of the prior's.
    ``cov γ = G_C H^-1 G_C^T + sum_j G_u,j P_u,j G_u,j^T`` and ``cov(δx_j, γ)`` come from
    one solve with five right-hand sides.

    Parameters
    ----------
    src, dst, w : (m + k, 2), (m + k, 2), (m + k,)
        Superimposition inputs (members first, then landmark points).
    offsets, wh : (m,)
        Heading correspondences ``Δ_h`` and their weights (members).
    Pu : (m, 3, 3)
        Preliminary covariances.

    Returns
    -------
    Ps : (m, 3, 3)
        Covariance of each member's superimposed pose.
    Cus : (m, 3, 3)
        ``E[δu_j δs_j^T]``, preliminary against superimposed errors.
    """
    layout = topo.layout
    G, Gu, S, T = _linear_maps(topo, sup, src, dst, w, offsets, wh)
    if layout.n_var:
        Y = np.asarray(factor_solve(topo.info, np.ascontiguousarray(G.T)))  # (n_var, 5)
        cov_g = G @ Y
    else:
        Y = np.zeros((0, 5))
        cov_g = np.zeros((5, 5))
    Cu_g = Pu @ Gu.transpose(0, 2, 1)  # (m, 3, 5): cov(δu_j, γ)
    cov_g = cov_g + np.einsum("jai,jib->ab", Gu, Cu_g)
    # cov(δx_j, γ): rows of Y at the member's columns (the gauge is fixed: zero).
    pc = layout.pose_cols
    Cx_g = np.where((pc >= 0)[:, :, None], Y[np.where(pc >= 0, pc, 0)], 0.0)  # (m, 3, 5)
    cross = S @ Cx_g @ T.transpose(0, 2, 1)
    Ps = S @ topo.cov_X @ S.T + T @ cov_g @ T.transpose(0, 2, 1) + cross
    Ps = Ps + cross.transpose(0, 2, 1)
    Cus = Cu_g @ T.transpose(0, 2, 1)
    return 0.5 * (Ps + Ps.transpose(0, 2, 1)), Cus


def prior_joint_cov(prior: Belief, part: NDArray[np.int64], Pu: FloatArray) -> FloatArray:
    """Joint covariance ``(3m, 3m)`` of the preliminary poses of members ``part``.

    The diagonal blocks are ``Pu`` (the floored marginals the estimator weighs with). The
    members of the belief's last fix (:attr:`Belief.fix`) that executed nothing since, or
    one command, keep the fix's correlations: ``F C F^T`` with ``C`` the fix's joint
    covariance and ``F`` the command's first-order map of the start pose (identity for a
    member that did not move); each block then gets what its marginal adds to that (the
    motion noise, the floors), clamped positive semi-definite. Everybody else is
    uncorrelated. A team re-localized from member-by-member marginals counts its common
    error (a tether's rotation about a landmark, which readings of a point landmark cannot
    see) as independent per member, and its covariance collapses with every fix.
    """
    m = len(part)
    out = np.zeros((3 * m, 3 * m))
    for j in range(m):
        out[3 * j : 3 * j + 3, 3 * j : 3 * j + 3] = Pu[j]
    fix = prior.fix
    if fix is None or m == 0:
        return out
    where = {int(w): k for k, w in enumerate(fix.members)}
    slot = np.array([where.get(int(w), -1) for w in part], dtype=np.int64)
    state = prior.fix_states()[part]
    lm = prior.last_move
    moved = (slot >= 0) & (state == ONE_COMMAND)
    if lm is not None:
        moved &= lm.valid[part]
    else:
        moved[:] = False
    cover = (slot >= 0) & ((state == AT_FIX) | moved)
    if cover.sum() < 2:
        return out
    keep = np.zeros(len(fix.members), dtype=bool)
    keep[slot[cover]] = True
    try:
        C_all = np.linalg.inv(schur_keep(fix.info, keep))
    except np.linalg.LinAlgError:
        return out
    pos = np.cumsum(keep) - 1  # fix slot -> block of C_all
    js = np.flatnonzero(cover)
    F = np.repeat(np.eye(3)[None], len(js), axis=0)
    if lm is not None:
        mv = moved[js]
        u = part[js[mv]]
        h = lm.start_X_GM[u, 2] + lm.turn[u]
        F[mv, 0, 2] = -lm.distance[u] * np.sin(h)
        F[mv, 1, 2] = lm.distance[u] * np.cos(h)
    blocks = [3 * pos[slot[j]] + np.arange(3) for j in js]
    for a, ja in enumerate(js):
        for b, jb in enumerate(js):
            C = C_all[np.ix_(blocks[a], blocks[b])]
            D = F[a] @ C @ F[b].T
            if a == b:
                extra = 0.5 * ((Pu[ja] - D) + (Pu[ja] - D).T)
                lam, V = np.linalg.eigh(extra)
                D = D + (V * np.maximum(lam, 0.0)) @ V.T
            out[3 * ja : 3 * ja + 3, 3 * jb : 3 * jb + 3] = D
    return 0.5 * (out + out.T)


def _block_diag(B: FloatArray) -> FloatArray:
    """``(k, 3, 3)`` blocks on the diagonal of a ``(3k, 3k)`` matrix."""
    k = len(B)
    out = np.zeros((3 * k, 3 * k))
    for j in range(k):
        out[3 * j : 3 * j + 3, 3 * j : 3 * j + 3] = B[j]
    return out


def _dense_inverse(info: FloatArray | sp.csc_matrix) -> FloatArray:
    """Return the local topology's covariance (its information inverted), dense."""
    H = np.asarray(info.toarray() if sp.issparse(info) else info, dtype=float)
    if len(H) == 0:
        return np.zeros((0, 0))
    out = np.linalg.inv(H)
    return 0.5 * (out + out.T)


def _superimposed_maps(
    topo: LocalTopology,
    sup: Superimposition,
    src: FloatArray,
    dst: FloatArray,
    w: FloatArray,
    offsets: FloatArray,
    wh: FloatArray,
    poses: NDArray[np.int64],
    m: int,
) -> tuple[FloatArray, FloatArray]:
    """Return the superimposed errors as ``Ax δx + Au δu`` (all of them, cross terms kept).

    ``Ax (3c, n_var)`` over the local-topology unknowns, ``Au (3c, 3m)`` over the
    preliminary poses of all ``m`` participants (component members ``poses`` at their
    blocks): member ``j``'s error is ``S δx_j + T_j γ`` (:func:`_linear_maps`).
    """
    G, Gu, S, T = _linear_maps(topo, sup, src, dst, w, offsets, wh)
    c = len(poses)
    n_var = topo.layout.n_var
    Ax = np.zeros((c, 3, n_var))
    pc = topo.layout.pose_cols
    for j in range(c):
        for a in range(3):
            if pc[j, a] >= 0:
                Ax[j, :, pc[j, a]] += S[:, a]
    Ax += np.einsum("jab,bv->jav", T, G)
    Gu_full = np.zeros((5, 3 * m))
    for j, p in enumerate(poses):
        Gu_full[:, 3 * p : 3 * p + 3] = Gu[j]
    Au = np.einsum("jab,bv->jav", T, Gu_full)
    return Ax.reshape(3 * c, n_var), Au.reshape(3 * c, 3 * m)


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
        ``cov`` the first-order covariance of each fused pose (all error sources, see the
        module docstring); ``cost`` the summed topology cost.
    """
    n = len(prior.X_GM)
    prep = prepare(measurements, n, world, sensing, members)
    part, m, nl = prep.part, len(prep.part), len(prep.landmarks)
    X_mean, P_mean = prior.centred()  # a Gaussian belongs at the mean, not the nominal pose
    Xu = X_mean[part].copy()
    Pu = floor_cov(P_mean[part], params)
    if prep.home >= 0:
        Xu[prep.home] = 0.0
        Pu[prep.home] = EXACT_VARIANCE * np.eye(3)
    # Per-coordinate position variance and heading variance (the paper's scalar λ_u).
    lam_u = np.stack([0.5 * (Pu[:, 0, 0] + Pu[:, 1, 1]), Pu[:, 2, 2]], axis=1)
    p_map = world.p_GL[prep.landmarks] if nl else np.zeros((0, 2))

    X_out = Xu.copy()
    P_out = Pu.copy()
    # Small teams: every error source's map into every fused pose, so the prior's
    # correlations (the last fix) enter and the estimate's joint covariance comes out.
    dense = m <= FIX_LIMIT
    if dense:
        # Weights (the gain) from the floored prior the estimator assumes; the reported
        # covariance from the prior's own error covariance (the floors are a weighting
        # choice, not an error the members have).
        Su = prior_joint_cov(prior, part, Pu)
        P_true = np.array(P_mean[part], dtype=float)
        if prep.home >= 0:
            P_true[prep.home] = Pu[prep.home]
        Su_true = prior_joint_cov(prior, part, P_true)
        Fu = np.eye(3 * m)  # fused error = Fu δu + (per component) Fx δx
        Px = np.zeros((3 * m, 3 * m))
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
        X_gG = invert(Xu[gauge])
        X_init = compose(X_gG, Xu[poses])
        Q_init = transform_points(X_gG, p_map[pts]) if len(pts) else np.zeros((0, 2))
        topo = local_topology(sub, X_init, Q_init, int(pose_local[gauge]), lam_u[poses], params)
        total_cost += topo.cost
        total_it += topo.iterations
        lam_p = 0.5 * (topo.cov_X[:, 0, 0] + topo.cov_X[:, 1, 1])
        lam_pq = 0.5 * (topo.cov_Q[:, 0, 0] + topo.cov_Q[:, 1, 1])
        # Superimposition onto the preliminary estimate and the landmark map (B.B), with
        # the heading correspondences of the members that have a heading reading.
        src = np.vstack([topo.X[:, :2], topo.Q])
        dst = np.vstack([Xu[poses, :2], p_map[pts]])
        var = np.concatenate([lam_u[poses, 0] + lam_p, lam_pq])
        w = 1.0 / np.maximum(var, EXACT_VARIANCE)
        observes = np.zeros(len(poses), dtype=bool)
        observes[sub.obs] = True
        observes[pose_local[gauge]] = True  # its local heading is exact by definition
        offsets = wrap_angle(Xu[poses, 2] - topo.X[:, 2])
        var_h = np.maximum(Pu[poses, 2, 2] + topo.cov_X[:, 2, 2], EXACT_VARIANCE)
        wh = np.where(observes, 1.0 / var_h, 0.0)
        sup = superimpose(src, dst, w, offsets, wh)
        R = rot2(sup.phi)
        Xs = np.column_stack(
            [(topo.X[:, :2] - sup.abar) @ R.T + sup.bbar, wrap_angle(topo.X[:, 2] + sup.phi)]
        )
        Pk = Pu[poses]
        if dense:
            Ax, Au = _superimposed_maps(topo, sup, src, dst, w, offsets, wh, poses, m)
            Hinv = _dense_inverse(topo.info)
            rows = (3 * poses[:, None] + np.arange(3)).reshape(-1)
            Ps_full = Ax @ Hinv @ Ax.T + Au @ Su @ Au.T
            Cus_full = Su[rows] @ Au.T
            idx = np.arange(len(poses))
            Ps = Ps_full.reshape(len(poses), 3, len(poses), 3)[idx, :, idx, :]
            Cus = Cus_full.reshape(len(poses), 3, len(poses), 3)[idx, :, idx, :]
        else:
            Ps, Cus = _propagate(topo, sup, src, dst, w, offsets, wh, Pk)
        # Final: the best linear combination of the preliminary and superimposed poses
        # (correlated through the superimposition): x_u + K (x_s - x_u).
        D = Pk + Ps - Cus - Cus.transpose(0, 2, 1)
        K = np.linalg.solve(D, (Pk - Cus).transpose(0, 2, 1)).transpose(0, 2, 1)
        innov = Xs - Xu[poses]
        innov[:, 2] = wrap_angle(innov[:, 2])
        X_out[poses] = Xu[poses] + np.einsum("kij,kj->ki", K, innov)
        IK = np.eye(3) - K
        if dense:
            Kbd = _block_diag(K)
            Fx = Kbd @ Ax
            Px[np.ix_(rows, rows)] = Fx @ Hinv @ Fx.T
            Fu[rows] = _block_diag(IK) @ Fu[rows] + Kbd @ Au
        else:
            KC = IK @ Cus @ K.transpose(0, 2, 1)
            Pf = IK @ Pk @ IK.transpose(0, 2, 1) + K @ Ps @ K.transpose(0, 2, 1) + KC
            Pf = Pf + KC.transpose(0, 2, 1)
            P_out[poses] = 0.5 * (Pf + Pf.transpose(0, 2, 1))
        loc[poses] = has_home or len(pts) > 0

    info_members, info = None, None
    if dense:
        Pf_full = Px + Fu @ Su_true @ Fu.T
        Pf_full = 0.5 * (Pf_full + Pf_full.T)
        idx = np.arange(m)
        P_out = Pf_full.reshape(m, 3, m, 3)[idx, :, idx, :].copy()
        if prep.home >= 0:
            P_out[prep.home] = Pu[prep.home]
        free = np.ones(m, dtype=bool)
        if prep.home >= 0:
            free[prep.home] = False
        if params.fix_prior and free.any():
            cols = (3 * np.flatnonzero(free)[:, None] + np.arange(3)).reshape(-1)
            try:
                info = np.linalg.inv(Pf_full[np.ix_(cols, cols)])
                info = 0.5 * (info + info.T)
                info_members = part[free]
            except np.linalg.LinAlgError:
                info_members, info = None, None
    X = prior.X_GM.copy()
    cov = prior.cov.copy()
    X[part] = X_out
    cov[part] = P_out
    localized = np.zeros(n, dtype=bool)
    localized[part] = loc
    if prep.home >= 0:
        X[HOME] = 0.0
        cov[HOME] = 0.0
        localized[HOME] = True
    X[:, 2] = wrap_angle(X[:, 2])
    return Estimate(X, cov, localized, total_cost, total_it, info_members, info)
