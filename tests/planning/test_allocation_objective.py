"""Eq. (4) recomputed from the allocation's waypoints, and the last switch exact given them.

A sensor's travel (eq. 4) is the sum of its legs between consecutive waypoints (eq. 5), all
of them, riders included: a sensor that already travelled far must not be sent far again.
Both are computed here from the waypoints alone, by brute force over the assignments of the
last switch, independently of the allocator's own bookkeeping.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tetherswarm.planning.allocation import Stage, allocate_exact


def euclid(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.hypot(A[:, None, 0] - B[None, :, 0], A[:, None, 1] - B[None, :, 1])


@pytest.mark.parametrize("seed", range(30))
def test_eq4_is_the_longest_total_travel_and_the_last_switch_minimises_it(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_S = int(rng.integers(3, 7))
    stages = [
        Stage(rng.uniform(-400, 400, size=(int(rng.integers(1, n_S)), 2)),
              rng.uniform(-400, 400, 2), keep_order=False)
        for _ in range(2)
    ]  # fmt: skip
    p_start = rng.uniform(-50, 50, size=(n_S, 2))
    alloc = allocate_exact(stages, p_start, range(n_S), euclid)
    W = alloc.waypoints  # (n_S, 3, 2)
    legs = np.hypot(*np.diff(W, axis=1).transpose(2, 0, 1))  # (n_S, 2)
    travel = legs.sum(axis=1)
    assert alloc.objective == pytest.approx(travel.max(), rel=1e-12)
    # Given where the first switch left the sensors, no assignment of the second is better.
    acc = legs[:, 0]
    nodes, rider = stages[1].p_GN, stages[1].p_rider
    targets = np.vstack([nodes, np.repeat(rider[None], n_S - len(nodes), axis=0)])
    cost = acc[:, None] + euclid(W[:, 1], targets)
    best = min(cost[list(p), np.arange(n_S)].max() for p in itertools.permutations(range(n_S)))
    assert alloc.objective == pytest.approx(best, rel=1e-12)
