import numpy as np
import pytest

from tetherswarm.estimation.metrics import (
    estimated_motion_error,
    localization_error,
    mean_travel,
    motion_error,
    motion_performance,
)


def test_errors_are_mean_euclidean_distances():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(7, 2))
    b = rng.normal(size=(7, 2))
    expect = float(np.mean(np.linalg.norm(a - b, axis=1)))
    for f in (localization_error, motion_error, estimated_motion_error, mean_travel):
        assert f(a, b) == pytest.approx(expect)
        assert f(b, a) == pytest.approx(expect)  # symmetric
        assert f(a, a) == 0.0


def test_poses_accepted_heading_ignored():
    p = np.array([[0.0, 0.0, 1.0], [1.0, 1.0, -2.0]])
    q = np.array([[3.0, 4.0, 0.0], [1.0, 1.0, 3.0]])
    assert localization_error(p, q) == pytest.approx(2.5)


def test_shape_mismatch_is_reported():
    with pytest.raises(ValueError, match="shapes differ"):
        motion_error(np.zeros((3, 2)), np.zeros((2, 2)))


def test_motion_performance_is_ratio_of_sums():
    e = [1.0, 2.0, 3.0]
    m = [10.0, 20.0, 30.0]
    assert motion_performance(e, m) == pytest.approx(6.0 / 60.0)
    with pytest.raises(ValueError, match="did not travel"):
        motion_performance([1.0], [0.0])
    with pytest.raises(ValueError, match="lengths differ"):
        motion_performance([1.0, 2.0], [1.0])
