"""Line of sight against obstacle regions: the cases of the issue and a shapely reference."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from tetherswarm.geometry.regions import Region

SQUARE = [(0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)]


@pytest.fixture
def square() -> Region:
    return Region([SQUARE])


@pytest.mark.parametrize(
    ("a", "b", "visible"),
    [
        pytest.param((-50, -50), (150, -50), True, id="clear"),
        pytest.param((-50, 50), (150, 50), False, id="through-interior"),
        pytest.param((-50, 50), (50, 50), False, id="ends-inside"),
        pytest.param((20, 20), (80, 80), False, id="wholly-inside"),
        pytest.param((-50, 50), (50, -50), True, id="grazes-vertex"),
        pytest.param((-100, 300), (300, -100), True, id="grazes-opposite-vertex"),
        pytest.param((-50, 0), (150, 0), True, id="along-an-edge"),
        pytest.param((20, 100), (80, 100), True, id="inside-an-edge"),
        pytest.param((-50, 50), (0, 50), True, id="ends-on-boundary"),
        pytest.param((0, 50), (50, 50), False, id="starts-on-boundary-goes-in"),
        pytest.param((0, 0), (100, 100), False, id="diagonal-vertex-to-vertex"),
        pytest.param((0, 0), (100, 0), True, id="vertex-to-vertex-along-edge"),
    ],
)
def test_line_of_sight_cases(square: Region, a, b, visible: bool) -> None:
    assert square.line_of_sight([a], [b]).tolist() == [visible]
    # Symmetric in the end points.
    assert square.line_of_sight([b], [a]).tolist() == [visible]


@pytest.mark.parametrize(
    ("p", "visible"), [((-10, 50), True), ((0, 50), True), ((100, 100), True), ((50, 50), False)]
)
def test_degenerate_segment_is_visible_unless_inside(square: Region, p, visible: bool) -> None:
    assert square.line_of_sight([p], [p]).tolist() == [visible]


def test_shared_edge_of_two_obstacles_is_interior() -> None:
    # Two boxes sharing the edge x = 100: a segment along it runs through their union.
    region = Region([SQUARE, [(100, 0), (200, 0), (200, 100), (100, 100)]])
    assert region.line_of_sight([(100, -50)], [(100, 150)]).tolist() == [False]
    # Their common outer edge y = 0 is still only boundary.
    assert region.line_of_sight([(-50, 0)], [(250, 0)]).tolist() == [True]


def test_empty_region_sees_everything() -> None:
    region = Region([])
    assert region.is_empty
    assert region.line_of_sight([(0, 0), (1, 1)], [(5, 5), (1, 1)]).tolist() == [True, True]
    assert region.contains_interior([(0, 0)]).tolist() == [False]
    assert region.segment_blocked_fraction([(0, 0)], [(5, 5)]).tolist() == [1.0]


def test_no_segments() -> None:
    region = Region([SQUARE])
    assert region.line_of_sight(np.zeros((0, 2)), np.zeros((0, 2))).shape == (0,)


def reference_visible(union: Polygon, a: np.ndarray, b: np.ndarray) -> bool:
    """Per-pair reference: the segment's interior does not meet the union's interior."""
    if np.array_equal(a, b):
        return not union.contains(Point(a))
    # DE-9IM: interior(union) x interior(segment) empty. The segment's end points are its
    # boundary; an end point strictly inside already makes the interiors meet.
    return not union.relate_pattern(LineString([a, b]), "T********")


def random_obstacles(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    polys = []
    for _ in range(n):
        c = rng.uniform(-400, 400, size=2)
        if rng.random() < 0.5:
            w, h = rng.uniform(20, 150, size=2)
            polys.append(c + np.array([[0, 0], [w, 0], [w, h], [0, h]]))
        else:
            tri = c + rng.uniform(-100, 100, size=(3, 2))
            if Polygon(tri).area > 100:
                polys.append(tri)
    return polys


def test_vectorised_equals_per_pair_shapely_reference() -> None:
    rng = np.random.default_rng(7)
    for _ in range(5):
        polys = random_obstacles(rng, 6)
        region = Region(polys)
        union = shapely.union_all([Polygon(p) for p in polys])
        verts = np.vstack(polys)
        n = 400
        a = rng.uniform(-500, 500, size=(n, 2))
        b = rng.uniform(-500, 500, size=(n, 2))
        # Plenty of end points exactly on vertices, so grazing and edge cases occur.
        on_vertex = rng.random(n) < 0.4
        a[on_vertex] = verts[rng.integers(len(verts), size=on_vertex.sum())]
        on_vertex = rng.random(n) < 0.4
        b[on_vertex] = verts[rng.integers(len(verts), size=on_vertex.sum())]
        b[:10] = a[:10]  # degenerate segments
        got = region.line_of_sight(a, b)
        want = [reference_visible(union, a[k], b[k]) for k in range(n)]
        assert got.tolist() == want
        assert 0 < got.sum() < n  # both outcomes occur


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_blocked_fraction_contact_is_on_boundary_and_approach_is_outside(seed: int) -> None:
    rng = np.random.default_rng(seed)
    polys = random_obstacles(rng, 4)
    region = Region(polys)
    n = 40
    a = rng.uniform(-500, 500, size=(n, 2))
    a = a[~region.contains_interior(a)]
    b = rng.uniform(-500, 500, size=(len(a), 2))
    frac = region.segment_blocked_fraction(a, b)
    visible = region.line_of_sight(a, b)
    assert np.all((0.0 <= frac) & (frac <= 1.0))
    # Exactly the blocked segments stop short (a segment blocked only at its very end point is
    # not blocked: that end point is on the boundary).
    assert np.array_equal(frac < 1.0, ~visible)
    for k in np.flatnonzero(~visible):
        contact = a[k] + frac[k] * (b[k] - a[k])
        length = np.hypot(*(b[k] - a[k]))
        assert region.geometry.boundary.distance(Point(contact)) <= 1e-6 * max(1.0, length)
        # Up to the contact point (less rounding) the segment stays outside ...
        before = a[k] + frac[k] * (1 - 1e-9) * (b[k] - a[k])
        assert region.line_of_sight(a[k][None], before[None])[0]
        # ... and just beyond it, it is inside.
        beyond = a[k] + min(frac[k] + 1e-4, 1.0) * (b[k] - a[k])
        assert not region.line_of_sight(a[k][None], beyond[None])[0]


def test_blocked_fraction_known_values(square: Region) -> None:
    frac = square.segment_blocked_fraction(
        [(-100, 50), (-100, 50), (50, 50)], [(100, 50), (-10, 50), (50, 200)]
    )
    # Enters at x = 0, halfway along; the second is clear; the third starts inside.
    assert frac.tolist() == pytest.approx([0.5, 1.0, 0.0])


def test_contains_interior_excludes_boundary(square: Region) -> None:
    pts = [(50, 50), (0, 50), (100, 100), (150, 50)]
    assert square.contains_interior(pts).tolist() == [True, False, False, False]
