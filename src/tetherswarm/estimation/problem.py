"""From the robot interface's readings and the team's belief to the factors of a problem.

:func:`prepare` selects the readings among the participating members and expresses them in
local indices (a :class:`~tetherswarm.estimation.factors.Graph`); :func:`split_priors` turns
the belief (:mod:`tetherswarm.estimation.belief`) into Gaussian, exact-motion and joint
priors; :func:`floor_cov` floors prior covariances; :func:`anchored` tells which members
have a measurement path to the home base or a landmark; :func:`pose_information` reduces a
solution's information to the free poses. Shared by every estimator and the Cramér-Rao bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from tetherswarm.estimation.belief import AT_FIX, ONE_COMMAND, Belief, schur_keep
from tetherswarm.estimation.factors import GaussPrior, Graph, JointPrior, Layout, MotionPrior
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.interface.swarm_io import HOME, Measurements
from tetherswarm.models.motion import EXACT_DRIFT_LIMIT, command_error_moments
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import World

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Prepared:
    """A localization problem in local indices.

    ``part (m,)`` are the participating member ids (the home base, if present, first);
    ``home`` its local index or -1; ``landmarks (k,)`` the world indices of the sensed
    landmarks (points ``0..k-1``); ``graph`` the readings among them.
    """

    part: IntArray
    home: int
    landmarks: IntArray
    graph: Graph
    n: int


def participants(n: int, members: ArrayLike | None) -> IntArray:
    """Sorted participating member ids; the home base always takes part (it is exact)."""
    if members is None:
        return np.arange(n, dtype=np.int64)
    m = np.unique(np.asarray(members, dtype=np.int64).reshape(-1))
    if len(m) and (m[0] < 0 or m[-1] >= n):
        raise ValueError(f"members: ids must be in [0, {n}), got {m.tolist()}")
    return np.union1d(m, [HOME]).astype(np.int64)


def prepare(
    measurements: Measurements,
    n: int,
    world: World,
    sensing: SensingModel,
    members: ArrayLike | None,
) -> Prepared:
    """Select the readings among participants and express them in local indices.

    Readings with a non-positive or non-finite distance, or an observer equal to its
    target, carry no usable bearing and are dropped.
    """
    part = participants(n, members)
    local = np.full(n, -1, dtype=np.int64)
    local[part] = np.arange(len(part))
    obs, tgt = measurements.observer, measurements.target
    if len(obs) and (obs.max() >= n or tgt.max() >= n or obs.min() < 0 or tgt.min() < 0):
        raise ValueError(f"measurements: member ids must be in [0, {n})")
    ok = (local[obs] >= 0) & (local[tgt] >= 0) & (obs != tgt)
    ok &= np.isfinite(measurements.distance) & (measurements.distance > 0.0)
    ok &= np.isfinite(measurements.bearing)
    lo, li = measurements.lm_observer, measurements.lm_index
    n_lm = len(world.landmarks)
    if len(li) and (li.max() >= n_lm or li.min() < 0):
        raise ValueError(f"measurements: landmark indices must be in [0, {n_lm})")
    if len(lo) and (lo.max() >= n or lo.min() < 0):
        raise ValueError(f"measurements: member ids must be in [0, {n})")
    lok = (local[lo] >= 0) if len(lo) else np.zeros(0, bool)
    lok &= np.isfinite(measurements.lm_distance) & (measurements.lm_distance > 0.0)
    lok &= np.isfinite(measurements.lm_bearing)
    used = np.unique(li[lok])
    lm_local = np.full(max(n_lm, 1), -1, dtype=np.int64)
    lm_local[used] = np.arange(len(used))
    m = len(part)
    sd, sb = sensing.sigma_distance, sensing.sigma_bearing
    scale = np.array([lm.variance_scale for lm in world.landmarks], dtype=float)
    lsd, lsb = sensing.sigmas(scale[li[lok]] if len(used) else np.ones(0))
    k_in = int(ok.sum())
    graph = Graph(
        obs=np.concatenate([local[obs[ok]], local[lo[lok]]]),
        tgt=np.concatenate([local[tgt[ok]], m + lm_local[li[lok]]]),
        distance=np.concatenate([measurements.distance[ok], measurements.lm_distance[lok]]),
        bearing=np.concatenate([measurements.bearing[ok], measurements.lm_bearing[lok]]),
        sigma_d=np.concatenate([np.full(k_in, sd), np.broadcast_to(lsd, (int(lok.sum()),))]),
        sigma_b=np.concatenate([np.full(k_in, sb), np.broadcast_to(lsb, (int(lok.sum()),))]),
    )
    home = int(local[HOME])
    return Prepared(part, home, used.astype(np.int64), graph, n)


def floor_cov(cov: ArrayLike, params: LocalizerParams) -> FloatArray:
    """Prior covariances ``(a, 3, 3)`` with variance floors, made positive definite.

    Each diagonal entry is raised to at least ``prior_floor^2`` (x, y) and
    ``heading_floor^2`` (theta) by adding a non-negative diagonal, which keeps the matrix
    positive semi-definite; then the eigenvalues of its correlation matrix are clamped at
    ``1e-9`` so a rank-deficient motion covariance (e.g. no drift noise) stays invertible.
    """
    P = np.array(cov, dtype=float).reshape(-1, 3, 3)
    P = 0.5 * (P + P.transpose(0, 2, 1))
    floor = np.array([params.prior_floor, params.prior_floor, params.heading_floor]) ** 2
    d = np.diagonal(P, axis1=1, axis2=2)
    add = np.maximum(floor - d, 0.0)
    idx = np.arange(3)
    P[:, idx, idx] += add
    s = np.sqrt(np.diagonal(P, axis1=1, axis2=2))
    Cn = P / (s[:, :, None] * s[:, None, :])
    w, V = np.linalg.eigh(Cn)
    if np.any(w < 1e-9):
        w = np.maximum(w, 1e-9)
        Cn = (V * w[:, None, :]) @ V.transpose(0, 2, 1)
        P = Cn * (s[:, :, None] * s[:, None, :])
    return P


def split_priors(
    belief: Belief, part: IntArray, fidx: IntArray, X_start: FloatArray | None,
    params: LocalizerParams, *, use_fix: bool = False,
) -> tuple[GaussPrior, MotionPrior, FloatArray, JointPrior]:
    """Build the priors of the free poses ``fidx`` (local; member ids ``part[fidx]``).

    With ``params.motion_prior == "exact"``, a member that made one command since its
    belief was Gaussian (:class:`~tetherswarm.estimation.belief.LastMove`) gets a
    :class:`MotionPrior`, if the command is invertible (it drove, every noise coefficient is
    positive, the drift is within :data:`~tetherswarm.models.motion.EXACT_DRIFT_LIMIT`) and
    its distance and drift noise are at least the floors (``prior_floor``,
    ``heading_floor``);
    every other member gets the Gaussian of its belief's second moments, centred at the
    belief's mean (:meth:`~tetherswarm.estimation.belief.Belief.centred`). Covariances are
    floored (:func:`floor_cov`), those of start poses too, except a start known exactly
    (zero covariance, e.g. the deployment at t = 0), which stays fixed: a floor there would
    be carried by the whole command (0.5 degree of heading is 4 mm across at 500 mm).

    With ``use_fix`` and a :attr:`~tetherswarm.estimation.belief.Belief.fix`, the members
    of the fix that executed nothing since (their pose) or one invertible command (its start
    pose) share one :class:`JointPrior`, the fix's joint information with every other fix
    member marginalized out; they get no Gaussian of their own (nor a start Gaussian).

    Returns the Gaussian priors, the motion priors and their start poses to evaluate at:
    ``X_start`` (member ids -> poses, e.g. the true start poses of a bound) or the start
    beliefs' means, and the joint prior.
    """
    ids = part[fidx]
    lm = belief.last_move
    use = np.zeros(len(ids), dtype=bool)
    if params.motion_prior == "exact" and lm is not None and len(ids):
        use = lm.valid[ids] & (lm.distance[ids] > 0.0) & (lm.sigma_turn[ids] > 0.0)
        use &= (lm.k_dist[ids] > 0.0) & (lm.k_drift[ids] > 0.0)
        use &= lm.k_drift[ids] * lm.distance[ids] <= EXACT_DRIFT_LIMIT
        # A command so short that its distance or drift noise is below the floors the
        # Gaussian path imposes (prior_floor, heading_floor; ~15 mm with the defaults) keeps
        # the floored Gaussian: its exact prior would be a near-equality (information
        # ~ 1 / (k d)^2) that ruins the conditioning of the problem.
        use &= lm.k_dist[ids] * lm.distance[ids] >= params.prior_floor
        use &= lm.k_drift[ids] * lm.distance[ids] >= params.heading_floor
    # Members covered by the last fix's joint Gaussian.
    stay = np.zeros(len(ids), dtype=bool)
    mov = np.zeros(len(ids), dtype=bool)
    fix = belief.fix
    slot = np.full(len(ids), -1, dtype=np.int64)
    if use_fix and fix is not None and len(ids):
        where = {int(w): j for j, w in enumerate(fix.members)}
        slot = np.array([where.get(int(w), -1) for w in ids], dtype=np.int64)
        state = belief.fix_states()[ids]
        stay = (slot >= 0) & (state == AT_FIX)
        # One command since the fix: its start pose joins the joint prior, through the exact
        # factor, or through a Gaussian odometry factor when too short to invert.
        mov = (slot >= 0) & (state == ONE_COMMAND) & (lm is not None) & ~stay
        if lm is not None:
            mov &= lm.valid[ids]
    moving = use | mov
    g = ~moving & ~stay
    X_mean, P_mean = belief.centred()
    gauss = GaussPrior.from_cov(fidx[g], X_mean[ids[g]], floor_cov(P_mean[ids[g]], params))
    motion, S = MotionPrior.none(), np.zeros((0, 3))
    if moving.any():
        assert lm is not None
        u = ids[moving]
        start = GaussPrior.from_cov(
            np.arange(len(u)), lm.start_X_GM[u], floor_cov(lm.start_cov[u], params)
        )
        # A start covered by the joint prior has no Gaussian of its own, and is free.
        in_joint = mov[moving]
        start = GaussPrior(start.idx, start.mean, start.sqrt_info * ~in_joint[:, None, None])
        known = ~np.any(lm.start_cov[u].reshape(len(u), -1) != 0.0, axis=1) & ~in_joint
        exact = use[moving]
        mean_c, ms = command_error_moments(
            lm.sigma_turn[u], lm.distance[u], lm.k_dist[u], lm.k_drift[u]
        )
        cov_c = ms - mean_c[:, :, None] * mean_c[:, None, :]
        T = np.zeros((len(u), 3, 3))
        h = lm.start_X_GM[u, 2] + lm.turn[u]
        T[:, 0, 0] = T[:, 1, 1] = np.cos(h)
        T[:, 1, 0] = np.sin(h)
        T[:, 0, 1] = -np.sin(h)
        T[:, 2, 2] = 1.0
        rel = GaussPrior.from_cov(
            np.arange(len(u)), np.einsum("aij,aj->ai", T, mean_c),
            floor_cov(T @ cov_c @ T.transpose(0, 2, 1), params),
        )  # fmt: skip
        motion = MotionPrior(
            fidx[moving], start, lm.turn[u], lm.distance[u], lm.sigma_turn[u], lm.k_dist[u],
            lm.k_drift[u], known, exact, rel.mean, rel.sqrt_info,
        )  # fmt: skip
        S = lm.start_X_GM[u] if X_start is None else np.asarray(X_start, dtype=float)[u]
    joint = JointPrior.none()
    cover = stay | mov
    if cover.any():
        assert fix is not None
        keep = np.zeros(len(fix.members), dtype=bool)
        keep[slot[cover]] = True
        info = schur_keep(fix.info, keep)
        order = np.full(len(fix.members), -1, dtype=np.int64)  # fix slot -> position in ids
        order[slot[cover]] = np.flatnonzero(cover)
        pos = order[keep]  # blocks in fix order
        motion_index = np.cumsum(moving) - 1  # position of a moving member among motion priors
        pose_idx = np.where(stay[pos], fidx[pos], -1)
        start_idx = np.where(mov[pos], motion_index[pos], -1)
        try:
            L = np.linalg.cholesky(info)
        except np.linalg.LinAlgError:  # numerically indefinite: fall back to the marginals
            return split_priors(belief, part, fidx, X_start, params, use_fix=False)
        joint = JointPrior(pose_idx, start_idx, fix.X_GM[keep], np.asarray(L.T, dtype=float))
    return gauss, motion, S, joint


def pose_information(
    info: FloatArray | sp.csc_matrix, layout: Layout, fidx: IntArray
) -> FloatArray:
    """Dense joint information ``(3f, 3f)`` of the free poses ``fidx``, member by member.

    Start poses (of motion priors) are marginalized out by a Schur complement.
    """
    H = np.asarray(info.toarray() if isinstance(info, sp.spmatrix) else info, dtype=float)
    c = layout.pose_cols[fidx].reshape(-1)
    s = layout.start_cols[(layout.start_cols >= 0) & (layout.start_cols < len(H))].reshape(-1)
    idx = np.concatenate([c, s])
    keep = np.arange(len(idx) // 3) < len(fidx)
    return schur_keep(H[np.ix_(idx, idx)], keep)


def anchored(prep: Prepared) -> NDArray[np.bool_]:
    """Which participants (local) have a measurement path to the home base or a landmark."""
    m, k = len(prep.part), len(prep.landmarks)
    anchor = m + k
    g = prep.graph
    src = [g.obs]
    dst = [g.tgt]
    if prep.home >= 0:
        src.append(np.array([prep.home]))
        dst.append(np.array([anchor]))
    if k:
        src.append(m + np.arange(k))
        dst.append(np.full(k, anchor))
    s = np.concatenate(src)
    d = np.concatenate(dst)
    A = sp.coo_matrix((np.ones(len(s)), (s, d)), shape=(anchor + 1, anchor + 1))
    _, labels = connected_components(A, directed=False)
    return labels[:m] == labels[anchor]

