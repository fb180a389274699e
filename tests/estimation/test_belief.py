"""Belief propagation: dead reckoning and the exact error moments, checked by Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

from tetherswarm.estimation.belief import Belief, gaussian_trig_moments, propagate
from tetherswarm.geometry.se2 import rot2, wrap_angle
from tetherswarm.interface.swarm_io import Commands, Executed, Roster
from tetherswarm.models.motion import MotionModel, MotionNoise
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import World


def executed(members, turn, distance, failed=None) -> Executed:
    k = len(members)
    return Executed(
        members=np.asarray(members, dtype=np.int64),
        turn=np.asarray(turn, dtype=float),
        distance=np.asarray(distance, dtype=float),
        guarded=np.zeros(k, bool),
        contact=np.zeros(k, bool),
        failed=np.zeros(k, bool) if failed is None else np.asarray(failed, bool),
    )


def random_belief(rng: np.random.Generator, n: int) -> Belief:
    X = np.column_stack([rng.uniform(-500, 500, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    X[0] = 0.0
    A = rng.normal(size=(n, 3, 3))
    cov = 0.5 * A @ A.transpose(0, 2, 1)
    cov[0] = 0.0
    return Belief(X, cov, rng.uniform(0, 100, n))


def test_mean_is_the_nominal_motion() -> None:
    rng = np.random.default_rng(0)
    b0 = random_belief(rng, 8)
    motion = MotionModel()
    members = np.array([1, 3, 4, 7])
    turn, dist = rng.uniform(-3, 3, 4), rng.uniform(0, 300, 4)
    b1 = propagate(b0, executed(members, turn, dist), motion)
    assert np.allclose(b1.X_GM[members], motion.nominal(b0.X_GM[members], turn, dist))
    others = np.setdiff1d(np.arange(8), members)
    assert np.array_equal(b1.X_GM[others], b0.X_GM[others])
    assert np.array_equal(b1.cov[others], b0.cov[others])
    assert np.allclose(b1.moved[members], b0.moved[members] + dist)
    # The input belief is not modified.
    assert not np.allclose(b0.X_GM[members], b1.X_GM[members])


def test_failed_members_keep_their_belief() -> None:
    b0 = Belief.exact([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    b1 = propagate(b0, executed([1, 2], [0.5, 0.5], [40.0, 40.0], [True, False]), MotionModel())
    assert np.array_equal(b1.X_GM[1], b0.X_GM[1]) and np.all(b1.cov[1] == 0.0)
    assert not np.allclose(b1.X_GM[2], b0.X_GM[2])


def test_home_base_never_moves() -> None:
    b0 = Belief.exact(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="home base never moves"):
        propagate(b0, executed([0], [0.0], [10.0]), MotionModel())


def test_empty_report_changes_nothing() -> None:
    b0 = Belief.exact(np.zeros((2, 3)))
    assert propagate(b0, executed([], [], []), MotionModel()) is b0


def test_covariance_stays_psd_and_grows_by_the_motion_noise() -> None:
    rng = np.random.default_rng(1)
    motion = MotionModel()
    b = Belief.exact(np.zeros((6, 3)))
    members = np.arange(1, 6)
    for step in range(6):
        turn, dist = rng.uniform(-2, 2, 5), rng.uniform(20, 300, 5)
        b_next = propagate(b, executed(members, turn, dist), motion)
        P0, P1 = b.cov[members], b_next.cov[members]
        assert np.allclose(P1, P1.transpose(0, 2, 1))
        assert np.all(np.linalg.eigvalsh(P1) >= -1e-9 * np.abs(P1).max())
        heading = b.X_GM[members, 2] + turn
        Rk = np.tile(np.eye(3), (5, 1, 1))
        Rk[:, :2, :2] = np.array([rot2(h) for h in heading])
        Q = motion.covariance(turn, dist)
        if step == 0:
            # From a known pose: the command's own moments, rotated into G.
            assert np.allclose(P1, Rk @ Q @ Rk.transpose(0, 2, 1))
        # The heading error is a sum of independent Gaussians: its variance adds exactly.
        added = motion.turn_sigma(turn) ** 2 + (motion.noise.k_drift * dist) ** 2
        assert np.allclose(P1[:, 2, 2], P0[:, 2, 2] + added)
        b = b_next


def test_small_noise_propagation_is_the_first_order_one() -> None:
    """For small noise the exact recursion is ``F P F^T + R Q R^T`` (EKF prediction)."""
    tiny = MotionNoise(k_turn=1e-4, sigma_turn0=1e-5, k_dist=1e-4, k_drift=1e-7)
    motion = MotionModel(tiny)
    rng = np.random.default_rng(7)
    b = Belief.exact(np.zeros((4, 3)))
    members = np.arange(1, 4)
    for _ in range(4):
        turn, dist = rng.uniform(-2, 2, 3), rng.uniform(50, 300, 3)
        b_next = propagate(b, executed(members, turn, dist), motion)
        heading = b.X_GM[members, 2] + turn
        F = np.tile(np.eye(3), (3, 1, 1))
        F[:, 0, 2], F[:, 1, 2] = -dist * np.sin(heading), dist * np.cos(heading)
        Rk = np.tile(np.eye(3), (3, 1, 1))
        Rk[:, :2, :2] = np.array([rot2(h) for h in heading])
        Q = motion.covariance(turn, dist)
        ekf = F @ b.cov[members] @ F.transpose(0, 2, 1) + Rk @ Q @ Rk.transpose(0, 2, 1)
        scale = np.sqrt(np.einsum("kii,kjj->kij", ekf, ekf))
        assert np.all(np.abs(b_next.cov[members] - ekf) <= 1e-3 * scale)
        b = b_next


def test_straight_moves_accumulate_uncertainty() -> None:
    motion = MotionModel()
    b = Belief.exact(np.zeros((2, 3)))
    traces = [0.0]
    for _ in range(5):
        b = propagate(b, executed([1], [0.0], [100.0]), motion)
        traces.append(float(np.trace(b.cov[1])))
    assert np.all(np.diff(traces) > 0)
    # Cross-track variance grows faster than linearly (heading error times distance).
    cross = [propagate(Belief.exact(np.zeros((2, 3))), executed([1], [0.0], [d]), motion).cov[1]
             for d in (100.0, 200.0)]  # fmt: skip
    assert cross[1][1, 1] > 4 * cross[0][1, 1]


def test_replace_resets_members() -> None:
    b = random_belief(np.random.default_rng(2), 4)
    r = b.replace([2], [[1.0, 2.0, 0.5]], np.eye(3)[None])
    assert np.array_equal(r.X_GM[2], [1.0, 2.0, 0.5]) and np.array_equal(r.cov[2], np.eye(3))
    assert r.moved[2] == 0.0 and r.moved[1] == b.moved[1]
    kept = b.replace([1], [[0.0, 0.0, 0.0]])
    assert np.array_equal(kept.cov[1], b.cov[1])
    assert np.array_equal(r.p_GM, r.X_GM[:, :2])
    # After dead reckoning the belief keeps the exact moments; a replaced member is Gaussian.
    moved = propagate(b, executed([1, 2], [1.0, 2.0], [100.0, 150.0]), MotionModel())
    assert moved.trig is not None and abs(moved.trig[1, 0]) > 0.1  # a real bias, mm
    r2 = moved.replace([2], [[1.0, 2.0, 0.5]], 2.0 * np.eye(3)[None])
    assert r2.trig is not None
    assert np.array_equal(r2.trig[2], gaussian_trig_moments(2.0 * np.eye(3)[None])[0])
    assert np.array_equal(r2.trig[1], moved.trig[1])


CALIBRATED_PATH = [(2.5, 300.0), (-2.0, 250.0), (1.0, 200.0)]


@pytest.mark.parametrize(
    ("noise", "commands"),
    [
        pytest.param(
            MotionNoise(k_turn=0.01, sigma_turn0=np.deg2rad(0.3), k_dist=0.01,
                        k_drift=np.deg2rad(0.5) / 100),
            [(0.6, 200.0), (-1.2, 150.0)], id="small-noise",
        ),
        pytest.param(
            MotionNoise(k_turn=0.02, sigma_turn0=np.deg2rad(0.5), k_dist=0.02,
                        k_drift=np.deg2rad(2.0) / 100),
            [(0.6, 200.0), (-1.2, 150.0)], id="moderate-noise",
        ),
        pytest.param(MotionNoise(), [(0.6, 200.0), (-1.2, 150.0)], id="calibrated-noise"),
        # Turn errors of sigma ~0.5 rad, three commands: far from first order (whose
        # mean square was off by a factor ~2 here).
        pytest.param(MotionNoise(), CALIBRATED_PATH, id="calibrated-large-turns"),
    ],
)  # fmt: skip
def test_propagated_covariance_matches_the_simulator(
    noise: MotionNoise, commands: list[tuple[float, float]]
) -> None:
    """The belief's covariance is the mean square of the true error about the belief.

    And the mean error (the dead-reckoning bias, a second-order shortening along-track
    that grows with the noise) is the one the belief carries in ``trig``.
    """
    world = World.create((-2000.0, -2000.0, 2000.0, 2000.0))
    motion = MotionModel(noise)
    n, seeds = 1000, 10
    members = np.arange(1, n + 1)
    start = np.array([100.0, 50.0, 0.3])
    finals = []
    for seed in range(seeds):
        X0 = np.zeros((n + 1, 3))
        X0[1:] = start
        sim = SimulatedSwarm(
            world, Roster(n, 0), X0, motion=motion, sensing=SensingModel(),
            rng=np.random.default_rng(seed),
        )  # fmt: skip
        belief = Belief.exact(X0)
        for turn, dist in commands:
            ex = sim.execute(Commands(members, np.full(n, turn), np.full(n, dist)))
            belief = propagate(belief, ex, motion)
        finals.append(sim.truth_X_GM()[1:])
    X = np.vstack(finals)
    # Every member got the same commands from the same start: one belief for all.
    assert np.allclose(belief.cov[1:], belief.cov[1])
    e = X - belief.X_GM[1]
    e[:, 2] = wrap_angle(e[:, 2])
    P = belief.cov[1]
    Li = np.linalg.inv(np.linalg.cholesky(P))
    eig = np.linalg.eigvalsh(Li @ (e.T @ e / len(e)) @ Li.T)
    assert np.all(np.abs(eig - 1.0) <= 0.10), eig
    assert belief.trig is not None
    mu = belief.trig[1, 0]
    se = e.std(axis=0, ddof=1) / np.sqrt(len(e))
    assert abs(e[:, 0].mean() - mu.real) <= 4 * se[0]
    assert abs(e[:, 1].mean() - mu.imag) <= 4 * se[1]
    assert abs(e[:, 2].mean()) <= 4 * se[2]


def test_gaussian_start_matches_the_simulator() -> None:
    """From a localized (Gaussian) belief, one command at the calibrated noise."""
    world = World.create((-2000.0, -2000.0, 2000.0, 2000.0))
    motion = MotionModel()
    n = 10_000
    rng = np.random.default_rng(11)
    A = np.array([[6.0, 2.0, 0.05], [0.0, 4.0, -0.03], [0.0, 0.0, 0.12]])
    P0 = A.T @ A  # correlated position and heading errors
    X_bel = np.array([100.0, 50.0, 0.3])
    X0 = np.zeros((n + 1, 3))
    X0[1:] = X_bel + rng.multivariate_normal(np.zeros(3), P0, size=n)
    sim = SimulatedSwarm(world, Roster(n, 0), X0, motion=motion, sensing=SensingModel(),
                         rng=rng)  # fmt: skip
    belief = Belief.exact(np.zeros((n + 1, 3))).replace(
        np.arange(1, n + 1), np.tile(X_bel, (n, 1)), np.tile(P0, (n, 1, 1))
    )
    ex = sim.execute(Commands(np.arange(1, n + 1), np.full(n, 1.8), np.full(n, 250.0)))
    belief = propagate(belief, ex, motion)
    e = sim.truth_X_GM()[1:] - belief.X_GM[1]
    e[:, 2] = wrap_angle(e[:, 2])
    Li = np.linalg.inv(np.linalg.cholesky(belief.cov[1]))
    eig = np.linalg.eigvalsh(Li @ (e.T @ e / n) @ Li.T)
    assert np.all(np.abs(eig - 1.0) <= 0.10), eig


def test_last_move_records_one_command_from_a_gaussian_belief() -> None:
    """The record holds exactly while a member made one command since its belief was Gaussian."""
    motion = MotionModel()
    b0 = Belief.exact([[0.0, 0.0, 0.0], [10.0, 0.0, 0.3], [20.0, 0.0, -0.2], [30.0, 5.0, 1.0]])
    b1 = propagate(b0, executed([1, 2], [0.5, -0.4], [40.0, 60.0]), motion)
    lm = b1.last_move
    assert lm is not None
    assert lm.valid.tolist() == [False, True, True, False]
    np.testing.assert_array_equal(lm.start_X_GM[[1, 2]], b0.X_GM[[1, 2]])
    np.testing.assert_array_equal(lm.start_cov[[1, 2]], 0.0)
    np.testing.assert_array_equal(lm.turn[[1, 2]], [0.5, -0.4])
    np.testing.assert_array_equal(lm.distance[[1, 2]], [40.0, 60.0])
    np.testing.assert_allclose(lm.sigma_turn[[1, 2]], motion.turn_sigma([0.5, -0.4]))
    # A second command before a fix: no longer one command from a Gaussian start.
    b2 = propagate(b1, executed([2, 3], [0.1, 0.2], [30.0, 30.0]), motion)
    assert b2.last_move is not None and b2.last_move.valid.tolist() == [False, True, False, True]
    # A fix (replace) clears the record; the next command starts from the estimate.
    cov = np.diag([4.0, 9.0, 1e-3])
    b3 = b2.replace([2], [[50.0, 20.0, 0.1]], [cov])
    assert b3.last_move is not None and not b3.last_move.valid[2]
    b4 = propagate(b3, executed([2], [0.2], [25.0]), motion)
    assert b4.last_move is not None and b4.last_move.valid[2]
    np.testing.assert_array_equal(b4.last_move.start_X_GM[2], [50.0, 20.0, 0.1])
    np.testing.assert_array_equal(b4.last_move.start_cov[2], cov)
    # A turn on the spot adds Gaussian heading noise only: the next command still qualifies,
    # from the turned belief.
    b5 = propagate(b0, executed([1], [0.7], [0.0]), motion)
    b6 = propagate(b5, executed([1], [0.1], [30.0]), motion)
    assert b6.last_move is not None and b6.last_move.valid[1]
    np.testing.assert_array_equal(b6.last_move.start_cov[1], b5.cov[1])
