"""Sensing, line of sight and the chain condition at scale, against brute-force all-pairs.

- ``sense()``: the simulator's readings by a spatial index (``cKDTree.query_pairs``) and one
  vectorised line-of-sight call, versus every ordered pair tested (dense distance matrix,
  the same sight test): time and whether both give exactly the same readings;
- line of sight: :meth:`Region.line_of_sight` on many segments in one shapely call, versus
  one shapely call per segment;
- the chain condition (IV.A.1.ii), checked by the simulator at every motion sample: a small
  team (all pairs at once) and a 1,000-robot swarm (nearest candidates first), versus a
  breadth-first search over all pairs in range.

Teams are discs of robots at 20 mm spacing as in ``large_swarm.yaml`` (about 80 neighbours
within z_max each) among a few obstacles. Prints; never asserts.

    python benchmarks/bench_sensing.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import shapely

from tetherswarm.interface.swarm_io import Roster
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel
from tetherswarm.models.swarm import random_topology
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Landmark, Obstacle, World

NOISE_FREE = SensingModel(var_distance=0.0, var_bearing_deg2=0.0)


def best_of(fn: Callable[[], Any], repeats: int) -> tuple[float, float, Any]:
    """Best wall and CPU seconds of ``repeats`` calls, and the last result."""
    wall, cpu, out = [], [], None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu), out


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def disc_team(
    n_robots: int, n_sensors: int = 0, *, centre: float = 0.0, seed: int = 0
) -> tuple[SimulatedSwarm, World]:
    """Robots in a disc of radius 22 sqrt(n) mm (20 mm apart) at ``(centre, 0)`` among three
    obstacles and two landmarks; sensors (if any) also in the disc."""
    rng = np.random.default_rng(seed)
    R = 22.0 * np.sqrt(n_robots)
    c = np.array([centre, 0.0])
    ext = centre + R + 600.0
    def at(fx: float, fy: float) -> np.ndarray:
        return c + R * np.array([fx, fy])

    world = World.create(
        (-ext, -ext, ext, ext),
        landmarks=(Landmark("L1", at(0.3, -0.2)), Landmark("L2", at(-0.5, 0.5))),
        obstacles=(
            Obstacle(box(*at(0.2, 0.2), *at(0.3, 0.35))),
            Obstacle(box(*at(-0.6, -0.3), *at(-0.55, 0.1))),
            Obstacle(box(*at(0.5, -0.7), *at(0.75, -0.65))),
        ),
    )
    region = world.region(known_only=False)
    p = c + random_topology(n_robots + n_sensors, rng=rng, radius=R, min_spacing=20.0)
    inside = region.contains_interior(p)
    p[inside] = p[inside] + [0.0, 0.5 * R]  # out of the obstacles (rare; still in the world)
    X = np.zeros((1 + n_robots + n_sensors, 3))
    X[1:, :2] = p
    X[1:, 2] = rng.uniform(-np.pi, np.pi, n_robots + n_sensors)
    sim = SimulatedSwarm(world, Roster(n_robots, n_sensors), X, motion=MotionModel(),
                         sensing=NOISE_FREE, rng=rng)  # fmt: skip
    return sim, world


def sense_all_pairs(sim: SimulatedSwarm, world: World) -> tuple[set, set]:
    """Every ordered pair and member-landmark pair tested: dense distances, one sight call."""
    X = sim.truth_X_GM()
    alive = np.flatnonzero(sim.truth_alive())
    P = X[alive, :2]
    r = sim.sensing.sensing_range
    region = world.region(known_only=False)
    d = np.hypot(P[:, None, 0] - P[None, :, 0], P[:, None, 1] - P[None, :, 1])
    i, j = np.nonzero((d <= r) & ~np.eye(len(P), dtype=bool))
    vis = region.line_of_sight(P[i], P[j])
    pairs = set(zip(alive[i[vis]].tolist(), alive[j[vis]].tolist(), strict=True))
    lm = set()
    for k, landmark in enumerate(world.landmarks):
        near = np.flatnonzero(np.hypot(*(P - landmark.p_GL).T) <= r)
        ok = region.line_of_sight(P[near], np.broadcast_to(landmark.p_GL, (len(near), 2)))
        lm |= {(int(alive[m]), k) for m in near[ok]}
    return pairs, lm


def bench_sense(sizes: list[int], repeats: int) -> list[dict[str, Any]]:
    rows = []
    for n in sizes:
        sim, world = disc_team(n)
        w_idx, c_idx, meas = best_of(sim.sense, repeats)
        w_all, c_all, (pairs, lm) = best_of(lambda s=sim, w=world: sense_all_pairs(s, w), repeats)
        got = set(zip(meas.observer.tolist(), meas.target.tolist(), strict=True))
        got_lm = set(zip(meas.lm_observer.tolist(), meas.lm_index.tolist(), strict=True))
        rows.append({
            "members": n + 1,
            "readings": len(meas),
            "index_s": w_idx,
            "index_cpu_s": c_idx,
            "all_pairs_s": w_all,
            "all_pairs_cpu_s": c_all,
            "speedup": w_all / w_idx,
            "identical": got == pairs and got_lm == lm,
        })  # fmt: skip
    return rows


def bench_line_of_sight(n_segments: int, repeats: int) -> dict[str, Any]:
    sim, world = disc_team(1000)
    region = world.region(known_only=False)
    rng = np.random.default_rng(1)
    X = sim.truth_X_GM()[1:, :2]
    a = X[rng.integers(0, len(X), n_segments)]
    b = a + rng.normal(0.0, 120.0, size=a.shape)
    w_vec, c_vec, vis = best_of(lambda: region.line_of_sight(a, b), repeats)
    geometry = region.geometry

    def per_segment() -> np.ndarray:
        out = np.ones(len(a), dtype=bool)
        for k in range(len(a)):
            line = shapely.LineString([a[k], b[k]])
            if shapely.intersects(geometry, line) and not shapely.touches(geometry, line):
                out[k] = False
        return out

    w_loop, c_loop, vis_loop = best_of(per_segment, 1)
    return {
        "segments": n_segments,
        "blocked": int((~vis).sum()),
        "vectorised_s": w_vec,
        "vectorised_cpu_s": c_vec,
        "per_segment_s": w_loop,
        "per_segment_cpu_s": c_loop,
        "speedup": w_loop / w_vec,
        "identical": bool(np.array_equal(vis, vis_loop)),
    }


def chain_all_pairs(sim: SimulatedSwarm, world: World, chain: tuple[int, ...]) -> bool:
    """The chain condition by breadth-first search over every pair in range (one sight call)."""
    X = sim.truth_X_GM()
    r = sim.sensing.sensing_range
    region = world.region(known_only=False)
    P = X[list(chain), :2]
    link0 = (np.hypot(*P.T) <= r) & region.line_of_sight(np.zeros_like(P), P)
    d = np.hypot(P[:, None, 0] - P[None, :, 0], P[:, None, 1] - P[None, :, 1])
    i, j = np.nonzero(np.triu(d <= r, 1))
    vis = region.line_of_sight(P[i], P[j])
    ok = link0.copy()
    ok[j[vis]] = True
    if not (link0[0] and ok.all()):
        return False
    R = X[sim.roster.robots, :2]
    Q = np.vstack([P, R])
    d = np.hypot(Q[:, None, 0] - Q[None, :, 0], Q[:, None, 1] - Q[None, :, 1])
    i, j = np.nonzero(np.triu(d <= r, 1))
    vis = region.line_of_sight(Q[i], Q[j])
    adj = np.zeros((len(Q), len(Q)), dtype=bool)
    adj[i[vis], j[vis]] = adj[j[vis], i[vis]] = True
    reached = np.zeros(len(Q), dtype=bool)
    reached[: len(P)] = True
    frontier = reached.copy()
    while frontier.any():
        new = adj[frontier].any(axis=0) & ~reached
        reached |= new
        frontier = new
    return bool(reached.all())


def bench_chain(sizes: list[int], repeats: int) -> list[dict[str, Any]]:
    rows = []
    for n in sizes:
        n_s = 6
        R = 22.0 * np.sqrt(n)
        # The swarm's edge 50 mm beyond the last of 6 nodes 100 mm apart from the home base.
        sim, world = disc_team(n, n_s, centre=100.0 * n_s + 50.0 + R, seed=2)
        chain = tuple(int(s) for s in sim.roster.sensors)
        X = sim.truth_X_GM()
        X[list(chain), :2] = np.column_stack([100.0 * np.arange(1, n_s + 1), np.zeros(n_s)])
        sim._X[:] = X  # benchmark set-up only: place the tether
        w_sim, c_sim, held = best_of(lambda s=sim, c=chain: s.chain_holds(c, "L0"), repeats)
        w_all, c_all, held_all = best_of(
            lambda s=sim, w=world, c=chain: chain_all_pairs(s, w, c), repeats
        )
        rows.append({
            "robots": n,
            "chain_holds": bool(held),
            "per_sample_s": w_sim,
            "per_sample_cpu_s": c_sim,
            "all_pairs_s": w_all,
            "all_pairs_cpu_s": c_all,
            "speedup": w_all / w_sim,
            "identical": bool(held) == bool(held_all),
        })  # fmt: skip
    return rows


def run(quick: bool = False) -> dict[str, Any]:
    """All measurements of this module, as a JSON-ready dict."""
    sizes = [100, 1000] if quick else [100, 1000, 3000]
    repeats = 2 if quick else 3
    return {
        "sense": bench_sense(sizes, repeats),
        "line_of_sight": bench_line_of_sight(2000 if quick else 20000, repeats),
        "chain_condition": bench_chain([10, 1000] if quick else [10, 100, 1000], 5),
    }


def report(res: dict[str, Any]) -> None:
    print("sense(): spatial index vs all pairs")
    for r in res["sense"]:
        print(f"  {r['members']:5d} members, {r['readings']:7d} readings: index "
              f"{1e3 * r['index_s']:8.1f} ms, all pairs {1e3 * r['all_pairs_s']:8.1f} ms "
              f"({r['speedup']:.1f}x), identical {r['identical']}")  # fmt: skip
    s = res["line_of_sight"]
    print(f"line of sight, {s['segments']} segments ({s['blocked']} blocked): vectorised "
          f"{1e3 * s['vectorised_s']:.1f} ms, per segment {1e3 * s['per_segment_s']:.1f} ms "
          f"({s['speedup']:.0f}x), identical {s['identical']}")  # fmt: skip
    print("chain condition per motion sample")
    for r in res["chain_condition"]:
        print(f"  {r['robots']:5d} robots: {1e3 * r['per_sample_s']:7.2f} ms, all pairs "
              f"{1e3 * r['all_pairs_s']:8.2f} ms ({r['speedup']:.1f}x), holds {r['chain_holds']},"
              f" identical {r['identical']}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes, fewer repeats")
    report(run(parser.parse_args().quick))


if __name__ == "__main__":
    main()
