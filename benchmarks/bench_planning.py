"""Planning time against swarm size (paper's scalability claim): 10, 100, 1,000 robots.

The planner only uses configuration centroids, so the time should not grow with n_R.
Run: ``python benchmarks/bench_planning.py``. Prints, does not assert.
"""

from __future__ import annotations

import time

import numpy as np

from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import PlannerParams
from tetherswarm.world import Landmark, Obstacle, World

WORLD = World.create(
    (-300.0, -800.0, 2200.0, 800.0),
    landmarks=(
        Landmark("L1", np.array([770.0, 335.0])),
        Landmark("L2", np.array([1440.0, -345.0]), 2.0),
        Landmark("L3", np.array([1200.0, 500.0]), 3.0),
    ),
    obstacles=(
        Obstacle(np.array([[300.0, 250.0], [450.0, 250.0], [450.0, 400.0], [300.0, 400.0]])),
        Obstacle(np.array([[1000.0, -500.0], [1150.0, -500.0], [1075.0, -380.0]])),
    ),
)
CENTROIDS = np.array([[220.0 * i, 0.0] for i in range(9)])


def configurations(n_robots: int, seed: int = 0) -> list[SwarmConfiguration]:
    rng = np.random.default_rng(seed)
    out = []
    for c in CENTROIDS:
        r = 75.0 * np.sqrt(rng.random(n_robots))
        a = rng.uniform(-np.pi, np.pi, n_robots)
        p = np.column_stack([r * np.cos(a), r * np.sin(a)])
        out.append(
            SwarmConfiguration(np.array([c[0], c[1], rng.uniform(-np.pi, np.pi)]), p - p.mean(0))
        )
    return out


def best_time(n_robots: int, repeats: int = 7) -> float:
    configs = configurations(n_robots)
    params = PlannerParams(n_sensors=6)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan_tethers(WORLD, configs, params)
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    plan_tethers(WORLD, configurations(10), PlannerParams(n_sensors=6))  # warm-up
    results = {n: best_time(n) for n in (10, 100, 1000)}
    for n, t in results.items():
        print(f"n_R = {n:5d}: plan_tethers {1e3 * t:8.2f} ms (best of 7)")
    print(f"ratio 1000/10: {results[1000] / results[10]:.2f}")


if __name__ == "__main__":
    main()
