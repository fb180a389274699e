"""The 10,000-robot scenario (issue 20) loads, validates and plans.

Functional checks only, no timing (``benchmarks/bench_scale.py`` times it): every
configuration is the same connected 10,000-robot formation clear of the obstacles and inside
the bounds, and its tether plan is exactly the plan of a 10-robot swarm on the same path
(the planner sees only configuration poses), using every landmark's side of the path.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.models.swarm import SwarmConfiguration, random_topology
from tetherswarm.planning.serialize import plan_to_dict
from tetherswarm.planning.tether_plan import plan_tethers


@pytest.fixture(scope="module")
def huge_setup():
    return load_scenario(builtin_scenario_path("huge_swarm")).setup()


def test_huge_swarm_configurations_are_one_connected_10000_robot_formation(huge_setup):
    setup = huge_setup
    z_max = setup.sensing.sensing_range
    assert setup.roster.n_robots == 10_000
    assert len(setup.world.landmarks) >= 3 and len(setup.world.obstacles) >= 3
    xmin, ymin, xmax, ymax = setup.world.bounds
    region = setup.world.region(known_only=False)
    first = setup.configurations[0].p_GR - setup.configurations[0].centroid
    pairs = cKDTree(first).query_pairs(z_max, output_type="ndarray")
    adj = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(10_000,) * 2)
    assert connected_components(adj, directed=False)[0] == 1
    for c in setup.configurations:
        p = c.p_GR
        assert p.shape == (10_000, 2)
        assert np.allclose(p - c.centroid, first)
        assert not region.contains_interior(p).any()
        assert ((p >= [xmin, ymin]) & (p <= [xmax, ymax])).all()


def test_huge_swarm_plan_equals_the_plan_of_a_ten_robot_swarm(huge_setup):
    setup = huge_setup
    known = setup.world.known()
    plan = plan_tethers(known, setup.configurations, setup.planner)
    small = [
        SwarmConfiguration(c.X_GC, random_topology(10, rng=np.random.default_rng(k)))
        for k, c in enumerate(setup.configurations)
    ]
    a = plan_to_dict(plan)
    b = plan_to_dict(plan_tethers(known, small, setup.planner))
    a.pop("configurations", None)
    b.pop("configurations", None)
    assert a == b
    assert len({t.connectivity_point for t in plan.tethers}) >= 2
    assert any(t.kind == "intermediate" for t in plan.tethers)
    assert max(t.n_nodes for t in plan.tethers) <= setup.planner.n_sensors

