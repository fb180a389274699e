"""Shortest tether paths: the exact visibility graph versus RRT* (the paper's planner, OMPL).

For every (connectivity point, configuration centroid) pair of the scenarios with obstacles
(``large_swarm``, ``corridor_wall`` with its unknown fin made known, and the planning
benchmark's world), both planners find the shortest obstacle-free path with the planner's
clearance. Reported: the length ratio RRT* / visibility graph over the pairs whose straight
segment is blocked (where the planners differ; >= 1 since the graph is exact), and the time
ratio (the graph's time includes building it once per world). Also the whole plan with
``path_method`` visibility and rrtstar. Needs the ``ompl`` extra; prints, never asserts.

    python benchmarks/bench_paths.py [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.geometry.shortest_path import VisibilityGraph
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.world import World

sys.path.insert(0, str(Path(__file__).resolve().parent))


def worlds() -> list[tuple[str, World, np.ndarray, Any]]:
    """``(name, known world, centroids (k, 2), planner params)`` of the benchmark worlds."""
    from bench_planning import CENTROIDS, WORLD

    from tetherswarm.planning.types import PlannerParams

    out = []
    for name, overrides in (
        ("large_swarm", ()),
        ("corridor_wall", ("world.obstacles[2].known=true",)),
    ):
        setup = load_scenario(builtin_scenario_path(name), overrides).setup()
        cents = np.array([c.centroid for c in setup.configurations[1:]])
        out.append((name, setup.world.known(), cents, setup.planner))
    out.append(("bench_planning", WORLD, CENTROIDS[1:], PlannerParams(n_sensors=6)))
    return out


def compare(quick: bool = False) -> dict[str, Any]:
    try:
        from tetherswarm.planning.rrtstar import RRTStarPlanner
    except ImportError:  # pragma: no cover - the extra
        return {"skipped": "ompl not installed"}
    rows = []
    plans = []
    for name, world, cents, params in worlds():
        t0 = time.perf_counter()
        graph = VisibilityGraph(
            world.region(known_only=True), clearance=params.clearance, bounds=world.bounds
        )
        t_build = time.perf_counter() - t0
        rrt = RRTStarPlanner(world, clearance=params.clearance, seed=params.seed)
        region = world.region(known_only=True)
        t_vg = t_build
        t_rrt = 0.0
        for lid, p_L in world.connectivity_points.items():
            for c in cents:
                t0 = time.perf_counter()
                _, l_vg = graph.path(p_L, c)
                t_vg += time.perf_counter() - t0
                t0 = time.perf_counter()
                _, l_rrt = rrt.path(p_L, c)
                t_rrt += time.perf_counter() - t0
                blocked = not bool(region.line_of_sight(p_L[None], c[None])[0])
                rows.append({"world": name, "point": lid, "centroid": c.tolist(),
                             "blocked": blocked, "visibility": l_vg, "rrtstar": l_rrt})  # fmt: skip
        rows[-1]["_times"] = (t_vg, t_rrt)
    for name, world, _, params in worlds()[:1]:  # the whole plan of large_swarm both ways
        configs = load_scenario(builtin_scenario_path(name)).setup().configurations
        t0 = time.perf_counter()
        p_vg = plan_tethers(world, configs, params)
        t_plan_vg = time.perf_counter() - t0
        t0 = time.perf_counter()
        p_rrt = plan_tethers(world, configs, dataclasses.replace(params, path_method="rrtstar"))
        t_plan_rrt = time.perf_counter() - t0
        plans.append({
            "world": name,
            "visibility_s": t_plan_vg,
            "rrtstar_s": t_plan_rrt,
            "time_ratio": t_plan_rrt / t_plan_vg,
            "tether_length_visibility": float(sum(t.length for t in p_vg.tethers)),
            "tether_length_rrtstar": float(sum(t.length for t in p_rrt.tethers)),
            "same_connectivity": [t.connectivity_point for t in p_vg.tethers]
            == [t.connectivity_point for t in p_rrt.tethers],
        })  # fmt: skip
    times: dict[str, tuple[float, float]] = {}
    for r in rows:
        if "_times" in r:
            times[r["world"]] = r.pop("_times")
    blocked = [r for r in rows if r["blocked"] and np.isfinite(r["visibility"])]
    found = [r for r in blocked if np.isfinite(r["rrtstar"])]
    ratios = np.array([r["rrtstar"] / r["visibility"] for r in found])
    t_vg = sum(t[0] for t in times.values())
    t_rrt = sum(t[1] for t in times.values())
    return {
        "queries": len(rows),
        "blocked_queries": len(blocked),
        "rrtstar_found": len(found),
        "length_ratio_mean": float(ratios.mean()) if len(ratios) else None,
        "length_ratio_max": float(ratios.max()) if len(ratios) else None,
        "length_ratio_min": float(ratios.min()) if len(ratios) else None,
        "visibility_s": t_vg,
        "rrtstar_s": t_rrt,
        "time_ratio": t_rrt / t_vg,
        "per_world_s": {k: {"visibility": v[0], "rrtstar": v[1]} for k, v in times.items()},
        "plans": plans,
        "pairs": rows,
    }


def run(quick: bool = False) -> dict[str, Any]:
    """All measurements of this module, as a JSON-ready dict."""
    return compare(quick)


def report(res: dict[str, Any]) -> None:
    if "skipped" in res:
        print(f"visibility graph vs RRT*: skipped ({res['skipped']})")
        return
    print(f"visibility graph vs RRT*: {res['queries']} queries, {res['blocked_queries']} "
          f"around obstacles (RRT* found {res['rrtstar_found']}): length ratio RRT*/graph "
          f"mean {res['length_ratio_mean']:.3f} (min {res['length_ratio_min']:.3f}, max "
          f"{res['length_ratio_max']:.3f}); time {res['visibility_s']:.3f} s vs "
          f"{res['rrtstar_s']:.3f} s, ratio {res['time_ratio']:.0f}x")  # fmt: skip
    for p in res["plans"]:
        print(f"  whole plan of {p['world']}: visibility {p['visibility_s']:.3f} s, rrtstar "
              f"{p['rrtstar_s']:.3f} s ({p['time_ratio']:.0f}x); total tether length "
              f"{p['tether_length_visibility']:.1f} vs {p['tether_length_rrtstar']:.1f} mm; "
              f"same connectivity points {p['same_connectivity']}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    report(run(parser.parse_args().quick))


if __name__ == "__main__":
    main()
