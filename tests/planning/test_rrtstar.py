"""RRT* (ompl extra) against the exact visibility graph."""

from __future__ import annotations

import numpy as np
import pytest

from tetherswarm.geometry.shortest_path import VisibilityGraph
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import PlannerParams
from tetherswarm.world import Landmark, Obstacle, World

pytest.importorskip("ompl")

WALL = Obstacle(np.array([[30.0, -150.0], [60.0, -150.0], [60.0, 150.0], [30.0, 150.0]]))
TRIANGLE = Obstacle(np.array([[80.0, 50.0], [150.0, 50.0], [150.0, 100.0]]))


@pytest.mark.parametrize(
    ("start", "goal"), [((-200.0, 0.0), (200.0, 0.0)), ((-200.0, -200.0), (200.0, 150.0))]
)
def test_rrtstar_is_within_a_few_percent_of_the_exact_path(start, goal) -> None:
    from tetherswarm.planning.rrtstar import RRTStarPlanner

    world = World.create((-300, -300, 300, 300), obstacles=(WALL, TRIANGLE))
    graph = VisibilityGraph(world.region(known_only=True), clearance=5.0, bounds=world.bounds)
    exact = graph.path(start, goal)[1]
    path, length = RRTStarPlanner(world, clearance=5.0, seed=3, iterations=2500).path(start, goal)
    assert exact <= length <= 1.05 * exact
    assert np.allclose(path[0], start) and np.allclose(path[-1], goal)
    # The exact motion validator: no segment enters the real obstacles.
    assert world.region(known_only=True).line_of_sight(path[:-1], path[1:]).all()


def test_rrtstar_is_reproducible_for_a_seed() -> None:
    from tetherswarm.planning.rrtstar import RRTStarPlanner

    world = World.create((-300, -300, 300, 300), obstacles=(WALL,))
    runs = [
        RRTStarPlanner(world, clearance=5.0, seed=s, iterations=300).path((-200, 0), (200, 0))[1]
        for s in (7, 7, 8)
    ]
    assert runs[0] == runs[1] != runs[2]


def test_plan_with_rrtstar_matches_the_visibility_plan_in_the_open() -> None:
    world = World.create(
        (-100, -300, 1200, 300), landmarks=(Landmark("L1", np.array([600.0, 100.0])),)
    )
    configs_x = [0.0, 250.0, 500.0, 750.0]
    from tetherswarm.models.swarm import SwarmConfiguration

    configs = [SwarmConfiguration(np.array([x, 0.0, 0.0]), np.zeros((1, 2))) for x in configs_x]
    a = plan_tethers(world, configs, PlannerParams(n_sensors=5))
    b = plan_tethers(world, configs, PlannerParams(n_sensors=5, path_method="rrtstar"))
    assert [h.connectivity_point for h in a.tethers] == [h.connectivity_point for h in b.tethers]
    assert [h.length for h in a.tethers] == pytest.approx([h.length for h in b.tethers])
