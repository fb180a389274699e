"""Swarm configurations (eq. 16) and the random topology and PTP path generators."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.distance import pdist

from tetherswarm.geometry.se2 import transform_points, wrap_angle
from tetherswarm.models.swarm import SwarmConfiguration, random_ptp_path, random_topology

FAST = settings(max_examples=50, deadline=None)
robot_points = arrays(
    np.float64, st.tuples(st.integers(1, 12), st.just(2)), elements=st.floats(-1e3, 1e3)
)


@FAST
@given(robot_points, st.floats(-10, 10))
def test_from_global_round_trips(p_GR: np.ndarray, theta: float) -> None:
    C = SwarmConfiguration.from_global(p_GR, theta)
    assert C.n_robots == len(p_GR)
    assert np.allclose(C.p_GR, p_GR, atol=1e-9)
    assert np.allclose(C.centroid, p_GR.mean(axis=0), atol=1e-9)
    assert np.allclose(C.p_CR.mean(axis=0), 0.0, atol=1e-9)
    assert C.X_GC[2] == theta
    # The topology is the global layout seen from C (eq. 16 read backwards).
    assert np.allclose(transform_points(C.X_GC, C.p_CR), p_GR, atol=1e-9)


def test_p_GR_rotates_the_topology_about_the_centroid() -> None:
    p_CR = np.array([[10.0, 0.0], [-10.0, 0.0]])
    C = SwarmConfiguration(np.array([100.0, 50.0, np.pi / 2]), p_CR)
    assert np.allclose(C.p_GR, [[100.0, 60.0], [100.0, 40.0]])


# Up to 12 robots the 25 mm spacing fits easily in the 75 mm disc (random packing jams near
# 25); beyond that the generator may shrink the spacing, tested separately below.
@FAST
@given(st.integers(1, 12), st.integers(0, 2**32 - 1))
def test_random_topology_invariants(n: int, seed: int) -> None:
    radius, spacing = 75.0, 25.0
    p = random_topology(n, rng=np.random.default_rng(seed), radius=radius, min_spacing=spacing)
    assert p.shape == (n, 2)
    assert np.allclose(p.mean(axis=0), 0.0, atol=1e-9)
    if n > 1:
        d = pdist(p)
        # Every point was drawn in one disc, so every pair is within its diameter: the team
        # is connected at z_max = 200 mm.
        assert d.max() <= 2 * radius + 1e-9
        assert d.min() >= spacing - 1e-9


def test_random_topology_shrinks_the_spacing_when_crowded() -> None:
    # 40 points cannot keep 25 mm apart in a 30 mm disc; they still come, closer together.
    p = random_topology(
        40, rng=np.random.default_rng(2), radius=30.0, min_spacing=25.0, max_tries=500
    )
    d = pdist(p)
    assert p.shape == (40, 2)
    assert d.max() <= 60.0 + 1e-9
    assert 0.0 < d.min() < 25.0


def test_random_topology_is_seeded() -> None:
    a = random_topology(10, rng=np.random.default_rng(5))
    b = random_topology(10, rng=np.random.default_rng(5))
    c = random_topology(10, rng=np.random.default_rng(6))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


@FAST
@given(
    st.integers(1, 8),
    st.integers(1, 12),
    st.integers(0, 2**32 - 1),
    st.floats(50.0, 300.0),
    st.floats(0.0, 200.0),
)
def test_random_ptp_path_invariants(n_c, n_r, seed, step_min, extra) -> None:
    step_max = step_min + extra
    bound = 3 * step_max
    path = random_ptp_path(
        n_c, n_r, rng=np.random.default_rng(seed), step_min=step_min, step_max=step_max,
        bound_radius=bound, start=(10.0, -20.0),
    )  # fmt: skip
    assert len(path) == n_c + 1
    assert np.allclose(path[0].centroid, [10.0, -20.0])
    c = np.array([C.centroid for C in path])
    steps = np.hypot(*np.diff(c, axis=0).T)
    assert np.all(steps >= step_min - 1e-9) and np.all(steps <= step_max + 1e-9)
    assert np.all(np.hypot(*c[1:].T) <= bound + 1e-9)
    for C in path:
        assert C.n_robots == n_r
        assert -np.pi <= C.X_GC[2] <= np.pi
        assert np.allclose(C.p_CR.mean(axis=0), 0.0, atol=1e-9)
    if n_c >= 2:
        # Every configuration gets its own topology and heading.
        assert len({float(wrap_angle(C.X_GC[2])) for C in path}) == len(path)


def test_random_ptp_path_rejects_an_impossible_bound() -> None:
    with pytest.raises(ValueError, match="bound_radius too small"):
        random_ptp_path(2, 3, rng=np.random.default_rng(0), bound_radius=10.0, start=(500.0, 0))


def test_ten_robot_fixture(ten_robot_swarm: SwarmConfiguration) -> None:
    assert ten_robot_swarm.n_robots == 10
    assert np.allclose(ten_robot_swarm.p_GR.mean(axis=0), [250.0, 0.0])
    assert pdist(ten_robot_swarm.p_GR).min() >= 25.0 - 1e-9
