"""One sparse Levenberg-Marquardt solver, with marginal covariances, for the factors.

:func:`solve` minimises the whitened cost of :mod:`tetherswarm.estimation.factors` by
Levenberg-Marquardt on the normal equations: dense linear algebra for small problems
(:data:`DENSE_LIMIT` unknowns), otherwise a banded Cholesky after reverse Cuthill-McKee
(:class:`BandSystem`) or, for bands too wide for it (teams of several thousand), a
supernodal Cholesky in nested-dissection order (:mod:`tetherswarm.estimation.supernodal`,
its ordering computed once per problem) — not scipy's ``least_squares``, whose default lsmr
tolerances stop early on 1,000-pose problems. Start poses of motion priors coupled to
nothing else are eliminated block by block in every step (a Schur complement).
:func:`marginal_blocks` gives the marginal covariances, the 3x3 diagonal blocks of the
inverse information, by a selected inversion (Takahashi) on the banded or the supernodal
factor; :func:`factor_solve` solves one SPD system.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import cho_solve_banded, cholesky_banded, solve_triangular
from scipy.sparse.csgraph import reverse_cuthill_mckee
from scipy.sparse.linalg import splu

from tetherswarm.estimation.factors import (
    GaussPrior,
    Graph,
    JointPrior,
    Layout,
    MotionPrior,
    huber_weights,
    linearize,
    linearize_pattern,
    normal_equations,
    robust_cost,
)
from tetherswarm.estimation.supernodal import Factor, Symbolic
from tetherswarm.geometry.se2 import wrap_angle

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Problems with at most this many unknowns are solved with dense linear algebra (faster).
DENSE_LIMIT = 240
#: Memory budget (number of doubles) of one block of right-hand sides in marginal_blocks.
_RHS_BUDGET = 4_000_000
#: Work budget ``n w^2`` of the banded selected inversion in marginal_blocks.
_BAND_BUDGET = 4e9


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



#: Largest band ``n_var * (bandwidth + 1)`` [doubles] an LM step factors as a band (~160 MB).
_STEP_BAND_BUDGET = 20_000_000


class BandSystem:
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


def factor_solve(A: FloatArray | sp.csc_matrix, b: FloatArray) -> FloatArray:
    """``A^-1 b`` for a symmetric positive definite ``A``.

    Dense, or sparse: banded Cholesky after reverse Cuthill-McKee (SuperLU if the band is too
    wide or the Cholesky fails).
    """
    if isinstance(A, np.ndarray):
        return np.asarray(np.linalg.solve(A, b), dtype=float)
    band = BandSystem(A)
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


class _Supernodal:
    """The supernodal Cholesky of the LM steps whose band is too wide, ordered once.

    ``groups`` are the columns of one unknown (a pose, a point), kept together by the
    ordering; the pattern of ``H`` is the same at every iteration, so is the ordering.
    """

    def __init__(self, groups: IntArray) -> None:
        self.groups = groups
        self.symbolic: Symbolic | None = None
        #: Whether the band of this pattern is known to exceed the budget (then the LM
        #: steps skip building it again).
        self.band_too_wide = False

    def solve(self, H: sp.csc_matrix, g: FloatArray, shift: FloatArray) -> FloatArray:
        if self.symbolic is None or self.symbolic.n != H.shape[0]:
            self.symbolic = Symbolic.analyse(H, self.groups)
        return Factor(H, self.symbolic, shift).solve(g)


def _sparse_step(
    H: sp.csc_matrix, g: FloatArray, shift: FloatArray, band: BandSystem | None,
    chol: _Supernodal | None = None,
) -> FloatArray:  # fmt: skip
    """``(H + diag(shift))^-1 g``: banded Cholesky, or the supernodal one if the band is wide.

    The supernodal Cholesky is ``chol``; sparse LU if neither is numerically positive definite.
    """
    if band is not None and band.ok:
        try:
            return band.solve(g, shift)
        except np.linalg.LinAlgError:
            pass  # not numerically positive definite: let the LU decide
    elif chol is not None:
        try:
            return chol.solve(H, g, shift)
        except np.linalg.LinAlgError:
            pass
    return _lu_solve((H + sp.diags(shift, format="csc")).tocsc(), g)


def _column_groups(layout: Layout, k: int) -> IntArray:
    """Group the columns of each pose, point and start pose among the first ``k`` columns."""
    parts = [layout.pose_cols, layout.start_cols]
    if len(layout.point_cols):
        parts.append(np.pad(layout.point_cols, ((0, 0), (0, 1)), constant_values=-1))
    g = np.vstack([np.asarray(p, dtype=np.int64).reshape(-1, 3) for p in parts])
    g = np.where(g < k, g, -1)
    return g[(g >= 0).any(axis=1)]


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
    joint: JointPrior | Sequence[JointPrior] | None = None,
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
    joint : JointPrior or sequence of JointPrior, optional
        A Gaussian over several poses (and start poses) at once, or several such.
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
    # The Jacobian's sparsity depends on the factors only: index it once, then only values.
    r, vals, nm, pattern = linearize_pattern(X, Q, graph, prior, layout, motion, S, joint)
    rows, cols = pattern.rows, pattern.cols
    cost = robust_cost(r, nm, k)
    if n_var == 0:
        empty = np.zeros((0, 0))
        return Solution(X, Q, empty, cost, 0, True, S)
    lam = 1e-6
    converged = False
    it = 0
    perm: IntArray | None = None
    private = motion is not None and layout.n_private > 0
    chol = None if dense else _Supernodal(
        _column_groups(layout, n_var - 3 * layout.n_private if private else n_var)
    )
    H, g = normal_equations(
        r, rows, cols, vals, n_var, huber_weights(r, nm, k), dense, pattern
    )
    while it < max_iterations:
        it += 1
        if dense:
            dH = np.diag(H).copy()
        else:
            dH = H.diagonal()
        dH = np.maximum(dH, 1e-12 * max(float(dH.max()), 1.0))
        band = None
        red = _Reduced(H, g, layout, motion) if motion is not None and private else None
        if not dense and red is None and not (chol is not None and chol.band_too_wide):
            band = BandSystem(H, perm)
            perm = band.perm  # the pattern is the same at every iteration
            if chol is not None:
                chol.band_too_wide = not band.ok
        accepted = False
        for _ in range(12):
            if red is not None:
                Hr, gr, Ci = red.system(lam * dH)
                shift = lam * dH[: red.k]
                if isinstance(Hr, np.ndarray):
                    dk = -factor_solve(Hr + np.diag(shift), gr)
                else:
                    if chol is None or not chol.band_too_wide:
                        band = BandSystem(Hr, perm)
                        perm = band.perm
                        if chol is not None:
                            chol.band_too_wide = not band.ok
                    dk = -_sparse_step(Hr, gr, shift, band, chol)
                delta = red.back(dk, Ci)
            elif dense:
                delta = -factor_solve(H + np.diag(lam * dH), g)
            else:
                delta = -_sparse_step(H, g, lam * dH, band, chol)
            Xn, Qn, Sn = _apply(X, Q, S, delta, layout)
            rn, _, _, vals_n, _ = linearize(
                Xn, Qn, graph, prior, layout, motion, Sn, joint, pattern
            )
            cost_n = robust_cost(rn, nm, k)
            if np.isfinite(cost_n) and cost_n <= cost:
                accepted = True
                break
            lam *= 10.0
        if not accepted:
            converged = True  # no descent direction left: at a (numerical) minimum
            break
        decrease = cost - cost_n
        X, Q, S, r, vals, cost = Xn, Qn, Sn, rn, vals_n, cost_n
        lam = max(lam * 0.1, 1e-9)
        H, g = normal_equations(
            r, rows, cols, vals, n_var, huber_weights(r, nm, k), dense, pattern
        )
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
    bandwidth ``w``. Bands beyond the budget (teams of several thousand: ``w`` grows as the
    square root of the team) use the same recurrence on a supernodal factor in
    nested-dissection order instead (:meth:`~tetherswarm.estimation.supernodal.Factor.
    diagonal_blocks`), whose blocks of ``cols`` the ordering keeps together; if that factor
    is not numerically positive definite, the blocks come from solves with the block unit
    vectors from one sparse LU.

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
    try:
        factor = Factor(info, Symbolic.analyse(info, cols))
    except np.linalg.LinAlgError:
        return _marginal_blocks_by_solves(info, cols)
    return factor.diagonal_blocks(cols)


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

