"""How far is the stage-wise exact allocation from the global optimum of eq. (4)?

On random small plans (Euclidean legs), compares the default allocation (heuristic + exact
bottleneck per switch) with brute force over (a) the heuristic's space (every switch stage
free, order kept elsewhere) and (b) the full space of eq. (15) (every stage free), and with
the GA. Run: ``python benchmarks/allocation_gap.py``. Prints, does not assert.
"""

from __future__ import annotations

import itertools

import numpy as np

from tetherswarm.planning.allocation import Stage, allocate_exact, allocate_ga, switch_stages


def euclid(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.hypot(A[:, None, 0] - B[None, :, 0], A[:, None, 1] - B[None, :, 1])


def random_plan(rng: np.random.Generator, n_S: int, n_stages: int) -> list[Stage]:
    stages = []
    for t in range(n_stages):
        n_N = int(rng.integers(1, n_S + 1))
        keep = t > 0 and rng.random() < 0.5
        stages.append(Stage(rng.uniform(-400, 400, (n_N, 2)), rng.uniform(-400, 400, 2), keep))
    return stages


def objective(stages, perms, n_S: int) -> float:
    """Eq. (4) for explicit per-stage permutations (first n_N take the nodes in order)."""
    pos = np.zeros((n_S, 2))
    acc = np.zeros(n_S)
    for st, perm in zip(stages, perms, strict=True):
        targets = np.vstack([st.p_GN, np.repeat(st.p_rider[None], n_S - len(st.p_GN), axis=0)])
        new = np.empty_like(pos)
        new[list(perm)] = targets
        acc += np.hypot(*(new - pos).T)
        pos = new
    return float(acc.max())


def full_brute(stages, n_S: int) -> float:
    all_perms = list(itertools.permutations(range(n_S)))
    return min(objective(stages, p, n_S) for p in itertools.product(all_perms, repeat=len(stages)))


def heuristic_brute(stages, n_S: int) -> float:
    """Brute force over the switch stages; keep-order stages follow the exact heuristic rule."""
    from tetherswarm.planning.allocation import run_allocation

    sw = switch_stages(stages)
    all_perms = list(itertools.permutations(range(n_S)))
    best = np.inf
    for combo in itertools.product(all_perms, repeat=len(sw)):
        where = dict(zip(sw, combo, strict=True))

        def choose(t, acc, legs, where=where):
            n_N = legs.shape[1] - 1
            slots = np.full(n_S, n_N)
            for j, s in enumerate(where[t][:n_N]):
                slots[s] = j
            return slots

        best = min(
            best, run_allocation(stages, np.zeros((n_S, 2)), range(n_S), euclid, choose).objective
        )
    return best


def main() -> None:
    rng = np.random.default_rng(2024)
    rows = []
    for _ in range(40):
        n_S, n_stages = 4, 3
        stages = random_plan(rng, n_S, n_stages)
        exact = allocate_exact(stages, np.zeros((n_S, 2)), range(n_S), euclid).objective
        heur = heuristic_brute(stages, n_S)
        full = full_brute(stages, n_S)
        ga = allocate_ga(
            stages, np.zeros((n_S, 2)), range(n_S), euclid, rng=np.random.default_rng(0)
        ).objective
        rows.append((exact, heur, full, ga))
    r = np.array(rows)
    gap_h = r[:, 0] / r[:, 1] - 1
    gap_f = r[:, 0] / r[:, 2] - 1
    gap_ga = r[:, 3] / r[:, 1] - 1
    print(f"{len(r)} random plans, 4 sensors, 3 stages (Euclidean legs)")
    print(
        f"stage-wise exact vs brute force in the heuristic's space: optimal in "
        f"{np.mean(gap_h < 1e-9):.0%}, mean excess {gap_h.mean():.1%}, max {gap_h.max():.1%}"
    )
    print(
        f"stage-wise exact vs brute force over all of eq. (15):      optimal in "
        f"{np.mean(gap_f < 1e-9):.0%}, mean excess {gap_f.mean():.1%}, max {gap_f.max():.1%}"
    )
    print(
        f"GA vs brute force in the heuristic's space:                optimal in "
        f"{np.mean(gap_ga < 1e-9):.0%}, mean excess {gap_ga.mean():.1%}, max {gap_ga.max():.1%}"
    )
    print(f"GA better than stage-wise exact in {np.mean(r[:, 3] < r[:, 0] - 1e-9):.0%} of plans")


if __name__ == "__main__":
    main()
