"""Appendix A studies: straight tethers of sensors driven open loop from the connectivity point.

Every study is seeded (one spawned stream per trial). Findings are printed (run with ``-s``)
and asserted as properties with wide, seeded statistical bands.
"""

import numpy as np
import pytest
from scipy import stats

from tetherswarm.experiments.statistics import mean_ci

from .appendix_a import Study, run_study, scaled_motion

N_TRIALS = 1000
METHODS = ("joint", "paper")


def _band(x: np.ndarray, family: int, level: float = 0.99) -> tuple[np.ndarray, np.ndarray]:
    """Per-column mean and Bonferroni half-width (family-wise ``level``) of ``x (N, ...)``."""
    n = len(x)
    q = stats.t.ppf(1.0 - (1.0 - level) / (2 * family), n - 1)
    return x.mean(axis=0), q * x.std(axis=0, ddof=1) / np.sqrt(n)


def _position_ratio(s: Study, method: str, rows: np.ndarray) -> np.ndarray:
    """Per-node MSE / CRLB trace (positions) over the selected trials."""
    se = s.dist[method][rows] ** 2
    assert s.crlb is not None
    bt = np.trace(s.crlb[rows][:, :, :2, :2], axis1=2, axis2=3)
    return se.mean(axis=0) / bt.mean(axis=0)


def _total_ratio(s: Study, method: str, rows: np.ndarray) -> float:
    se = s.dist[method][rows] ** 2
    assert s.crlb is not None
    bt = np.trace(s.crlb[rows][:, :, :2, :2], axis1=2, axis2=3)
    return float(se.sum(axis=1).mean() / bt.sum(axis=1).mean())


@pytest.fixture(scope="module")
def default_study() -> Study:
    """1,000 trials, 500 mm, 5 nodes, home base, the DEFAULT motion noise."""
    return run_study(N_TRIALS, 20221, ml=True)


@pytest.fixture(scope="module")
def efficiency_study() -> Study:
    """4,000 trials as ``default_study`` (another seed): joint, joint with the Gaussian prior,
    paper; the bound; no maximum-likelihood run."""
    return run_study(4000, 20223, methods=("joint", "joint-gaussian", "paper"))


@pytest.fixture(scope="module")
def consistent_study() -> Study:
    """600 trials as ``default_study``, motion noise x 0.05: the prior is nearly Gaussian
    there, no tether breaks, and the priors are informative enough that the estimators
    differ.
    """
    return run_study(600, 20222, motion=scaled_motion(0.05))


# --------------------------------------------------------------------------------------
# Default motion noise
# --------------------------------------------------------------------------------------
def test_report_default_study(default_study):
    s = default_study
    c = s.connected
    print(f"\n[Appendix A, default noise] tethers fully connected: {c.mean():.3f}")
    for m in METHODS:
        print(
            f"  {m}: MSE/CRLB (positions) connected trials {_total_ratio(s, m, c):.3f} "
            f"per node {np.round(_position_ratio(s, m, c), 3).tolist()}; "
            f"all trials {_total_ratio(s, m, np.ones(len(c), bool)):.3f}"
        )
        print(f"  {m}: mean error per node (all) {s.dist[m].mean(axis=0).round(2).tolist()} mm")
    print(f"  prior NEES per node (3 expected) {s.prior_nees.mean(axis=0).round(2).tolist()}")
    for m in METHODS:
        print(f"  {m}: NEES per node (connected) {s.nees[m][c].mean(axis=0).round(2).tolist()}")
    pred = s.extra["pred_se"][c].sum(axis=1).mean()
    bound = np.trace(s.crlb[c][:, :, :2, :2], axis1=2, axis2=3).sum(axis=1).mean()
    joint = (s.dist["joint"][c] ** 2).sum(axis=1).mean()
    print(f"  joint: MSE / first-order prediction {joint / pred:.3f}; "
          f"prediction / CRLB {pred / bound:.3f}")  # fmt: skip
    ml = s.extra["ml_se"][c].mean(axis=0) / s.extra["ml_crlb"][c].mean(axis=0)
    print(f"  readings-only ML: MSE/CRLB per node {ml.round(3).tolist()}")
    assert c.mean() > 0.3  # the study is about connected tethers: enough must connect


@pytest.mark.parametrize("method", METHODS)
def test_error_grows_with_distance_from_connectivity_point(default_study, method):
    """Appendix A (a): the localization error accumulates along the tether."""
    d = default_study.dist[method]
    ci = [mean_ci(d[:, k]) for k in range(d.shape[1])]
    for k in range(len(ci) - 1):
        assert ci[k + 1][2] > ci[k][3], f"node {k + 2} not above node {k + 1}: {ci}"


def test_prior_is_consistent(default_study):
    """The dead-reckoned prior's covariance is its error's mean square: NEES 3.

    ``propagate`` carries the exact second moments of the turn-then-arc motion (with the
    along-track shortening ``d (1 - cos)`` of turn errors up to ~0.6 rad); the first-order
    covariance it replaced had NEES ~20 here.
    """
    nees = default_study.prior_nees
    _, _, lo, hi = mean_ci(nees.reshape(-1))
    assert lo < 3.0 < hi, (lo, hi)
    mean, half = _band(nees, family=nees.shape[1])
    assert np.all(np.abs(mean - 3.0) < half), (mean, half)


def _ratio_ci(se: np.ndarray, bound: np.ndarray, level: float = 0.99) -> tuple[float, float]:
    """``mean(se) / mean(bound)`` over trials and its ``level`` half-width (delta method)."""
    n = len(se)
    r = se.mean() / bound.mean()
    cov = np.cov(se, bound) / n
    g = np.array([1.0 / bound.mean(), -se.mean() / bound.mean() ** 2])
    return float(r), float(stats.norm.ppf(0.5 + level / 2) * np.sqrt(g @ cov @ g))


def test_joint_attains_the_crlb_at_the_default_noise(default_study, efficiency_study):
    """At the calibrated noise the joint estimator's MSE is the Cramér-Rao bound (±10 %).

    The bound is that of the estimator's own problem: the exact motion prior (each sensor's
    one command from its known start, weighed through the command's three standard-normal
    draws) and the readings that exist, at the true poses. 4,000 trials (~1,900 connected):
    the squared errors are heavy-tailed, so 1,000 trials (the default study) leave a 99 %
    half-width of ~0.18 on the ratio (printed); 20,000 trials gave 0.981 ± 0.036
    (docs/REPRODUCTION.md). Also: readings only (prior inflated 1e8x: maximum likelihood)
    within 10 % of its bound, and the MSE within 10 % of its first-order prediction from
    each trial's true draws, ``E tr[M J M + (M g)(M g)^T]`` (the solver reaches the optimum
    and its error is what the linearised problem says).
    """
    for name, s in (("1,000 trials", default_study), ("4,000 trials", efficiency_study)):
        c = s.connected
        assert s.crlb is not None
        bound = np.trace(s.crlb[c][:, :, :2, :2], axis1=2, axis2=3)
        r, h = _ratio_ci((s.dist["joint"][c] ** 2).sum(axis=1), bound.sum(axis=1))
        print(f"\n[Appendix A, default noise, {name}] joint MSE/CRLB {r:.3f} ± {h:.3f} (99 %)")
    s = efficiency_study
    c = s.connected
    assert s.crlb is not None
    bound = np.trace(s.crlb[c][:, :, :2, :2], axis1=2, axis2=3)
    se = s.dist["joint"][c] ** 2
    ratio = se.sum(axis=1).mean() / bound.sum(axis=1).mean()
    assert abs(ratio - 1.0) < 0.1, ratio
    per_node = se.mean(axis=0) / bound.mean(axis=0)
    assert np.all(np.abs(per_node - 1.0) < 0.15), per_node
    pred = s.extra["pred_se"][c]
    assert abs(se.sum(axis=1).mean() / pred.sum(axis=1).mean() - 1.0) < 0.1
    d = default_study
    cd = d.connected
    ml_ratio = d.extra["ml_se"][cd].sum(axis=1).mean() / d.extra["ml_crlb"][cd].sum(axis=1).mean()
    assert abs(ml_ratio - 1.0) < 0.1, ml_ratio


def test_exact_motion_prior_beats_the_gaussian_one(efficiency_study):
    """Same trials, paired: weighing the dead-reckoned prior by its second moments only (a
    Gaussian about the mean) costs MSE; the exact prior is significantly better (99 %)."""
    s = efficiency_study
    c = s.connected
    diff = (s.dist["joint-gaussian"][c] ** 2).sum(axis=1) - (s.dist["joint"][c] ** 2).sum(axis=1)
    m, _, lo, hi = mean_ci(diff)
    gain = m / (s.dist["joint"][c] ** 2).sum(axis=1).mean()
    print(f"\n[Appendix A] Gaussian-prior minus exact-prior squared error {m:.1f} mm^2 "
          f"[{lo:.1f}, {hi:.1f}] ({100 * gain:.1f} % of the exact prior's MSE)")  # fmt: skip
    assert lo > 0.0


@pytest.mark.parametrize("method", METHODS)
def test_estimators_are_unbiased_at_the_default_noise(efficiency_study, method):
    """Along-track, cross-track and heading mean errors of connected tethers: within the
    family-wise 99 % band at every node (4,000 trials). The paper estimator, the joint
    estimator's Gaussian fallback and the CRLB's prior all centre the dead-reckoned prior at
    its exact mean (``Belief.centred``): about the nominal pose they were biased along-track
    by the dead-reckoning shortfall (0.1-0.7 mm, up to 7 standard errors here).
    """
    s = efficiency_study
    e = s.err[method][s.connected]
    mean, half = _band(e, family=e.shape[1] * 3)
    assert np.all(np.abs(mean) < half), (mean, half)


@pytest.mark.parametrize("method", METHODS)
def test_reported_covariances_are_consistent(default_study, consistent_study, method):
    """Both estimators report the uncertainty they have (NEES ~3 on connected tethers).

    The paper estimator propagates every error source (local topology, preliminary poses,
    hence the superimposition); the paper's own ``1 / (1/λ_u + 1/λ_s)`` ignored the latter
    (NEES ~4 here, and far worse in closed loop).
    """
    for s in (default_study, consistent_study):
        c = s.connected
        per_node = s.nees[method][c].mean(axis=0)
        assert 2.6 < s.nees[method][c].mean() < 3.45, per_node
        assert np.all((per_node > 2.4) & (per_node < 3.6)), per_node


@pytest.mark.parametrize("method", METHODS)
def test_headings_from_mutual_bearings_default_noise(default_study, method):
    """Headings of localized sensors: unbiased, and far better than dead reckoning.

    Both estimators get relative headings from mutual bearings; the absolute heading comes
    from the home base's (exact) heading, which the paper estimator's superimposition now
    matches too (positions alone left its rotation to the dead-reckoned positions).
    """
    s = default_study
    loc = s.localized
    th = s.err[method][:, :, 2]
    gain = 4.0
    for k in range(th.shape[1]):
        x = th[loc[:, k], k]
        mean, half = _band(x, family=th.shape[1])
        assert abs(mean) < half, (k, mean, half)
        prior_rms = np.sqrt(np.mean(s.prior_err[loc[:, k], k, 2] ** 2))
        assert np.sqrt(np.mean(x**2)) < prior_rms / gain
    both = loc[:, 1:] & loc[:, :-1]
    rel = {m: np.sqrt(np.mean(np.diff(s.err[m][:, :, 2], axis=1)[both] ** 2)) for m in METHODS}
    print(f"\n[headings] rms relative heading error of neighbours: {rel}")
    assert rel[method] < 1.3 * rel["joint"]


# --------------------------------------------------------------------------------------
# Consistent prior (motion noise x 0.05)
# --------------------------------------------------------------------------------------
@pytest.mark.slow
def test_joint_attains_the_crlb(consistent_study):
    """Joint MSE within 10 % of the CRLB trace, positions and headings; NEES ~ 3."""
    s = consistent_study
    rows = np.ones(len(s.connected), dtype=bool)
    assert s.connected.all()
    total = _total_ratio(s, "joint", rows)
    per_node = _position_ratio(s, "joint", rows)
    print(f"\n[Appendix A, noise x0.05] joint MSE/CRLB {total:.3f} per node {per_node.round(3)}")
    assert abs(total - 1.0) < 0.1
    assert np.all(np.abs(per_node - 1.0) < 0.15)
    assert s.crlb is not None
    th_ratio = np.mean(s.err["joint"][:, :, 2] ** 2) / np.mean(s.crlb[:, :, 2, 2])
    assert abs(th_ratio - 1.0) < 0.1
    nees = s.nees["joint"].mean()
    assert 2.7 < nees < 3.3


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_estimators_are_unbiased_with_a_consistent_prior(consistent_study, method):
    """Along-track, cross-track and heading mean errors within the family-wise 99 % band.

    At this noise the along-track prior variance is tiny, so a prior weighed about the
    nominal pose instead of its mean (dead reckoning overshoots the true mean along-track by
    ``d sigma^2 / 2``) showed up as a bias of ~0.05 mm; the priors are now centred
    (``Belief.centred``) or exact (the joint estimator's motion prior).
    """
    s = consistent_study
    e = s.err[method]
    mean, half = _band(e, family=e.shape[1] * 3)
    assert np.all(np.abs(mean) < half), (mean, half)


@pytest.mark.slow
def test_paper_estimator_ratio(consistent_study, default_study):
    """The paper's estimator cannot beat the bound; its ratio is reported whatever it is."""
    for name, s in (("noise x0.05", consistent_study), ("default", default_study)):
        c = s.connected
        r = _total_ratio(s, "paper", c)
        rj = _total_ratio(s, "joint", c)
        print(f"\n[Appendix A, {name}] paper MSE/CRLB {r:.3f} (joint {rj:.3f}), "
              f"per node {_position_ratio(s, 'paper', c).round(2).tolist()}")  # fmt: skip
        assert r > 0.9
        assert r > rj


# --------------------------------------------------------------------------------------
# Connectivity to landmarks, number of nodes
# --------------------------------------------------------------------------------------
def _slope(s: Study, method: str, spacing: float) -> tuple[float, float]:
    """Rate of growth of the error with distance [mm/mm] and its std error (connected trials)."""
    d = s.dist[method][s.connected]
    n_nodes = d.shape[1]
    x = np.tile(spacing * np.arange(1, n_nodes + 1), len(d))
    res = stats.linregress(x, d.reshape(-1))
    return float(res.slope), float(res.stderr)


@pytest.mark.slow
def test_landmark_connectivity_grows_faster():
    """Appendix A (b): a landmark at the connectivity point instead of the home base.

    The home-base sensor measures bearings in a known frame; a landmark does not measure, so
    the tether's rotation about it is left to the members' priors: the error grows faster.
    A larger landmark variance raises the bound and the error, but only by ~1 %: the rotation
    about the landmark is the members' priors' business, not the landmark's noise (paired
    trials; the paper shows a clear growth, which we do not reproduce).
    """
    n = 200
    studies = {"L0": run_study(n, 77, methods=("joint",), with_crlb=False)}
    for scale in (1.0, 2.0, 3.0):
        studies[f"L1x{scale:g}"] = run_study(
            n, 77, methods=("joint",), with_crlb=True, landmark_scale=scale
        )
    slopes = {k: _slope(s, "joint", 100.0) for k, s in studies.items()}
    print("\n[Appendix A (b)] joint error growth [mm per mm]:",
          {k: (round(v[0], 4), round(v[1], 4)) for k, v in slopes.items()})  # fmt: skip
    for k, s in studies.items():
        print(f"  {k}: mean error per node {s.dist['joint'].mean(axis=0).round(2).tolist()}")
    assert slopes["L1x1"][0] - slopes["L0"][0] > 3 * np.hypot(slopes["L1x1"][1], slopes["L0"][1])
    # Paired (same seeds, hence the same true poses): a larger landmark variance can only
    # lower the information, so the bound grows; it grows little (~1 %), and so do the
    # measured errors of L1 x1 -> x3 (paired difference printed, ~1 % of the error).
    tr = {k: np.trace(s.crlb[:, :, :2, :2], axis1=2, axis2=3).sum(axis=1)  # type: ignore[index]
          for k, s in studies.items() if k != "L0"}  # fmt: skip
    assert np.all(tr["L1x2"] >= tr["L1x1"] - 1e-9)
    assert np.all(tr["L1x3"] >= tr["L1x2"] - 1e-9)
    both = studies["L1x1"].connected & studies["L1x3"].connected
    d = studies["L1x3"].dist["joint"].sum(axis=1) - studies["L1x1"].dist["joint"].sum(axis=1)
    m, _, lo, hi = mean_ci(d[both])
    ratio = np.mean(tr["L1x3"] / tr["L1x1"])
    print(f"  bound (sum of traces) L1x3 / L1x1: {ratio:.4f}; paired error difference "
          f"x3 - x1 (sum over nodes) {m:.3f} [{lo:.3f}, {hi:.3f}] mm")  # fmt: skip


@pytest.mark.slow
def test_tip_error_versus_number_of_nodes():
    """Appendix A (c): tip error for 3..10 nodes over 500 mm (the paper: unchanged).

    Ours, at the calibrated default noise: on connected tethers the tip error does not change
    significantly with the number of nodes (as the paper says); more nodes keep the tether
    connected far more often (open-loop placement, node spacing 500 / n_N against z_max).
    """
    n = 150
    tips, frac = {}, {}
    for n_nodes in range(3, 11):
        s = run_study(n, 300 + n_nodes, methods=("joint",), with_crlb=False, n_nodes=n_nodes)
        c = s.connected
        tips[n_nodes] = mean_ci(s.dist["joint"][c, -1])
        frac[n_nodes] = c.mean()
    print("\n[Appendix A (c)] tip error (connected tethers) mean [99% CI] and connected fraction:")
    for k, v in tips.items():
        print(f"  n_N={k:2d}: {v[0]:6.2f} [{v[2]:6.2f}, {v[3]:6.2f}] mm, connected {frac[k]:.2f}")
    assert frac[10] > frac[3] + 0.1
    assert tips[10][0] < tips[3][3]  # not worse with more nodes
