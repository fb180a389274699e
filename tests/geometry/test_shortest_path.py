"""Exact visibility-graph shortest paths against an exhaustive search, and their rules."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from tetherswarm.geometry.regions import Region
from tetherswarm.geometry.shortest_path import (
    VisibilityGraph,
    points_at_arc_length,
    polyline_length,
    shortest_path,
)
from tetherswarm.world import Obstacle, World


def _random_polygon(rng: np.random.Generator, centre: np.ndarray, size: float) -> np.ndarray:
    pts = centre + rng.uniform(-size, size, size=(int(rng.integers(3, 6)), 2))
    hull = shapely.convex_hull(shapely.multipoints(pts))
    return np.asarray(hull.exterior.coords)[:-1]


def _brute_force(graph: VisibilityGraph, s: np.ndarray, g: np.ndarray) -> float:
    """Shortest length over *all* simple vertex sequences (depth-first, bound-pruned)."""
    pts = np.vstack([s, g, graph.p_V])
    n = len(pts)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    vis = graph.inflated.line_of_sight(pts[i.ravel()], pts[j.ravel()]).reshape(n, n)
    w = np.hypot(*(pts[i] - pts[j]).transpose(2, 0, 1))
    best = [np.inf]

    def dfs(node: int, length: float, used: set[int]) -> None:
        if length >= best[0]:
            return
        if vis[node, 1]:
            best[0] = min(best[0], length + w[node, 1])
        for nxt in range(2, n):
            if nxt not in used and vis[node, nxt]:
                dfs(nxt, length + w[node, nxt], used | {nxt})

    dfs(0, 0.0, {0})
    return best[0]


def _check_path(path: np.ndarray, s, g, region: Region) -> None:
    assert np.allclose(path[0], s) and np.allclose(path[-1], g)
    assert region.line_of_sight(path[:-1], path[1:]).all()


@pytest.mark.parametrize("seed", range(25))
def test_equals_exhaustive_search_on_small_maps(seed: int) -> None:
    rng = np.random.default_rng(seed)
    polys = [
        _random_polygon(rng, rng.uniform(-40, 40, 2), 30.0) for _ in range(int(rng.integers(1, 3)))
    ]
    region = Region(polys)
    clearance = float(rng.choice([0.0, 4.0]))
    graph = VisibilityGraph(region, clearance=clearance)
    while True:
        s, g = rng.uniform(-100, 100, size=(2, 2))
        if not graph.inflated.contains_interior(np.vstack([s, g])).any():
            break
    path, length = graph.path(s, g)
    brute = _brute_force(graph, s, g)
    assert length == pytest.approx(brute, rel=1e-12, abs=1e-9)
    assert polyline_length(path) == pytest.approx(length, rel=1e-12)
    _check_path(path, s, g, graph.inflated)
    assert graph.distances(s[None], g[None])[0, 0] == pytest.approx(length, rel=1e-12)


def test_no_obstacles_gives_the_straight_segment() -> None:
    path, length = shortest_path([1, 2], [4, 6], Region([]), clearance=10.0)
    assert length == pytest.approx(5.0)
    assert path.tolist() == [[1.0, 2.0], [4.0, 6.0]]


def test_path_keeps_the_clearance_and_goes_around() -> None:
    square = [(-10, -10), (10, -10), (10, 10), (-10, 10)]
    path, length = shortest_path([-50, 0], [50, 0], Region([square]), clearance=5.0)
    # Around the 30 x 30 inflated square: two straight legs to its corners plus a side.
    expected = 2 * np.hypot(35.0, 15.0) + 30.0
    assert length == pytest.approx(expected)
    geom = shapely.Polygon(square)
    dist = shapely.distance(geom, shapely.linestrings(path))
    assert dist >= 5.0 - 1e-9


def test_endpoint_inside_the_inflation_still_has_a_path() -> None:
    square = [(-10, -10), (10, -10), (10, 10), (-10, 10)]
    graph = VisibilityGraph(Region([square]), clearance=5.0)
    start = np.array([-12.0, 0.0])  # 2 mm from the real obstacle: inside the inflation
    path, length = graph.path(start, [50, 0])
    assert np.isfinite(length)
    _check_path(path, start, [50, 0], graph.real)
    # Every edge but the first keeps the full clearance.
    assert graph.inflated.line_of_sight(path[1:-1], path[2:]).all()


def test_endpoint_inside_a_real_obstacle_has_no_path() -> None:
    square = [(-10, -10), (10, -10), (10, 10), (-10, 10)]
    path, length = shortest_path([0, 0], [50, 0], Region([square]), clearance=5.0)
    assert length == np.inf and path.shape == (0, 2)
    d = VisibilityGraph(Region([square]), clearance=5.0).distances([[0, 0], [-50, 0]], [[50, 0]])
    assert d[0, 0] == np.inf and np.isfinite(d[1, 0])


def test_world_bounds_are_walls_and_unknown_obstacles_are_ignored() -> None:
    # A wall from the bottom bound with a gap at the top: the path must use the gap.
    wall = Obstacle(np.array([[90.0, -100.0], [110.0, -100.0], [110.0, 60.0], [90.0, 60.0]]))
    hidden = Obstacle(
        np.array([[140.0, -50.0], [160.0, -50.0], [160.0, 50.0], [140.0, 50.0]]), known=False
    )
    world = World.create((0.0, -100.0, 200.0, 100.0), obstacles=(wall, hidden))
    path, length = shortest_path(
        [50, 0], [180, 0], world.region(known_only=True), clearance=5.0, bounds=world.bounds
    )
    assert np.isfinite(length)
    assert np.all(path[:, 1] <= 100.0 - 5.0 + 1e-9) and np.all(path[:, 1] >= -100.0)
    assert np.max(path[:, 1]) >= 60.0 + 5.0 - 1e-9
    # The unknown obstacle does not bend the path: after the gap it heads straight to the goal.
    assert np.allclose(path[-1], [180, 0])
    assert not world.region(known_only=False).line_of_sight(path[-2:-1], path[-1:])[0]


def test_distances_match_single_queries() -> None:
    rng = np.random.default_rng(3)
    region = Region([_random_polygon(rng, np.zeros(2), 30.0)])
    graph = VisibilityGraph(region, clearance=2.0)
    A = rng.uniform(-80, 80, size=(5, 2))
    B = rng.uniform(-80, 80, size=(4, 2))
    D = graph.distances(A, B)
    for a in range(5):
        for b in range(4):
            assert D[a, b] == pytest.approx(graph.path(A[a], B[b])[1], rel=1e-12)


def test_points_at_arc_length_lie_on_the_polyline() -> None:
    path = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]])
    pts = points_at_arc_length(path, [0.0, 2.5, 5.0, 8.0, 11.0, 50.0])
    assert np.allclose(pts, [[0, 0], [1.5, 2.0], [3, 4], [3, 7], [3, 10], [3, 10]])


def test_a_world_is_refused_with_a_message_saying_what_to_pass() -> None:
    world = World.create((0.0, -100.0, 200.0, 100.0))
    with pytest.raises(TypeError, match=r"VisibilityGraph: obstacles must be a Region, got World"):
        VisibilityGraph(world, clearance=5.0)  # type: ignore[arg-type]
