"""Inner loop: node placement (eqs. 11-14), the chain condition and the cost of eq. (10)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetherswarm.geometry.shortest_path import VisibilityGraph
from tetherswarm.planning.tether_formation import (
    check_chain,
    default_delta,
    delta_table,
    form_tether,
    n_tether_nodes,
    place_nodes,
)
from tetherswarm.planning.types import PlannerParams
from tetherswarm.world import Landmark, Obstacle, World


@pytest.mark.parametrize(
    ("length", "expected"),
    [
        (0.0, 1),
        (1e-9, 1),
        (100.0, 1),
        (100.0 + 1e-7, 1),
        (100.01, 2),
        (499.99, 5),
        (500.0, 5),
        (500.0000001, 5),
        (500.001, 6),
    ],
)
def test_n_nodes_eq13_with_a_tolerance(length: float, expected: int) -> None:
    assert n_tether_nodes(length, sensing_range=200.0, safety_factor=2.0) == expected


def test_straight_tether_follows_eqs_11_to_14() -> None:
    world = World.create(
        (-1000, -1000, 1000, 1000), landmarks=(Landmark("L1", np.array([100.0, -50.0])),)
    )
    params = PlannerParams(sensing_range=200.0, safety_factor=2.5)
    graph = VisibilityGraph(
        world.region(known_only=True), clearance=params.clearance, bounds=world.bounds
    )
    p_GL, p_GC = np.array([100.0, -50.0]), np.array([-310.0, 260.0])
    c = form_tether(
        "L1",
        p_GL,
        p_GC,
        path_function=graph.path,
        region=world.region(known_only=True),
        params=params,
        delta=2.0,
    )
    length = float(np.hypot(*(p_GC - p_GL)))
    gamma = math.atan2(p_GC[1] - p_GL[1], p_GC[0] - p_GL[0])  # eq. (12)
    n = math.ceil(length / params.spacing)  # eq. (13)
    j = np.arange(1, n)[:, None]
    expected = p_GL + j * params.spacing * np.array([math.cos(gamma), math.sin(gamma)])  # eq. (11)
    assert c.n_nodes == n and c.geometric_ok
    assert np.allclose(c.p_GN[:-1], expected)
    assert np.array_equal(c.p_GN[-1], p_GC)  # eq. (14)
    assert c.length == pytest.approx(length) and c.cost == pytest.approx(2.0 * length)  # eq. (10)


def test_a_tether_around_an_obstacle_corner_puts_a_node_on_the_corner() -> None:
    # A thin wall: the path wraps its tip, and the chord between eq. (11)'s nodes on either
    # side of the tip passes through the wall; the corner itself becomes a node instead.
    wall = Obstacle(np.array([[100.0, -300.0], [104.0, -300.0], [104.0, 20.0], [100.0, 20.0]]))
    world = World.create((-400, -400, 400, 400), obstacles=(wall,))
    params = PlannerParams(clearance=5.0)
    graph = VisibilityGraph(
        world.region(known_only=True), clearance=params.clearance, bounds=world.bounds
    )
    region = world.region(known_only=True)
    path, length = graph.path(np.zeros(2), np.array([200.0, -100.0]))
    n13 = n_tether_nodes(length, params.sensing_range, params.safety_factor)
    assert "out of sight" in check_chain(
        np.zeros(2), place_nodes(path, params.spacing, n13), region, params.sensing_range
    )
    c = form_tether(
        "L0",
        np.zeros(2),
        np.array([200.0, -100.0]),
        path_function=graph.path,
        region=region,
        params=params,
        delta=1.0,
    )
    assert c.geometric_ok, c.problem
    corners = path[1:-1]
    assert any(np.allclose(node, corner) for node in c.p_GN for corner in corners)
    assert n13 <= c.n_nodes <= n13 + len(corners)


def test_default_delta_orders_home_base_below_landmarks_by_variance() -> None:
    d = [default_delta(1.0, home_base=True)] + [
        default_delta(s, home_base=False) for s in (1, 2, 3)
    ]
    assert d == sorted(d) and len(set(d)) == 4 and d[0] == 1.0


def test_delta_overrides_replace_defaults_and_are_validated() -> None:
    world = World.create((-10, -10, 10, 10), landmarks=(Landmark("L1", np.array([5.0, 0.0]), 3.0),))
    table = delta_table(world, PlannerParams(delta_overrides=(("L1", 0.5),)))
    assert table == {"L0": 1.0, "L1": 0.5}
    with pytest.raises(ValueError, match="unknown connectivity point 'L7'"):
        delta_table(world, PlannerParams(delta_overrides=(("L7", 0.5),)))
