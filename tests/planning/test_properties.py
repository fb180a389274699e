"""Property tests over random worlds (hypothesis): tether, allocation and sensor-path invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tetherswarm.errors import InfeasibleError
from tetherswarm.geometry.shortest_path import VisibilityGraph
from tetherswarm.models.swarm import SwarmConfiguration, random_topology
from tetherswarm.planning.tether_formation import LENGTH_TOLERANCE, form_tether
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import PlannerParams
from tetherswarm.world import Landmark, Obstacle, World

SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _random_world(rng: np.random.Generator) -> World:
    obstacles: list[Obstacle] = []
    taken = shapely.Point(0, 0).buffer(60.0)
    for _ in range(int(rng.integers(0, 4))):
        c = rng.uniform(-450, 450, 2)
        pts = c + rng.uniform(-80, 80, size=(int(rng.integers(3, 7)), 2))
        hull = shapely.convex_hull(shapely.multipoints(pts))
        if hull.area < 50.0 or hull.intersects(taken):
            continue
        obstacles.append(Obstacle(np.asarray(hull.exterior.coords)[:-1]))
        taken = taken.union(hull.buffer(15.0))
    landmarks = []
    for k in range(int(rng.integers(0, 4))):
        for _ in range(50):
            p = rng.uniform(-500, 500, 2)
            if not taken.contains(shapely.Point(p)):
                landmarks.append(Landmark(f"L{k + 1}", p, float(rng.choice([1.0, 2.0, 3.0]))))
                break
    return World.create((-600, -600, 600, 600), tuple(landmarks), tuple(obstacles))


def _random_path(rng: np.random.Generator, world: World, n: int) -> list[SwarmConfiguration]:
    region = world.region(known_only=True)
    configs = [SwarmConfiguration(np.zeros(3), random_topology(3, rng=rng))]
    while len(configs) <= n:
        c = rng.uniform(-500, 500, 2)
        if not region.contains_interior(c[None])[0]:
            X = np.array([c[0], c[1], rng.uniform(-np.pi, np.pi)])
            configs.append(SwarmConfiguration(X, random_topology(3, rng=rng)))
    return configs


def _arc_position(path: np.ndarray, p: np.ndarray) -> float:
    """Arc length along ``path`` of a point lying on it."""
    seg = np.diff(path, axis=0)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*seg.T))])
    best = (np.inf, 0.0)
    for k in range(len(seg)):
        L2 = float(seg[k] @ seg[k])
        t = 0.0 if L2 == 0 else float(np.clip((p - path[k]) @ seg[k] / L2, 0.0, 1.0))
        q = path[k] + t * seg[k]
        d = float(np.hypot(*(p - q)))
        if d < best[0] - 1e-9:
            best = (d, cum[k] + t * math.sqrt(L2))
    assert best[0] < 1e-6, "node off its path"
    return best[1]


def _check_tether(h, world: World, params: PlannerParams, p_GC: np.ndarray) -> None:
    region = world.region(known_only=True)
    spacing = params.spacing
    nodes = h.p_GN
    prev = np.vstack([h.p_GL[None], nodes[:-1]])
    assert np.allclose(h.path[0], h.p_GL) and np.array_equal(nodes[-1], p_GC)
    s = np.array([0.0] + [_arc_position(h.path, p) for p in nodes])
    assert np.all(np.diff(s) <= spacing * (1 + 1e-9))
    assert np.all(np.hypot(*(nodes - prev).T) <= spacing * (1 + 1e-9))
    assert np.all(np.hypot(*(nodes - prev).T) <= params.sensing_range * (1 + 1e-9))
    assert region.line_of_sight(prev, nodes).all()
    assert not region.contains_interior(nodes).any()
    n13 = max(1, math.ceil((h.length - LENGTH_TOLERANCE) / spacing))
    if len(h.path) == 2:
        assert len(nodes) == n13  # eq. (13) exactly on a straight tether
    else:
        # Bent tethers: eq. (13), plus at most one node per corner the chain must honour.
        assert n13 <= len(nodes) <= n13 + len(h.path) - 2


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), sf=st.sampled_from([1.0, 2.0, 3.0]))
def test_every_tether_satisfies_the_chain_invariants(seed: int, sf: float) -> None:
    rng = np.random.default_rng(seed)
    world = _random_world(rng)
    params = PlannerParams(safety_factor=sf, clearance=float(rng.choice([0.0, 5.0, 10.0])))
    graph = VisibilityGraph(
        world.region(known_only=True), clearance=params.clearance, bounds=world.bounds
    )
    region = world.region(known_only=True)
    for p_GC in _random_path(rng, world, 4)[1:]:
        for lid, p_GL in world.connectivity_points.items():
            c = form_tether(
                lid,
                p_GL,
                p_GC.centroid,
                path_function=graph.path,
                region=region,
                params=params,
                delta=1.0,
            )
            if c.geometric_ok:
                _check_tether(c, world, params, p_GC.centroid)
            else:
                assert c.problem


@SETTINGS
@given(
    gamma=st.floats(-math.pi, math.pi),
    length=st.floats(0.0, 1500.0),
    sf=st.floats(1.0, 4.0),
)
def test_straight_tethers_have_eq13_nodes_on_the_line(
    gamma: float, length: float, sf: float
) -> None:
    world = World.create((-2000, -2000, 2000, 2000))
    params = PlannerParams(safety_factor=sf)
    u = np.array([math.cos(gamma), math.sin(gamma)])
    p_GL = np.array([-100.0, 50.0])
    p_GC = p_GL + length * u
    graph = VisibilityGraph(
        world.region(known_only=True), clearance=params.clearance, bounds=world.bounds
    )
    c = form_tether(
        "L0",
        p_GL,
        p_GC,
        path_function=graph.path,
        region=world.region(known_only=True),
        params=params,
        delta=1.0,
    )
    ratio = c.length / params.spacing
    if abs(ratio - round(ratio)) * params.spacing > 2 * LENGTH_TOLERANCE:
        assert c.n_nodes == max(1, math.ceil(ratio))  # eq. (13)
    j = np.arange(1, c.n_nodes)[:, None]
    assert np.allclose(c.p_GN[:-1], p_GL + j * params.spacing * u, atol=1e-6)  # eq. (11)
    assert np.array_equal(c.p_GN[-1], p_GC)  # eq. (14)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1))
def test_plans_allocate_one_to_one_and_sensor_paths_avoid_known_obstacles(seed: int) -> None:
    rng = np.random.default_rng(seed)
    world = _random_world(rng)
    configs = _random_path(rng, world, int(rng.integers(1, 5)))
    params = PlannerParams(n_sensors=int(rng.integers(4, 9)), clearance=5.0)
    try:
        plan = plan_tethers(world, configs, params)
    except InfeasibleError as exc:
        assert str(exc).startswith("configuration C")
        return
    region = world.region(known_only=True)
    for t, h in enumerate(plan.tethers):
        assert len(set(h.sensors)) == h.n_nodes == len(h.sensors)  # one-to-one, eq. (3)
        assert all(0 <= s < params.n_sensors for s in h.sensors)
        p_GC = configs[h.configuration - (h.kind == "intermediate")].centroid
        _check_tether(h, world, params, p_GC)
        assert np.allclose(plan.sensor_paths[list(h.sensors), t + 1], h.p_GN)
    for legs in plan.sensor_legs:
        for leg in legs:
            assert region.line_of_sight(leg[:-1], leg[1:]).all()
    # Tabu finds the same optimum of the outer loop.
    tabu = plan_tethers(
        world, configs, PlannerParams(**{**params.__dict__, "connectivity_search": "tabu"})
    )
    assert tabu.formation_cost == pytest.approx(plan.formation_cost, rel=1e-9)
