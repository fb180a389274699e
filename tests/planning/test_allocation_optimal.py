"""Whole-plan optimal allocation against an exhaustive search written here.

The exhaustive search enumerates, stage by stage, every one-to-one map of the nodes to the
sensors (``itertools.permutations``); in the heuristic's space it keeps only the maps allowed
by the rule of docs/ALLOCATION.md (node j < min(n_k, n_{k-1}) keeps its sensor, nodes
j >= n_{k-1} take sensors that rode at k - 1). Coordinates lie on a coarse grid so that ties
of the bottleneck are common and the tie-break (least total travel) is exercised.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
import pytest

from tetherswarm.errors import InfeasibleError
from tetherswarm.planning.allocation import (
    Allocation,
    Stage,
    allocate,
    allocate_exact,
    allocate_ga,
    allocate_optimal,
    allocation_lower_bound,
)

N_PLANS = 220


def euclid(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.hypot(A[:, None, 0] - B[None, :, 0], A[:, None, 1] - B[None, :, 1])


def random_plan(seed: int) -> tuple[list[Stage], np.ndarray]:
    rng = np.random.default_rng(seed)
    n_S = int(rng.integers(2, 5))
    n_stages = int(rng.integers(2, 4))
    stages = []
    for _ in range(n_stages):
        n_N = int(rng.integers(1, n_S + 1))
        nodes = rng.integers(-4, 5, size=(n_N, 2)) * 100.0
        stages.append(Stage(nodes, rng.integers(-4, 5, size=2) * 100.0, bool(rng.random() < 0.6)))
    if rng.random() < 0.5:
        start = np.zeros((n_S, 2))  # a mission's start: every sensor at the origin
    else:
        start = rng.integers(-2, 3, size=(n_S, 2)) * 100.0  # a re-plan: sensors spread out
    return stages, start


def exhaustive(stages: list[Stage], start: np.ndarray, space: str) -> tuple[float, float]:
    """(least largest travel, least total travel among those) by enumeration."""
    m = len(start)
    outcomes: list[tuple[float, float]] = []
    nodes = [[tuple(p) for p in st.p_GN.tolist()] for st in stages]
    riders = [tuple(st.p_rider.tolist()) for st in stages]

    def rec(k: int, pos: list[tuple[float, ...]], acc: list[float], prev: tuple[int, ...]) -> None:
        if k == len(stages):
            outcomes.append((max(acc), sum(acc)))
            return
        st = stages[k]
        n = len(st.p_GN)
        for on in itertools.permutations(range(m), n):  # on[j]: the sensor at node j
            if space == "heuristic" and k > 0 and st.keep_order:
                if any(on[j] != prev[j] for j in range(min(n, len(prev)))):
                    continue
                if any(on[j] in prev for j in range(len(prev), n)):
                    continue
            new_pos = [riders[k]] * m
            for j, s in enumerate(on):
                new_pos[s] = nodes[k][j]
            new_acc = [acc[s] + math.dist(pos[s], new_pos[s]) for s in range(m)]
            rec(k + 1, new_pos, new_acc, on)

    rec(0, [tuple(p) for p in start.tolist()], [0.0] * m, ())
    best = min(o[0] for o in outcomes)
    total = min(o[1] for o in outcomes if o[0] <= best + 1e-6)
    return best, total


def in_heuristic_space(sensors: tuple[tuple[int, ...], ...], stages: list[Stage]) -> bool:
    for k in range(1, len(stages)):
        if not stages[k].keep_order:
            continue
        prev, on = sensors[k - 1], sensors[k]
        if any(on[j] != prev[j] for j in range(min(len(on), len(prev)))):
            return False
        if any(on[j] in prev for j in range(len(prev), len(on))):
            return False
    return True


PLANS = [random_plan(seed) for seed in range(N_PLANS)]


@functools.cache
def optimum(seed: int, space: str) -> tuple[float, float]:
    stages, start = PLANS[seed]
    return exhaustive(stages, start, space)


@functools.cache
def searched(seed: int, space: str) -> Allocation:
    stages, start = PLANS[seed]
    return allocate_optimal(stages, start, range(len(start)), euclid, space=space)


@pytest.mark.parametrize("space", ["heuristic", "full"])
def test_equals_exhaustive_search_on_every_random_plan(space: str) -> None:
    mismatches = []
    for seed, (stages, _) in enumerate(PLANS):
        best, total = optimum(seed, space)
        alloc = searched(seed, space)
        ok = (
            alloc.method == ("optimal" if space == "heuristic" else "optimal-full")
            and alloc.objective == pytest.approx(best, abs=1e-6)
            and alloc.travel.sum() == pytest.approx(total, abs=1e-6)
            and alloc.lower_bound == pytest.approx(best, abs=1e-6)
            and all(sorted(set(s)) == sorted(s) for s in alloc.sensors)
            and [len(s) for s in alloc.sensors] == [len(st.p_GN) for st in stages]
            and (space == "full" or in_heuristic_space(alloc.sensors, stages))
        )
        if not ok:
            mismatches.append((seed, alloc.objective, best, alloc.travel.sum(), total))
    assert mismatches == []


def test_travel_and_waypoints_match_the_sensors_it_reports() -> None:
    for seed, (stages, start) in enumerate(PLANS[:40]):
        alloc = searched(seed, "heuristic")
        W = alloc.waypoints
        assert np.array_equal(W[:, 0], start)
        for k, st in enumerate(stages):
            for j, s in enumerate(alloc.sensors[k]):
                assert np.array_equal(W[s, k + 1], st.p_GN[j])
            for s in set(range(len(start))) - set(alloc.sensors[k]):
                assert np.array_equal(W[s, k + 1], st.p_rider)
        legs = np.hypot(*np.diff(W, axis=1).transpose(2, 0, 1)).sum(axis=1)
        assert np.allclose(legs, alloc.travel)
        assert alloc.objective == pytest.approx(alloc.travel.max())


def test_never_worse_than_stagewise_and_lower_bounds_hold() -> None:
    better = 0
    for seed, (stages, start) in enumerate(PLANS):
        n_S = len(start)
        best, _ = optimum(seed, "heuristic")
        opt = searched(seed, "heuristic")
        sw = allocate_exact(stages, start, range(n_S), euclid)
        assert opt.objective <= sw.objective + 1e-9
        better += opt.objective < sw.objective - 1e-9
        # The root bound is a valid lower bound in each space.
        assert sw.lower_bound <= best + 1e-9
        full_best, _ = optimum(seed, "full")
        lb_full = allocation_lower_bound(stages, start, range(n_S), euclid, "full")
        assert lb_full <= full_best + 1e-9
    assert better > 0  # the stage-wise method is not optimal on some plans


def test_never_worse_than_the_ga() -> None:
    for seed, (stages, start) in enumerate(PLANS[:25]):
        n_S = len(start)
        opt = searched(seed, "heuristic")
        ga = allocate_ga(
            stages,
            start,
            range(n_S),
            euclid,
            rng=np.random.default_rng(seed),
            population=10,
            generations=6,
        )
        assert opt.objective <= ga.objective + 1e-9
        assert ga.method == "ga" and ga.lower_bound <= opt.objective + 1e-9


def test_out_of_budget_returns_best_found_with_a_valid_bound() -> None:
    seen = 0
    for seed, (stages, start) in enumerate(PLANS):
        n_S = len(start)
        sw = allocate_exact(stages, start, range(n_S), euclid)
        best, _ = optimum(seed, "heuristic")
        if sw.objective <= best + 1e-9:
            continue
        seen += 1
        alloc = allocate_optimal(stages, start, range(n_S), euclid, budget=1)
        assert alloc.method == "bounded"
        assert alloc.lower_bound <= best + 1e-9 <= alloc.objective + 2e-9
        assert alloc.objective <= sw.objective + 1e-9
        assert alloc.gap > 0
        # Interrupted later, the bound of the unsearched branches must still hold.
        for budget in (3, 10, 30):
            part = allocate_optimal(stages, start, range(n_S), euclid, budget=budget)
            assert part.lower_bound <= best + 1e-9 <= part.objective + 2e-9
            assert (part.method == "optimal") == (part.lower_bound == part.objective)
    assert seen > 0


def test_unavailable_sensors_stay_put_and_riders_are_free() -> None:
    start = np.array([[0.0, 0.0], [500.0, 0.0], [0.0, 50.0]])
    stages = [Stage(np.array([[10.0, 0.0]]), np.array([0.0, 0.0]), False)]
    alloc = allocate_optimal(stages, start, [0, 2], euclid)
    assert np.array_equal(alloc.waypoints[1], np.repeat(start[1:2], 2, axis=0))
    assert alloc.sensors == ((0,),) and alloc.travel[1] == 0.0


def test_too_few_sensors_names_the_stage() -> None:
    stages = [Stage(np.zeros((3, 2)), np.zeros(2), False, label="configuration C1: final")]
    with pytest.raises(InfeasibleError, match=r"^configuration C1: final needs 3 sensors, 2"):
        allocate_optimal(stages, np.zeros((2, 2)), range(2), euclid)


def test_no_path_is_infeasible() -> None:
    def walled(A: np.ndarray, B: np.ndarray) -> np.ndarray:
        D = euclid(A, B)
        D[:, B[:, 0] > 0] = np.inf  # nothing reaches x > 0
        return D

    stages = [Stage(np.array([[100.0, 0.0]]), np.zeros(2), False)]
    with pytest.raises(InfeasibleError, match="obstacle-free"):
        allocate_optimal(stages, np.zeros((2, 2)), range(2), walled)


def test_unknown_method_is_refused_with_the_choices() -> None:
    with pytest.raises(ValueError, match=r"^allocation: must be one of optimal, optimal-full"):
        allocate([], np.zeros((1, 2)), [0], euclid, "best")


def test_plan_records_method_bound_and_gap_in_json_and_the_cli_prints_them(
    tmp_path, capsys
) -> None:
    import json
    from pathlib import Path

    from tetherswarm.cli import main
    from tetherswarm.planning.serialize import plan_from_dict

    scenario = Path(__file__).resolve().parents[2] / "scenarios" / "fig11.yaml"
    out = tmp_path / "plan.json"
    args = ["plan", str(scenario), "--out", str(out), "--set", "planner.allocation=stagewise"]
    assert main(args) == 0
    text = " ".join(capsys.readouterr().out.split())
    data = json.loads(out.read_text())
    assert data["allocation_method"] == "stagewise"
    lb, obj = data["allocation_lower_bound"], data["allocation_objective"]
    assert 0 < lb < obj and data["allocation_gap"] == pytest.approx(obj / lb - 1)
    assert f"(method stagewise, lower bound {lb:.1f} mm, optimality gap " in text
    assert f"{100 * (obj / lb - 1):.1f} %)" in text
    back = plan_from_dict(data)
    assert (back.allocation_method, back.allocation_lower_bound) == ("stagewise", lb)
