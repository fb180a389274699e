"""Integrity of a localization: consistency tests and the re-solve of a failing solution."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tetherswarm.estimation.integrity import CHI2_2_95, IntegrityParams, check, position_bound
from tetherswarm.estimation.localization import localize, localize_checked
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.models.sensing import SensingModel

from .teams import grid_team


@pytest.mark.parametrize("method", ["paper", "joint"])
def test_clean_solutions_pass(method: str) -> None:
    """A correct optimum on clean readings raises nothing (20 teams of 30)."""
    lp = LocalizerParams(method=method)
    for seed in range(20):
        team = grid_team(30, rng=np.random.default_rng(seed))
        est = localize(team.measurements, team.prior, team.world, team.sensing, lp)
        report = check(est, team.measurements, team.prior, team.world, team.sensing, lp)
        assert report.ok, (seed, report.failed.tolist())
        assert report.chi2_total < report.threshold_total


def test_planted_wrong_pose_is_named() -> None:
    """A pose moved 256 mm and turned 143 degrees fails, and only that member is named."""
    lp = LocalizerParams(method="joint")
    team = grid_team(25, rng=np.random.default_rng(3))
    est = localize(team.measurements, team.prior, team.world, team.sensing, lp)
    X = est.X_GM.copy()
    X[7, :2] += [256.0 * np.cos(0.4), 256.0 * np.sin(0.4)]
    X[7, 2] += np.deg2rad(143.0)
    bad = replace(est, X_GM=X)
    report = check(bad, team.measurements, team.prior, team.world, team.sensing, lp)
    assert not report.ok
    assert 7 in report.failed.tolist()
    # Its neighbours share readings with it, so they may be named too; nobody else is.
    m = team.measurements
    linked = set(m.target[m.observer == 7].tolist()) | set(m.observer[m.target == 7].tolist())
    assert set(report.failed.tolist()) <= linked | {7}


@pytest.mark.parametrize("method", ["paper", "joint"])
def test_wrong_optimum_detected_and_repaired(method: str) -> None:
    """Poor priors (60 mm, 1.2 rad) lead this team's solver to a wrong optimum (~220 mm off);
    the test catches it and the re-solve finds the right one."""
    lp = LocalizerParams(method=method)
    team = grid_team(16, rng=np.random.default_rng(8), prior_sd=(60.0, 1.2))
    est = localize(team.measurements, team.prior, team.world, team.sensing, lp)
    err = np.hypot(*(est.X_GM[:, :2] - team.truth[:, :2]).T)
    assert err.max() > 100.0  # the planted failure is there
    report = check(est, team.measurements, team.prior, team.world, team.sensing, lp)
    assert not report.ok
    fixed = localize_checked(team.measurements, team.prior, team.world, team.sensing, lp)
    assert fixed.integrity is not None and fixed.integrity.ok
    assert fixed.integrity.source != "primary"
    err2 = np.hypot(*(fixed.X_GM[:, :2] - team.truth[:, :2]).T)
    assert err2.max() < 15.0


def test_outliers_rejected_by_robust_loss() -> None:
    """With 30-sigma outliers the least-squares solution fails the test; the re-solve keeps
    a robust one that passes (outliers rejected, counted in the report)."""
    sensing = SensingModel(outlier_fraction=0.05)
    lp = LocalizerParams(method="joint")
    caught = 0
    for seed in range(6):
        team = grid_team(30, rng=np.random.default_rng(seed), sensing=sensing)
        est = localize(team.measurements, team.prior, team.world, sensing, lp)
        report = check(est, team.measurements, team.prior, team.world, sensing, lp)
        fixed = localize_checked(team.measurements, team.prior, team.world, sensing, lp)
        assert fixed.integrity is not None
        if not report.ok:
            caught += 1
            assert fixed.integrity.ok
            assert fixed.integrity.rejected.sum() > 0
            err = np.hypot(*(fixed.X_GM[:, :2] - team.truth[:, :2]).T)
            assert err.max() < 20.0
    assert caught >= 4


def test_sidak_level_and_bound() -> None:
    """The per-test level is the Šidák correction; the bound's radius holds 95 %."""
    p = IntegrityParams(alpha=0.01, tests_per_run=3000)
    assert 1.0 - (1.0 - p.level) ** 3000 == pytest.approx(0.01, rel=1e-9)
    rng = np.random.default_rng(0)
    cov = np.diag([9.0, 9.0, 0.0])
    e = rng.multivariate_normal(np.zeros(3), cov, size=20000)[:, :2]
    r = float(position_bound(cov[None])[0])
    assert np.mean(np.hypot(*e.T) <= r) == pytest.approx(0.95, abs=0.01)
    with pytest.raises(ValueError, match=r"IntegrityParams\.alpha"):
        IntegrityParams(alpha=1.5)


@pytest.mark.parametrize("minor", [0.0, 0.5, 3.0, 9.0])
def test_bound_holds_95_percent_of_anisotropic_errors(minor: float) -> None:
    """The radius is the 95 % quantile of the error's length, whatever the axis ratio."""
    rng = np.random.default_rng(1)
    cov = np.array([[9.0, 0.0, 0.0], [0.0, minor, 0.0], [0.0, 0.0, 0.0]])
    R = np.array([[np.cos(0.7), -np.sin(0.7), 0.0], [np.sin(0.7), np.cos(0.7), 0.0], [0, 0, 1]])
    cov = R @ cov @ R.T
    e = rng.multivariate_normal(np.zeros(3), cov, size=40000)[:, :2]
    r = float(position_bound(cov[None])[0])
    assert np.mean(np.hypot(*e.T) <= r) == pytest.approx(0.95, abs=0.004)
    assert 1.959 * 3.0 <= r <= np.sqrt(CHI2_2_95 * 9.0) + 1e-9
