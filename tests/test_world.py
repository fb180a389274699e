"""World: validation messages and the known/true views of the obstacles."""

from __future__ import annotations

import re

import numpy as np
import pytest

from tetherswarm.errors import TetherswarmError
from tetherswarm.world import HOME_BASE_ID, Landmark, Obstacle, World, WorldError

BOUNDS = (-100.0, -100.0, 500.0, 300.0)
BOWTIE = np.array([[0.0, 50.0], [20.0, 70.0], [20.0, 50.0], [0.0, 70.0]])  # crosses at (10, 60)


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def lm(id_: str, x: float, y: float, scale: float = 1.0) -> Landmark:
    return Landmark(id_, np.array([x, y]), scale)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        pytest.param(
            dict(obstacles=(Obstacle(BOWTIE, name="bow"),)),
            "bow: polygon is not simple (Self-intersection[10 60])",
            id="bowtie",
        ),
        pytest.param(
            dict(obstacles=(Obstacle(np.array([[10, 10], [20, 20], [30, 30]])),)),
            "obstacles[0]: polygon is not simple (Self-intersection[20 20])",
            id="collinear",
        ),
        pytest.param(
            dict(obstacles=(Obstacle(np.array([[10, 10], [20, 20]])),)),
            "obstacles[0]: needs at least 3 vertices of (x, y)",
            id="two-vertices",
        ),
        pytest.param(
            dict(obstacles=(Obstacle(box(50, 50, 80, 80)), Obstacle(box(400, 0, 600, 50)))),
            "obstacles[1]: polygon extends outside the bounds (-100.0, -100.0, 500.0, 300.0)",
            id="obstacle-outside-bounds",
        ),
        pytest.param(
            dict(landmarks=(lm("L1", 100, 100),), obstacles=(Obstacle(box(50, 50, 150, 150)),)),
            "landmark L1: position [100.0, 100.0] lies inside an obstacle",
            id="landmark-inside-obstacle",
        ),
        pytest.param(
            dict(obstacles=(Obstacle(box(-50, -50, 50, 50), known=False),)),
            "home base L0 at (0, 0) lies inside an obstacle",
            id="home-base-inside-unknown-obstacle",
        ),
        pytest.param(
            dict(landmarks=(lm("L1", 100, 400),)),
            "landmark L1: position [100.0, 400.0] is outside the bounds",
            id="landmark-outside-bounds",
        ),
        pytest.param(
            dict(landmarks=(lm("L1", 100, 100), lm("L1", 200, 100))),
            "landmark L1: duplicate id",
            id="duplicate-landmark",
        ),
        pytest.param(
            dict(landmarks=(lm("L0", 100, 100),)),
            "landmark L0: duplicate id",
            id="landmark-named-like-home-base",
        ),
        pytest.param(
            dict(landmarks=(lm("L1", np.nan, 100),)),
            "landmark L1: position must be two finite numbers",
            id="landmark-nan",
        ),
        pytest.param(
            dict(landmarks=(lm("L1", 100, 100, scale=0.0),)),
            "landmark L1: variance_scale must be > 0",
            id="landmark-zero-variance",
        ),
    ],
)
def test_invalid_world_raises_with_exact_message(kwargs: dict, message: str) -> None:
    with pytest.raises(WorldError, match=f"^{re.escape(message)}$"):
        World.create(BOUNDS, **kwargs)


@pytest.mark.parametrize(
    ("bounds", "message"),
    [
        (
            (10.0, -10.0, 5.0, 10.0),
            "bounds: must satisfy xmin < xmax and ymin < ymax, got (10.0, -10.0, 5.0, 10.0)",
        ),
        ((10.0, 10.0, 50.0, 50.0), "bounds: the home base (0, 0) must lie inside the bounds"),
    ],
)
def test_invalid_bounds(bounds: tuple, message: str) -> None:
    with pytest.raises(WorldError, match=f"^{re.escape(message)}$"):
        World.create(bounds)


def test_world_error_is_a_user_error() -> None:
    assert issubclass(WorldError, TetherswarmError)
    assert issubclass(WorldError, ValueError)


def test_boundary_contact_is_allowed() -> None:
    # A landmark on an obstacle's edge and an obstacle touching the home base are valid.
    world = World.create(
        BOUNDS,
        landmarks=(lm("L1", 50, 100),),
        obstacles=(Obstacle(box(0, 0, 50, 200)), Obstacle(box(-100, -100, 500, -90))),
    )
    assert len(world.obstacles) == 2


def test_known_view_and_regions() -> None:
    hidden = Obstacle(box(200, 0, 250, 200), known=False, name="hidden")
    shown = Obstacle(box(50, 0, 100, 200), known=True, name="shown")
    world = World.create(BOUNDS, landmarks=(lm("L1", 300, 100, 2.0),), obstacles=(shown, hidden))
    probe = np.array([[75.0, 100.0], [225.0, 100.0]])
    assert world.region(known_only=False).contains_interior(probe).tolist() == [True, True]
    assert world.region(known_only=True).contains_interior(probe).tolist() == [True, False]
    known = world.known()
    assert [o.name for o in known.obstacles] == ["shown"]
    assert known.region(known_only=False).contains_interior(probe).tolist() == [True, False]
    revealed = world.with_revealed([1])
    assert all(o.known for o in revealed.obstacles)
    assert revealed.region(known_only=True).contains_interior(probe).tolist() == [True, True]
    # The original is unchanged (frozen, its cached regions too).
    assert world.region(known_only=True).contains_interior(probe).tolist() == [True, False]


def test_landmark_accessors(two_landmark_world: World) -> None:
    w = two_landmark_world
    assert w.p_GL.shape == (2, 2)
    assert np.array_equal(w.p_GL, [[600.0, 0.0], [1000.0, 500.0]])
    points = w.connectivity_points
    assert list(points) == [HOME_BASE_ID, "L1", "L2"]
    assert np.array_equal(points[HOME_BASE_ID], [0.0, 0.0])
    assert w.landmark_index("L2") == 1
    with pytest.raises(KeyError):
        w.landmark_index("L9")
    assert World.create(BOUNDS).p_GL.shape == (0, 2)


def test_with_obstacles_adds_known_obstacles(corridor_world: World) -> None:
    extra = Obstacle(box(1000, -200, 1040, -100), name="extra")
    w = corridor_world.with_obstacles((extra,))
    assert len(w.obstacles) == len(corridor_world.obstacles) + 1
    assert w.region(known_only=True).contains_interior([(1020, -150)]).tolist() == [True]
    assert corridor_world.region(known_only=True).contains_interior([(1020, -150)]).tolist() == [
        False
    ]


def test_corridor_fixture_geometry(corridor_world: World) -> None:
    region = corridor_world.region(known_only=True)
    # Along the corridor: blocked above the wall's lower end, open below it.
    assert region.line_of_sight([(300, 100)], [(900, 100)]).tolist() == [False]
    assert region.line_of_sight([(300, -100)], [(900, -100)]).tolist() == [True]
