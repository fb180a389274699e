"""The joint estimator carries its joint information from one fix to the next.

Made the next prior member by member (3x3 marginals), an estimate forgets how its members'
errors are correlated, and the tether's common error then looks far better known than it is
(``benchmarks/sequential_fusion.py``). These tests hold the fix prior to the exact answer:
the batch problem over every reading since the placement.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tetherswarm.estimation.belief import (
    AT_FIX,
    OFF_FIX,
    ONE_COMMAND,
    propagate,
    schur_keep,
)
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.swarm_io import Commands, Executed, Measurements
from tetherswarm.models.motion import MotionModel, command_to
from tetherswarm.models.sensing import SensingModel

from .appendix_a import tether_trial

JOINT = LocalizerParams(method="joint")
MARGINAL = LocalizerParams(method="joint", fix_prior=False)
SENSORS = np.arange(1, 6)


def _sequential(t, sensings, params):
    """Localize after each sensing, the estimate becoming the belief as the controller does."""
    b = t.prior
    out = []
    for m in sensings:
        est = localize(m, b, t.world, t.sensing, params)
        joint = None if est.info is None else (est.info_members, est.info)
        b = b.replace(SENSORS, est.X_GM[SENSORS], est.cov[SENSORS], joint)
        out.append(est)
    return out, b


def _nees(e, cov):
    return float(np.mean(np.einsum("ki,ki->k", e, np.linalg.solve(cov, e[..., None])[..., 0])))


def _err(est, truth):
    e = est.X_GM[1:] - truth[1:]
    e[:, 2] = wrap_angle(e[:, 2])
    return e


def test_schur_keep_is_the_marginal_information():
    """Identity: the kept blocks' information is the inverse of their covariance block."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(12, 12))
    H = A @ A.T + 12 * np.eye(12)
    keep = np.array([True, False, True, False])
    k3 = np.repeat(keep, 3)
    expected = np.linalg.inv(np.linalg.inv(H)[np.ix_(k3, k3)])
    np.testing.assert_allclose(schur_keep(H, keep), expected, rtol=1e-10)


def test_estimate_information_inverts_to_the_reported_covariances():
    """Identity: ``Estimate.info`` is the joint information whose inverse's diagonal blocks
    are the marginal covariances the estimator reports."""
    t = tether_trial(rng=np.random.default_rng(21))
    est = localize(t.measurements, t.prior, t.world, t.sensing, JOINT)
    assert est.info is not None and est.info_members is not None
    np.testing.assert_array_equal(est.info_members, SENSORS)
    C = np.linalg.inv(est.info)
    for k, member in enumerate(est.info_members):
        np.testing.assert_allclose(C[3 * k : 3 * k + 3, 3 * k : 3 * k + 3], est.cov[member],
                                   rtol=1e-6, atol=1e-12)  # fmt: skip


def test_fix_states_follow_the_commands():
    """At the fix, one command since, then off the fix; a fix without joint information
    takes the replaced members off it."""
    t = tether_trial(rng=np.random.default_rng(22))
    (est,), b = _sequential(t, [t.measurements], JOINT)
    assert b.fix is not None
    np.testing.assert_array_equal(b.fix.members, SENSORS)
    assert b.fix_states()[SENSORS].tolist() == [AT_FIX] * 5
    ex = Executed(np.array([2, 3]), np.zeros(2), np.full(2, 30.0), np.zeros(2, bool),
                  np.zeros(2, bool))  # fmt: skip
    b1 = propagate(b, ex, MotionModel())
    assert b1.fix_states()[SENSORS].tolist() == [0, ONE_COMMAND, ONE_COMMAND, 0, 0]
    b2 = propagate(b1, Executed(np.array([3]), np.zeros(1), np.full(1, 30.0), np.zeros(1, bool),
                                np.zeros(1, bool)), MotionModel())  # fmt: skip
    assert b2.fix_states()[SENSORS].tolist() == [0, ONE_COMMAND, OFF_FIX, 0, 0]
    b3 = b2.replace([1, 2], est.X_GM[[1, 2]], est.cov[[1, 2]])
    assert b3.fix_states()[SENSORS].tolist() == [OFF_FIX, OFF_FIX, OFF_FIX, 0, 0]


def test_sequential_fixes_equal_the_batch_posterior():
    """A still tether sensed 5 times: localizing after each sensing with the fix prior is as
    good as one problem over all readings (MSE within 15 %; the estimates differ by ~1/4 of
    the error, the readings of earlier fixes being linearised where those fixes left the
    poses), with honest covariances (NEES ~3); with marginals only it is much worse and
    grossly over-confident.
    """
    diffs, errs, nees, nees_marg, se, se_marg, se_batch = [], [], [], [], [], [], []
    for ss in np.random.SeedSequence(23).spawn(120):
        t = tether_trial(rng=np.random.default_rng(ss))
        sensings = [t.measurements] + [t.sim.sense() for _ in range(4)]
        seq, _ = _sequential(t, sensings, JOINT)
        if not seq[0].localized[1:].all():
            continue
        batch = localize(Measurements.concatenate(sensings), t.prior, t.world, t.sensing, JOINT)
        marg, _ = _sequential(t, sensings, MARGINAL)
        d = _err(seq[-1], batch.X_GM)
        diffs.append(np.sum(d[:, :2] ** 2))
        e = _err(seq[-1], t.truth)
        errs.append(np.sum(e[:, :2] ** 2))
        nees.append(_nees(e, seq[-1].cov[1:]))
        em = _err(marg[-1], t.truth)
        se.append(np.sum(e[:, :2] ** 2))
        se_batch.append(np.sum(_err(batch, t.truth)[:, :2] ** 2))
        se_marg.append(np.sum(em[:, :2] ** 2))
        nees_marg.append(_nees(em, marg[-1].cov[1:]))
    assert len(errs) > 40
    rel = np.sqrt(np.mean(diffs) / np.mean(errs))
    print(f"\n[fix prior] {len(errs)} tethers: |sequential - batch| / error {rel:.3f}; NEES "
          f"{np.mean(nees):.2f} (marginals only {np.mean(nees_marg):.1f}); MSE "
          f"{np.mean(se):.1f}, batch {np.mean(se_batch):.1f}, marginals only "
          f"{np.mean(se_marg):.1f} mm^2")  # fmt: skip
    assert rel < 0.4
    assert abs(np.mean(se) / np.mean(se_batch) - 1.0) < 0.15
    assert 2.0 < np.mean(nees) < 4.2
    assert np.mean(nees_marg) > 8.0
    assert np.mean(se) < 0.8 * np.mean(se_marg)


def test_one_command_since_the_fix_keeps_the_correlations():
    """Sensors corrected after a fix (one short and one long command): their start poses
    stay in the joint prior, so the tether's common error keeps its true uncertainty: the
    estimate after the move is better than with marginal priors (paired, 99 %)."""
    motion = MotionModel()
    diff = []
    for ss in np.random.SeedSequence(24).spawn(200):
        t = tether_trial(rng=np.random.default_rng(ss))
        sensings = [t.measurements, t.sim.sense(), t.sim.sense()]
        res = {}
        for name, params in (("fix", JOINT), ("marg", MARGINAL)):
            res[name] = _sequential(t, sensings, params)
        if not res["fix"][0][0].localized[1:].all():
            continue
        # Both variants command the same moves from the same true poses: back to the goals.
        b_fix = res["fix"][1]
        goals = t.p_goal + np.array([[8.0, 0], [0, 40.0], [8.0, 0], [0, 40.0], [8.0, 0]])
        turn, dist = command_to(b_fix.X_GM[SENSORS], goals)
        executed = t.sim.execute(Commands(SENSORS, turn, dist))
        readings = t.sim.sense()
        truth = t.sim.truth_X_GM()
        se = {}
        for name in ("fix", "marg"):
            prior = propagate(res[name][1], executed, motion)
            params = JOINT if name == "fix" else MARGINAL
            est = localize(readings, prior, t.world, SensingModel(), params)
            se[name] = np.sum(_err(est, truth)[:, :2] ** 2)
        diff.append(se["marg"] - se["fix"])
    d = np.array(diff)
    assert len(d) > 20
    half = 2.6 * d.std(ddof=1) / np.sqrt(len(d))
    print(f"\n[fix prior after a move] marginal - fix squared error {d.mean():.1f} "
          f"± {half:.1f} mm^2")  # fmt: skip
    assert d.mean() > half


def test_an_unusable_fix_falls_back_to_the_marginals():
    """A fix whose information is not positive definite (numerically broken) is not used:
    the estimate equals the one with ``fix_prior=False``."""
    t = tether_trial(rng=np.random.default_rng(25))
    _, b = _sequential(t, [t.measurements], JOINT)
    assert b.fix is not None
    broken = dataclasses.replace(b.fix, info=-np.eye(len(b.fix.info)))
    bb = dataclasses.replace(b, fix=broken)
    again = t.sim.sense()
    a = localize(again, bb, t.world, t.sensing, JOINT)
    m = localize(again, bb, t.world, t.sensing, MARGINAL)
    np.testing.assert_array_equal(a.X_GM, m.X_GM)
    np.testing.assert_array_equal(a.cov, m.cov)
    # ... while the intact fix does change the estimate.
    c = localize(again, b, t.world, t.sensing, JOINT)
    assert not np.allclose(c.X_GM, m.X_GM)
