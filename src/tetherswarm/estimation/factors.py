"""The factors of the localization problem: what is measured and what is believed, whitened.

The estimators (``joint``, ``paper``, ``dac``) and the Cramér-Rao bound all minimise or
evaluate the same sum of squared whitened residuals over member poses ``(x, y, theta)`` and
landmark points:

``1/2 sum_m ((h_m(X) - z_m) / sigma_m)^2 + 1/2 sum_i |W_i (X_i - X̄_i)|^2 + ...``

- :class:`Graph`: range-bearing readings (eqs. 7-9); ``h`` and its Jacobian come from
  :func:`~tetherswarm.models.sensing.range_bearing_jacobian`;
- :class:`GaussPrior`: a Gaussian on a pose (a dead-reckoned prior, an anchor);
- :class:`MotionPrior`: the exact prior of a pose one command from a Gaussian start, through
  the command's three noise draws (:func:`~tetherswarm.models.motion.command_noise`);
- :class:`JointPrior`: one Gaussian over several poses (the last fix's joint information);
- :class:`Layout`: which coordinates are unknown, and their columns.

:func:`linearize` stacks the residuals and the sparse Jacobian of all factors;
:func:`huber_weights`, :func:`robust_cost` and :func:`normal_equations` turn them into the
(robust) cost and the Gauss-Newton system that :mod:`tetherswarm.estimation.solver` solves.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.models.motion import command_noise
from tetherswarm.models.sensing import range_bearing_jacobian

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


# --------------------------------------------------------------------------------------
# The factors and the unknowns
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



# --------------------------------------------------------------------------------------
# Residuals and their Jacobians
# --------------------------------------------------------------------------------------
def motion_residuals(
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

@dataclass(frozen=True, eq=False)
class Pattern:
    """The sparsity structure of :func:`linearize`'s Jacobian for one problem.

    It depends on the factors and the layout only, never on the point of linearization, so
    :func:`~tetherswarm.estimation.solver.solve` builds it once and every later
    linearization computes values only. ``keep`` selects the nonzeros over free columns
    among all Jacobian entries; ``rows, cols`` are the kept ones. ``order``, ``indptr`` and
    ``indices`` are the CSR layout of the Jacobian (rows, then columns ascending, as scipy's
    COO to CSR conversion gives it), or ``order`` is None if some entry is duplicated (then
    :func:`normal_equations` converts from triplets as without a pattern).
    """

    rows: IntArray
    cols: IntArray
    keep: NDArray[np.bool_]
    n_rows: int
    n_var: int
    order: IntArray | None
    indptr: IntArray
    indices: IntArray

    @staticmethod
    def create(
        rows: IntArray, cols: IntArray, keep: NDArray[np.bool_], n_rows: int, n_var: int
    ) -> Pattern:
        """Index the kept triplets ``rows, cols`` (``keep`` over all entries) once."""
        order = np.lexsort((cols, rows)).astype(np.int64)
        r_s, c_s = rows[order], cols[order]
        dup = bool(np.any((r_s[1:] == r_s[:-1]) & (c_s[1:] == c_s[:-1])))
        indptr = np.zeros(n_rows + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=n_rows), out=indptr[1:])
        return Pattern(
            rows, cols, keep, n_rows, n_var, None if dup else order, indptr, c_s.copy()
        )


def linearize(
    X: FloatArray,
    Q: FloatArray,
    graph: Graph,
    prior: GaussPrior,
    layout: Layout,
    motion: MotionPrior | None = None,
    S: FloatArray | None = None,
    joint: JointPrior | Sequence[JointPrior] | None = None,
    pattern: Pattern | None = None,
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
        prior (of each in turn, if several: one Gaussian per group of poses).
    rows, cols, vals : ndarrays
        Nonzeros of the Jacobian ``dr/dx`` over the free coordinates (no duplicates).
    n_meas_rows : int
        ``2e``: the rows that a robust loss may down-weight.

    With ``pattern`` (:func:`linearize_pattern` of the same problem) only the values are
    computed; ``rows, cols`` are the pattern's.
    """
    r, R, C, V, keep, n_meas = _linearize(X, Q, graph, prior, layout, motion, S, joint, pattern)
    if pattern is not None:
        return r, pattern.rows, pattern.cols, V[pattern.keep], n_meas
    assert R is not None and C is not None and keep is not None
    return r, R[keep], C[keep], V[keep], n_meas


def linearize_pattern(
    X: FloatArray,
    Q: FloatArray,
    graph: Graph,
    prior: GaussPrior,
    layout: Layout,
    motion: MotionPrior | None = None,
    S: FloatArray | None = None,
    joint: JointPrior | Sequence[JointPrior] | None = None,
) -> tuple[FloatArray, FloatArray, int, Pattern]:
    """:func:`linearize`, returning ``(r, vals, n_meas_rows, pattern)`` with the pattern."""
    r, R, C, V, keep, n_meas = _linearize(X, Q, graph, prior, layout, motion, S, joint, None)
    assert R is not None and C is not None and keep is not None
    pattern = Pattern.create(R[keep], C[keep], keep, len(r), layout.n_var)
    return r, V[keep], n_meas, pattern


def _linearize(
    X: FloatArray,
    Q: FloatArray,
    graph: Graph,
    prior: GaussPrior,
    layout: Layout,
    motion: MotionPrior | None,
    S: FloatArray | None,
    joint: JointPrior | Sequence[JointPrior] | None,
    pattern: Pattern | None,
) -> tuple[
    FloatArray, IntArray | None, IntArray | None, FloatArray, NDArray[np.bool_] | None, int
]:
    """Residuals, all Jacobian triplets (rows and columns unless ``pattern``) and ``keep``."""
    index = pattern is None
    e = len(graph)
    pos = np.vstack([X[:, :2], Q]) if len(Q) else X[:, :2]
    a, q = graph.obs, graph.tgt
    # The range-bearing factors: the sensing model's h and whitened Jacobian (eq. 7).
    d, b, Hab = range_bearing_jacobian(
        X[a], pos[q], sigma_distance=graph.sigma_d, sigma_bearing=graph.sigma_b
    )
    r_d = (d - graph.distance) / graph.sigma_d
    r_b = wrap_angle(b - graph.bearing) / graph.sigma_b
    rows: list[IntArray] = []
    cols: list[IntArray] = []
    if index:
        pos_cols = np.vstack([layout.pose_cols[:, :2], layout.point_cols])
        row_d = 2 * np.arange(e)
        row_b = row_d + 1
        ca, cq = layout.pose_cols[a], pos_cols[q]
        rows += [np.tile(row_d, 4), np.tile(row_b, 5)]
        cols += [
            np.concatenate([ca[:, 0], ca[:, 1], cq[:, 0], cq[:, 1]]),
            np.concatenate([ca[:, 0], ca[:, 1], ca[:, 2], cq[:, 0], cq[:, 1]]),
        ]
    vals = [
        Hab[:, 0, [0, 1, 3, 4]].T.reshape(-1),  # the distance does not depend on theta_A
        Hab[:, 1, :].T.reshape(-1),
    ]
    r = [np.stack([r_d, r_b], axis=1).reshape(-1)]
    three = np.arange(3)
    na = len(prior.idx)
    if na:
        i = prior.idx
        err = X[i] - prior.mean
        err[:, 2] = wrap_angle(err[:, 2])
        r.append(np.einsum("aij,aj->ai", prior.sqrt_info, err).reshape(-1))
        if index:
            base = 2 * e + 3 * np.arange(na)
            rows.append(
                np.repeat(base[:, None, None] + three[None, :, None], 3, axis=2).reshape(-1)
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
        if index:
            srow = mbase + 3 * np.arange(nb)
            rows.append(
                np.repeat(srow[:, None, None] + three[None, :, None], 3, axis=2).reshape(-1)
            )
            cols.append(np.repeat(layout.start_cols[:, None, :], 3, axis=1).reshape(-1))
        vals.append(motion.start.sqrt_info.reshape(-1))
        z, dz_s, dz_x = motion_residuals(motion, S, X[motion.idx])
        r.append(z.reshape(-1))
        if index:
            zrow = np.repeat(
                (mbase + 3 * nb + 3 * np.arange(nb))[:, None, None] + three[None, :, None],
                3, axis=2,
            ).reshape(-1)  # fmt: skip
            rows += [zrow, zrow]
            cols.append(np.repeat(layout.start_cols[:, None, :], 3, axis=1).reshape(-1))
            cols.append(
                np.repeat(layout.pose_cols[motion.idx][:, None, :], 3, axis=1).reshape(-1)
            )
        vals += [dz_s.reshape(-1), dz_x.reshape(-1)]
    for jp in _joints(joint):
        k = len(jp)
        on_pose = jp.pose_idx >= 0
        v = np.empty((k, 3))
        vcols = np.empty((k, 3), dtype=np.int64)
        v[on_pose] = X[jp.pose_idx[on_pose]]
        vcols[on_pose] = layout.pose_cols[jp.pose_idx[on_pose]]
        if (~on_pose).any():
            assert S is not None
            v[~on_pose] = S[jp.start_idx[~on_pose]]
            vcols[~on_pose] = layout.start_cols[jp.start_idx[~on_pose]]
        err = v - jp.mean
        err[:, 2] = wrap_angle(err[:, 2])
        r.append(jp.sqrt_info @ err.reshape(-1))
        if index:
            jbase = sum(len(x) for x in r) - 3 * k
            rows.append(np.repeat(jbase + np.arange(3 * k), 3 * k))
            cols.append(np.tile(vcols.reshape(-1), 3 * k))
        vals.append(jp.sqrt_info.reshape(-1))
    V = np.concatenate(vals)
    if not index:
        return np.concatenate(r), None, None, V, None, 2 * e
    R = np.concatenate(rows)
    C = np.concatenate(cols)
    keep = C >= 0
    return np.concatenate(r), R, C, V, keep, 2 * e


def _joints(joint: JointPrior | Sequence[JointPrior] | None) -> list[JointPrior]:
    """List the non-empty joint priors of ``joint`` (one, several, or None)."""
    if joint is None:
        return []
    many = [joint] if isinstance(joint, JointPrior) else list(joint)
    return [jp for jp in many if len(jp)]


def huber_weights(r: FloatArray, n_meas: int, k: float | None) -> FloatArray:
    """IRLS weights of the Huber loss on the measurement rows (priors keep weight 1)."""
    w = np.ones(len(r))
    if k is not None and n_meas:
        a = np.abs(r[:n_meas])
        w[:n_meas] = np.where(a <= k, 1.0, k / np.maximum(a, 1e-300))
    return w


def robust_cost(r: FloatArray, n_meas: int, k: float | None) -> float:
    """Half the sum of squares, or of the Huber loss on measurement rows."""
    if k is None or n_meas == 0:
        return 0.5 * float(r @ r)
    a = np.abs(r[:n_meas])
    rho = np.where(a <= k, 0.5 * a * a, k * a - 0.5 * k * k)
    rest = r[n_meas:]
    return float(rho.sum()) + 0.5 * float(rest @ rest)


#: Largest dense normal-equations product ``rows * n_var^2`` (multiply-adds) formed densely;
#: beyond it the sparse product is faster (it costs ~25 per row instead of n_var^2).
DENSE_PRODUCT_LIMIT = 10_000_000


def normal_equations(
    r: FloatArray,
    rows: IntArray,
    cols: IntArray,
    vals: FloatArray,
    n_var: int,
    w: FloatArray,
    dense: bool,
    pattern: Pattern | None = None,
) -> tuple[FloatArray | sp.csc_matrix, FloatArray]:
    """``H = J^T diag(w) J`` and ``g = J^T diag(w) r``; ``dense``: ``H`` as a dense array.

    A small product (``rows * n_var^2`` at most :data:`DENSE_PRODUCT_LIMIT`) is formed
    densely; larger ones as a sparse product (a reading's rows have at most five nonzeros,
    so ~25 operations per row where the dense product costs ``n_var^2``), densified if
    ``dense``. With the problem's ``pattern`` (same ``rows, cols``) the sparse Jacobian is
    laid out from its cached CSR structure instead of being converted from triplets (same
    matrix).
    """
    sw = np.sqrt(w)
    v = vals * sw[rows]
    rw = r * sw
    if dense and len(r) * n_var * n_var <= DENSE_PRODUCT_LIMIT:
        J = np.zeros((len(r), n_var))
        J[rows, cols] = v
        return J.T @ J, J.T @ rw
    if pattern is not None and pattern.order is not None:
        Js = sp.csr_matrix(
            (v[pattern.order], pattern.indices, pattern.indptr), shape=(len(r), n_var)
        )
        Js.has_canonical_format = True
    else:
        Js = sp.csr_matrix((v, (rows, cols)), shape=(len(r), n_var))
    if dense:
        return np.asarray((Js.T @ Js).toarray()), np.asarray(Js.T @ rw)
    H = (Js.T @ Js).tocsc()
    return H, Js.T @ rw

