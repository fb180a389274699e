"""How far are the allocation methods from the optimum of eq. (4)?

1. Small random plans (3-4 sensors, 3 stages, Euclidean legs): every method against brute force
   written here, in the order heuristic's space (switch stages free; at an order-keeping stage
   node j < min(n_k, n_{k-1}) keeps its sensor and nodes j >= n_{k-1} take riders) and over all
   of eq. (15): how often each is optimal, the mean and worst excess.
2. Mid-size random plans (10-20 sensors, 10 stages; tethers are node chains from a connectivity
   point to the swarm centroid, the point switching now and then): the whole-plan search
   (``optimal``, bounded by its search budget) and the stage-wise method against the search's
   lower bound: the optimality gap each would report, and how many the search proved.

Run: ``python benchmarks/allocation_gap.py [--small 200] [--mid 20]``. Prints, does not assert.
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from tetherswarm.planning.allocation import (
    Stage,
    allocate_exact,
    allocate_ga,
    allocate_optimal,
)


def euclid(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.hypot(A[:, None, 0] - B[None, :, 0], A[:, None, 1] - B[None, :, 1])


def random_plan(rng: np.random.Generator, n_S: int, n_stages: int) -> list[Stage]:
    stages = []
    for t in range(n_stages):
        n_N = int(rng.integers(1, n_S + 1))
        keep = t > 0 and rng.random() < 0.5
        stages.append(Stage(rng.uniform(-400, 400, (n_N, 2)), rng.uniform(-400, 400, 2), keep))
    return stages


def chain_plan(rng: np.random.Generator, n_S: int, n_stages: int) -> list[Stage]:
    """Tethers as node chains 100 mm apart from a connectivity point to a moving centroid."""
    points = rng.uniform(-1500, 1500, size=(4, 2))
    points[0] = 0.0
    centroid, k, stages = np.zeros(2), 0, []
    for t in range(n_stages):
        centroid = centroid + rng.uniform(-250, 250, 2)
        switch = t > 0 and rng.random() < 0.3
        k = (k + int(rng.integers(1, 4))) % 4 if switch else k
        span = centroid - points[k]
        n_N = int(np.clip(np.ceil(np.linalg.norm(span) / 100.0), 1, n_S))
        nodes = points[k] + np.outer(np.arange(1, n_N + 1) / n_N, span)
        stages.append(Stage(nodes, centroid.copy(), keep_order=t > 0 and not switch))
    return stages


def evaluate(stages, perms, n_S: int) -> tuple[float, float]:
    pos = np.zeros((n_S, 2))
    acc = np.zeros(n_S)
    for st, on in zip(stages, perms, strict=True):
        new = np.repeat(st.p_rider[None], n_S, axis=0)
        new[list(on)] = st.p_GN
        acc += np.hypot(*(new - pos).T)
        pos = new
    return float(acc.max()), float(acc.sum())


def brute(stages, n_S: int, space: str) -> float:
    choices = [list(itertools.permutations(range(n_S), len(st.p_GN))) for st in stages]
    best = np.inf
    for combo in itertools.product(*choices):
        ok = True
        for k in range(1, len(stages)):
            if space == "heuristic" and stages[k].keep_order:
                prev, on = combo[k - 1], combo[k]
                if any(on[j] != prev[j] for j in range(min(len(on), len(prev)))) or any(
                    on[j] in prev for j in range(len(prev), len(on))
                ):
                    ok = False
                    break
        if ok:
            best = min(best, evaluate(stages, combo, n_S)[0])
    return best


def small(n_plans: int) -> None:
    rng = np.random.default_rng(2024)
    rows = []
    for _ in range(n_plans):
        n_S = int(rng.integers(3, 5))
        stages = random_plan(rng, n_S, 3)
        start, sensors = np.zeros((n_S, 2)), range(n_S)
        rows.append(
            (
                brute(stages, n_S, "heuristic"),
                brute(stages, n_S, "full"),
                allocate_exact(stages, start, sensors, euclid).objective,
                allocate_ga(stages, start, sensors, euclid, rng=np.random.default_rng(0)).objective,
                allocate_optimal(stages, start, sensors, euclid).objective,
                allocate_optimal(stages, start, sensors, euclid, space="full").objective,
            )
        )
    r = np.array(rows)
    print(f"{len(r)} random plans, 3-4 sensors, 3 stages (Euclidean legs)")
    for name, col, ref in (
        ("stage-wise  vs heuristic-space optimum", 2, 0),
        ("GA          vs heuristic-space optimum", 3, 0),
        ("optimal     vs heuristic-space optimum", 4, 0),
        ("stage-wise  vs eq. (15) optimum        ", 2, 1),
        ("optimal     vs eq. (15) optimum        ", 4, 1),
        ("optimal-full vs eq. (15) optimum       ", 5, 1),
    ):
        x = r[:, col] / r[:, ref] - 1
        print(
            f"  {name}: optimal in {np.mean(x < 1e-9):6.1%}, mean excess {x.mean():6.2%}, "
            f"max {x.max():6.2%}"
        )


def mid(n_plans: int) -> None:
    rng = np.random.default_rng(7)
    print(f"\n{n_plans} mid-size plans (10-20 sensors, 10 stages, node chains), default budget")
    print(
        f"{'sensors':>7} {'switches':>8} {'stage-wise':>10} {'optimal':>9} {'method':>8} "
        f"{'bound':>9} {'gap sw':>7} {'gap opt':>7} {'time s':>7}"
    )
    gaps_sw, gaps_opt, proven = [], [], 0
    for _ in range(n_plans):
        n_S = int(rng.integers(10, 21))
        stages = chain_plan(rng, n_S, 10)
        start, sensors = np.zeros((n_S, 2)), range(n_S)
        sw = allocate_exact(stages, start, sensors, euclid)
        t0 = time.perf_counter()
        opt = allocate_optimal(stages, start, sensors, euclid)
        dt = time.perf_counter() - t0
        lb = max(opt.lower_bound, sw.lower_bound)
        g_sw, g_opt = sw.objective / lb - 1, opt.objective / lb - 1
        gaps_sw.append(g_sw)
        gaps_opt.append(g_opt)
        proven += opt.method == "optimal"
        n_sw = sum(1 for t, st in enumerate(stages) if t == 0 or not st.keep_order)
        print(
            f"{n_S:7d} {n_sw:8d} {sw.objective:10.1f} {opt.objective:9.1f} {opt.method:>8} "
            f"{lb:9.1f} {g_sw:7.2%} {g_opt:7.2%} {dt:7.2f}"
        )
    print(
        f"proven optimal: {proven}/{n_plans}; gap to the lower bound: stage-wise mean "
        f"{np.mean(gaps_sw):.2%} (max {np.max(gaps_sw):.2%}), optimal mean {np.mean(gaps_opt):.2%} "
        f"(max {np.max(gaps_opt):.2%})"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", type=int, default=200)
    ap.add_argument("--mid", type=int, default=20)
    args = ap.parse_args()
    if args.small:
        small(args.small)
    if args.mid:
        mid(args.mid)


if __name__ == "__main__":
    main()
