import re

import numpy as np
import pytest
from scipy.optimize import least_squares

from tetherswarm.estimation.belief import Belief, propagate
from tetherswarm.estimation.crlb import crlb
from tetherswarm.estimation.factors import GaussPrior, Layout, linearize
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.problem import prepare
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.swarm_io import Commands, Executed, Measurements, Roster
from tetherswarm.models.motion import MotionModel, command_to
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import World

from .teams import grid_team

JOINT = LocalizerParams(method="joint")
NEAR_EXACT = SensingModel(var_distance=1e-10, var_bearing_deg2=1e-10)


def _err(est, truth):
    e = est.X_GM - truth
    e[:, 2] = wrap_angle(e[:, 2])
    return e


def _nees(est, truth):
    e = _err(est, truth)[1:]
    return float(
        np.mean(np.einsum("ki,ki->k", e, np.linalg.solve(est.cov[1:], e[..., None])[..., 0]))
    )


def test_joint_on_a_sparse_team_is_consistent():
    """100 members (sparse path): errors match the reported covariances (NEES ~ 3)."""
    nees, rms = [], []
    for seed in range(6):
        t = grid_team(100, rng=np.random.default_rng(seed))
        est = localize(t.measurements, t.prior, t.world, t.sensing, JOINT)
        assert est.localized.all()
        nees.append(_nees(est, t.truth))
        rms.append(np.sqrt(np.mean(np.sum(_err(est, t.truth)[1:, :2] ** 2, axis=1))))
    # Six correlated teams: a wide band around 3.
    assert 2.0 < np.mean(nees) < 4.2
    assert np.mean(rms) < 15.0 / 3  # far better than the 15 mm prior


def _finite_difference_jacobian(residuals, v0, steps):
    """Central differences of ``residuals`` at ``v0``, one column per coordinate."""
    cols = []
    for j, h in enumerate(steps):
        e = np.zeros_like(v0)
        e[j] = h
        cols.append((residuals(v0 + e) - residuals(v0 - e)) / (2 * h))
    return np.stack(cols, axis=1)


def _block_marginals(H, n_poses):
    C = np.linalg.inv(H)
    i = np.arange(3 * n_poses).reshape(-1, 3)
    return C[i[:, :, None], i[:, None, :]]


def test_joint_covariance_is_the_inverse_fisher_information_of_finite_differences():
    """The joint marginals at its optimum equal the inverse of ``J^T J``, ``J`` the central
    differences of whitened residuals written here from the model (se2's range and bearing,
    the Gaussian priors): independent of the estimator's analytic Jacobian."""
    from tetherswarm.geometry.se2 import relative_range_bearing

    t = grid_team(40, rng=np.random.default_rng(7))
    est = localize(t.measurements, t.prior, t.world, t.sensing, JOINT)
    m, sd, sb = t.measurements, t.sensing.sigma_distance, t.sensing.sigma_bearing
    floors = np.array([JOINT.prior_floor, JOINT.prior_floor, JOINT.heading_floor]) ** 2
    assert np.all(np.diagonal(t.prior.cov[1:], axis1=1, axis2=2) > floors)  # no floor binds
    W = np.linalg.inv(np.linalg.cholesky(t.prior.cov[1:]))
    assert len(m.lm_observer) == 0  # the grid world has no landmarks

    def residuals(v):
        X = np.vstack([np.zeros(3), v.reshape(-1, 3)])
        d, b = relative_range_bearing(X[m.observer], X[m.target, :2])
        e = X[1:] - t.prior.X_GM[1:]
        e[:, 2] = wrap_angle(e[:, 2])
        return np.concatenate([(d - m.distance) / sd, wrap_angle(b - m.bearing) / sb,
                               np.einsum("aij,aj->ai", W, e).ravel()])  # fmt: skip

    v = est.X_GM[1:].ravel()
    J = _finite_difference_jacobian(residuals, v, np.tile([1e-4, 1e-4, 1e-6], len(v) // 3))
    np.testing.assert_allclose(est.cov[1:], _block_marginals(J.T @ J, len(v) // 3),
                               rtol=1e-5, atol=1e-10)  # fmt: skip


def test_crlb_scales_with_the_noise_and_grows_when_readings_are_lost():
    t = grid_team(30, rng=np.random.default_rng(8))
    b1 = crlb(t.truth, t.measurements, t.prior.cov, t.world, t.sensing)
    # All variances x4 (readings and prior): the bound scales by exactly 4.
    s4 = SensingModel(var_distance=4 * t.sensing.var_distance,
                      var_bearing_deg2=4 * t.sensing.var_bearing_deg2)  # fmt: skip
    floors = LocalizerParams(prior_floor=1.0, heading_floor=2 * LocalizerParams().heading_floor)
    b4 = crlb(t.truth, t.measurements, 4 * t.prior.cov, t.world, s4, params=floors)
    np.testing.assert_allclose(b4, 4 * b1, rtol=1e-9, atol=1e-12)
    # Dropping readings can only increase every member's bound (Loewner order).
    m = t.measurements
    keep = np.arange(len(m.observer)) % 3 != 0
    fewer = Measurements.from_arrays(m.observer[keep], m.target[keep], m.distance[keep],
                                     m.bearing[keep])  # fmt: skip
    b2 = crlb(t.truth, fewer, t.prior.cov, t.world, t.sensing)
    w = np.linalg.eigvalsh(b2[1:] - b1[1:])
    assert np.all(w > -1e-9)
    assert np.all(b1[0] == 0.0)
    # ... and never exceeds the prior.
    w = np.linalg.eigvalsh(t.prior.cov[1:] - b1[1:])
    assert np.all(w > -1e-9)


def test_divide_and_conquer_recovers_the_truth_from_exact_readings():
    t = grid_team(100, rng=np.random.default_rng(0), sensing=NEAR_EXACT)
    est = localize(t.measurements, t.prior, t.world, t.sensing,
                   LocalizerParams(method="joint", divide_and_conquer=25))  # fmt: skip
    e = _err(est, t.truth)
    assert np.abs(e[:, :2]).max() < 0.01
    assert np.abs(e[:, 2]).max() < 1e-4


def test_divide_and_conquer_with_one_sub_swarm_is_the_joint_estimate():
    t = grid_team(40, rng=np.random.default_rng(1))
    a = localize(t.measurements, t.prior, t.world, t.sensing, JOINT)
    b = localize(t.measurements, t.prior, t.world, t.sensing,
                 LocalizerParams(method="joint", divide_and_conquer=1000))  # fmt: skip
    np.testing.assert_allclose(b.X_GM, a.X_GM, atol=1e-5)
    np.testing.assert_allclose(b.cov, a.cov, rtol=1e-4, atol=1e-8)


def test_divide_and_conquer_is_close_to_joint_and_consistent():
    rms_j, rms_d, nees = [], [], []
    for seed in range(4):
        t = grid_team(100, rng=np.random.default_rng(10 + seed))
        a = localize(t.measurements, t.prior, t.world, t.sensing, JOINT)
        b = localize(t.measurements, t.prior, t.world, t.sensing,
                     LocalizerParams(method="joint", divide_and_conquer=25))  # fmt: skip
        rms_j.append(np.sqrt(np.mean(np.sum(_err(a, t.truth)[1:, :2] ** 2, axis=1))))
        rms_d.append(np.sqrt(np.mean(np.sum(_err(b, t.truth)[1:, :2] ** 2, axis=1))))
        nees.append(_nees(b, t.truth))
    assert np.mean(rms_d) < 1.15 * np.mean(rms_j)
    assert 2.0 < np.mean(nees) < 4.5


@pytest.mark.parametrize(("dac", "n_seeds"), [(0, 3), (25, 1)])
def test_robust_loss_rejects_outliers(dac, n_seeds):
    """5 % of readings with 30x the noise: Huber keeps the error near the clean one."""
    out = SensingModel(outlier_fraction=0.05, outlier_scale=30.0)
    plain, robust, clean = [], [], []
    for seed in range(n_seeds):
        rng_seed = 20 + seed
        t = grid_team(64, rng=np.random.default_rng(rng_seed), sensing=out)
        c = grid_team(64, rng=np.random.default_rng(rng_seed))
        for store, team, rob in ((plain, t, False), (robust, t, True), (clean, c, False)):
            p = LocalizerParams(method="joint", robust=rob, divide_and_conquer=dac)
            est = localize(team.measurements, team.prior, team.world, team.sensing, p)
            store.append(np.sqrt(np.mean(np.sum(_err(est, team.truth)[1:, :2] ** 2, axis=1))))
    assert np.mean(robust) < 0.6 * np.mean(plain)
    assert np.mean(robust) < 2.0 * np.mean(clean)


def test_paper_robust_option_also_helps():
    out = SensingModel(outlier_fraction=0.05, outlier_scale=30.0)
    t = grid_team(64, rng=np.random.default_rng(30), sensing=out)
    errs = {}
    for rob in (False, True):
        est = localize(t.measurements, t.prior, t.world, t.sensing,
                       LocalizerParams(method="paper", robust=rob))  # fmt: skip
        errs[rob] = np.sqrt(np.mean(np.sum(_err(est, t.truth)[1:, :2] ** 2, axis=1)))
    assert errs[True] < errs[False]


def test_landmarks_anchor_a_team_without_the_home_base():
    """Members that see only landmarks are localized (flag), and exact readings make it exact."""
    from tetherswarm.world import Landmark, World

    world = World.create((-1000, -1000, 1000, 1000),
                         (Landmark("L1", np.array([500.0, 500.0]), 2.0),
                          Landmark("L2", np.array([650.0, 500.0]), 3.0)))  # fmt: skip
    X = np.array([[0.0, 0.0, 0.0], [560.0, 450.0, 0.3], [600.0, 560.0, -2.0]])
    s = NEAR_EXACT
    obs, tgt = [1, 2], [2, 1]
    d, b = s.expected(X[obs], X[tgt, :2])
    lo, li = [1, 1, 2, 2], [0, 1, 0, 1]
    ld, lb = s.expected(X[lo], world.p_GL[li])
    meas = Measurements.from_arrays(obs, tgt, d, b, lo, li, ld, lb)
    cov = np.tile(np.diag([400.0, 400.0, 0.05]), (3, 1, 1))
    cov[0] = 0.0
    Xp = X + np.array([[0, 0, 0], [12.0, -9.0, 0.1], [-7.0, 15.0, -0.12]])
    for method in ("joint", "paper"):
        est = localize(meas, Belief(Xp, cov, np.zeros(3)), world, s,
                       LocalizerParams(method=method))  # fmt: skip
        assert est.localized.tolist() == [True, True, True]
        np.testing.assert_allclose(est.X_GM[:, :2], X[:, :2], atol=1e-3)
        np.testing.assert_allclose(wrap_angle(est.X_GM[:, 2] - X[:, 2]), 0.0, atol=1e-5)


@pytest.mark.parametrize("method", ["joint", "paper"])
def test_mutual_bearing_identity(method):
    """Estimated headings satisfy phi_j = phi_i + b_ij - b_ji + pi for exact mutual readings.

    Pairs with the home base included: the paper's superimposition matches the home base's
    known heading too, so it does not rotate the topology away from it.
    """
    t = grid_team(25, rng=np.random.default_rng(3), sensing=NEAR_EXACT)
    est = localize(t.measurements, t.prior, t.world, t.sensing, LocalizerParams(method=method))
    m = t.measurements
    key = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(m.observer, m.target, strict=True))}
    checked = 0
    for (i, j), k in key.items():
        if (j, i) in key:
            pred = est.X_GM[i, 2] + m.bearing[k] - m.bearing[key[(j, i)]] + np.pi
            assert abs(wrap_angle(pred - est.X_GM[j, 2])) < 1e-5
            checked += 1
    assert checked > 50


# --------------------------------------------------------------------------------------
# The exact motion prior (one command from a Gaussian start, weighed in noise space)
# --------------------------------------------------------------------------------------
def _moved_team(seed: int, start_sd: tuple[float, float] | None):
    """Four sensors, one command each from a start belief; then the readings.

    ``start_sd=None``: the start is known exactly; else the start belief is the true start
    plus Gaussian noise of these standard deviations (position [mm], heading [rad]).
    """
    rng = np.random.default_rng(seed)
    world = World.create((-1000, -1000, 1000, 1000))
    roster = Roster(n_robots=0, n_sensors=4)
    X0 = np.zeros((5, 3))
    X0[1:, :2] = rng.uniform(-60, 60, (4, 2))
    X0[1:, 2] = rng.uniform(-np.pi, np.pi, 4)
    motion, sensing = MotionModel(), SensingModel()
    sim = SimulatedSwarm(world, roster, X0, motion=motion, sensing=sensing, rng=rng)
    if start_sd is None:
        start = Belief.exact(X0)
    else:
        sd = np.array([start_sd[0], start_sd[0], start_sd[1]])
        Xb = X0.copy()
        Xb[1:] += rng.normal(size=(4, 3)) * sd
        cov = np.tile(np.diag(sd**2), (5, 1, 1))
        cov[0] = 0.0
        start = Belief(Xb, cov, np.zeros(5))
    goals = np.column_stack([np.arange(1, 5) * 90.0, 30.0 * np.sin(np.arange(1, 5))])
    turn, dist = command_to(start.X_GM[1:], goals)
    executed = sim.execute(Commands(np.arange(1, 5), turn, dist))
    prior = propagate(start, executed, motion)
    return sim.sense(), prior, sim.truth_X_GM(), X0, world, sensing, motion


@pytest.mark.parametrize("start_sd", [None, (3.0, 0.02)])
def test_exact_motion_prior_optimum_equals_a_forward_parameterised_reference(start_sd):
    """The joint optimum equals that of the same MAP problem written forward, over the start
    poses and the noise draws (x = realise(S, command, z)), solved by scipy.

    The estimator inverts the motion (command_noise) and solves over end poses; the
    reference never inverts it, so agreement checks the inverse, its Jacobians and the
    solver together.
    """
    meas, prior, _, _, world, sensing, motion = _moved_team(11, start_sd)
    est = localize(meas, prior, world, sensing, JOINT)
    assert est.localized.all()
    lm = prior.last_move
    assert lm is not None and lm.valid[1:].all()
    prep = prepare(meas, 5, world, sensing, None)
    free = np.ones(5, dtype=bool)
    free[prep.home] = False
    layout = Layout.create(free, np.zeros(0, dtype=bool))
    start_known = start_sd is None
    W = None
    if not start_known:
        W = np.linalg.inv(np.linalg.cholesky(lm.start_cov[1:]))

    def poses(v):
        S = lm.start_X_GM[1:].copy() if start_known else v[12:].reshape(4, 3)
        z = v[:12].reshape(4, 3)
        X = np.zeros((5, 3))
        X[1:] = motion.realise(S, lm.turn[1:], lm.distance[1:], z)
        return X, S, z

    def residuals(v):
        X, S, z = poses(v)
        r_meas = linearize(X, np.zeros((0, 2)), prep.graph, GaussPrior.none(), layout)[0]
        parts = [r_meas, z.reshape(-1)]
        if W is not None:
            e = S - lm.start_X_GM[1:]
            e[:, 2] = wrap_angle(e[:, 2])
            parts.append(np.einsum("aij,aj->ai", W, e).reshape(-1))
        return np.concatenate(parts)

    v0 = np.zeros(12) if start_known else np.concatenate([np.zeros(12), lm.start_X_GM[1:].ravel()])
    ref = least_squares(residuals, v0, method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    X_ref = poses(ref.x)[0]
    e = est.X_GM[1:] - X_ref[1:]
    e[:, 2] = wrap_angle(e[:, 2])
    np.testing.assert_allclose(e[:, :2], 0.0, atol=1e-5)  # mm
    np.testing.assert_allclose(e[:, 2], 0.0, atol=1e-8)  # rad
    np.testing.assert_allclose(est.cost, ref.cost, rtol=1e-7)  # both: half the sum of squares


def test_exact_motion_prior_bound_of_a_lone_member_is_the_linearised_motion():
    """No readings, a known start: the bound is ``G G^T``, ``G = d realise / d z`` at the
    true draws (the prior information ``D^T D`` with ``D = G^-1``), from finite differences
    of the forward motion.
    """
    motion = MotionModel()
    S = np.array([[0.0, 0.0, 0.0], [20.0, -10.0, 0.6]])
    z = np.array([[0.0, 0.0, 0.0], [1.3, -0.7, 1.9]])
    turn, dist = np.array([0.0, 0.9]), np.array([0.0, 420.0])
    X = motion.realise(S, turn, dist, z)
    X[0] = 0.0
    ex = Executed(np.array([1]), turn[1:], dist[1:], np.zeros(1, bool), np.zeros(1, bool))
    prior = propagate(Belief.exact(S), ex, motion)
    none = Measurements.from_arrays([], [], [], [])
    world = World.create((-1000, -1000, 1000, 1000))
    bound = crlb(X, none, prior.cov, world, SensingModel(), prior=prior)[1]
    G = np.zeros((3, 3))
    for j in range(3):
        h = 1e-6
        zp, zm = z[1:].copy(), z[1:].copy()
        zp[0, j] += h
        zm[0, j] -= h
        G[:, j] = (motion.realise(S[1:], turn[1:], dist[1:], zp)
                   - motion.realise(S[1:], turn[1:], dist[1:], zm))[0] / (2 * h)  # fmt: skip
    np.testing.assert_allclose(bound, G @ G.T, rtol=1e-6, atol=1e-9)
    # The Gaussian prior's bound is the propagated second moments (floored) instead.
    gauss = crlb(X, none, prior.cov, world, SensingModel())[1]
    assert not np.allclose(gauss, bound, rtol=0.05)


def test_exact_motion_prior_covariance_is_the_inverse_of_finite_difference_information():
    """The reported marginals with exact motion priors equal the inverse of ``J^T J``, ``J``
    the central differences of the problem's whitened residuals over the end and start poses
    at the optimum (not the analytic Jacobians of the readings and of ``command_noise``)."""
    from tetherswarm.estimation.problem import split_priors
    from tetherswarm.estimation.solver import solve

    meas, prior, _, _, world, sensing, _ = _moved_team(12, (3.0, 0.02))
    est = localize(meas, prior, world, sensing, JOINT)
    prep = prepare(meas, 5, world, sensing, None)
    free = np.ones(5, dtype=bool)
    free[prep.home] = False
    fidx = np.flatnonzero(free)
    pri, motion, _, joint = split_priors(prior, prep.part, fidx, None, JOINT, use_fix=True)
    assert len(motion) == 4 and not motion.known.any() and len(joint) == 0
    layout = Layout.create(free, np.zeros(0, bool), len(motion), ~motion.known)
    sol = solve(prior.X_GM.copy(), np.zeros((0, 2)), prep.graph, pri, layout, motion=motion)
    np.testing.assert_allclose(sol.X, est.X_GM, atol=1e-7)

    def residuals(v):
        X = np.vstack([np.zeros(3), v[:12].reshape(-1, 3)])
        S = v[12:].reshape(-1, 3)
        return linearize(X, np.zeros((0, 2)), prep.graph, pri, layout, motion, S)[0]

    v = np.concatenate([sol.X[1:].ravel(), sol.S.ravel()])
    J = _finite_difference_jacobian(residuals, v, np.tile([1e-4, 1e-4, 1e-6], 8))
    np.testing.assert_allclose(est.cov[1:], _block_marginals(J.T @ J, 4), rtol=1e-5, atol=1e-10)


def test_gaussian_motion_prior_option_ignores_the_record():
    """``motion_prior="gaussian"`` is the second-moment prior: the same estimate as a belief
    without the record; the default uses the record and differs."""
    meas, prior, _, _, world, sensing, _ = _moved_team(13, (3.0, 0.02))
    gauss = LocalizerParams(method="joint", motion_prior="gaussian")
    g = localize(meas, prior, world, sensing, gauss)
    bare = Belief(prior.X_GM, prior.cov, prior.moved, prior.trig)
    ref = localize(meas, bare, world, sensing, JOINT)
    np.testing.assert_array_equal(g.X_GM, ref.X_GM)
    np.testing.assert_array_equal(g.cov, ref.cov)
    exact = localize(meas, prior, world, sensing, JOINT)
    assert not np.allclose(exact.X_GM, g.X_GM)
    msg = "LocalizerParams.motion_prior: must be 'exact' or 'gaussian', got 'banana'"
    with pytest.raises(ValueError, match=re.escape(msg)):
        LocalizerParams(method="joint", motion_prior="banana")  # type: ignore[arg-type]


def test_eliminating_private_start_poses_changes_nothing_but_the_size():
    """Identity: solving with the private start poses eliminated block by block (Schur)
    gives the optimum and pose marginals of solving with them as plain unknowns."""
    from tetherswarm.estimation.problem import split_priors
    from tetherswarm.estimation.solver import solve

    meas, prior, _, _, world, sensing, _ = _moved_team(14, (3.0, 0.02))
    prep = prepare(meas, 5, world, sensing, None)
    free = np.ones(5, dtype=bool)
    free[prep.home] = False
    fidx = np.flatnonzero(free)
    pri, motion, _, joint = split_priors(prior, prep.part, fidx, None, JOINT)
    assert len(motion) == 4 and not motion.known.any()
    out = {}
    for private in (False, True):
        layout = Layout.create(free, np.zeros(0, bool), len(motion), ~motion.known,
                               np.full(len(motion), private))  # fmt: skip
        assert layout.n_private == (4 if private else 0)
        sol = solve(prior.X_GM.copy(), np.zeros((0, 2)), prep.graph, pri, layout,
                    motion=motion, joint=joint)  # fmt: skip
        H = np.asarray(sol.info)
        assert H.shape[0] == layout.n_var - 3 * layout.n_private
        cols = layout.pose_cols[fidx].reshape(-1)
        out[private] = (sol.X, sol.S, np.linalg.inv(H)[np.ix_(cols, cols)])
    np.testing.assert_allclose(out[True][0], out[False][0], atol=1e-7)
    np.testing.assert_allclose(out[True][1], out[False][1], atol=1e-7)
    np.testing.assert_allclose(out[True][2], out[False][2], rtol=1e-6, atol=1e-10)
