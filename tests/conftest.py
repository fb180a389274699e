"""Shared fixtures: named worlds and swarms used across the test suite.

Append new fixtures at the end; do not change the meaning of existing ones (other tests rely
on their geometry). All lengths in mm.
"""

from __future__ import annotations

import numpy as np
import pytest

from tetherswarm.models.swarm import SwarmConfiguration, random_topology
from tetherswarm.world import Landmark, Obstacle, World

#: Half-width of the corridor of :func:`corridor_world` [mm].
CORRIDOR_HALF_WIDTH = 200.0


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator; each test gets a fresh one with the same seed."""
    return np.random.default_rng(20220601)


@pytest.fixture
def corridor_world() -> World:
    """A 400 mm wide corridor along +x from the home base, with a wall across half of it.

    - bounds ``(-200, -400, 1600, 400)``;
    - corridor walls ``y in [200, 300]`` and ``y in [-300, -200]`` for ``x in [100, 1500]``
      (known);
    - ``"wall"``: a known wall ``x in [600, 640]`` hanging from the upper corridor wall down to
      ``y = 0``, so the way along the corridor passes below it (``y in [-200, 0]``);
    - no landmarks (the only connectivity point is L0).
    """
    return World.create(
        (-200.0, -400.0, 1600.0, 400.0),
        obstacles=(
            Obstacle(_box(100, 200, 1500, 300), known=True, name="upper"),
            Obstacle(_box(100, -300, 1500, -200), known=True, name="lower"),
            Obstacle(_box(600, 0, 640, 200), known=True, name="wall"),
        ),
    )


@pytest.fixture
def two_landmark_world() -> World:
    """Open world with two landmarks and one known obstacle between them.

    - bounds ``(-500, -500, 1500, 1000)``;
    - ``L1`` at ``(600, 0)`` with variance scale 1, ``L2`` at ``(1000, 500)`` with scale 2;
    - ``"block"``: a known box ``x in [700, 900], y in [100, 300]``.
    """
    return World.create(
        (-500.0, -500.0, 1500.0, 1000.0),
        landmarks=(
            Landmark("L1", np.array([600.0, 0.0]), 1.0),
            Landmark("L2", np.array([1000.0, 500.0]), 2.0),
        ),
        obstacles=(Obstacle(_box(700, 100, 900, 300), known=True, name="block"),),
    )


@pytest.fixture
def ten_robot_swarm() -> SwarmConfiguration:
    """A 10-robot configuration centred at (250, 0), heading 0 (Fig. 8 scale).

    Topology: :func:`random_topology` with its defaults (disc radius 75 mm, spacing 25 mm)
    from a fixed seed, so it is the same in every test.
    """
    p_CR = random_topology(10, rng=np.random.default_rng(8))
    return SwarmConfiguration(np.array([250.0, 0.0, 0.0]), p_CR)


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    """Counter-clockwise vertices of an axis-aligned box."""
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
