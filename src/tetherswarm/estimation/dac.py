"""Divide-and-conquer localization for very large teams (paper IV.B.3).

The paper's DaC option divides the swarm into smaller sub-swarms, each with a leader; every
sub-swarm is localized over a mesh spanning only its members, then the leaders combine the
localized sub-swarms. Here (the classic submap-joining form of the joint MAP problem):

1. **Partition**: members are binned on a square grid over their believed positions, with
   cells sized for ``params.divide_and_conquer`` members each; each cell is split into the
   connected components of its internal readings.
2. **Sub-swarm localization** (by its leader): the joint MAP problem of the sub-swarm's
   members' priors and internal readings. Its *boundary* members are those with readings to
   other sub-swarms or to landmarks, and the home base. The leader reduces its solution to
   a Gaussian on its boundary members (the Schur complement of its interior) and keeps the
   gain that maps boundary corrections to its interior.
3. **Leaders combine**: one MAP problem over all boundary members with the sub-swarms'
   Gaussians, every reading between sub-swarms and every landmark reading; the home base is
   fixed at ``[0, 0, 0]`` (conditioning its sub-swarm's Gaussian on it).
4. **Back-substitution**: each leader corrects its interior, ``X_I = X̂_I - K (X_B - X̂_B)``,
   then re-solves it (nonlinear) with its boundary fixed; covariance
   ``H_II^-1 + K Σ_BB K^T``.

For a linear problem this equals the joint MAP estimate and its marginals; here the
sub-swarm's information is linearised at its own solution, so the result is close to, not
identical with, the joint estimate (compared in the tests). The work per sub-swarm is
bounded by the sub-swarm size; the combination step is over the boundary members only.
``params.method`` does not apply to this scheme.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu

from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.factors import (
    GaussPrior,
    Graph,
    JointPrior,
    Layout,
    huber_weights,
    linearize,
    normal_equations,
    robust_cost,
)
from tetherswarm.estimation.problem import anchored, floor_cov, prepare
from tetherswarm.estimation.solver import marginal_blocks, solve
from tetherswarm.estimation.types import Estimate, LocalizerParams
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.swarm_io import HOME, Measurements
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import World

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Prior variance (position [mm^2], heading [rad^2]) keeping the home base's sub-swarm
#: problem well posed before the home base is fixed in the combination step.
_LOOSE = (1e8, 1e4)


def partition(p_GM: ArrayLike, graph: Graph, size: int) -> IntArray:
    """Sub-swarm label of each member ``(m,)``: grid cells of ~``size`` members, connected.

    Parameters
    ----------
    p_GM : (m, 2) array_like
        Believed positions [mm].
    graph : Graph
        Readings among the members (position nodes ``>= m``, landmarks, are ignored).
    size : int
        Target number of members per sub-swarm.
    """
    p = np.asarray(p_GM, dtype=float).reshape(-1, 2)
    m = len(p)
    lo = p.min(axis=0)
    span = np.maximum(p.max(axis=0) - lo, 1.0)
    side = max(float(np.sqrt(span[0] * span[1] * size / max(m, 1))), 1e-6)
    # Half a cell of margin, so members on the far edge do not form a cell of their own.
    cell = np.floor((p - lo + 0.5 * (np.ceil(span / side) * side - span)) / side)
    _, cell_id = np.unique(cell.astype(np.int64), axis=0, return_inverse=True)
    cell_id = cell_id.reshape(-1)
    inner = (graph.tgt < m) & (cell_id[graph.obs] == cell_id[np.minimum(graph.tgt, m - 1)])
    A = sp.coo_matrix(
        (np.ones(int(inner.sum())), (graph.obs[inner], graph.tgt[inner])), shape=(m, m)
    )
    _, labels = connected_components(A, directed=False)
    return np.asarray(labels, dtype=np.int64)


def _sub_graph(graph: Graph, keep: NDArray[np.bool_], local: IntArray) -> Graph:
    return Graph(
        local[graph.obs[keep]],
        local[graph.tgt[keep]],
        graph.distance[keep],
        graph.bearing[keep],
        graph.sigma_d[keep],
        graph.sigma_b[keep],
    )


@dataclass(frozen=True, eq=False)
class _SubSwarm:
    """A leader's summary: members, boundary, linearisation point, reduced Gaussian, gain."""

    idx: IntArray  # member (local prep) indices
    bnd: NDArray[np.bool_]  # which of idx are boundary members
    X: FloatArray  # (k, 3) linearisation point
    target_B: FloatArray  # (b, 3) mean of the reduced Gaussian on the boundary
    sqrt_info_B: FloatArray  # (3b, 3b) W with W^T W = Schur complement on the boundary
    K: FloatArray  # (3(k-b), 3b) interior gain H_II^-1 H_IB
    step_I: FloatArray  # (k-b, 3) interior Gauss-Newton step at fixed boundary
    cov_I: FloatArray  # (k-b, 3, 3) interior conditional marginals (H_II^-1 blocks)


def _dense(A: FloatArray | sp.csc_matrix) -> FloatArray:
    return np.asarray(A.toarray() if sp.issparse(A) else A, dtype=float)  # type: ignore[union-attr]


def _sub_problem(
    idx: IntArray, Xu: FloatArray, Pu: FloatArray, home: int
) -> tuple[GaussPrior, Layout]:
    k = len(idx)
    P = Pu[idx].copy()
    if home >= 0 and home in idx:
        P[idx == home] = np.diag([_LOOSE[0], _LOOSE[0], _LOOSE[1]])
    return (
        GaussPrior.from_cov(np.arange(k), Xu[idx], P),
        Layout.create(np.ones(k, dtype=bool), np.zeros(0, dtype=bool)),
    )


def _localize_sub_swarm(
    idx: IntArray,
    bnd: NDArray[np.bool_],
    X_start: FloatArray,
    Xu: FloatArray,
    Pu: FloatArray,
    home: int,
    graph: Graph,
    params: LocalizerParams,
    *,
    relinearize_only: bool,
) -> tuple[_SubSwarm, float, int]:
    """Solve (or only linearise at ``X_start``) a sub-swarm and reduce it to its boundary."""
    pri, layout = _sub_problem(idx, Xu, Pu, home)
    huber = params.huber_threshold if params.robust else None
    if relinearize_only:
        X = X_start.copy()
        r, rows, cols, vals, nm = linearize(X, np.zeros((0, 2)), graph, pri, layout)
        Hs, gs = normal_equations(
            r, rows, cols, vals, layout.n_var, huber_weights(r, nm, huber), False
        )
        H = _dense(Hs)
        grad = np.asarray(gs, dtype=float)
        cost, it = robust_cost(r, nm, huber), 0
    else:
        sol = solve(
            X_start,
            np.zeros((0, 2)),
            graph,
            pri,
            layout,
            max_iterations=params.max_iterations,
            huber_threshold=huber,
        )
        X = sol.X
        H = _dense(sol.info)
        grad = np.zeros(layout.n_var)
        cost, it = sol.cost, sol.iterations
    cB = (3 * np.flatnonzero(bnd)[:, None] + np.arange(3)).reshape(-1)
    cI = (3 * np.flatnonzero(~bnd)[:, None] + np.arange(3)).reshape(-1)
    HIB = H[np.ix_(cI, cB)]
    if len(cI):
        HII_inv = np.linalg.inv(H[np.ix_(cI, cI)])
        K = HII_inv @ HIB
        schur = H[np.ix_(cB, cB)] - HIB.T @ K
        step_I = -(HII_inv @ grad[cI])
        g_red = grad[cB] - K.T @ grad[cI]
        ii = np.arange(len(cI)).reshape(-1, 3)
        cov_I = HII_inv[ii[:, :, None], ii[:, None, :]]
    else:
        K = np.zeros((0, len(cB)))
        schur = H[np.ix_(cB, cB)]
        step_I = np.zeros(0)
        g_red = grad[cB]
        cov_I = np.zeros((0, 3, 3))
    schur = 0.5 * (schur + schur.T)
    target = X[bnd] - np.linalg.solve(schur, g_red).reshape(-1, 3)
    W = np.linalg.cholesky(schur).T
    return (
        _SubSwarm(idx, bnd, X, target, W, K, step_I.reshape(-1, 3), cov_I),
        cost,
        it,
    )


def localize_dac(
    measurements: Measurements,
    prior: Belief,
    world: World,
    sensing: SensingModel,
    params: LocalizerParams,
    members: ArrayLike | None = None,
) -> Estimate:
    """Divide-and-conquer estimate of all participating members; see the module docstring."""
    n = len(prior.X_GM)
    prep = prepare(measurements, n, world, sensing, members)
    part, m = prep.part, len(prep.part)
    g = prep.graph
    X_mean, P_mean = prior.centred()  # a Gaussian belongs at the mean, not the nominal pose
    Xu = X_mean[part].copy()
    if prep.home >= 0:
        Xu[prep.home] = 0.0
    Pu = floor_cov(P_mean[part], params)
    group = partition(Xu[:, :2], g, params.divide_and_conquer)
    n_groups = int(group.max(initial=-1)) + 1
    is_pt = g.tgt >= m
    tgt_m = np.minimum(g.tgt, m - 1)
    inner = ~is_pt & (group[g.obs] == group[tgt_m])
    boundary = np.zeros(m, dtype=bool)
    boundary[g.obs[~inner]] = True
    boundary[tgt_m[~inner & ~is_pt]] = True
    if prep.home >= 0:
        boundary[prep.home] = True

    order = np.argsort(group, kind="stable")
    starts = np.searchsorted(group[order], np.arange(n_groups + 1))
    groups = [order[starts[s] : starts[s + 1]] for s in range(n_groups)]
    for idx in groups:
        if not boundary[idx].any():
            boundary[idx[0]] = True  # an isolated sub-swarm needs one member in step 3
    sub_graphs = []
    for idx in groups:
        local = np.full(m, -1, dtype=np.int64)
        local[idx] = np.arange(len(idx))
        sub_graphs.append(_sub_graph(g, inner & (local[g.obs] >= 0), local))
    B = np.flatnonzero(boundary)
    b_local = np.full(m, -1, dtype=np.int64)
    b_local[B] = np.arange(len(B))
    free = np.ones(len(B), dtype=bool)
    if prep.home >= 0:
        free[b_local[prep.home]] = False
    cols = np.full((len(B), 3), -1, dtype=np.int64)
    cols[free] = np.arange(3 * int(free.sum())).reshape(-1, 3)
    n_var = 3 * int(free.sum())
    cross = ~inner
    cross_graph = Graph(
        b_local[g.obs[cross]],
        np.where(is_pt[cross], g.tgt[cross] - m + len(B), b_local[tgt_m[cross]]),
        g.distance[cross], g.bearing[cross], g.sigma_d[cross], g.sigma_b[cross],
    )  # fmt: skip
    Q = world.p_GL[prep.landmarks] if len(prep.landmarks) else np.zeros((0, 2))
    layout = Layout(cols, np.full((len(Q), 2), -1, dtype=np.int64), n_var)
    huber = params.huber_threshold if params.robust else None

    X = Xu.copy()
    total_cost, total_it = 0.0, 0
    # Two passes: the second re-linearises every sub-swarm where the first pass put it, so
    # the reduced Gaussians hold after the sub-swarms moved rigidly in the combination.
    for n_pass in range(2):
        # 2. Each leader localizes its sub-swarm and reduces it to its boundary.
        subs: list[_SubSwarm] = []
        pass_cost = 0.0
        for idx, sgraph in zip(groups, sub_graphs, strict=True):
            sub, cost, it = _localize_sub_swarm(
                idx, boundary[idx], X[idx], Xu, Pu, prep.home, sgraph, params,
                relinearize_only=n_pass > 0,
            )  # fmt: skip
            subs.append(sub)
            pass_cost += cost
            total_it += it
        sub_rows = [(b_local[sub.idx[sub.bnd]], sub) for sub in subs]

        # 3. Leaders combine over the boundary members: the readings between sub-swarms
        # and with landmarks, and each sub-swarm's Gaussian on its boundary members.
        gaussians = [
            JointPrior(bl, np.full(len(bl), -1, dtype=np.int64), sub.target_B, sub.sqrt_info_B)
            for bl, sub in sub_rows
        ]
        x0 = X[B].copy()
        if prep.home >= 0:
            x0[b_local[prep.home]] = 0.0
        combined = solve(
            x0, Q, cross_graph, GaussPrior.none(), layout,
            max_iterations=params.max_iterations, huber_threshold=huber, joint=gaussians,
        )  # fmt: skip
        xB, info, cost2, it2 = combined.X, combined.info, combined.cost, combined.iterations
        total_it += it2
        total_cost = pass_cost + cost2
        X[B] = xB
        # 4. Back-substitution: linear correction, then the interior re-solved.
        for (bl, sub), sgraph in zip(sub_rows, sub_graphs, strict=True):
            if sub.bnd.all():
                continue
            dB = xB[bl] - sub.X[sub.bnd]
            dB[:, 2] = wrap_angle(dB[:, 2])
            interior = sub.idx[~sub.bnd]
            X[interior] = sub.X[~sub.bnd] + sub.step_I - (sub.K @ dB.reshape(-1)).reshape(-1, 3)
            fi = np.flatnonzero(~sub.bnd)
            pri, _ = _sub_problem(sub.idx, Xu, Pu, prep.home)
            sol = solve(
                X[sub.idx],
                np.zeros((0, 2)),
                sgraph,
                pri,
                Layout.create(~sub.bnd, np.zeros(0, dtype=bool)),
                max_iterations=params.max_iterations,
                huber_threshold=huber,
            )
            X[interior] = sol.X[fi]
            total_it += sol.iterations

    # Covariances: boundary marginals from step 3; interiors H_II^-1 + K S_BB K^T.
    cov = np.zeros((m, 3, 3))
    cov[B] = marginal_blocks(info, cols)
    if sp.issparse(info):
        lu = splu(sp.csc_matrix(info), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                  options={"SymmetricMode": True})  # fmt: skip
        solve_info: Callable[[FloatArray], FloatArray] = lu.solve
    else:
        dense_info = np.asarray(info)

        def solve_info(b: FloatArray) -> FloatArray:
            return np.asarray(np.linalg.solve(dense_info, b), dtype=float)

    for bl, sub in sub_rows:
        if sub.bnd.all():
            continue
        interior = sub.idx[~sub.bnd]
        c = cols[bl].reshape(-1)
        ok = c >= 0
        S_BB = np.zeros((len(c), len(c)))
        if ok.any():
            E = np.zeros((n_var, int(ok.sum())), order="F")
            E[c[ok], np.arange(int(ok.sum()))] = 1.0
            S_BB[np.ix_(ok, ok)] = solve_info(E)[c[ok]]
        KS = sub.K @ S_BB @ sub.K.T
        ii = np.arange(len(interior) * 3).reshape(-1, 3)
        cov[interior] = sub.cov_I + KS[ii[:, :, None], ii[:, None, :]]
    X[:, 2] = wrap_angle(X[:, 2])
    X_out = prior.X_GM.copy()
    cov_out = prior.cov.copy()
    X_out[part] = X
    cov_out[part] = 0.5 * (cov + cov.transpose(0, 2, 1))
    loc = np.zeros(n, dtype=bool)
    loc[part] = anchored(prep)
    if prep.home >= 0:
        X_out[HOME] = 0.0
        cov_out[HOME] = 0.0
    return Estimate(X_out, cov_out, loc, total_cost, total_it)
