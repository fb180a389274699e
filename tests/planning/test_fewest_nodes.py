"""A tether uses the fewest nodes that keep every link in range and in sight with the clearance.

The check is independent of the planner: each link's distance to each known obstacle is
measured with shapely, and the fewest nodes is found by brute force (breadth-first search over
points every 0.5 mm along the path and its vertices).
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from tetherswarm.geometry.regions import Region
from tetherswarm.geometry.shortest_path import VisibilityGraph
from tetherswarm.planning.tether_formation import place_nodes_around_corners

SPACING = 100.0
CLEARANCE = 10.0
# The thin-armed U of the u_thin_arms scenario and a box beside its tip.
U = [(100, -150), (720, -150), (720, -146), (104, -146), (104, 146), (720, 146), (720, 150),
     (100, 150)]  # fmt: skip
BOX = [(800, -320), (860, -320), (860, -200), (800, -200)]


def _link_ok(polygons: list[shapely.Polygon], a: np.ndarray, b: np.ndarray) -> bool:
    link = shapely.LineString([a, b])
    return float(np.hypot(*(b - a))) <= SPACING + 1e-6 and all(
        link.distance(poly) >= CLEARANCE - 1e-6 for poly in polygons
    )


def _fewest(polygons: list[shapely.Polygon], path: np.ndarray) -> int:
    """Fewest nodes (the last at the path's end) on the path, by breadth-first search."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.unique(np.concatenate([np.arange(0.0, cum[-1], 0.5), cum]))
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    p = path[k] + ((s - cum[k]) / seg[k])[:, None] * (path[k + 1] - path[k])
    hops = np.full(len(s), np.inf)
    hops[0] = 0.0
    for i in range(len(s)):  # s is sorted: a node's successors lie farther along
        if not np.isfinite(hops[i]):
            continue
        for j in range(i + 1, len(s)):
            if s[j] - s[i] > SPACING + 1e-6 and np.hypot(*(p[j] - p[i])) > SPACING + 1e-6:
                break  # farther along the path than a link can reach (chords <= arcs)
            if hops[j] > hops[i] + 1 and _link_ok(polygons, p[i], p[j]):
                hops[j] = hops[i] + 1
    return int(hops[-1])


@pytest.mark.parametrize(
    ("start", "goal"),
    [((0.0, -250.0), (600.0, 0.0)),  # into the U round the tip of its lower arm
     ((-100.0, 0.0), (600.0, 0.0)),  # round the U's back and the tip: two pairs of bends
     ((900.0, -350.0), (600.0, 0.0)),  # past the box, round the tip
     ((950.0, -260.0), (600.0, -60.0))],  # fmt: skip
)
def test_corner_nodes_are_the_fewest_that_keep_every_link_in_range_and_clear(start, goal):
    polygons = [shapely.Polygon(U), shapely.Polygon(BOX)]
    region = Region([U, BOX])
    path, length = VisibilityGraph(region, clearance=CLEARANCE).path(start, goal)
    assert np.isfinite(length) and len(path) > 2  # a bent path
    nodes = place_nodes_around_corners(path, SPACING, region, clearance=CLEARANCE)
    chain = np.vstack([path[:1], nodes])
    for a, b in zip(chain[:-1], chain[1:], strict=True):
        assert _link_ok(polygons, a, b), f"link {a} -> {b}"
    np.testing.assert_allclose(nodes[-1], path[-1])
    assert len(nodes) == _fewest(polygons, path)
