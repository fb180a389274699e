"""Tether links keep the planner's clearance from known obstacles (issue 15).

The checks here measure distances with shapely on the raw obstacle polygons, independently
of the planner's own predicate (:func:`~tetherswarm.planning.tether_formation.links_clear`).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, Polygon

from tetherswarm.errors import InfeasibleError
from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.geometry.shortest_path import VisibilityGraph
from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.planning.tether_formation import check_chain, form_tether, links_clear
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import Plan, PlannerParams
from tetherswarm.world import Obstacle, World

TOLERANCE = 1e-6  # [mm]


def _link_gaps(plan: Plan) -> list[tuple[str, float, float]]:
    """(tether and link, distance to the known obstacles, the clearance it owes) per link."""
    known = shapely.union_all([Polygon(o.vertices) for o in plan.world.obstacles if o.known])
    c = plan.params.clearance
    out = []
    for h in plan.tethers:
        chain = np.vstack([h.p_GL[None], h.p_GN])
        for k in range(1, len(chain)):
            a, b = chain[k - 1], chain[k]
            # A link to the connectivity point or the centroid that itself stands closer
            # owes only what that point has; links between nodes owe the full clearance.
            ends = [known.distance(Point(a))] if k == 1 else []
            ends += [known.distance(Point(b))] if k == len(chain) - 1 else []
            owed = min([c, *ends])
            gap = known.distance(LineString([a, b]) if np.any(a != b) else Point(a))
            out.append((f"C{h.configuration} {h.kind} link {k}", gap, owed))
    return out


def _u_world(tip: float = 720.0) -> tuple[World, list[SwarmConfiguration]]:
    U = np.array([[100, -150], [tip, -150], [tip, -146], [104, -146], [104, 146], [tip, 146],
                  [tip, 150], [100, 150]], dtype=float)  # fmt: skip
    world = World.create((-300, -400, 1100, 600), obstacles=(Obstacle(U, True, "U"),))
    topo = np.array([[10.0, 0.0], [-10.0, 0.0]])
    centres = [(0, 0), (0, 300), (tip + 130, 300), (tip + 130, 0), (tip - 200, 0)]
    return world, [SwarmConfiguration(np.array([x, y, 0.0]), topo) for x, y in centres]


def test_the_thin_armed_u_tether_honours_both_bends_at_the_tip() -> None:
    world, configs = _u_world()
    plan = plan_tethers(world, configs, PlannerParams(n_sensors=14))
    h = plan.final_tether(4)
    assert h.n_nodes == 13
    # Every bend of the path is a node: no link cuts the arm's tip.
    for corner in h.path[1:-1]:
        assert np.min(np.hypot(*(h.p_GN - corner).T)) < 1e-9
    for where, gap, owed in _link_gaps(plan):
        assert gap >= owed - TOLERANCE, where
    with pytest.raises(InfeasibleError, match="C4: best connectivity point L0 needs 13 sensors"):
        plan_tethers(world, configs, PlannerParams(n_sensors=12))


@pytest.mark.parametrize("name", ["u_thin_arms", "large_swarm", "corridor_wall"])
def test_no_planned_link_of_a_shipped_scenario_comes_closer_than_the_clearance(name: str) -> None:
    setup = load_scenario(builtin_scenario_path(name)).setup()
    plan = plan_tethers(setup.world.known(), setup.configurations, setup.planner)
    gaps = _link_gaps(plan)
    assert gaps
    for where, gap, owed in gaps:
        assert gap >= owed - TOLERANCE, where


def test_random_tethers_keep_the_clearance(rng: np.random.Generator) -> None:
    for _ in range(6):
        polys = []
        for _ in range(6):
            c = rng.uniform(-400, 400, 2)
            hull = shapely.convex_hull(shapely.multipoints(c + rng.uniform(-70, 70, (5, 2))))
            if hull.distance(Point(0, 0)) > 40 and all(hull.distance(p) > 30 for p in polys):
                polys.append(hull)
        obstacles = tuple(Obstacle(np.asarray(p.exterior.coords)[:-1]) for p in polys)
        world = World.create((-600, -600, 600, 600), obstacles=obstacles)
        params = PlannerParams(clearance=float(rng.choice([5.0, 10.0, 20.0])))
        region = world.region(known_only=True)
        graph = VisibilityGraph(region, clearance=params.clearance, bounds=world.bounds)
        known = shapely.union_all(polys)
        for _ in range(6):
            goal = rng.uniform(-550, 550, 2)
            if known.distance(Point(goal)) < params.clearance:
                continue
            t = form_tether("L0", np.zeros(2), goal, path_function=graph.path, region=region,
                            params=params, delta=1.0)  # fmt: skip
            if not t.geometric_ok:
                continue
            chain = np.vstack([np.zeros((1, 2)), t.p_GN])
            for a, b in itertools.pairwise(chain):
                line = LineString([a, b]) if np.any(a != b) else Point(a)
                assert known.distance(line) >= params.clearance - TOLERANCE
                assert np.hypot(*(b - a)) <= params.spacing * (1 + 1e-9)


def test_a_link_inside_the_clearance_is_named_with_its_nodes() -> None:
    box = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]])
    world = World.create((-300, -300, 300, 300), obstacles=(Obstacle(box),))
    region = world.region(known_only=True)
    p_GL = np.array([-50.0, 104.0])
    nodes = np.array([[0.0, 120.0], [150.0, 104.0]])  # link 2 passes 9.3 mm from a corner
    assert check_chain(p_GL, nodes, region, 200.0) == ""
    assert check_chain(p_GL, nodes, region, 200.0, clearance=10.0) == (
        "link 2 (node 1 -> node 2) passes within the 10 mm clearance of an obstacle"
    )
    assert links_clear(p_GL[None], nodes[:1], region, 10.0).tolist() == [True]
    # A path that grazes the box within the clearance is refused, naming the link; its
    # nodes 4 mm above the box do not excuse their links.

    def grazing(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
        path = np.array([a, [50.0, 104.0], b])
        return path, float(np.sum(np.hypot(*np.diff(path, axis=0).T)))

    t = form_tether("L1", p_GL, np.array([150.0, 104.0]), path_function=grazing, region=region,
                    params=PlannerParams(), delta=1.0)  # fmt: skip
    assert not t.geometric_ok
    assert t.problem.startswith("link ") and "within the 10 mm clearance" in t.problem
