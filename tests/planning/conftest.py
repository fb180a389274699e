"""Worlds and paths shared by the planning tests."""

from __future__ import annotations

import numpy as np
import pytest

from tetherswarm.models.swarm import SwarmConfiguration, random_topology
from tetherswarm.world import Landmark, Obstacle, World


def make_straight_path(n_configurations: int, step: float, *, n_robots: int = 10, seed: int = 0):
    """C_0 at the origin, then configurations ``step`` apart along +x."""
    rng = np.random.default_rng(seed)
    return [
        SwarmConfiguration(np.array([i * step, 0.0, 0.0]), random_topology(n_robots, rng=rng))
        for i in range(n_configurations + 1)
    ]


@pytest.fixture
def two_landmark_world() -> World:
    """Open world with L1 and L2 beside a straight path along +x and one box off it."""
    return World.create(
        (-200.0, -400.0, 2500.0, 400.0),
        landmarks=(
            Landmark("L1", np.array([800.0, 150.0])),
            Landmark("L2", np.array([1500.0, -150.0])),
        ),
        obstacles=(
            Obstacle(np.array([[300.0, 100.0], [400.0, 100.0], [400.0, 300.0], [300.0, 300.0]])),
        ),
    )


@pytest.fixture
def straight_path():
    """Factory of straight PTP paths along +x (see :func:`make_straight_path`)."""
    return make_straight_path
