"""Run time and peak memory of planning + one localization versus swarm size.

At constant density: size ``n`` is ``large_swarm.yaml``'s 1,000-robot world with every
length scaled by ``s = sqrt(n / 1000)`` (the disc of radius ``700 s`` mm, the path's 4
configurations ``500 s`` apart, landmarks and obstacles, ``ceil(14 s)`` sensors), so
``n = 10000`` is ``huge_swarm.yaml``'s geometry. Each size runs in a fresh process, which
reports its own wall times and peak memory (``resource.getrusage`` max RSS, and the
``tracemalloc`` peak of Python allocations during the measured stages):

- ``topology``: ``random_topology(n, radius=700 s, min_spacing=20)`` (not scaled work:
  rejection sampling, quadratic);
- ``plan``: ``plan_tethers`` of the 5 configurations (the planner sees only their poses);
- ``localize``: one ``joint`` localization of all ``n`` robots (and the home base) at C_0,
  from the simulator's readings and a prior of truth + ``N(0, diag(15^2, 15^2, 0.1^2))``;
  split into the LM solve (``solve``) and the marginal covariances (``marginals``,
  ``solver.marginal_blocks``), each in wall and process CPU time (CPU is the fairer number
  on a shared machine).

Prints a table and the log-log exponent of each stage between consecutive sizes and over
the whole range (one run, no repeats: quote it with the machine's load). Never asserts.

Run: ``python benchmarks/bench_scale.py [sizes ...]`` (default 100 300 1000).
"""

from __future__ import annotations

import itertools
import json
import math
import resource
import subprocess
import sys
import time
import tracemalloc

import numpy as np


def one(n: int) -> dict[str, float]:
    from tetherswarm.estimation.belief import Belief
    from tetherswarm.estimation.localization import localize
    from tetherswarm.estimation.types import LocalizerParams
    from tetherswarm.interface.swarm_io import Roster
    from tetherswarm.models.motion import MotionModel
    from tetherswarm.models.sensing import SensingModel
    from tetherswarm.models.swarm import SwarmConfiguration, random_topology
    from tetherswarm.planning.tether_plan import plan_tethers
    from tetherswarm.planning.types import PlannerParams
    from tetherswarm.simulation import SimulatedSwarm
    from tetherswarm.world import Landmark, Obstacle, World

    s = math.sqrt(n / 1000.0)
    rng = np.random.default_rng(n)

    def box(x0: float, y0: float, x1: float, y1: float) -> Obstacle:
        return Obstacle(s * np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))

    world = World.create(
        tuple(s * np.array([-1000.0, -1600.0, 3400.0, 1600.0])),
        landmarks=(Landmark("L1", s * np.array([1250.0, 950.0])),
                   Landmark("L2", s * np.array([2250.0, -950.0]))),
        obstacles=(box(1150, 800, 1350, 860),
                   Obstacle(s * np.array([[2150.0, -800.0], [2350.0, -800.0], [2250.0, -880.0]])),
                   box(2950, -300, 3100, 300)),
    )  # fmt: skip
    out: dict[str, float] = {"n": n}
    tracemalloc.start()
    t0 = time.perf_counter()
    p_CR = random_topology(n, rng=rng, radius=700.0 * s, min_spacing=20.0, max_tries=50 * n)
    out["topology_s"] = time.perf_counter() - t0
    configs = [
        SwarmConfiguration(np.array([500.0 * s * i, 0.0, 0.0]), p_CR) for i in range(5)
    ]
    n_sensors = math.ceil(14 * s)
    planner = PlannerParams(safety_factor=2.0, n_sensors=n_sensors)
    t0 = time.perf_counter()
    plan = plan_tethers(world, configs, planner)
    out["plan_s"] = time.perf_counter() - t0
    out["tethers"] = len(plan.tethers)
    sensing = SensingModel()
    X = np.zeros((n + 1 + n_sensors, 3))
    X[1 : n + 1, :2] = configs[0].p_GR
    X[1 : n + 1, 2] = rng.uniform(-np.pi, np.pi, n)
    # The sensors stand at the home base (t = 0), just apart so that none coincide.
    X[n + 1 :, 0] = -20.0 * np.arange(1, n_sensors + 1)
    sim = SimulatedSwarm(world, Roster(n, n_sensors), X, motion=MotionModel(), sensing=sensing,
                         rng=rng)  # fmt: skip
    t0 = time.perf_counter()
    meas = sim.sense()
    out["sense_s"] = time.perf_counter() - t0
    m = len(X)
    cov = np.tile(np.diag([15.0**2, 15.0**2, 0.1**2]), (m, 1, 1))
    cov[0] = 0.0
    Xp = X + rng.normal(size=X.shape) * np.array([15.0, 15.0, 0.1])
    Xp[0] = 0.0
    prior = Belief(Xp, cov, np.full(m, 100.0))
    import tetherswarm.estimation.joint as joint_module

    def timed(name: str, f):
        def g(*a, **k):
            w0, c0 = time.perf_counter(), time.process_time()
            res = f(*a, **k)
            out[f"{name}_s"] = out.get(f"{name}_s", 0.0) + time.perf_counter() - w0
            out[f"{name}_cpu_s"] = out.get(f"{name}_cpu_s", 0.0) + time.process_time() - c0
            return res

        return g

    joint_module.solve = timed("solve", joint_module.solve)
    joint_module.marginal_blocks = timed("marginals", joint_module.marginal_blocks)
    t0, c0 = time.perf_counter(), time.process_time()
    est = localize(meas, prior, world, sensing, LocalizerParams(method="joint"))
    out["localize_s"] = time.perf_counter() - t0
    out["localize_cpu_s"] = time.process_time() - c0
    out["localized"] = int(est.localized.sum())
    err = np.hypot(*(est.X_GM[:, :2] - X[:, :2]).T)
    out["rms_err_mm"] = float(np.sqrt(np.mean(err[est.localized] ** 2)))
    out["tracemalloc_peak_MB"] = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    out["maxrss_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def main(sizes: list[int]) -> None:
    rows = []
    for n in sizes:
        res = subprocess.run([sys.executable, __file__, "--one", str(n)], capture_output=True,
                             text=True, check=True)  # fmt: skip
        rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
        r = rows[-1]
        print(f"n={r['n']:>6}  topology {r['topology_s']:7.2f} s  plan {r['plan_s']:7.2f} s "
              f"({r['tethers']} tethers)  sense {r['sense_s']:6.2f} s  localize "
              f"{r['localize_s']:7.2f} s (CPU {r['localize_cpu_s']:.2f}: solve "
              f"{r['solve_cpu_s']:.2f}, marginals {r['marginals_cpu_s']:.2f}; {r['localized']} "
              f"localized, rms {r['rms_err_mm']:.2f} mm)  peak RSS {r['maxrss_MB']:7.0f} MB  "
              f"tracemalloc peak {r['tracemalloc_peak_MB']:7.0f} MB", flush=True)  # fmt: skip
    keys = ["plan_s", "sense_s", "localize_s", "localize_cpu_s", "solve_cpu_s",
            "marginals_cpu_s", "maxrss_MB", "tracemalloc_peak_MB"]  # fmt: skip

    def slope(a: dict, b: dict, k: str) -> float:
        return math.log(b[k] / a[k]) / math.log(b["n"] / a["n"])

    for a, b in itertools.pairwise(rows):
        print(f"exponent {a['n']}->{b['n']}: "
              + "  ".join(f"{k} {slope(a, b, k):.2f}" for k in keys))  # fmt: skip
    if len(rows) > 2:
        print(f"exponent {rows[0]['n']}->{rows[-1]['n']}: "
              + "  ".join(f"{k} {slope(rows[0], rows[-1], k):.2f}" for k in keys))  # fmt: skip


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--one":
        print(json.dumps(one(int(sys.argv[2]))))
    else:
        main([int(a) for a in sys.argv[1:]] or [100, 300, 1000])
