"""Outer loop: DP and Tabu against brute force over all connectivity sequences."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tetherswarm.planning.connectivity import (
    Unreachable,
    sequence_objective,
    solve_exact,
    solve_tabu,
)


def _random_table(rng: np.random.Generator, n: int, K: int) -> np.ndarray:
    cost = rng.integers(1, 6, size=(n + 1, K)).astype(float)  # small integers: many ties
    cost[rng.random(cost.shape) < 0.35] = np.inf
    return cost


def _brute(cost: np.ndarray, k0: int):
    n, K = cost.shape[0] - 1, cost.shape[1]
    best = (np.inf, np.inf)
    for seq in itertools.product(range(K), repeat=n):
        obj = sequence_objective(cost, k0, np.array(seq))
        if np.isfinite(obj[0]) and obj < best:
            best = obj
    return best


@pytest.mark.parametrize("seed", range(60))
def test_dp_and_tabu_match_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, K = int(rng.integers(1, 6)), int(rng.integers(1, 4))
    cost = _random_table(rng, n, K)
    k0 = int(rng.integers(K))
    brute = _brute(cost, k0)
    dp = solve_exact(cost, k0)
    tabu = solve_tabu(cost, k0, rng=np.random.default_rng(seed))
    if not np.isfinite(brute[0]):
        assert isinstance(dp, Unreachable) and isinstance(tabu, Unreachable)
        return
    assert sequence_objective(cost, k0, dp) == (pytest.approx(brute[0]), brute[1])
    assert sequence_objective(cost, k0, tabu) == (pytest.approx(brute[0]), brute[1])


def test_a_switch_needs_a_feasible_intermediate_tether() -> None:
    # L1 is far cheaper at rows 2-3, but its intermediate tether from row 1 is infeasible
    # and from row 2 feasible: the switch must wait until row 3.
    inf = np.inf
    cost = np.array([[1.0, inf], [1.0, inf], [5.0, 1.0], [5.0, 1.0]])
    assert solve_exact(cost, 0).tolist() == [0, 0, 1]


def test_unreachable_reports_the_first_dead_row() -> None:
    inf = np.inf
    cost = np.array([[1.0, inf], [1.0, inf], [inf, 2.0], [1.0, 1.0]])
    out = solve_exact(cost, 0)
    assert out == Unreachable(row=2, finals_feasible=True)
    cost[2] = inf
    assert solve_exact(cost, 0) == Unreachable(row=2, finals_feasible=False)
