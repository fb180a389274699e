"""Integrity of a localization: the test of a solution against its own models.

After every localization the solution is tested against the readings it was computed from
and the prior it started from, using only the models' expected values (the sensing model's
``h``, the prior's mean and covariance) and the estimate's reported covariances, never the
solver's internals:

- every reading's normalized residual ``r = (z - h(X̂)) / σ`` (distance, and bearing wrapped
  to ``(-π, π]``);
- every member's prior residual, the Mahalanobis distance squared of its estimate from its
  (centred, floored) prior ``(X̂ - X̄)^T P^-1 (X̂ - X̄)``.

Per member the statistic is the sum of the squared residuals of the readings it takes part
in and of its prior; overall, the sum of all of them, with one degree of freedom per
residual component. A residual's variance is at most the noise's plus what the estimate's
own error puts there, ``1 + J P̂ J^T / σ²`` per reading component (observer and target
errors taken as independent) and ``3 + tr(P^-1 P̂)`` for a prior; the test is a χ² scaled to
that mean. This holds for the MAP (``joint``, whose residuals are smaller: measured
χ²/dof 0.8 on 30-member grids) and for an estimator that is not (``paper``, 1.6), and is
conservative: a wrong optimum (residuals of many σ) fails by orders of magnitude.

The threshold is corrected for the number of tests a run makes (Šidák): with
``IntegrityParams.tests_per_run`` tests (localizations × members) and a family-wise false
alarm probability ``alpha``, each test is made at ``1 - (1 - alpha)^(1 / tests_per_run)``.

With a robust loss (``LocalizerParams.robust``) readings whose residual exceeds ``gate``
standard deviations are rejected as outliers and left out of the χ² sums; a member fails
if more of its readings were rejected than the outlier rate of the sensing model makes
plausible (binomial tail at the same per-test level): a pose at a wrong optimum has most
of its readings "rejected".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.problem import floor_cov, prepare
from tetherswarm.estimation.types import Estimate, LocalizerParams
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.swarm_io import HOME, Measurements
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import World

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Chi-square quantile of a 95 % bound on a 2-D position error (2 degrees of freedom).
CHI2_2_95 = float(stats.chi2.isf(0.05, 2))


@dataclass(frozen=True)
class IntegrityParams:
    """Settings of the consistency tests.

    Parameters
    ----------
    alpha : float
        Family-wise probability that a clean run raises a false alarm.
    tests_per_run : int
        Number of tests (localizations × members) a run is expected to make; the per-test
        level is the Šidák correction of ``alpha`` over them.
    gate : float
        With a robust loss: residual [standard deviations] beyond which a reading is an
        outlier.
    resolve : bool
        Re-solve a failing localization from other starts (:func:`localize_checked
        <tetherswarm.estimation.localization.localize_checked>`); False: only test.
    lost_bound : float
        A robot whose 95 % position bound exceeds this [mm] counts as lost (controller).
    recovery_steps : int
        Dead-reckoned search legs a lost robot drives before it is given up.
    goal_tolerance : float
        After Algorithm 1, a robot whose estimated distance from its goal plus its 95 %
        bound exceeds this [mm] is named by a ``"goal_not_reached"`` event.
    """

    alpha: float = 0.01
    tests_per_run: int = 20_000
    gate: float = 6.0
    resolve: bool = True
    lost_bound: float = 60.0
    recovery_steps: int = 10
    goal_tolerance: float = 30.0

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha < 1.0:
            raise ValueError(f"IntegrityParams.alpha: must be in (0, 1), got {self.alpha}")
        if self.tests_per_run < 1:
            raise ValueError("IntegrityParams.tests_per_run: must be >= 1")
        if not self.gate > 0.0:
            raise ValueError(f"IntegrityParams.gate: must be > 0, got {self.gate}")
        if not self.lost_bound > 0.0:
            raise ValueError(f"IntegrityParams.lost_bound: must be > 0, got {self.lost_bound}")
        if self.recovery_steps < 0:
            raise ValueError("IntegrityParams.recovery_steps: must be >= 0")

    @property
    def level(self) -> float:
        """Per-test false-alarm probability (Šidák).

        >>> round(IntegrityParams(alpha=0.01, tests_per_run=100).level, 7)
        0.0001005
        """
        return float(-np.expm1(np.log1p(-self.alpha) / self.tests_per_run))


@dataclass(frozen=True, eq=False)
class IntegrityReport:
    """The consistency test of one localization.

    Parameters
    ----------
    members : (k,) int ndarray
        Members tested (those with at least one reading; not the home base).
    chi2, dof, threshold : (k,) ndarrays
        Each member's statistic, its degrees of freedom and the corrected threshold.
    rejected, readings : (k,) int ndarrays
        Readings of each member rejected as outliers (robust loss) and in all.
    chi2_total, dof_total, threshold_total : float
        The same over the whole solution.
    failed : (f,) int ndarray
        Members that failed (their own test, or the outlier count).
    level : float
        Per-test false-alarm probability used.
    """

    members: IntArray
    chi2: FloatArray
    dof: FloatArray
    threshold: FloatArray
    rejected: IntArray
    readings: IntArray
    chi2_total: float
    dof_total: float
    threshold_total: float
    failed: IntArray
    level: float
    source: str = "primary"

    @property
    def ok(self) -> bool:
        """No member and not the whole solution failed."""
        return len(self.failed) == 0 and self.chi2_total <= self.threshold_total

    @property
    def score(self) -> float:
        """How badly it fails: summed excess of the failing tests over their thresholds."""
        bad = self.chi2 > self.threshold
        excess = float(np.sum(self.chi2[bad] / self.threshold[bad]))
        return excess + max(self.chi2_total / max(self.threshold_total, 1e-12) - 1.0, 0.0)

    def summary(self) -> dict[str, object]:
        """JSON-ready digest."""
        return {
            "ok": self.ok,
            "chi2": self.chi2_total,
            "dof": self.dof_total,
            "threshold": self.threshold_total,
            "failed": self.failed.tolist(),
            "rejected": int(self.rejected.sum()),
            "source": self.source,
        }


#: Readings shorter than this many distance standard deviations are outside the sensing
#: model's Gaussian regime (the distance is truncated at 0, the bearing of two coincident
#: members is meaningless, e.g. the sensors stacked on the home base at the start): the
#: tests ignore them and the re-solve drops them.
MIN_DISTANCE_SIGMAS = 3.0


def valid_readings(measurements: Measurements, sensing: SensingModel) -> Measurements:
    """Drop the inter-member readings closer than :data:`MIN_DISTANCE_SIGMAS` sigmas.

    Returns ``measurements`` itself when there are none.
    """
    keep = measurements.distance >= MIN_DISTANCE_SIGMAS * sensing.sigma_distance
    if keep.all():
        return measurements
    m = measurements
    return Measurements(
        m.observer[keep], m.target[keep], m.distance[keep], m.bearing[keep],
        m.lm_observer, m.lm_index, m.lm_distance, m.lm_bearing,
    )  # fmt: skip


def reading_residuals(
    estimate: Estimate,
    measurements: Measurements,
    world: World,
    sensing: SensingModel,
    members: IntArray | None = None,
) -> tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Return the normalized residuals of the readings at the estimate and their spread.

    Returns ``(observer, target, r_distance, r_bearing, v_distance, v_bearing)``: member ids
    (``target`` is ``-1 - j`` for landmark ``j``), residuals in standard deviations, from
    the sensing model's expected readings at the estimated poses (landmarks at their map
    positions), and the part of each residual's variance [σ²] that the estimate's own
    (marginal) covariances put there, ``J P J^T / σ²`` (observer and target errors taken
    as independent).
    """
    n = len(estimate.X_GM)
    prep = prepare(valid_readings(measurements, sensing), n, world, sensing, members)
    g = prep.graph
    part, m = prep.part, len(prep.part)
    X = estimate.X_GM[part]
    P = np.asarray(estimate.cov, dtype=float)[part]
    is_lm = g.tgt >= m
    k = len(g.tgt)
    p_target = np.zeros((k, 2))
    P_target = np.zeros((k, 2, 2))
    if k:
        p_target[~is_lm] = X[g.tgt[~is_lm], :2]
        P_target[~is_lm] = P[g.tgt[~is_lm], :2, :2]
        if is_lm.any():
            p_target[is_lm] = world.p_GL[prep.landmarks[g.tgt[is_lm] - m]]
    d, b = sensing.expected(X[g.obs], p_target) if k else (np.zeros(0), np.zeros(0))
    d = np.asarray(d, dtype=float)
    r_d = (g.distance - d) / g.sigma_d
    r_b = wrap_angle(g.bearing - np.asarray(b)) / g.sigma_b
    delta = p_target - X[g.obs, :2]
    rng_ = np.maximum(d, 1e-9)
    u = delta / rng_[:, None]
    w = np.column_stack([-u[:, 1], u[:, 0]]) / rng_[:, None]
    # Jacobians wrt the observer's pose (3) and the target's position (2).
    J_d_obs = np.column_stack([-u, np.zeros(k)])
    J_b_obs = np.column_stack([-w, -np.ones(k)])
    P_obs = P[g.obs] if k else np.zeros((0, 3, 3))

    def quad(J: FloatArray, C: FloatArray) -> FloatArray:
        return np.einsum("ki,kij,kj->k", J, C, J)

    v_d = (quad(J_d_obs, P_obs) + quad(u, P_target)) / g.sigma_d**2
    v_b = (quad(J_b_obs, P_obs) + quad(w, P_target)) / g.sigma_b**2
    observer = part[g.obs]
    target = part[np.where(is_lm, 0, g.tgt)]
    if is_lm.any():
        target = np.where(is_lm, -1 - prep.landmarks[np.where(is_lm, g.tgt - m, 0)], target)
    return observer.astype(np.int64), target.astype(np.int64), r_d, r_b, v_d, v_b


def prior_residuals(
    estimate: Estimate, prior: Belief, localizer: LocalizerParams
) -> tuple[FloatArray, FloatArray]:
    """Each member's Mahalanobis distance squared of its estimate from its prior ``(n,)``.

    The prior is centred at its mean (:meth:`Belief.centred`) with the variance floors the
    estimators use; the home base (exact) gets 0. Also returns ``tr(P_prior^-1 P_est)``,
    the part of its expected value the estimate's own error adds (``(n,)``).
    """
    X_mean, P_mean = prior.centred()
    P = floor_cov(P_mean, localizer)
    e = estimate.X_GM - X_mean
    e[:, 2] = wrap_angle(e[:, 2])
    m2 = np.einsum("ki,ki->k", e, np.linalg.solve(P, e[:, :, None])[:, :, 0])
    m2[HOME] = 0.0
    tr = np.einsum("kij,kji->k", np.linalg.inv(P), np.asarray(estimate.cov, dtype=float))
    tr[HOME] = 0.0
    return np.asarray(m2, dtype=float), np.asarray(tr, dtype=float)


def check(
    estimate: Estimate,
    measurements: Measurements,
    prior: Belief,
    world: World,
    sensing: SensingModel,
    localizer: LocalizerParams,
    params: IntegrityParams | None = None,
    *,
    members: IntArray | None = None,
) -> IntegrityReport:
    """Test ``estimate`` against the readings and the prior it was computed from.

    ``members``: the participants of the localization (default all), as given to
    :func:`~tetherswarm.estimation.localization.localize`. See the module docstring.
    """
    params = params if params is not None else IntegrityParams()
    n = len(estimate.X_GM)
    level = params.level
    obs, tgt, r_d, r_b, v_d, v_b = reading_residuals(estimate, measurements, world, sensing,
                                                     members)  # fmt: skip
    sq = r_d**2 + r_b**2
    expect = 2.0 + v_d + v_b  # E[r_d^2 + r_b^2] at most (see the module docstring)
    rejected = np.zeros(len(sq), dtype=bool)
    if localizer.robust:
        rejected = np.maximum(np.abs(r_d), np.abs(r_b)) > params.gate
    keep = ~rejected
    chi2_m = np.zeros(n)
    mean_m = np.zeros(n)
    comps = np.zeros(n)
    n_read = np.zeros(n, dtype=np.int64)
    n_rej = np.zeros(n, dtype=np.int64)
    for who, valid in ((obs, np.ones(len(obs), bool)), (tgt, tgt >= 0)):
        w = np.where(valid, who, 0)
        np.add.at(chi2_m, w[valid & keep], sq[valid & keep])
        np.add.at(mean_m, w[valid & keep], expect[valid & keep])
        np.add.at(comps, w[valid & keep], 2.0)
        np.add.at(n_read, w[valid], 1)
        np.add.at(n_rej, w[valid & rejected], 1)
    tested = np.flatnonzero(n_read > 0)
    tested = tested[tested != HOME]
    m2, tr = prior_residuals(estimate, prior, localizer)
    chi2_m[tested] += m2[tested]
    mean_m[tested] += 3.0 + tr[tested]
    comps[tested] += 3.0
    chi2 = chi2_m[tested]
    dof = comps[tested]
    # A χ² with ``dof`` components, scaled to the mean the models and the estimate's
    # covariance give (at least the χ² itself: the noise alone).
    scale = np.maximum(mean_m[tested] / np.maximum(dof, 1.0), 1.0)
    threshold = scale * np.asarray(stats.chi2.isf(level, np.maximum(dof, 1.0)), dtype=float)
    fail = chi2 > threshold
    if localizer.robust:
        # Outliers the sensing model expects, plus the Gaussian tail beyond the gate.
        rate = sensing.outlier_fraction + 2.0 * float(stats.norm.sf(params.gate))
        rate = min(max(rate, 1e-12), 1.0)
        p_many = stats.binom.sf(n_rej[tested] - 1, n_read[tested], rate)
        fail |= (n_rej[tested] > 0) & (p_many < level)
    chi2_total = float(sq[keep].sum() + m2[tested].sum())
    dof_total = float(2.0 * keep.sum() + 3.0 * len(tested))
    mean_total = float(expect[keep].sum() + (3.0 + tr[tested]).sum())
    scale_total = max(mean_total / max(dof_total, 1.0), 1.0)
    threshold_total = scale_total * float(stats.chi2.isf(level, max(dof_total, 1.0)))
    failed = tested[fail]
    if chi2_total > threshold_total and len(failed) == 0 and len(tested):
        # The whole fails but no member alone: name those that contribute most.
        ratio = chi2 / threshold
        failed = tested[ratio >= np.quantile(ratio, 0.9)]
    return IntegrityReport(
        members=tested.astype(np.int64),
        chi2=chi2,
        dof=dof,
        threshold=threshold,
        rejected=n_rej[tested],
        readings=n_read[tested],
        chi2_total=chi2_total,
        dof_total=dof_total,
        threshold_total=threshold_total,
        failed=np.sort(failed).astype(np.int64),
        level=level,
    )


#: Quadrature nodes of :func:`position_bound` (the periodic trapezoid rule converges
#: geometrically; 64 nodes are exact to ~1e-12 for axis ratios up to 100).
_BOUND_NODES = 64


def radial_probability(radius: FloatArray, lam: FloatArray) -> FloatArray:
    """``P(|e| <= radius)`` of a zero-mean 2-D Gaussian error with eigenvalues ``lam``.

    ``radius (k,)`` [mm], ``lam (k, 2)`` [mm²] (both positive). In polar coordinates the
    density is ``exp(-ρ² g(ψ) / 2) / (2π sqrt(λ1 λ2))`` with ``g = cos²ψ / λ1 + sin²ψ / λ2``,
    so ``P = ∫ (1 - exp(-r² g / 2)) / g dψ / (2π sqrt(λ1 λ2))``.

    >>> r = np.array([np.sqrt(CHI2_2_95)])
    >>> round(float(radial_probability(r, np.array([[1.0, 1.0]]))[0]), 12)
    0.95
    """
    psi = (np.arange(_BOUND_NODES) + 0.5) * (2.0 * np.pi / _BOUND_NODES)
    lam = np.asarray(lam, dtype=float)
    g = np.cos(psi) ** 2 / lam[:, :1] + np.sin(psi) ** 2 / lam[:, 1:]
    r2 = np.asarray(radius, dtype=float)[:, None] ** 2
    mean = np.mean(-np.expm1(-0.5 * r2 * g) / g, axis=1)
    return np.asarray(mean / np.sqrt(lam[:, 0] * lam[:, 1]), dtype=float)


def position_bound(cov: FloatArray, probability: float = 0.95) -> FloatArray:
    """Radius [mm] that holds each position error with ``probability``.

    ``cov (k, 3, 3)`` or ``(k, 2, 2)``: the exact ``probability`` quantile of the length of
    a zero-mean Gaussian error with the position block as covariance
    (:func:`radial_probability`, solved by bisection between ``z sqrt(λ_max)`` and
    ``sqrt(χ²_2(p) λ_max)``, ``z`` the two-sided normal quantile). An isotropic error gives
    ``sqrt(χ²_2(p) λ)``; an error along one axis only, ``z sqrt(λ)``.

    >>> position_bound(np.diag([4.0, 4.0, 0.0])[None]).round(3).tolist()
    [4.895]
    >>> position_bound(np.diag([4.0, 0.0, 0.0])[None]).round(3).tolist()
    [3.92]
    """
    P = np.asarray(cov, dtype=float)[..., :2, :2]
    lam = np.linalg.eigvalsh(0.5 * (P + np.swapaxes(P, -1, -2)))
    lam = np.maximum(lam, 0.0).reshape(-1, 2)[:, ::-1]  # (λ_max, λ_min)
    q2 = float(stats.chi2.isf(1.0 - probability, 2))
    z = float(stats.norm.isf(0.5 * (1.0 - probability)))
    hi = np.sqrt(q2 * lam[:, 0])
    lo = z * np.sqrt(lam[:, 0])
    ok = lam[:, 0] > 0.0
    # Below 1e-6 of λ_max the minor axis adds nothing at this precision.
    flat = ok & (lam[:, 1] <= 1e-6 * lam[:, 0])
    work = ok & ~flat
    if work.any():
        a, b = lo[work].copy(), hi[work].copy()
        lw = lam[work]
        for _ in range(40):
            mid = 0.5 * (a + b)
            below = radial_probability(mid, lw) < probability
            a = np.where(below, mid, a)
            b = np.where(below, b, mid)
        hi[work] = 0.5 * (a + b)
    hi[flat] = lo[flat]
    hi[~ok] = 0.0
    return np.asarray(hi.reshape(np.shape(P)[:-2]), dtype=float)
