"""Sensor allocation on the paper's scenarios and large_swarm: objective, gap and time per method.

For every scenario, ``plan_tethers`` with each allocation method (``stagewise``, the old
default; ``optimal``, the whole-plan search in the order heuristic's space, the new default;
``optimal-full``, the whole-plan search over all of eq. 15; ``ga``, the paper's GA): eq. (4)
(the largest sensor travel), its ratio to the stage-wise one, the method reported (``bounded``
when the search budget ran out), the lower bound and the optimality gap, and the planning time
(best of ``--rounds`` interleaved rounds, so a change of machine load hits all methods alike)
with its ratio to the stage-wise planning time. Table I draws a random path per trial: here
the paths of its first ``--table1-paths`` trials (``experiment table1 --seed S``'s, with
``--table1-seed S``; default the scenario's seed), and a summary line over them.

    python benchmarks/bench_allocation.py [--rounds 3] [--table1-paths 10] [--table1-seed S]
        [--no-ga] [--only NAME ...]

Prints; never asserts.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from tetherswarm.experiments.monte_carlo import spawn_keys
from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.planning.tether_plan import plan_tethers

SCENARIOS = ("fig8", "fig11", "fig16", "corridor_wall", "long_path", "large_swarm")


def cases(n: int, table1_seed: int | None) -> list[tuple[str, object, list, object]]:
    out = []
    for name in SCENARIOS:
        setup = load_scenario(builtin_scenario_path(name)).setup()
        out.append((name, setup.world.known(), setup.configurations, setup.planner))
    sc = load_scenario(builtin_scenario_path("table1"))
    for k, key in enumerate(spawn_keys(table1_seed if table1_seed is not None else sc.seed, n)):
        # A Table I trial's stream splits into its path stream and its noise stream.
        path_ss, _ = np.random.SeedSequence(sc.seed if table1_seed is None else table1_seed,
                                            spawn_key=key).spawn(2)  # fmt: skip
        setup = sc.setup(rng=np.random.default_rng(path_ss))
        out.append((f"table1 trial {k}", setup.world.known(), setup.configurations, setup.planner))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--table1-paths", type=int, default=10)
    ap.add_argument("--table1-seed", type=int, default=None, help="default: the scenario's")
    ap.add_argument("--no-ga", action="store_true", help="skip the GA (slow; ga extra)")
    ap.add_argument("--only", nargs="*", help="scenario names to run (default: all)")
    args = ap.parse_args()
    methods = ["stagewise", "optimal", "optimal-full"] + ([] if args.no_ga else ["ga"])
    print(
        f"{'scenario':18} {'method':13} {'reported':13} {'eq.4 mm':>9} {'/stagewise':>10} "
        f"{'bound mm':>9} {'gap':>7} {'plan s':>8} {'t/stagewise':>11}"
    )
    t1: dict[str, list[float]] = {m: [] for m in methods}
    for name, world, configs, planner in cases(args.table1_paths, args.table1_seed):
        if args.only and name.split(" ")[0] not in args.only:
            continue
        times: dict[str, list[float]] = {m: [] for m in methods}
        plans = {}
        for _ in range(args.rounds):
            for m in methods:
                params = dataclasses.replace(planner, allocation=m)  # type: ignore[arg-type]
                t0 = time.perf_counter()
                plans[m] = plan_tethers(world, configs, params)
                times[m].append(time.perf_counter() - t0)
        ref_obj = plans["stagewise"].allocation_objective
        ref_t = min(times["stagewise"])
        if name.startswith("table1"):
            for m in methods:
                t1[m].append(plans[m].allocation_objective / ref_obj)
        for m in methods:
            p = plans[m]
            print(
                f"{name:18} {m:13} {p.allocation_method:13} {p.allocation_objective:9.1f} "
                f"{p.allocation_objective / ref_obj:10.4f} {p.allocation_lower_bound:9.1f} "
                f"{100 * p.allocation_gap:6.2f}% {min(times[m]):8.3f} "
                f"{min(times[m]) / ref_t:11.2f}"
            )
    if t1["stagewise"]:
        for m in methods:
            r = np.array(t1[m])
            print(
                f"table1, {len(r)} trial paths, {m}: eq. (4) / stage-wise mean {r.mean():.4f}, "
                f"min {r.min():.4f}, better on {np.mean(r < 1 - 1e-12):.0%}"
            )


if __name__ == "__main__":
    main()
