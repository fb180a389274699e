"""Joint MAP localization of the whole team, and the sparse least-squares core it shares.

The ``joint`` estimator solves one nonlinear least-squares problem over the poses
``(x, y, theta)`` of all participating members in G:

``min  1/2 sum_i |W_i (X_i - X̄_i)|^2 + 1/2 sum_m ((h_m(X) - z_m) / sigma_m)^2``

where ``X̄_i`` is the dead-reckoned prior (``W_i^T W_i = P_i^-1``, the full 3x3 covariance,
floored, centred at the belief's mean), and the measurements are every inter-member and
member-landmark distance and bearing (eqs. 7-9); the home base is fixed at ``[0, 0, 0]`` and
landmarks at their known positions. Two refinements of the prior term (both on by default):

- a member that made one command since its belief was Gaussian is weighed exactly, in noise
  space (:class:`MotionPrior`): its start pose ``S_i`` is an extra unknown with the start
  belief's Gaussian, and the command contributes ``|z(S_i, X_i)|^2``, the three standard-normal
  draws that lead from ``S_i`` to ``X_i`` (:func:`~tetherswarm.models.motion.command_noise`);
  start poses coupled to nothing else are eliminated block by block in every step;
- the members localized together last keep their *joint* information (:class:`JointPrior`,
  from ``Estimate.info``), so the next prior knows how their errors are correlated.

It is solved by Levenberg-Marquardt on the normal equations with a vectorised
sparse Jacobian and a sparse LU (``scipy.sparse.linalg.splu``) — not scipy's
``least_squares``, whose default lsmr tolerances stop early on 1,000-pose problems (DESIGN).
Marginal covariances are the 3x3 diagonal blocks of the inverse information matrix, solved
block-column by block-column from one factorisation.

The same core (:func:`linearize`, :func:`solve`, :func:`marginal_blocks`) also solves the
measurement-only local topology of the ``paper`` estimator (landmarks as free points, one
member as the gauge) and gives the Fisher information of the Cramér-Rao bound.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import cho_solve_banded, cholesky_banded, solve_triangular
from scipy.sparse.csgraph import connected_components, reverse_cuthill_mckee
from scipy.sparse.linalg import splu

from tetherswarm.estimation.belief import AT_FIX, ONE_COMMAND, Belief, schur_keep
from tetherswarm.estimation.types import Estimate, LocalizerParams
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.swarm_io import HOME, Measurements
from tetherswarm.models.motion import EXACT_DRIFT_LIMIT, command_error_moments, command_noise
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import World

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Problems with at most this many unknowns are solved with dense linear algebra (faster).
DENSE_LIMIT = 240
#: Largest team (free poses) whose joint information an estimate carries to the next prior
#: (``Estimate.info``, a dense ``3f x 3f`` matrix); larger teams keep marginals only.
FIX_LIMIT = 100
#: Memory budget (number of doubles) of one block of right-hand sides in marginal_blocks.
_RHS_BUDGET = 4_000_000
#: Work budget ``n w^2`` of the banded selected inversion in marginal_blocks.
_BAND_BUDGET = 4e9


# --------------------------------------------------------------------------------------
# Problem description
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Graph:
    """Distance-bearing readings between pose nodes and position nodes (local indices).

    Position node ``q < n_poses`` is the position of pose ``q``; ``q >= n_poses`` is point
    ``q - n_poses`` (a landmark).

    Parameters
    ----------
    obs : (e,) int ndarray
        Observer pose of each reading.
    tgt : (e,) int ndarray
        Target position node.
    distance, bearing : (e,) float ndarray
        Measured distance [mm] and bearing in the observer's frame [rad].
    sigma_d, sigma_b : (e,) float ndarray
        Their noise standard deviations [mm], [rad].
    """

    obs: IntArray
    tgt: IntArray
    distance: FloatArray
    bearing: FloatArray
    sigma_d: FloatArray
    sigma_b: FloatArray

    def __len__(self) -> int:
        return len(self.obs)


@dataclass(frozen=True, eq=False)
class GaussPrior:
    """Gaussian priors on some poses: ``idx (a,)``, ``mean (a, 3)``, ``sqrt_info (a, 3, 3)``.

    ``sqrt_info`` is ``W`` with ``W^T W = P^-1``; the whitened residual is ``W (X - mean)``
    with the heading difference wrapped.
    """

    idx: IntArray
    mean: FloatArray
    sqrt_info: FloatArray

    @staticmethod
    def from_cov(idx: ArrayLike, mean: ArrayLike, cov: ArrayLike) -> GaussPrior:
        """Priors from covariances ``(a, 3, 3)`` (must be positive definite)."""
        P = np.asarray(cov, dtype=float).reshape(-1, 3, 3)
        L = np.linalg.cholesky(P)
        W = np.linalg.inv(L)
        return GaussPrior(
            np.asarray(idx, dtype=np.int64).reshape(-1),
            np.asarray(mean, dtype=float).reshape(-1, 3),
            W,
        )

    @staticmethod
    def none() -> GaussPrior:
        """No priors."""
        return GaussPrior(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3, 3)))


@dataclass(frozen=True, eq=False)
class MotionPrior:
    """Exact motion priors of poses reached by one command from a Gaussian start.

    Pose ``idx[j]`` was reached from a start pose ``~ N(start.mean[j], P_j)`` by the command
    ``(turn[j], distance[j])``. The start pose is an extra unknown (unless ``known[j]``: it
    was known exactly, ``P_j = 0``, and stays fixed); its factor is the
    Gaussian ``start`` (``start.idx`` = ``0..a-1``) and the command's factor is the three
    standard-normal draws that lead from it to the pose
    (:func:`~tetherswarm.models.motion.command_noise`). Unlike a Gaussian on the end pose,
    this keeps the curved, heading-dependent shape of the dead-reckoning error.

    Where ``exact[j]`` is False (a command too short to invert well, from a start in a
    :class:`JointPrior`), the command's factor is the Gaussian odometry factor
    ``rel_sqrt_info[j] (X - nominal(S) - rel_mean[j])`` instead: the command's own error
    moments (:func:`~tetherswarm.models.motion.command_error_moments`) about the nominal end
    pose, floored, in G along the start belief's commanded heading.
    """

    idx: IntArray
    start: GaussPrior
    turn: FloatArray
    distance: FloatArray
    sigma_turn: FloatArray
    k_dist: FloatArray
    k_drift: FloatArray
    known: NDArray[np.bool_]
    exact: NDArray[np.bool_] | None = None
    rel_mean: FloatArray | None = None
    rel_sqrt_info: FloatArray | None = None

    def __len__(self) -> int:
        return len(self.idx)

    @staticmethod
    def none() -> MotionPrior:
        """No motion priors."""
        z = np.zeros(0)
        return MotionPrior(
            np.zeros(0, np.int64), GaussPrior.none(), z, z, z, z, z, np.zeros(0, bool)
        )


@dataclass(frozen=True, eq=False)
class JointPrior:
    """One Gaussian over several poses at once (the last fix's joint information).

    Block ``j`` is pose ``pose_idx[j]`` (local), or, if that is ``-1``, the start pose
    ``start_idx[j]`` of a :class:`MotionPrior` (a member that moved once since the fix). The
    whitened residual is ``sqrt_info @ (v - mean).ravel()`` with headings wrapped,
    ``sqrt_info^T sqrt_info`` the information ``(3k, 3k)``.
    """

    pose_idx: IntArray
    start_idx: IntArray
    mean: FloatArray
    sqrt_info: FloatArray

    def __len__(self) -> int:
        return len(self.pose_idx)

    @staticmethod
    def none() -> JointPrior:
        """No joint prior."""
        e = np.zeros(0, np.int64)
        return JointPrior(e, e, np.zeros((0, 3)), np.zeros((0, 0)))


@dataclass(frozen=True, eq=False)
class Layout:
    """Column of each unknown; ``-1`` = fixed.

    ``pose_cols (m, 3)``, ``point_cols (k, 2)``, and ``start_cols (a, 3)`` of the start poses
    of :class:`MotionPrior`.
    """

    pose_cols: IntArray
    point_cols: IntArray
    n_var: int
    start_cols: IntArray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    #: Free start poses coupled to their own end pose only (in no joint prior): the last
    #: ``3 * n_private`` columns, which :func:`solve` eliminates block by block.
    n_private: int = 0
    private_of: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @staticmethod
    def create(
        pose_free: ArrayLike,
        point_free: ArrayLike,
        n_start: int = 0,
        start_free: ArrayLike | None = None,
        start_private: ArrayLike | None = None,
    ) -> Layout:
        """Assign columns to the free coordinates, in this order.

        ``pose_free (m,) | (m, 3)``, ``point_free (k,)``, then the free ones of ``n_start``
        start poses (``start_free (n_start,)``, default all): first those not in
        ``start_private``, then the private ones (coupled to their own end pose only;
        ``private_of`` lists their motion-prior indices in column order).
        """
        pf = np.asarray(pose_free, dtype=bool)
        if pf.ndim == 1:
            pf = np.repeat(pf[:, None], 3, axis=1)
        qf = np.repeat(np.asarray(point_free, dtype=bool).reshape(-1)[:, None], 2, axis=1)
        pose_cols = np.full(pf.shape, -1, dtype=np.int64)
        point_cols = np.full(qf.shape, -1, dtype=np.int64)
        n_pose = int(pf.sum())
        n_point = int(qf.sum())
        pose_cols[pf] = np.arange(n_pose)
        point_cols[qf] = n_pose + np.arange(n_point)
        sf = np.ones(n_start, dtype=bool) if start_free is None else np.asarray(start_free, bool)
        sp_ = np.zeros(len(sf), bool) if start_private is None else np.asarray(start_private, bool)
        sp_ = sp_ & sf
        order = np.concatenate([np.flatnonzero(sf & ~sp_), np.flatnonzero(sp_)])
        n_s = 3 * len(order)
        start_cols = np.full((len(sf), 3), -1, dtype=np.int64)
        start_cols[order] = (n_pose + n_point + np.arange(n_s, dtype=np.int64)).reshape(-1, 3)
        return Layout(
            pose_cols, point_cols, n_pose + n_point + n_s, start_cols, int(sp_.sum()),
            np.flatnonzero(sp_).astype(np.int64),
        )  # fmt: skip


@dataclass(frozen=True, eq=False)
class Solution:
    """Result of :func:`solve`: poses, points, information matrix at the optimum, cost."""

    X: FloatArray
    Q: FloatArray
    info: FloatArray | sp.csc_matrix
    cost: float
    iterations: int
    converged: bool
    S: FloatArray | None = None


# --------------------------------------------------------------------------------------
# Linearisation
# --------------------------------------------------------------------------------------
def _motion_residuals(
    motion: MotionPrior, S: FloatArray, X: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Whitened command residuals ``(a, 3)`` and their Jacobians on the start and end poses."""
    nb = len(motion)
    ex = np.ones(nb, dtype=bool) if motion.exact is None else motion.exact
    z = np.zeros((nb, 3))
    dz_s = np.zeros((nb, 3, 3))
    dz_x = np.zeros((nb, 3, 3))
    if ex.any():
        z[ex], dz_s[ex], dz_x[ex] = command_noise(
            S[ex], X[ex], motion.turn[ex], motion.distance[ex], motion.sigma_turn[ex],
            motion.k_dist[ex], motion.k_drift[ex],
        )  # fmt: skip
    g = ~ex
    if g.any():
        assert motion.rel_mean is not None and motion.rel_sqrt_info is not None
        W = motion.rel_sqrt_info[g]
        h = S[g, 2] + motion.turn[g]
        d = motion.distance[g]
        nominal = np.column_stack([S[g, 0] + d * np.cos(h), S[g, 1] + d * np.sin(h), h])
        e = X[g] - nominal - motion.rel_mean[g]
        e[:, 2] = wrap_angle(e[:, 2])
        z[g] = np.einsum("aij,aj->ai", W, e)
        F = np.zeros((int(g.sum()), 3, 3))
        F[:, 0, 0] = F[:, 1, 1] = F[:, 2, 2] = 1.0
        F[:, 0, 2] = -d * np.sin(h)
        F[:, 1, 2] = d * np.cos(h)
        dz_x[g] = W
        dz_s[g] = -W @ F
    return z, dz_s, dz_x

def linearize(
    X: FloatArray,
    Q: FloatArray,
    graph: Graph,
    prior: GaussPrior,
    layout: Layout,
    motion: MotionPrior | None = None,
    S: FloatArray | None = None,
    joint: JointPrior | None = None,
) -> tuple[FloatArray, IntArray, IntArray, FloatArray, int]:
    """Whitened residuals and Jacobian triplets at poses, points and start poses.

    Poses ``X (m, 3)``, points ``Q (k, 2)``, and the start poses ``S (a, 3)`` of the
    ``motion`` priors, if any.

    Returns
    -------
    r : (2e + 3a + 6b,) ndarray
        Residuals: reading ``e`` gives rows ``2e`` (distance) and ``2e + 1`` (bearing), then
        three rows per Gaussian prior, then per motion prior three rows of its start pose's
        Gaussian and three of its command's noise draws, then ``3k`` rows of the ``joint``
        prior.
    rows, cols, vals : ndarrays
        Nonzeros of the Jacobian ``dr/dx`` over the free coordinates (no duplicates).
    n_meas_rows : int
        ``2e``: the rows that a robust loss may down-weight.
    """
    m = len(X)
    e = len(graph)
    pos = np.vstack([X[:, :2], Q]) if len(Q) else X[:, :2]
    pos_cols = np.vstack([layout.pose_cols[:, :2], layout.point_cols])
    a, q = graph.obs, graph.tgt
    dx = pos[q, 0] - X[a, 0]
    dy = pos[q, 1] - X[a, 1]
    rho2 = np.maximum(dx * dx + dy * dy, 1e-12)
    rho = np.sqrt(rho2)
    r_d = (rho - graph.distance) / graph.sigma_d
    r_b = wrap_angle(np.arctan2(dy, dx) - X[a, 2] - graph.bearing) / graph.sigma_b
    fd = 1.0 / (rho * graph.sigma_d)
    fb = 1.0 / (rho2 * graph.sigma_b)
    row_d = 2 * np.arange(e)
    row_b = row_d + 1
    ca, cq = layout.pose_cols[a], pos_cols[q]
    rows = [
        np.tile(row_d, 4),
        np.tile(row_b, 5),
    ]
    cols = [
        np.concatenate([ca[:, 0], ca[:, 1], cq[:, 0], cq[:, 1]]),
        np.concatenate([ca[:, 0], ca[:, 1], ca[:, 2], cq[:, 0], cq[:, 1]]),
    ]
    vals = [
        np.concatenate([-dx * fd, -dy * fd, dx * fd, dy * fd]),
        np.concatenate([dy * fb, -dx * fb, -1.0 / graph.sigma_b, -dy * fb, dx * fb]),
    ]
    r = [np.stack([r_d, r_b], axis=1).reshape(-1)]
    na = len(prior.idx)
    if na:
        i = prior.idx
        err = X[i] - prior.mean
        err[:, 2] = wrap_angle(err[:, 2])
        r.append(np.einsum("aij,aj->ai", prior.sqrt_info, err).reshape(-1))
        base = 2 * e + 3 * np.arange(na)
        rows.append(
            np.repeat(base[:, None, None] + np.arange(3)[None, :, None], 3, axis=2).reshape(-1)
        )
        cols.append(np.repeat(layout.pose_cols[i][:, None, :], 3, axis=1).reshape(-1))
        vals.append(prior.sqrt_info.reshape(-1))
    if motion is not None and len(motion):
        assert S is not None
        nb = len(motion)
        mbase = 2 * e + 3 * na
        err = S - motion.start.mean
        err[:, 2] = wrap_angle(err[:, 2])
        r.append(np.einsum("aij,aj->ai", motion.start.sqrt_info, err).reshape(-1))
        three = np.arange(3)
        srow = mbase + 3 * np.arange(nb)
        rows.append(np.repeat(srow[:, None, None] + three[None, :, None], 3, axis=2).reshape(-1))
        cols.append(np.repeat(layout.start_cols[:, None, :], 3, axis=1).reshape(-1))
        vals.append(motion.start.sqrt_info.reshape(-1))
        z, dz_s, dz_x = _motion_residuals(motion, S, X[motion.idx])
        r.append(z.reshape(-1))
        zrow = np.repeat((mbase + 3 * nb + 3 * np.arange(nb))[:, None, None] + three[None, :, None],
                         3, axis=2).reshape(-1)  # fmt: skip
        rows += [zrow, zrow]
        cols.append(np.repeat(layout.start_cols[:, None, :], 3, axis=1).reshape(-1))
        cols.append(np.repeat(layout.pose_cols[motion.idx][:, None, :], 3, axis=1).reshape(-1))
        vals += [dz_s.reshape(-1), dz_x.reshape(-1)]
    if joint is not None and len(joint):
        k = len(joint)
        on_pose = joint.pose_idx >= 0
        v = np.empty((k, 3))
        vcols = np.empty((k, 3), dtype=np.int64)
        v[on_pose] = X[joint.pose_idx[on_pose]]
        vcols[on_pose] = layout.pose_cols[joint.pose_idx[on_pose]]
        if (~on_pose).any():
            assert S is not None
            v[~on_pose] = S[joint.start_idx[~on_pose]]
            vcols[~on_pose] = layout.start_cols[joint.start_idx[~on_pose]]
        err = v - joint.mean
        err[:, 2] = wrap_angle(err[:, 2])
        r.append(joint.sqrt_info @ err.reshape(-1))
        jbase = sum(len(x) for x in r) - 3 * k
        rows.append(np.repeat(jbase + np.arange(3 * k), 3 * k))
        cols.append(np.tile(vcols.reshape(-1), 3 * k))
        vals.append(joint.sqrt_info.reshape(-1))
    del m
    R = np.concatenate(rows)
    C = np.concatenate(cols)
    V = np.concatenate(vals)
    keep = C >= 0
    return np.concatenate(r), R[keep], C[keep], V[keep], 2 * e


def _huber_weights(r: FloatArray, n_meas: int, k: float | None) -> FloatArray:
    """IRLS weights of the Huber loss on the measurement rows (priors keep weight 1)."""
    w = np.ones(len(r))
    if k is not None and n_meas:
        a = np.abs(r[:n_meas])
        w[:n_meas] = np.where(a <= k, 1.0, k / np.maximum(a, 1e-300))
    return w


def _cost(r: FloatArray, n_meas: int, k: float | None) -> float:
    """Half the sum of squares, or of the Huber loss on measurement rows."""
    if k is None or n_meas == 0:
        return 0.5 * float(r @ r)
    a = np.abs(r[:n_meas])
    rho = np.where(a <= k, 0.5 * a * a, k * a - 0.5 * k * k)
    rest = r[n_meas:]
    return float(rho.sum()) + 0.5 * float(rest @ rest)


def _normal_equations(
    r: FloatArray,
    rows: IntArray,
    cols: IntArray,
    vals: FloatArray,
    n_var: int,
    w: FloatArray,
    dense: bool,
) -> tuple[FloatArray | sp.csc_matrix, FloatArray]:
    """``H = J^T diag(w) J`` and ``g = J^T diag(w) r``."""
    sw = np.sqrt(w)
    v = vals * sw[rows]
    rw = r * sw
    if dense:
        J = np.zeros((len(r), n_var))
        J[rows, cols] = v
        return J.T @ J, J.T @ rw
    Js = sp.csr_matrix((v, (rows, cols)), shape=(len(r), n_var))
    H = (Js.T @ Js).tocsc()
    return H, Js.T @ rw


#: Largest band ``n_var * (bandwidth + 1)`` [doubles] an LM step factors as a band (~160 MB).
_STEP_BAND_BUDGET = 20_000_000


class _BandSystem:
    """A sparse SPD matrix ``H`` reordered by reverse Cuthill-McKee, in LAPACK lower-band form.

    Solves ``(H + diag(shift)) x = b`` by a banded Cholesky (``O(n w^2)`` for bandwidth ``w``):
    teams spread in the plane have narrow bands after RCM, and on them this is several times
    faster than a general sparse LU (measured: 2.4x on a 1,000-member grid, 8.6x on a dense
    1,000-robot disc). ``ok`` is False when the band would exceed the memory budget.
    """

    def __init__(self, H: sp.csc_matrix, perm: IntArray | None = None) -> None:
        Hr = sp.csr_matrix(H)
        n = Hr.shape[0]
        if perm is None:
            perm = np.asarray(reverse_cuthill_mckee(Hr, symmetric_mode=True), dtype=np.int64)
        self.perm = perm
        Hp = Hr[perm][:, perm].tocoo()
        low = Hp.row >= Hp.col
        w = int((Hp.row[low] - Hp.col[low]).max(initial=0))
        self.ok = n * (w + 1) <= _STEP_BAND_BUDGET
        self.ab = np.zeros((w + 1, n)) if self.ok else np.zeros((1, 0))
        if self.ok:
            self.ab[Hp.row[low] - Hp.col[low], Hp.col[low]] = Hp.data[low]  # no duplicates

    def solve(self, b: FloatArray, shift: FloatArray) -> FloatArray:
        """``(H + diag(shift))^-1 b``; raises ``LinAlgError`` if that is not positive definite."""
        ab = self.ab.copy()
        ab[0] += shift[self.perm]
        c = cholesky_banded(ab, lower=True, check_finite=False)
        y = cho_solve_banded((c, True), b[self.perm], check_finite=False)
        x = np.empty_like(y)
        x[self.perm] = y
        return x


def _factor_solve(A: FloatArray | sp.csc_matrix, b: FloatArray) -> FloatArray:
    """``A^-1 b`` for a symmetric positive definite ``A``.

    Dense, or sparse: banded Cholesky after reverse Cuthill-McKee (SuperLU if the band is too
    wide or the Cholesky fails).
    """
    if isinstance(A, np.ndarray):
        return np.asarray(np.linalg.solve(A, b), dtype=float)
    band = _BandSystem(A)
    if band.ok:
        try:
            return band.solve(np.asarray(b, dtype=float), np.zeros(A.shape[0]))
        except np.linalg.LinAlgError:
            pass
    return _lu_solve(A, b)


def _lu_solve(A: sp.csc_matrix, b: FloatArray) -> FloatArray:
    lu = splu(
        A,
        permc_spec="MMD_AT_PLUS_A",
        diag_pivot_thresh=0.0,
        options={"SymmetricMode": True},
    )
    return lu.solve(b)


def _sparse_step(
    H: sp.csc_matrix, g: FloatArray, shift: FloatArray, band: _BandSystem | None
) -> FloatArray:
    """``(H + diag(shift))^-1 g``: banded Cholesky, or sparse LU if the band is too wide."""
    if band is not None and band.ok:
        try:
            return band.solve(g, shift)
        except np.linalg.LinAlgError:
            pass  # not numerically positive definite: let the LU decide
    return _lu_solve((H + sp.diags(shift, format="csc")).tocsc(), g)


class _Reduced:
    """The normal equations with the private start poses eliminated (Schur complement).

    A private start pose couples only to its own end pose (its Gaussian and its command's
    factor), so its 3x3 block can be eliminated exactly: the reduced system has the
    sparsity of the problem without start poses, and the start steps follow by
    back-substitution. ``k`` is the number of kept columns (all but the last ``3 a``).
    """

    def __init__(
        self, H: FloatArray | sp.csc_matrix, g: FloatArray, layout: Layout,
        motion: MotionPrior,
    ) -> None:  # fmt: skip
        a = layout.n_private
        n = layout.n_var
        self.k = k = n - 3 * a
        sc = layout.start_cols[layout.private_of]  # (a, 3), in column order
        pc = layout.pose_cols[motion.idx[layout.private_of]]  # their end poses' columns
        Hm = sp.csr_matrix(H) if sp.issparse(H) else np.asarray(H)

        def gather(r: IntArray, c: IntArray) -> FloatArray:
            rr = np.broadcast_to(r[:, :, None], (a, 3, 3)).reshape(-1)
            cc = np.broadcast_to(c[:, None, :], (a, 3, 3)).reshape(-1)
            v = Hm[rr, cc]
            return np.asarray(v, dtype=float).reshape(a, 3, 3)

        self.C = gather(sc, sc)
        self.B = gather(pc, sc)  # rows: end pose, columns: start
        self.gs = g[sc]
        self.pc = pc
        self.sc = sc
        if sp.issparse(H):
            self.Hk = sp.csc_matrix(H[:k, :k])
        else:
            self.Hk = np.asarray(H)[:k, :k]
        self.gk = g[:k]

    def system(
        self, shift: FloatArray
    ) -> tuple[FloatArray | sp.csc_matrix, FloatArray, FloatArray]:
        """Reduced ``(H_r, g_r)`` of ``H + diag(shift)`` and the damped ``C^-1`` blocks."""
        a = len(self.C)
        C = self.C.copy()
        i3 = np.arange(3)
        C[:, i3, i3] += shift[self.sc]
        Ci = np.asarray(np.linalg.inv(C), dtype=float)
        BCi = self.B @ Ci
        S = BCi @ self.B.transpose(0, 2, 1)  # (a, 3, 3) on each end pose's own block
        gr = self.gk.copy()
        np.add.at(gr, self.pc.reshape(-1), -np.einsum("aij,aj->ai", BCi, self.gs).reshape(-1))
        rr = np.broadcast_to(self.pc[:, :, None], (a, 3, 3)).reshape(-1)
        cc = np.broadcast_to(self.pc[:, None, :], (a, 3, 3)).reshape(-1)
        k = self.k
        if sp.issparse(self.Hk):
            Hr = (self.Hk + sp.csc_matrix((-S.reshape(-1), (rr, cc)), shape=(k, k))).tocsc()
        else:
            Hr = np.asarray(self.Hk).copy()
            np.add.at(Hr, (rr, cc), -S.reshape(-1))
        return Hr, gr, Ci

    def back(self, delta_k: FloatArray, Ci: FloatArray) -> FloatArray:
        """Return the full step from the kept part ``delta_k`` (``H_r delta_k = -g_r``)."""
        rhs = -self.gs - np.einsum("aji,aj->ai", self.B, delta_k[self.pc])
        out = np.empty(self.k + 3 * len(self.C))
        out[: self.k] = delta_k
        out[self.sc.reshape(-1)] = np.einsum("aij,aj->ai", Ci, rhs).reshape(-1)
        return out


def _apply(
    X: FloatArray, Q: FloatArray, S: FloatArray, delta: FloatArray, layout: Layout
) -> tuple[FloatArray, FloatArray, FloatArray]:
    Xn = X.copy()
    Qn = Q.copy()
    fp = layout.pose_cols >= 0
    Xn[fp] += delta[layout.pose_cols[fp]]
    Xn[:, 2] = wrap_angle(Xn[:, 2])
    if len(Q):
        fq = layout.point_cols >= 0
        Qn[fq] += delta[layout.point_cols[fq]]
    Sn = S
    if len(S):
        Sn = S.copy()
        fs = layout.start_cols >= 0
        Sn[fs] += delta[layout.start_cols[fs]]
        Sn[:, 2] = wrap_angle(Sn[:, 2])
    return Xn, Qn, Sn


def solve(
    X0: ArrayLike,
    Q0: ArrayLike,
    graph: Graph,
    prior: GaussPrior,
    layout: Layout,
    *,
    max_iterations: int = 50,
    huber_threshold: float | None = None,
    tolerance: float = 1e-10,
    motion: MotionPrior | None = None,
    joint: JointPrior | None = None,
) -> Solution:
    """Levenberg-Marquardt from ``X0 (m, 3)``, ``Q0 (k, 2)`` on the whitened problem.

    Parameters
    ----------
    X0, Q0 : array_like
        Starting poses and points (fixed coordinates keep these values).
    graph, prior, layout :
        The readings, the pose priors and which coordinates are unknown.
    motion : MotionPrior, optional
        Exact motion priors; their start poses (columns ``layout.start_cols``) start at
        their prior means.
    joint : JointPrior, optional
        A Gaussian over several poses (and start poses) at once.
    max_iterations : int
        Cap on linearisations.
    huber_threshold : float or None
        Huber loss on the measurement rows (IRLS), in standard deviations; ``None``:
        least squares.
    tolerance : float
        Stop when the relative cost decrease of an accepted step is below this, or the step
        is below ``1e-9`` in every coordinate.

    Returns
    -------
    Solution
        ``info`` is the Gauss-Newton information matrix ``J^T W J`` at the optimum (dense
        for small problems, sparse CSC otherwise), with the private start poses
        (``layout.n_private``) marginalized out: over the first ``n_var - 3 n_private``
        columns.
    """
    X = np.array(X0, dtype=float).reshape(-1, 3)
    Q = np.array(Q0, dtype=float).reshape(-1, 2)
    S = np.zeros((0, 3)) if motion is None else motion.start.mean.copy()
    n_var = layout.n_var
    dense = n_var <= DENSE_LIMIT
    k = huber_threshold
    r, rows, cols, vals, nm = linearize(X, Q, graph, prior, layout, motion, S, joint)
    cost = _cost(r, nm, k)
    if n_var == 0:
        empty = np.zeros((0, 0))
        return Solution(X, Q, empty, cost, 0, True, S)
    lam = 1e-6
    converged = False
    it = 0
    perm: IntArray | None = None
    private = motion is not None and layout.n_private > 0
    H, g = _normal_equations(r, rows, cols, vals, n_var, _huber_weights(r, nm, k), dense)
    while it < max_iterations:
        it += 1
        if dense:
            dH = np.diag(H).copy()
        else:
            dH = H.diagonal()
        dH = np.maximum(dH, 1e-12 * max(float(dH.max()), 1.0))
        band = None
        red = _Reduced(H, g, layout, motion) if motion is not None and private else None
        if not dense and red is None:
            band = _BandSystem(H, perm)
            perm = band.perm  # the pattern is the same at every iteration
        accepted = False
        for _ in range(12):
            if red is not None:
                Hr, gr, Ci = red.system(lam * dH)
                shift = lam * dH[: red.k]
                if isinstance(Hr, np.ndarray):
                    dk = -_factor_solve(Hr + np.diag(shift), gr)
                else:
                    band = _BandSystem(Hr, perm)
                    perm = band.perm
                    dk = -_sparse_step(Hr, gr, shift, band)
                delta = red.back(dk, Ci)
            elif dense:
                delta = -_factor_solve(H + np.diag(lam * dH), g)
            else:
                delta = -_sparse_step(H, g, lam * dH, band)
            Xn, Qn, Sn = _apply(X, Q, S, delta, layout)
            rn, rows_n, cols_n, vals_n, _ = linearize(
                Xn, Qn, graph, prior, layout, motion, Sn, joint
            )
            cost_n = _cost(rn, nm, k)
            if np.isfinite(cost_n) and cost_n <= cost:
                accepted = True
                break
            lam *= 10.0
        if not accepted:
            converged = True  # no descent direction left: at a (numerical) minimum
            break
        decrease = cost - cost_n
        X, Q, S, r, rows, cols, vals, cost = Xn, Qn, Sn, rn, rows_n, cols_n, vals_n, cost_n
        lam = max(lam * 0.1, 1e-9)
        H, g = _normal_equations(r, rows, cols, vals, n_var, _huber_weights(r, nm, k), dense)
        if decrease <= tolerance * max(cost, 1e-300) or float(np.abs(delta).max()) < 1e-9:
            converged = True
            break
    if motion is not None and private:
        H = _Reduced(H, g, layout, motion).system(np.zeros(n_var))[0]
    return Solution(X, Q, H, cost, it, converged, S)


def marginal_blocks(info: FloatArray | sp.csc_matrix, cols: IntArray) -> FloatArray:
    """Diagonal blocks of ``info^-1`` for the groups of columns ``cols (g, b)``.

    Columns ``-1`` (fixed coordinates) get zero rows and columns in their block. Small
    problems invert densely. Sparse ones are reordered by reverse Cuthill-McKee and factored
    as a band (LAPACK ``pbtrf``); the band of the inverse then follows from the Takahashi
    recurrence ``Z[j+1:, j] = -Z[j+1:, j+1:] l_j``, ``Z[j, j] = 1/L_jj^2 - l_j . Z[j+1:, j]``
    (``l_j`` column ``j`` of ``L`` below the diagonal over ``L_jj``), in ``O(n w^2)`` for
    bandwidth ``w`` — near-linear for teams spread in the plane. Very wide bands fall back to
    solving for the block unit vectors in batches from one sparse LU.

    Returns
    -------
    (g, b, b) ndarray
    """
    cols = np.asarray(cols, dtype=np.int64)
    g, b = cols.shape
    out = np.zeros((g, b, b))
    if g == 0:
        return out
    valid = cols >= 0
    if isinstance(info, np.ndarray):
        if info.size == 0:
            return out
        Hinv = np.linalg.inv(info)
        c = np.where(valid, cols, 0)
        blocks = Hinv[c[:, :, None], c[:, None, :]]
        return np.asarray(blocks * (valid[:, :, None] & valid[:, None, :]), dtype=float)
    H = sp.csr_matrix(info)
    n_var = H.shape[0]
    perm = np.asarray(reverse_cuthill_mckee(H, symmetric_mode=True), dtype=np.int64)
    Hp = H[perm][:, perm].tocoo()
    w = int(np.abs(Hp.row - Hp.col).max(initial=0))
    inv_perm = np.empty_like(perm)
    inv_perm[perm] = np.arange(n_var)
    q = np.where(valid, inv_perm[np.where(valid, cols, 0)], 0)
    dq = np.abs(q[:, :, None] - q[:, None, :])
    in_band = bool(np.all(dq[valid[:, :, None] & valid[:, None, :]] <= w))
    if in_band and n_var * (w + 1) ** 2 <= _BAND_BUDGET:
        Zb = _banded_inverse_band(Hp, w)
        lo = np.minimum(q[:, :, None], q[:, None, :])
        blocks = Zb[np.minimum(dq, w), lo]
        return np.asarray(blocks * (valid[:, :, None] & valid[:, None, :]), dtype=float)
    return _marginal_blocks_by_solves(info, cols)


def _banded_inverse_band(Hp: sp.coo_matrix, w: int) -> FloatArray:
    """Band ``Zb[k, j] = (H^-1)[j + k, j]``, ``k = 0..w``, of a banded SPD matrix.

    The Takahashi recurrence by blocks of columns ``J`` (BLAS-3, one Python step per block
    instead of per column): with ``S`` the ``w`` rows below ``J`` that ``L[:, J]`` reaches and
    ``B = L_SJ L_JJ^-1``, ``Z_SJ = -Z_SS B`` and ``Z_JJ = (L_JJ L_JJ^T)^-1 - B^T Z_SJ``;
    ``Z_SS`` lies within the band, kept as a dense sliding window. Measured 3.6x faster than
    the column recurrence on a 3,000-member grid, 7x on a dense 1,000-robot disc.
    """
    n = Hp.shape[0]
    ab = np.zeros((w + 1, n))
    low = Hp.row >= Hp.col
    ab[Hp.row[low] - Hp.col[low], Hp.col[low]] = Hp.data[low]
    c = cholesky_banded(ab, lower=True, check_finite=False)
    Zb = np.zeros((w + 1, n))
    win = np.zeros((w, w))  # Z over rows and columns [j1, j1 + w) of the block below
    size = max(1, min(64 if w < 300 else 128, w))
    for j1 in range(n, 0, -size):
        j0 = max(0, j1 - size)
        b = j1 - j0
        s = min(w, n - j1)
        L = np.zeros((b + s, b))  # L[j0 : j1 + s, j0 : j1] from the band
        for t in range(b):
            m = min(w + 1, b + s - t)
            L[t : t + m, t] = c[:m, j0 + t]
        L_inv = solve_triangular(L[:b], np.eye(b), lower=True, check_finite=False)
        Z_JJ = L_inv.T @ L_inv
        Z_SJ = np.zeros((0, b))
        if s:
            B = L[b:] @ L_inv
            Z_SJ = -(win[:s, :s] @ B)
            Z_JJ -= B.T @ Z_SJ
        Z_JJ = 0.5 * (Z_JJ + Z_JJ.T)
        for t in range(b):
            m1 = b - t
            Zb[:m1, j0 + t] = Z_JJ[t:, t]
            m2 = min(s, w + 1 - m1)
            if m2 > 0:
                Zb[m1 : m1 + m2, j0 + t] = Z_SJ[:m2, t]
        # Slide the window up to [j0, j0 + w): Z_JJ, then Z_SJ and the old window's top.
        nxt = np.zeros((w, w))
        k = min(b, w)
        nxt[:k, :k] = Z_JJ[:k, :k]
        r = min(w - k, s)
        if r > 0:
            nxt[k : k + r, :k] = Z_SJ[:r, :k]
            nxt[:k, k : k + r] = Z_SJ[:r, :k].T
            nxt[k : k + r, k : k + r] = win[:r, :r]
        win = nxt
    return Zb


def _marginal_blocks_by_solves(info: FloatArray | sp.csc_matrix, cols: IntArray) -> FloatArray:
    """Diagonal blocks of ``info^-1`` from batched solves with block unit vectors."""
    g, b = cols.shape
    out = np.zeros((g, b, b))
    valid = cols >= 0
    n_var = info.shape[0]
    lu = splu(
        sp.csc_matrix(info),
        permc_spec="MMD_AT_PLUS_A",
        diag_pivot_thresh=0.0,
        options={"SymmetricMode": True},
    )
    per = max(1, _RHS_BUDGET // max(n_var * b, 1))
    for start in range(0, g, per):
        sl = slice(start, min(start + per, g))
        c = cols[sl]
        v = valid[sl]
        flat = c[v]
        if len(flat) == 0:
            continue
        E = np.zeros((n_var, len(flat)), order="F")  # SuperLU solves F-order RHS ~5x faster
        E[flat, np.arange(len(flat))] = 1.0
        S = lu.solve(E)  # (n_var, len(flat))
        pos = np.full(c.shape, -1, dtype=np.int64)
        pos[v] = np.arange(len(flat))
        cc = np.where(v, c, 0)
        pp = np.where(v, pos, 0)
        blk = S[cc[:, :, None], pp[:, None, :]]
        out[sl] = blk * (v[:, :, None] & v[:, None, :])
    return out


# --------------------------------------------------------------------------------------
# From the SwarmIO types to a problem
# --------------------------------------------------------------------------------------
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
