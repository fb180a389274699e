"""A supernodal sparse Cholesky factor with nested-dissection ordering, and its selected inverse.

The information matrix of a team spread in the plane is the matrix of a geometric graph:
every member is coupled to the members within sensing range. Ordered by reverse
Cuthill-McKee, its band grows as the square root of the team, so a banded Cholesky costs
``O(n^2)`` and its band ``O(n^1.5)`` memory (3,000 members: minutes; 10,000: over the
budget). Nested dissection orders the members of a separator (a level set of a
breadth-first search across the team, one sensing range wide) after the two halves it
separates, recursively; the factor then only fills within the separators' fronts
(``O(n^1.5)`` work, ``O(n log n)`` memory for a planar team).

:class:`Symbolic` holds the ordering and the structure (which depend on the sparsity
pattern only, so an LM solve computes them once); :class:`Factor` is the numeric factor
``H[p][:, p] = L L^T`` computed front by front (multifrontal, dense BLAS-3 per supernode,
fronts kept as lower triangles),
with :meth:`Factor.solve` and :meth:`Factor.diagonal_blocks`, the diagonal blocks of
``H^-1`` by the Takahashi recurrence on the factor's own structure:
``Z_SJ = -Z_SS L_SJ L_JJ^-1``, ``Z_JJ = (L_JJ L_JJ^T)^-1 - (L_SJ L_JJ^-1)^T Z_SJ``, where
``S`` is the structure below supernode ``J``; ``Z_SS`` lies in the structure of ``J``'s
ancestors, so only the entries of ``H^-1`` on the factor's structure are ever formed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.linalg.blas import dsyrk
from scipy.linalg.lapack import dpotrf, dtrtrs
from scipy.sparse.csgraph import connected_components, shortest_path

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Parts of at most this many nodes (members) are not dissected further: one dense front.
LEAF_NODES = 24


def _nodes(n: int, groups: IntArray) -> tuple[IntArray, int]:
    """Node of each column: the rows of ``groups`` (columns ``-1`` ignored), else singletons."""
    node = np.full(n, -1, dtype=np.int64)
    g = np.asarray(groups, dtype=np.int64).reshape(len(groups), -1) if len(groups) else None
    k = 0
    if g is not None:
        ok = g >= 0
        rows = np.flatnonzero(ok.any(axis=1))
        ids = np.broadcast_to(np.arange(len(rows))[:, None], (len(rows), g.shape[1]))
        sel = ok[rows]
        node[g[rows][sel]] = ids[sel]
        k = len(rows)
    rest = np.flatnonzero(node < 0)
    node[rest] = k + np.arange(len(rest))
    return node, k + len(rest)


def _dissect(A: sp.csr_matrix, idx: IntArray, out: list[IntArray]) -> None:
    """Append the supernodes (node arrays) of ``idx`` to ``out``, separators last."""
    if len(idx) <= LEAF_NODES:
        out.append(idx)
        return
    sub = A[idx][:, idx]
    n_comp, labels = connected_components(sub, directed=False)
    if n_comp > 1:
        for c in range(n_comp):
            _dissect(A, idx[labels == c], out)
        return
    # Level sets of a breadth-first search from a pseudo-peripheral node.
    d = shortest_path(sub, unweighted=True, indices=0, directed=False)
    u = int(np.argmax(d))
    d = shortest_path(sub, unweighted=True, indices=u, directed=False).astype(np.int64)
    depth = int(d.max())
    if depth < 2:
        out.append(idx)  # too dense to dissect: one front
        return
    count = np.bincount(d, minlength=depth + 1)
    below = np.cumsum(count) - count  # nodes before each level
    above = len(idx) - below - count
    ok = (np.arange(depth + 1) > 0) & (np.arange(depth + 1) < depth)
    balanced = ok & (np.minimum(below, above) >= 0.25 * len(idx))
    cand = np.flatnonzero(balanced) if balanced.any() else np.flatnonzero(ok)
    if len(cand) == 0:
        out.append(idx)
        return
    level = int(cand[np.argmin(count[cand])])
    _dissect(A, idx[d < level], out)
    _dissect(A, idx[d > level], out)
    out.append(idx[d == level])


@dataclass(frozen=True, eq=False)
class Symbolic:
    """Ordering and supernodal structure of an SPD sparsity pattern.

    ``perm[i]`` is the original column at position ``i``; supernode ``s`` is the positions
    ``start[s]:start[s+1]``, ``below[s]`` the sorted positions of its structure below itself,
    ``children[s]`` the supernodes whose fronts update it. Children precede parents.
    """

    n: int
    perm: IntArray
    iperm: IntArray
    start: IntArray
    below: list[IntArray]
    children: list[list[int]]
    #: The last pattern permuted (:meth:`permuted`): its indptr, indices, and the gather.
    _cache: list[IntArray] = field(default_factory=list, repr=False)

    @staticmethod
    def analyse(H: sp.spmatrix, groups: ArrayLike | None = None) -> Symbolic:
        """Nested-dissection ordering and structure of ``H``.

        ``groups (g, b)``: columns kept together (a member's pose); ``-1`` entries ignored.
        """
        Hc = sp.csc_matrix(H)
        n = Hc.shape[0]
        node, k = _nodes(n, np.zeros((0, 1), np.int64) if groups is None else np.asarray(groups))
        P = sp.csr_matrix((np.ones(n), (np.arange(n), node)), shape=(n, k))
        pat = sp.csc_matrix((np.ones(len(Hc.data)), Hc.indices, Hc.indptr), shape=Hc.shape)
        A = sp.csr_matrix(P.T @ pat @ P)
        A.setdiag(0)
        A.eliminate_zeros()
        snodes: list[IntArray] = []
        _dissect(A, np.arange(k, dtype=np.int64), snodes)
        # Columns of each node in their original order, nodes in supernode order.
        col_order = np.argsort(node, kind="stable")
        first = np.searchsorted(node[col_order], np.arange(k + 1))
        perm_parts = []
        start: list[int] = [0]
        for nodes in snodes:
            cols = np.concatenate([col_order[first[v] : first[v + 1]] for v in nodes])
            perm_parts.append(cols)
            start.append(start[-1] + len(cols))
        perm = np.concatenate(perm_parts).astype(np.int64)
        iperm = np.empty(n, dtype=np.int64)
        iperm[perm] = np.arange(n)
        start_a = np.asarray(start, dtype=np.int64)
        Hp = sp.csc_matrix(Hc[perm][:, perm])
        owner = np.repeat(np.arange(len(snodes)), np.diff(start_a))
        below: list[IntArray] = []
        children: list[list[int]] = [[] for _ in snodes]
        for s in range(len(snodes)):
            j0, j1 = int(start_a[s]), int(start_a[s + 1])
            r = Hp.indices[Hp.indptr[j0] : Hp.indptr[j1]]
            parts = [r[r >= j1]] + [below[c][below[c] >= j1] for c in children[s]]
            b = np.unique(np.concatenate(parts)).astype(np.int64)
            below.append(b)
            if len(b):
                children[int(owner[b[0]])].append(s)
        return Symbolic(n, perm, iperm, start_a, below, children)

    def permuted(self, H: sp.spmatrix) -> sp.csc_matrix:
        """``H[perm][:, perm]`` as sorted CSC; for the pattern seen last, by one gather."""
        Hc = sp.csc_matrix(H)
        cache = self._cache
        if cache and np.array_equal(cache[0], Hc.indptr) and np.array_equal(cache[1], Hc.indices):
            _, _, gather, indptr, indices = cache
        else:
            tag = sp.csc_matrix((np.arange(1.0, Hc.nnz + 1.0), Hc.indices, Hc.indptr),
                                shape=Hc.shape)  # fmt: skip
            tp = sp.csc_matrix(tag[self.perm][:, self.perm])
            tp.sort_indices()
            gather = tp.data.astype(np.int64) - 1  # (1-based: no entry is an explicit zero)
            indptr, indices = tp.indptr.copy(), tp.indices.copy()
            cache[:] = [Hc.indptr.copy(), Hc.indices.copy(), gather, indptr, indices]
        return sp.csc_matrix((Hc.data[gather], indices, indptr), shape=Hc.shape)

    @property
    def n_supernodes(self) -> int:
        """Number of supernodes (dense fronts)."""
        return len(self.below)

    def factor_nnz(self) -> int:
        """Count the stored entries of ``L`` (supernode by supernode, dense)."""
        w = np.diff(self.start)
        return int(sum(int(w[s]) * (int(w[s]) + len(self.below[s])) for s in range(len(w))))


def _trsolve(L: FloatArray, b: FloatArray, trans: int = 0) -> FloatArray:
    """Solve ``L x = b`` (``trans`` 1: ``L^T x = b``) for lower triangular ``L``.

    By LAPACK ``trtrs`` as ``scipy.linalg.solve_triangular`` calls it (same results), without
    its per-call checks.
    """
    if L.flags.f_contiguous:
        x, info = dtrtrs(L, b, lower=1, trans=trans)
    else:  # the transposed system: trtrs expects Fortran order
        x, info = dtrtrs(L.T, b, lower=0, trans=1 - trans)
    if info != 0:
        raise np.linalg.LinAlgError(f"triangular solve: singular at {info - 1}")
    return np.asarray(x)


class Factor:
    """Numeric supernodal Cholesky ``H[p][:, p] = L L^T`` of ``H + diag(shift)``.

    ``H`` has the pattern of ``symbolic``; raises ``numpy.linalg.LinAlgError`` if
    ``H + diag(shift)`` is not positive definite.
    """

    def __init__(self, H: sp.spmatrix, symbolic: Symbolic, shift: FloatArray | None = None) -> None:
        sym = symbolic
        self.sym = sym
        Hp = sym.permuted(H)
        diag_shift = None if shift is None else np.asarray(shift, dtype=float)[sym.perm]
        pos = np.zeros(sym.n, dtype=np.int64)
        self.L: list[FloatArray] = []
        update: dict[int, FloatArray] = {}
        for s in range(sym.n_supernodes):
            j0, j1 = int(sym.start[s]), int(sym.start[s + 1])
            nj = j1 - j0
            b = sym.below[s]
            rows = np.concatenate([np.arange(j0, j1), b])
            r = len(rows)
            pos[rows] = np.arange(r)
            F = np.zeros((r, r))
            lo, hi = Hp.indptr[j0], Hp.indptr[j1]
            ri = Hp.indices[lo:hi]
            ci = np.repeat(np.arange(nj), np.diff(Hp.indptr[j0 : j1 + 1]))
            keep = ri >= j0
            F[pos[ri[keep]], ci[keep]] = Hp.data[lo:hi][keep]
            if diag_shift is not None:
                F[np.arange(nj), np.arange(nj)] += diag_shift[j0:j1]
            flat = F.reshape(-1)
            for c in sym.children[s]:
                pc = pos[sym.below[c]]
                flat[(pc[:, None] * r + pc[None, :]).reshape(-1)] += update.pop(c).reshape(-1)
            # LAPACK and BLAS directly (the routines scipy.linalg's cholesky and
            # solve_triangular call, without their per-call checks: hundreds of fronts).
            L_JJ, info = dpotrf(F[:nj, :nj], lower=1, clean=1)
            if info != 0:
                raise np.linalg.LinAlgError(f"supernode {s}: not positive definite ({info})")
            if len(b):
                L_SJ = _trsolve(L_JJ, F[nj:, :nj].T).T
                # Only the lower triangle of a front is ever read (potrf, the block below).
                U = dsyrk(-1.0, L_SJ, beta=1.0, c=F[nj:, nj:], lower=1)
                update[s] = np.ascontiguousarray(U)
                self.L.append(np.vstack([L_JJ, L_SJ]))
            else:
                self.L.append(L_JJ)

    def solve(self, b: ArrayLike) -> FloatArray:
        """``H^-1 b`` for ``b (n,)`` or ``(n, k)``."""
        sym = self.sym
        x = np.array(np.asarray(b, dtype=float)[sym.perm], dtype=float)
        for s in range(sym.n_supernodes):
            j0, j1 = int(sym.start[s]), int(sym.start[s + 1])
            nj = j1 - j0
            L = self.L[s]
            x[j0:j1] = _trsolve(L[:nj], x[j0:j1])
            if len(sym.below[s]):
                x[sym.below[s]] -= L[nj:] @ x[j0:j1]
        for s in range(sym.n_supernodes - 1, -1, -1):
            j0, j1 = int(sym.start[s]), int(sym.start[s + 1])
            nj = j1 - j0
            L = self.L[s]
            if len(sym.below[s]):
                x[j0:j1] -= L[nj:].T @ x[sym.below[s]]
            x[j0:j1] = _trsolve(L[:nj], x[j0:j1], trans=1)
        out = np.empty_like(x)
        out[sym.perm] = x
        return out

    def diagonal_blocks(self, cols: ArrayLike) -> FloatArray:
        """Blocks ``(H^-1)[cols[i], cols[i]]`` ``(g, b, b)``; ``-1`` columns give zeros.

        The columns of one block must be kept together by the ordering (one row of the
        ``groups`` of :meth:`Symbolic.analyse`).
        """
        sym = self.sym
        c = np.asarray(cols, dtype=np.int64)
        g, bb = c.shape
        valid = c >= 0
        q = np.where(valid, sym.iperm[np.where(valid, c, 0)], 0)
        owner = np.repeat(np.arange(sym.n_supernodes), np.diff(sym.start))
        own = owner[q]
        first = np.where(valid, own, -1).max(axis=1)
        if np.any(valid & (own != first[:, None])):
            raise ValueError("diagonal_blocks: a block's columns lie in different supernodes")
        Z: list[FloatArray | None] = [None] * sym.n_supernodes
        out = np.zeros((g, bb, bb))
        by_snode = np.argsort(first, kind="stable")
        bounds = np.searchsorted(first[by_snode], np.arange(sym.n_supernodes + 1))
        for s in range(sym.n_supernodes - 1, -1, -1):
            j0, j1 = int(sym.start[s]), int(sym.start[s + 1])
            nj = j1 - j0
            L = self.L[s]
            b = sym.below[s]
            L_inv = _trsolve(L[:nj], np.eye(nj))
            Z_JJ = L_inv.T @ L_inv
            if len(b):
                B = L[nj:] @ L_inv
                Z_SJ = -(self._gather(Z, b, owner) @ B)
                Z_JJ -= B.T @ Z_SJ
                Z_JJ = 0.5 * (Z_JJ + Z_JJ.T)
                Z[s] = np.vstack([Z_JJ, Z_SJ])
            else:
                Z_JJ = 0.5 * (Z_JJ + Z_JJ.T)
                Z[s] = Z_JJ
            mine = by_snode[bounds[s] : bounds[s + 1]]
            if len(mine):
                lq = np.where(valid[mine], q[mine] - j0, 0)
                blk = Z_JJ[lq[:, :, None], lq[:, None, :]]
                vm = valid[mine]
                out[mine] = blk * (vm[:, :, None] & vm[:, None, :])
        return out

    def _gather(self, Z: list[FloatArray | None], b: IntArray, owner: IntArray) -> FloatArray:
        """``Z[b, b]`` from the stored columns of the supernodes that own ``b``."""
        sym = self.sym
        m = len(b)
        out = np.empty((m, m))
        ob = owner[b]
        cut = np.flatnonzero(np.diff(ob)) + 1
        edges = np.concatenate([[0], cut, [m]])
        for a0, a1 in itertools.pairwise(edges):
            k = int(ob[a0])
            k0, k1 = int(sym.start[k]), int(sym.start[k + 1])
            Zk = Z[k]
            assert Zk is not None
            rows_k = np.concatenate([np.arange(k0, k1), sym.below[k]])
            ri = np.searchsorted(rows_k, b[a0:])
            blk = Zk[ri][:, b[a0:a1] - k0]  # rows b[a0:], columns b[a0:a1]
            out[a0:, a0:a1] = blk
            out[a0:a1, a1:] = blk[a1 - a0 :].T
        return out
