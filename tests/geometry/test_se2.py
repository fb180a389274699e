"""SE(2) helpers: group identities, round trips and angle wrapping."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from tetherswarm.geometry.se2 import (
    compose,
    invert,
    relative_range_bearing,
    rot2,
    transform_points,
    wrap_angle,
)

coord = st.floats(-1e4, 1e4, allow_nan=False)
angle = st.floats(-20.0, 20.0, allow_nan=False)
poses = st.tuples(coord, coord, angle).map(lambda t: np.array(t, dtype=float))
points = arrays(np.float64, st.tuples(st.integers(1, 5), st.just(2)), elements=coord)
# Any finite angle, including huge ones and those a rounding step away from +-pi.
any_angle = st.one_of(
    st.floats(-1e6, 1e6, allow_nan=False),
    st.sampled_from([np.pi, -np.pi, np.nextafter(-np.pi, -4.0), np.nextafter(np.pi, 4.0),
                     3 * np.pi, -3 * np.pi, 0.0, -0.0]),
)  # fmt: skip

FAST = settings(max_examples=60, deadline=None)


def angle_close(a: np.ndarray, b: np.ndarray, atol: float = 1e-9) -> bool:
    return bool(np.all(np.abs(wrap_angle(np.asarray(a) - np.asarray(b))) <= atol))


@FAST
@given(any_angle)
def test_wrap_angle_range_and_idempotence(a: float) -> None:
    w = float(wrap_angle(a))
    assert -np.pi <= w < np.pi
    assert float(wrap_angle(w)) == w
    # It only removes whole turns.
    turns = (a - w) / (2 * np.pi)
    assert abs(turns - round(turns)) <= 1e-9 * max(1.0, abs(a))


def test_wrap_angle_vectorised_matches_scalar() -> None:
    a = np.linspace(-30, 30, 101)
    assert np.array_equal(wrap_angle(a), [float(wrap_angle(x)) for x in a])


@FAST
@given(angle)
def test_rot2_is_a_rotation(theta: float) -> None:
    R = rot2(theta)
    assert np.allclose(R @ R.T, np.eye(2), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(rot2(-theta), R.T, atol=1e-12)


@FAST
@given(poses)
def test_compose_with_inverse_is_identity(X: np.ndarray) -> None:
    scale = 1e-9 * max(1.0, float(np.abs(X[:2]).max()))
    for X_AA in (compose(X, invert(X)), compose(invert(X), X)):
        assert np.allclose(X_AA[:2], 0.0, atol=scale)
        assert angle_close(X_AA[2], 0.0)
    back = invert(invert(X))
    assert np.allclose(back[:2], X[:2], atol=scale)
    assert angle_close(back[2], X[2])


@FAST
@given(poses, poses, poses)
def test_compose_is_associative(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> None:
    left = compose(compose(A, B), C)
    right = compose(A, compose(B, C))
    assert np.allclose(left[:2], right[:2], atol=1e-7)
    assert angle_close(left[2], right[2])


@FAST
@given(poses, points)
def test_transform_then_inverse_transform_round_trips(X: np.ndarray, p: np.ndarray) -> None:
    q = transform_points(invert(X), transform_points(X, p))
    assert np.allclose(q, p, atol=1e-7)


@FAST
@given(poses, poses, points)
def test_transform_of_composition(A: np.ndarray, B: np.ndarray, p: np.ndarray) -> None:
    direct = transform_points(compose(A, B), p)
    chained = transform_points(A, transform_points(B, p))
    assert np.allclose(direct, chained, atol=1e-7)


def test_compose_broadcasts_over_many_poses() -> None:
    A = np.array([10.0, -5.0, 0.7])
    B = np.array([[1.0, 2.0, 0.1], [-3.0, 4.0, -2.0], [0.0, 0.0, 3.0]])
    many = compose(A, B)
    assert many.shape == (3, 3)
    for k in range(3):
        assert np.allclose(many[k], compose(A, B[k]))


@FAST
@given(poses, points)
def test_range_bearing_inverts_to_the_point(X: np.ndarray, p: np.ndarray) -> None:
    d, b = relative_range_bearing(np.broadcast_to(X, (len(p), 3)), p)
    assert np.all(d >= 0) and np.all((-np.pi <= b) & (b < np.pi))
    # The point in the observer's body frame is (d cos b, d sin b).
    p_A = transform_points(invert(X), p)
    assert np.allclose(d, np.hypot(p_A[:, 0], p_A[:, 1]), atol=1e-7)
    recovered = transform_points(X, np.column_stack([d * np.cos(b), d * np.sin(b)]))
    assert np.allclose(recovered, p, atol=1e-6)
