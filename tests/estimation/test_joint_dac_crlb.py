import numpy as np
import pytest

from tetherswarm.control.interfaces import Measurements
from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.crlb import crlb
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.models.sensing import SensingModel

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


def test_joint_covariance_is_the_crlb_at_the_estimate():
    """Identity: the joint marginals are the inverse Fisher information at its optimum."""
    t = grid_team(60, rng=np.random.default_rng(7))
    est = localize(t.measurements, t.prior, t.world, t.sensing, JOINT)
    bound = crlb(est.X_GM, t.measurements, t.prior.cov, t.world, t.sensing)
    np.testing.assert_allclose(bound, est.cov, rtol=1e-6, atol=1e-10)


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
