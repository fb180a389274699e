"""Tethers along bent shortest paths keep every link in range and sight (corner nodes)."""

import numpy as np
import pytest

from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.planning.tether_formation import (
    check_chain,
    n_tether_nodes,
    place_nodes,
    place_nodes_around_corners,
)
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import PlannerParams
from tetherswarm.world import Obstacle, World


def _wall_world(gap_y: float) -> World:
    wall = np.array([[240.0, -400.0], [260.0, -400.0], [260.0, gap_y], [240.0, gap_y]])
    return World.create((-600.0, -600.0, 900.0, 600.0), obstacles=(Obstacle(wall, True, "wall"),))


def _config_at(x: float, y: float) -> SwarmConfiguration:
    topology = np.array([[10.0, 0.0], [-10.0, 0.0]])
    return SwarmConfiguration(np.array([x, y, 0.0]), topology)


@pytest.mark.parametrize("gap_y", [120.0, 200.0, 300.0])
def test_tether_around_a_wall_keeps_the_chain(gap_y):
    world = _wall_world(gap_y)
    params = PlannerParams(n_sensors=12)
    configs = [_config_at(0.0, -150.0), _config_at(500.0, -150.0)]
    plan = plan_tethers(world, configs, params)
    tether = plan.final_tether(1)
    region = world.region(known_only=True)
    assert check_chain(tether.p_GL, tether.p_GN, region, params.sensing_range) == ""
    assert len(tether.path) > 2, "the shortest path must bend around the wall"
    # Eq. (13) is the lower bound; each honoured corner costs at most one node more.
    n13 = n_tether_nodes(tether.length, params.sensing_range, params.safety_factor)
    assert n13 <= tether.n_nodes <= n13 + len(tether.path) - 2
    np.testing.assert_allclose(tether.p_GN[-1], configs[1].centroid)


def test_corner_placement_equals_eq11_on_straight_paths(rng):
    region = _wall_world(120.0).region(known_only=True)
    for _ in range(20):
        a = rng.uniform([-500, -500], [200, 500])
        b = a + rng.uniform(-300, 300, 2)
        if not region.line_of_sight(a[None], b[None])[0]:
            continue
        path = np.array([a, b])
        length = float(np.hypot(*(b - a)))
        n = n_tether_nodes(length, 200.0, 2.0)
        np.testing.assert_allclose(
            place_nodes_around_corners(path, 100.0, region), place_nodes(path, 100.0, n)
        )
