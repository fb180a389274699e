import copy
import dataclasses

import numpy as np
import pytest

from tetherswarm.estimation.belief import Belief, propagate
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.swarm_io import Commands, Measurements, Roster
from tetherswarm.models.motion import MotionModel, command_to
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Landmark, World

METHODS = ["joint", "paper"]
NEAR_EXACT = SensingModel(var_distance=1e-10, var_bearing_deg2=1e-10)


def _team(*, rng, sensing=None, landmarks=True, n_robots=4, n_sensors=2):
    """A small team around the home base, moved once from known poses; sensed."""
    sensing = SensingModel() if sensing is None else sensing
    lms = (Landmark("L1", np.array([150.0, 120.0]), 2.0),) if landmarks else ()
    world = World.create((-500, -500, 500, 500), lms)
    roster = Roster(n_robots=n_robots, n_sensors=n_sensors)
    n = roster.n_members
    X0 = np.zeros((n, 3))
    X0[1:, :2] = rng.uniform(-60, 60, size=(n - 1, 2)) + np.array([80.0, 40.0])
    X0[1:, 2] = rng.uniform(-np.pi, np.pi, n - 1)
    motion = MotionModel()
    sim = SimulatedSwarm(world, roster, X0, motion=motion, sensing=sensing, rng=rng)
    goal = X0[1:, :2] + rng.uniform(-30, 30, size=(n - 1, 2))
    turn, dist = command_to(X0[1:], goal)
    ex = sim.execute(Commands(np.arange(1, n), turn, dist))
    prior = propagate(Belief.exact(X0), ex, motion)
    return sim, prior, world, sensing, sim.sense()


@pytest.mark.parametrize("method", METHODS)
def test_near_exact_readings_recover_the_truth(method):
    rng = np.random.default_rng(1)
    sim, prior, world, sensing, meas = _team(rng=rng, sensing=NEAR_EXACT)
    est = localize(meas, prior, world, sensing, LocalizerParams(method=method))
    truth = sim.truth_X_GM()
    assert est.localized.all()
    # The prior is off by millimetres; the estimate by far less.
    assert np.abs(prior.X_GM[1:, :2] - truth[1:, :2]).max() > 1.0
    np.testing.assert_allclose(est.X_GM[:, :2], truth[:, :2], atol=1e-3)
    np.testing.assert_allclose(wrap_angle(est.X_GM[:, 2] - truth[:, 2]), 0.0, atol=1e-5)


@pytest.mark.parametrize("method", METHODS)
def test_home_base_is_exact_and_covariances_are_psd(method):
    rng = np.random.default_rng(2)
    _, prior, world, sensing, meas = _team(rng=rng)
    est = localize(meas, prior, world, sensing, LocalizerParams(method=method))
    assert est.X_GM[0].tolist() == [0.0, 0.0, 0.0]
    assert np.all(est.cov[0] == 0.0)
    w = np.linalg.eigvalsh(est.cov[1:])
    assert np.all(w > 0.0)
    np.testing.assert_allclose(est.cov, est.cov.transpose(0, 2, 1))
    # Readings shrink the uncertainty below the dead-reckoned prior.
    assert np.all(
        np.trace(est.cov[1:, :2, :2], axis1=1, axis2=2)
        < np.trace(prior.cov[1:, :2, :2], axis1=1, axis2=2)
    )


@pytest.mark.parametrize("method", METHODS)
def test_information_barrier(method):
    """The estimator sees only its arguments: replacing the truth after sensing changes nothing."""
    rng = np.random.default_rng(3)
    sim, prior, world, sensing, meas = _team(rng=rng)
    params = LocalizerParams(method=method)
    meas_copy = copy.deepcopy(meas)
    prior_copy = copy.deepcopy(prior)
    a = localize(meas, prior, world, sensing, params)
    sim._X[:] = np.random.default_rng(99).normal(0.0, 1e4, size=sim._X.shape)
    sim._alive[:] = False
    b = localize(meas, prior, world, sensing, params)
    np.testing.assert_array_equal(a.X_GM, b.X_GM)
    np.testing.assert_array_equal(a.cov, b.cov)
    np.testing.assert_array_equal(a.localized, b.localized)
    # ... and it does not modify its inputs.
    for f in ("observer", "target", "distance", "bearing", "lm_observer", "lm_distance"):
        np.testing.assert_array_equal(getattr(meas, f), getattr(meas_copy, f))
    np.testing.assert_array_equal(prior.X_GM, prior_copy.X_GM)
    np.testing.assert_array_equal(prior.cov, prior_copy.cov)


@pytest.mark.parametrize("method", METHODS)
def test_non_participants_are_unchanged_and_ignored(method):
    rng = np.random.default_rng(4)
    _, prior, world, sensing, meas = _team(rng=rng)
    params = LocalizerParams(method=method)
    members = [1, 2, 3]  # the home base takes part anyway
    est = localize(meas, prior, world, sensing, params, members=members)
    out = [4, 5, 6]
    np.testing.assert_array_equal(est.X_GM[out], prior.X_GM[out])
    np.testing.assert_array_equal(est.cov[out], prior.cov[out])
    assert not est.localized[out].any()
    # A non-participant's belief has no influence on the participants.
    X2 = prior.X_GM.copy()
    X2[out, :2] += 50.0
    last = prior.last_move
    assert last is not None
    S2 = last.start_X_GM.copy()
    S2[out, :2] -= 30.0
    last2 = dataclasses.replace(last, start_X_GM=S2)
    est2 = localize(
        meas, Belief(X2, prior.cov, prior.moved, prior.trig, last2), world, sensing, params,
        members=members,
    )  # fmt: skip
    np.testing.assert_allclose(est2.X_GM[[0, *members]], est.X_GM[[0, *members]], atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_unanchored_members_are_flagged(method):
    """Two members far from everything, sensing only each other."""
    world = World.create((-2000, -2000, 2000, 2000))
    X = np.array([[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [1100.0, 0.0, np.pi]])
    cov = np.tile(np.diag([100.0, 100.0, 0.01]), (3, 1, 1))
    cov[0] = 0.0
    prior_X = X.copy()
    prior_X[1, :2] += [5.0, 0.0]
    prior_X[2, :2] += [-5.0, 0.0]
    sensing = SensingModel()
    meas = Measurements.from_arrays([1, 2], [2, 1], [100.0, 100.0], [0.0, 0.0])
    est = localize(
        meas, Belief(prior_X, cov, np.zeros(3)), world, sensing, LocalizerParams(method=method)
    )
    assert est.localized.tolist() == [True, False, False]
    # The reading (100 mm, variance 2) pulls the priors (90 mm apart, variance 100 each)
    # symmetrically apart: MAP gap 90 + 10 * 200 / 202. The paper's estimator gets there
    # too: its superimposition and best linear combination with the prior lose nothing
    # with two members (no correlations between members to ignore).
    gap = est.X_GM[2, 0] - est.X_GM[1, 0]
    assert gap == pytest.approx(90.0 + 10.0 * 200.0 / 202.0, abs=0.05)
    assert est.X_GM[1, 0] + est.X_GM[2, 0] == pytest.approx(2100.0, abs=1e-6)


def test_member_that_never_moved_gets_the_floor():
    """A sensor still at its exact start pose is not taken as exact (prior_floor)."""
    world = World.create((-500, -500, 500, 500))
    X = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, np.pi]])
    sensing = SensingModel()
    d, b = sensing.expected(X[[0, 1]], X[[1, 0], :2])
    meas = Measurements.from_arrays([0, 1], [1, 0], d + np.array([3.0, 3.0]), b)
    for method in METHODS:
        est = localize(meas, Belief.exact(X), world, sensing, LocalizerParams(method=method))
        # Without a floor the estimate could not move; with the 0.5 mm floor (variance 0.25)
        # it moves toward the 103 mm readings (information 2 / 2) but stays near the prior:
        # the MAP moves 3 * 1 / (1 + 4) = 0.6 mm, and so does the paper's estimator (one
        # member: its weighted average with the prior is the MAP).
        shift = est.X_GM[1, 0] - 100.0
        assert shift == pytest.approx(0.6, abs=0.02)
        assert np.all(np.isfinite(est.cov))


def test_bad_arguments_are_reported():
    rng = np.random.default_rng(5)
    _, prior, world, sensing, meas = _team(rng=rng)
    with pytest.raises(ValueError, match="members"):
        localize(meas, prior, world, sensing, members=[1, 99])
    with pytest.raises(ValueError, match="method"):
        LocalizerParams(method="magic")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="prior"):
        localize(meas, Belief(prior.X_GM[:, :2], prior.cov, prior.moved), world, sensing)
