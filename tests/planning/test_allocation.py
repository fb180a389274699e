"""Allocation: exact bottleneck assignment against brute force; the GA never beats it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tetherswarm.planning.allocation import (
    Stage,
    allocate_exact,
    allocate_ga,
    bottleneck_assignment,
    run_allocation,
)


def euclid(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.hypot(A[:, None, 0] - B[None, :, 0], A[:, None, 1] - B[None, :, 1])


@pytest.mark.parametrize("seed", range(40))
def test_bottleneck_assignment_equals_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 7))
    C = rng.integers(0, 8, size=(n, n)).astype(float)  # small integers: ties
    C[rng.random((n, n)) < 0.2] = np.inf
    col, b = bottleneck_assignment(C)
    best = (np.inf, np.inf)
    for perm in itertools.permutations(range(n)):
        vals = C[np.arange(n), perm]
        best = min(best, (vals.max(), vals.sum()))
    if not np.isfinite(best[0]):
        assert b == np.inf
        return
    assert sorted(col.tolist()) == list(range(n))
    vals = C[np.arange(n), col]
    assert (b, vals.max(), vals.sum()) == (best[0], best[0], best[1])


@pytest.mark.parametrize("seed", range(25))
def test_single_transition_equals_brute_force_over_permutations(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_S = int(rng.integers(2, 7))
    n_N = int(rng.integers(1, n_S + 1))
    p_start = rng.uniform(-300, 300, size=(n_S, 2))
    nodes = rng.uniform(-300, 300, size=(n_N, 2))
    rider = rng.uniform(-300, 300, size=2)
    alloc = allocate_exact([Stage(nodes, rider, keep_order=False)], p_start, range(n_S), euclid)
    targets = np.vstack([nodes, np.repeat(rider[None], n_S - n_N, axis=0)])
    legs = euclid(p_start, targets)
    brute = min(
        legs[list(perm), np.arange(n_S)].max() for perm in itertools.permutations(range(n_S))
    )
    assert alloc.objective == pytest.approx(brute, rel=1e-12)
    assert sorted(alloc.sensors[0]) == sorted(set(alloc.sensors[0]))  # one-to-one
    assert np.allclose(alloc.waypoints[list(alloc.sensors[0]), 1], nodes)
    ga = allocate_ga(
        [Stage(nodes, rider, keep_order=False)],
        p_start,
        range(n_S),
        euclid,
        rng=np.random.default_rng(seed),
        population=12,
        generations=8,
    )
    assert ga.objective >= alloc.objective - 1e-9


def _random_stages(rng: np.random.Generator, n_S: int, n_stages: int) -> list[Stage]:
    stages, point = [], 0
    for t in range(n_stages):
        n_N = int(rng.integers(1, n_S + 1))
        same = t > 0 and rng.random() < 0.5
        point = point if same else point + 1
        stages.append(Stage(rng.uniform(-400, 400, size=(n_N, 2)), rng.uniform(-400, 400, 2), same))
    return stages


@pytest.mark.parametrize("seed", range(6))
def test_ga_never_beats_exact_on_single_stages_and_never_loses_on_plans(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    stages = _random_stages(rng, 5, 5)
    start = np.zeros((5, 2))
    exact = allocate_exact(stages, start, range(5), euclid)
    ga = allocate_ga(
        stages,
        start,
        range(5),
        euclid,
        rng=np.random.default_rng(seed),
        population=16,
        generations=10,
    )
    assert ga.objective <= exact.objective + 1e-9  # seeded from exact, elitist
    for t, st in enumerate(stages):
        assert len(set(ga.sensors[t])) == len(st.p_GN)


def test_keep_order_keeps_node_sensors_and_extra_nodes_take_riders() -> None:
    nodes_a = np.array([[100.0, 0.0], [200.0, 0.0]])
    nodes_b = np.array([[100.0, 10.0], [200.0, 10.0], [300.0, 10.0]])
    stages = [
        Stage(nodes_a, np.array([200.0, 0.0]), False),
        Stage(nodes_b, np.array([300.0, 10.0]), True),
    ]
    alloc = allocate_exact(stages, np.zeros((4, 2)), range(4), euclid)
    assert alloc.sensors[1][:2] == alloc.sensors[0]
    riders = set(range(4)) - set(alloc.sensors[0])
    assert alloc.sensors[1][2] in riders
    # Riders stand at the stage's centroid; waypoint 0 is the start.
    for s in set(range(4)) - set(alloc.sensors[1]):
        assert np.allclose(alloc.waypoints[s, 2], [300.0, 10.0])
    assert np.allclose(alloc.waypoints[:, 0], 0.0)
    assert alloc.objective == pytest.approx(alloc.travel.max())


def test_unavailable_sensors_stay_put() -> None:
    start = np.array([[0.0, 0.0], [50.0, 0.0], [0.0, 50.0]])
    alloc = run_allocation(
        [Stage(np.array([[10.0, 0.0]]), np.array([0.0, 0.0]), False)], start, [0, 2], euclid
    )
    assert np.array_equal(alloc.waypoints[1], np.repeat(start[1:2], 2, axis=0))
    assert 1 not in alloc.sensors[0]


def _heuristic_space_brute_force(stages, n_S: int) -> float:
    """Eq. (4) minimised over every choice at the switch stages (keep-order stages fixed)."""
    sw = [t for t, st in enumerate(stages) if not (st.keep_order and t > 0)]
    perms = list(itertools.permutations(range(n_S)))
    best = np.inf
    for combo in itertools.product(perms, repeat=len(sw)):
        where = dict(zip(sw, combo, strict=True))

        def choose(t, acc, legs, where=where):
            slots = np.full(n_S, legs.shape[1] - 1)
            for j, s in enumerate(where[t][: legs.shape[1] - 1]):
                slots[s] = j
            return slots

        alloc = run_allocation(stages, np.zeros((n_S, 2)), range(n_S), euclid, choose)
        best = min(best, alloc.objective)
    return best


@pytest.mark.parametrize("seed", range(8))
def test_whole_plan_brute_force_bounds_exact_and_ga(seed: int) -> None:
    # Stage-wise exact is exact per stage, not globally for eq. (4): the global optimum over
    # the heuristic's space is never worse, and the GA lies between the two.
    rng = np.random.default_rng(500 + seed)
    stages = _random_stages(rng, 3, 3)
    exact = allocate_exact(stages, np.zeros((3, 2)), range(3), euclid).objective
    best = _heuristic_space_brute_force(stages, 3)
    ga = allocate_ga(
        stages,
        np.zeros((3, 2)),
        range(3),
        euclid,
        rng=np.random.default_rng(seed),
        population=12,
        generations=10,
    ).objective
    assert best <= ga + 1e-9 and ga <= exact + 1e-9
