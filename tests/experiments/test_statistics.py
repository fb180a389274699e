import numpy as np
import pytest
from scipy import stats

from tetherswarm.experiments.statistics import mean_ci


@pytest.mark.parametrize("level", [0.9, 0.95, 0.99])
@pytest.mark.parametrize("n", [2, 5, 40])
def test_confidence_interval_matches_scipy(level, n):
    x = np.random.default_rng(n).gamma(2.0, 3.0, n)
    mean, std, lo, hi = mean_ci(x, level)
    ref = stats.t.interval(level, n - 1, loc=x.mean(), scale=stats.sem(x))
    assert mean == pytest.approx(x.mean(), rel=1e-12)
    assert std == pytest.approx(np.std(x, ddof=1), rel=1e-12)
    assert (lo, hi) == pytest.approx(ref, rel=1e-12)


def test_confidence_interval_of_one_sample_is_undefined():
    assert mean_ci([4.0]) == (4.0, None, None, None)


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
    with pytest.raises(ValueError, match="no samples"):
        mean_ci([])
    with pytest.raises(ValueError, match="NaN"):
        mean_ci([1.0, np.nan])
    with pytest.raises(ValueError, match="level"):
        mean_ci([1.0, 2.0], level=1.0)
