"""Bounded error (issue 5): along a long path the corrected error does not grow, open loop does.

50 seeded runs of the packaged ``long_path`` scenario (10 configurations, 200 mm apart,
straight away from the home base, landmark pairs beside the path), tether strategy and the
open-loop baseline on the same noise streams. Statements (99 % confidence):

- the regression slope of the corrected error ``e_m_final`` on the configuration index, over
  ``C_2..C_10``, has a confidence interval containing 0 and inside +-0.15 mm per
  configuration. (``C_1`` is left out: its tether is formed from the start, where all sensors
  stand stacked on the home base and none of their headings can be read, so it starts worse;
  that is not growth.)
- the open-loop slope's interval lies above 20 mm per configuration;
- the corrected error is of the size of the localization error: mean ``e_m_final`` over mean
  ``e_l`` between 0.8 and 2 (Algorithm 1 drives the estimate, not the truth, to the goal).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from tetherswarm.experiments.single_run import run_scenario

from .helpers import packaged

RUNS = 50
LEVEL = 0.99
SLOPE_BOUND = 0.15  # mm per configuration
OPEN_LOOP_MIN_SLOPE = 20.0  # mm per configuration
RATIO_BAND = (0.8, 2.0)


def slope_ci(e: np.ndarray, first: int) -> tuple[float, float, float]:
    """Least-squares slope of ``e[:, k]`` on the index ``first + k`` with its interval."""
    x = np.tile(np.arange(first, first + e.shape[1]), e.shape[0])
    fit = stats.linregress(x, e.reshape(-1))
    half = stats.t.ppf(0.5 * (1 + LEVEL), len(x) - 2) * fit.stderr
    return float(fit.slope), float(fit.slope - half), float(fit.slope + half)


@pytest.fixture(scope="module")
def runs() -> dict[str, np.ndarray]:
    setup, plan = packaged("long_path")
    assert len(setup.configurations) - 1 >= 10
    centroids = np.array([c.centroid for c in setup.configurations])
    assert np.all(np.diff(np.hypot(*centroids.T)) > 0)  # moving away from the home base
    out: dict[str, list] = {"tether": [], "e_l": [], "open": []}
    for seed in range(RUNS):
        r = run_scenario(setup, seed=seed, plan=plan)
        o = run_scenario(setup, strategy="open-loop", seed=seed)
        out["tether"].append([c.e_m_final for c in r.configurations])
        out["e_l"].append([c.e_l for c in r.configurations])
        out["open"].append([c.e_m_final for c in o.configurations])
    return {k: np.array(v) for k, v in out.items()}


def test_corrected_error_does_not_grow_with_the_configuration(runs) -> None:
    slope, lo, hi = slope_ci(runs["tether"][:, 1:], first=2)
    assert lo <= 0.0 <= hi, (slope, lo, hi)
    assert -SLOPE_BOUND < lo and hi < SLOPE_BOUND, (slope, lo, hi)


def test_open_loop_error_grows(runs) -> None:
    slope, lo, hi = slope_ci(runs["open"], first=1)
    assert lo > OPEN_LOOP_MIN_SLOPE, (slope, lo, hi)
    # ... and ends far above the corrected error.
    assert runs["open"][:, -1].mean() > 50 * runs["tether"][:, -1].mean()


def test_corrected_error_is_of_the_size_of_the_localization_error(runs) -> None:
    ratio = runs["tether"].mean() / runs["e_l"].mean()
    assert RATIO_BAND[0] < ratio < RATIO_BAND[1], ratio
