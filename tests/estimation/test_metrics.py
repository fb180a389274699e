import numpy as np
import pytest
from scipy import stats

from tetherswarm.estimation.metrics import (
    estimated_motion_error,
    localization_error,
    mean_ci,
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


@pytest.mark.parametrize("level", [0.9, 0.95, 0.99])
def test_mean_ci_matches_scipy(level):
    x = np.random.default_rng(3).normal(5.0, 2.0, size=37)
    m, s, lo, hi = mean_ci(x, level=level)
    lo_ref, hi_ref = stats.t.interval(level, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert m == pytest.approx(x.mean())
    assert s == pytest.approx(x.std(ddof=1))
    assert lo == pytest.approx(lo_ref)
    assert hi == pytest.approx(hi_ref)


def test_mean_ci_coverage():
    # A 90 % interval covers the true mean in ~90 % of seeded experiments.
    rng = np.random.default_rng(11)
    hits = 0
    n_exp = 2000
    for _ in range(n_exp):
        _, _, lo, hi = mean_ci(rng.normal(1.0, 3.0, size=8), level=0.9)
        hits += lo <= 1.0 <= hi
    p = hits / n_exp
    assert abs(p - 0.9) < 4 * np.sqrt(0.9 * 0.1 / n_exp)


def test_mean_ci_edge_cases():
    m, s, lo, hi = mean_ci([2.0])
    assert m == 2.0 and np.isnan(s) and lo == -np.inf and hi == np.inf
    with pytest.raises(ValueError, match="no samples"):
        mean_ci([])
    with pytest.raises(ValueError, match="NaN"):
        mean_ci([1.0, np.nan])
    with pytest.raises(ValueError, match="level"):
        mean_ci([1.0, 2.0], level=1.0)
