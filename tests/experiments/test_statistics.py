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


def test_wilson_interval_at_the_edges_and_its_coverage():
    from tetherswarm.experiments.statistics import wilson_interval

    z = stats.norm.ppf(0.995)
    assert wilson_interval(1.0, 20) == pytest.approx((20 / (20 + z * z), 1.0))
    assert wilson_interval(0.0, 20) == pytest.approx((0.0, z * z / (20 + z * z)))
    rng = np.random.default_rng(5)
    n_exp, p = 4000, 0.9
    hits = 0
    for k in rng.binomial(30, p, size=n_exp):
        lo, hi = wilson_interval(k / 30, 30, level=0.9)
        hits += lo <= p <= hi
    assert abs(hits / n_exp - 0.9) < 0.03


def test_log_t_interval_is_positive_multiplicatively_symmetric_and_covers():
    from tetherswarm.experiments.statistics import log_t_interval

    lo, hi = log_t_interval(0.02, 0.14, 100)
    assert 0.0 < lo < 0.02 < hi and lo * hi == pytest.approx(0.02**2)
    assert log_t_interval(0.0, 0.0, 10) == (0.0, 0.0)
    # On skewed data (lognormal(0, 1), n = 50) every mean interval under-covers a little; the
    # log-scale one, on the same samples, at least as little as Student t.
    rng = np.random.default_rng(6)
    hits = hits_t = 0
    n_exp = 2000
    true_mean = np.exp(0.5)
    for _ in range(n_exp):
        x = rng.lognormal(0.0, 1.0, size=50)
        lo, hi = log_t_interval(x.mean(), x.std(ddof=1), 50, level=0.9)
        hits += lo <= true_mean <= hi
        lo, hi = stats.t.interval(0.9, 49, loc=x.mean(), scale=stats.sem(x))
        hits_t += lo <= true_mean <= hi
    assert abs(hits / n_exp - 0.9) < 0.07
    assert hits >= hits_t


@pytest.mark.parametrize("seed", range(20))
def test_summary_intervals_never_leave_the_metric_range(seed):
    from tetherswarm.experiments.monte_carlo import summarize
    from tetherswarm.experiments.store import StoredRow

    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 30))
    rows = [
        StoredRow(i, "s", None, {
            "success": float(rng.random() < 0.95),
            "connectivity_fraction": float(rng.choice([0.0, 1.0, rng.random()])),
            "p_m": float(rng.exponential(0.01) * (rng.random() < 0.3)),
        })
        for i in range(n)
    ]
    for r in summarize(rows):
        lo, hi = r["ci99"]
        high = 1.0 if r["metric"] != "p_m" else np.inf
        assert 0.0 <= lo <= r["mean"] <= hi <= high, r


def test_a_fraction_outside_0_1_is_an_error_and_a_negative_metric_is_signed():
    from tetherswarm.experiments.statistics import metric_interval

    with pytest.raises(ValueError, match="success: a fraction outside"):
        metric_interval([0.0, 1.5], "success")
    # A metric with a negative value is signed: Student t, as mean_ci.
    m, s, lo, hi, method = metric_interval([-1.0, 1.5, 2.0], "improvement")
    assert method == "t" and (m, s, lo, hi) == mean_ci([-1.0, 1.5, 2.0])


def test_every_metric_of_the_committed_studies_lies_in_the_range_its_interval_assumes():
    import json
    from pathlib import Path

    from tetherswarm.experiments.statistics import metric_range

    folder = Path(__file__).resolve().parents[2] / "docs" / "reproduction"
    seen = set()
    for path in sorted(folder.glob("*.summary.json")):
        for r in json.loads(path.read_text())["rows"]:
            if r["mean"] is None:
                continue
            kind = metric_range(r["metric"])
            high = 1.0 if kind == "fraction" else np.inf
            assert 0.0 <= r["mean"] <= high, (path.name, r)
            if r.get("ci99") is not None and kind != "real":
                lo, hi = r["ci99"]  # no interval leaves its metric's range
                assert 0.0 <= lo <= r["mean"] <= hi <= high, (path.name, r)
            seen.add(r["metric"])
    assert {"success", "tether_connected", "p_m", "e_m", "crlb"} <= seen
