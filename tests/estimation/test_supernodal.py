"""The supernodal Cholesky and its selected inverse against dense linear algebra."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from tetherswarm.estimation import solver
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.supernodal import Factor, Symbolic
from tetherswarm.estimation.types import LocalizerParams

from .teams import grid_team


def geometric_information(m: int, *, rng: np.random.Generator) -> np.ndarray:
    """SPD ``(3m, 3m)``: random 3x6 factors between members within 120 of each other."""
    p = rng.uniform(0.0, 1000.0, (m, 2))
    D = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1))
    H = 0.1 * np.eye(3 * m)
    for i, j in zip(*np.nonzero(np.triu((D < 120.0) & (D > 0.0))), strict=True):
        J = rng.normal(size=(2, 6))
        idx = np.r_[3 * i : 3 * i + 3, 3 * j : 3 * j + 3]
        H[np.ix_(idx, idx)] += J.T @ J
    return H


def test_factor_solves_and_gives_the_diagonal_blocks_of_the_inverse():
    rng = np.random.default_rng(1)
    H = geometric_information(300, rng=rng)
    Hs = sp.csc_matrix(H)
    groups = np.arange(len(H)).reshape(-1, 3)
    sym = Symbolic.analyse(Hs, groups)
    assert sym.n_supernodes > 5  # dissected, not one dense front
    assert sorted(sym.perm.tolist()) == list(range(len(H)))
    f = Factor(Hs, sym)
    b = rng.normal(size=(len(H), 2))
    assert np.allclose(H @ f.solve(b), b, rtol=0, atol=1e-9 * np.abs(b).max())
    cols = groups.copy()
    cols[7, 1] = -1  # a fixed coordinate: zero row and column in its block
    blocks = f.diagonal_blocks(cols)
    Hinv = np.linalg.inv(H)
    v = cols >= 0
    want = Hinv[np.where(v, cols, 0)[:, :, None], np.where(v, cols, 0)[:, None, :]]
    want *= v[:, :, None] & v[:, None, :]
    assert np.allclose(blocks, want, rtol=0, atol=1e-10 * np.abs(want).max())
    assert np.all(blocks[7, 1] == 0.0) and np.all(blocks[7, :, 1] == 0.0)


def test_factor_of_a_shifted_matrix_and_an_indefinite_one():
    rng = np.random.default_rng(2)
    H = geometric_information(120, rng=rng)
    Hs = sp.csc_matrix(H)
    sym = Symbolic.analyse(Hs, np.arange(len(H)).reshape(-1, 3))
    shift = rng.uniform(0.0, 2.0, len(H))
    b = rng.normal(size=len(H))
    x = Factor(Hs, sym, shift).solve(b)
    assert np.allclose((H + np.diag(shift)) @ x, b, atol=1e-9)
    with pytest.raises(np.linalg.LinAlgError):
        Factor(Hs, sym, np.full(len(H), -2.0 * np.abs(np.diag(H)).max()))


def test_marginal_blocks_beyond_the_band_budget_equal_the_banded_ones(monkeypatch):
    team = grid_team(150, rng=np.random.default_rng(3))
    captured = {}

    def keep(info, cols):
        captured["args"] = (info, cols)
        return np.zeros((len(cols), 3, 3))

    import tetherswarm.estimation.joint as joint

    monkeypatch.setattr(joint, "marginal_blocks", keep)
    localize(team.measurements, team.prior, team.world, team.sensing,
             LocalizerParams(method="joint"))  # fmt: skip
    info, cols = captured["args"]
    assert sp.issparse(info)
    banded = solver.marginal_blocks(info, cols)
    monkeypatch.setattr(solver, "_BAND_BUDGET", 0.0)
    supernodal = solver.marginal_blocks(info, cols)
    assert np.allclose(supernodal, banded, rtol=0, atol=1e-9 * np.abs(banded).max())


def test_lm_steps_beyond_the_band_budget_reach_the_same_optimum(monkeypatch):
    team = grid_team(150, rng=np.random.default_rng(4))
    lp = LocalizerParams(method="joint")
    a = localize(team.measurements, team.prior, team.world, team.sensing, lp)
    monkeypatch.setattr(solver, "_STEP_BAND_BUDGET", 0)
    monkeypatch.setattr(solver, "_BAND_BUDGET", 0.0)
    b = localize(team.measurements, team.prior, team.world, team.sensing, lp)
    assert np.allclose(a.X_GM, b.X_GM, rtol=0, atol=1e-6)
    assert np.allclose(a.cov, b.cov, rtol=1e-6, atol=1e-12)
    assert abs(a.cost - b.cost) <= 1e-9 * a.cost


def test_permuted_pattern_by_gather_equals_fancy_indexing():
    rng = np.random.default_rng(5)
    H = sp.csc_matrix(geometric_information(80, rng=rng))
    sym = Symbolic.analyse(H, np.arange(H.shape[0]).reshape(-1, 3))
    for scale in (1.0, 3.0):  # the second call gathers from the cached pattern
        A = H * scale
        got = sym.permuted(A)
        want = sp.csc_matrix(A[sym.perm][:, sym.perm])
        want.sort_indices()
        assert np.array_equal(got.indptr, want.indptr)
        assert np.array_equal(got.indices, want.indices)
        assert np.array_equal(got.data, want.data)
