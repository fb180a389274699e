"""The cached sparsity pattern of the Jacobian gives the same numbers as indexing anew."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from tetherswarm.estimation.factors import (
    JointPrior,
    Layout,
    Pattern,
    huber_weights,
    linearize,
    linearize_pattern,
    normal_equations,
)
from tetherswarm.estimation.problem import prepare, split_priors
from tetherswarm.estimation.types import LocalizerParams

from .teams import grid_team


def _problem(n, seed):
    t = grid_team(n, rng=np.random.default_rng(seed))
    prep = prepare(t.measurements, n, t.world, t.sensing, None)
    m = len(prep.part)
    free = np.ones(m, dtype=bool)
    free[prep.home] = False
    fidx = np.flatnonzero(free)
    pri, _, _, _ = split_priors(t.prior, prep.part, fidx, None, LocalizerParams())
    # A joint prior over a few poses (a random SPD square-root information).
    rng = np.random.default_rng(seed + 1)
    jp = fidx[:4]
    A = rng.normal(size=(12, 12))
    joint = JointPrior(jp, np.full(4, -1), t.prior.X_GM[prep.part][jp], A + 12 * np.eye(12))
    layout = Layout.create(free, np.zeros(len(prep.landmarks), dtype=bool))
    X = t.prior.X_GM[prep.part].copy()
    X[prep.home] = 0.0
    return X, np.zeros((0, 2)), prep.graph, pri, layout, joint


def _same(a, b):
    if sp.issparse(a):
        a, b = a.tocsr(), b.tocsr()
        a.sort_indices()
        b.sort_indices()
        return (
            np.array_equal(a.indptr, b.indptr)
            and np.array_equal(a.indices, b.indices)
            and np.array_equal(a.data, b.data)
        )
    return np.array_equal(a, b)


def test_pattern_gives_bit_identical_normal_equations_at_another_point():
    for n, dense in ((30, True), (150, False)):
        X, Q, graph, pri, layout, joint = _problem(n, seed=n)
        _, _, _, pattern = linearize_pattern(X, Q, graph, pri, layout, joint=joint)
        # Linearize elsewhere: the pattern of the first point serves every later one.
        X2 = X + np.random.default_rng(7).normal(size=X.shape) * np.array([5.0, 5.0, 0.05])
        r, rows, cols, vals, nm = linearize(X2, Q, graph, pri, layout, joint=joint)
        rp, rows_p, cols_p, vals_p, nm_p = linearize(
            X2, Q, graph, pri, layout, joint=joint, pattern=pattern
        )
        assert nm == nm_p and np.array_equal(r, rp) and np.array_equal(vals, vals_p)
        assert np.array_equal(rows, rows_p) and np.array_equal(cols, cols_p)
        w = huber_weights(r, nm, 1.5)
        H, g = normal_equations(r, rows, cols, vals, layout.n_var, w, dense)
        Hp, gp = normal_equations(r, rows, cols, vals, layout.n_var, w, dense, pattern)
        assert _same(H, Hp) and np.array_equal(g, gp)


def test_duplicated_triplets_fall_back_to_summing_them():
    rows = np.array([0, 0, 1, 1], dtype=np.int64)
    cols = np.array([1, 1, 0, 2], dtype=np.int64)
    pattern = Pattern.create(rows, cols, np.ones(4, dtype=bool), 2, 3)
    assert pattern.order is None
    r = np.array([1.0, 2.0])
    vals = np.array([1.0, 2.0, 3.0, 4.0])
    H, g = normal_equations(r, rows, cols, vals, 3, np.ones(2), False, pattern)
    J = np.array([[0.0, 3.0, 0.0], [3.0, 0.0, 4.0]])
    assert np.array_equal(H.toarray(), J.T @ J) and np.array_equal(g, J.T @ r)
