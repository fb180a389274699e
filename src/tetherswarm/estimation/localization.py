"""Swarm localization: one entry point for the ``paper`` and ``joint`` estimators.

The estimator consumes only what :class:`~tetherswarm.interface.swarm_io.SwarmIO` provides
(the readings of :meth:`sense`) and the team's own belief (dead-reckoned from the executed
commands, or the previous estimate): never the simulator's truth (the information barrier of
docs/ARCHITECTURE.md).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from tetherswarm import registry
from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.integrity import (
    IntegrityParams,
    IntegrityReport,
    check,
    valid_readings,
)
from tetherswarm.estimation.types import Estimate, LocalizerParams
from tetherswarm.interface.swarm_io import HOME, Measurements
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import World


def localize(
    measurements: Measurements,
    prior: Belief,
    world: World,
    sensing: SensingModel,
    params: LocalizerParams | None = None,
    *,
    members: ArrayLike | None = None,
) -> Estimate:
    """Estimate the poses of the team from its readings and its prior belief (Appendix B).

    Parameters
    ----------
    measurements : Measurements
        Inter-member and member-landmark distance-bearing readings (eq. 7).
    prior : Belief
        Dead-reckoned poses ``X_GM (n, 3)`` [mm, rad] and covariances ``(n, 3, 3)``: the
        preliminary estimate of Appendix B.A.1 and the prior of the joint MAP problem. Prior
        standard deviations are floored at ``params.prior_floor`` [mm] and
        ``params.heading_floor`` [rad].
    world : World
        Known landmark positions and their variance scales.
    sensing : SensingModel
        Noise of the readings.
    params : LocalizerParams, optional
        ``method`` ``"paper"`` (:func:`~tetherswarm.estimation.paper.localize_paper`) or
        ``"joint"`` (:func:`~tetherswarm.estimation.joint.localize_joint`); ``robust`` for a
        Huber loss; ``divide_and_conquer`` for the sub-swarm scheme of paper IV.B.3
        (:func:`~tetherswarm.estimation.dac.localize_dac`).
    members : array_like of int, optional
        Members taking part (default all). Readings involving others are ignored and the
        others are returned unchanged with ``localized=False``. The home base (member 0)
        always takes part: it is known exactly at ``[0, 0, 0]``.

    Returns
    -------
    Estimate
        Poses, covariances, ``localized`` (members with a reading path to the home base or
        a landmark), the solver cost and iterations.
    """
    params = LocalizerParams() if params is None else params
    X = np.asarray(prior.X_GM)
    n = len(X)
    if X.shape != (n, 3) or np.asarray(prior.cov).shape != (n, 3, 3):
        raise ValueError(
            f"prior: expected X_GM (n, 3) and cov (n, 3, 3), got {X.shape} and "
            f"{np.asarray(prior.cov).shape}"
        )
    if params.divide_and_conquer:
        from tetherswarm.estimation.dac import localize_dac

        return localize_dac(measurements, prior, world, sensing, params, members)
    if params.method not in registry.names("estimator"):
        raise ValueError(registry.must_be("estimator", "LocalizerParams.method", params.method))
    estimator = registry.make("estimator", params.method)
    est: Estimate = estimator(measurements, prior, world, sensing, params, members)
    return est


#: Prior variances [mm^2, mm^2, rad^2] of a member whose prior is dropped (see
#: :func:`localize_checked`): uninformative against any reading.
LOOSE_PRIOR = np.array([1e8, 1e8, 1e2])


def _solve(
    measurements: Measurements,
    prior: Belief,
    world: World,
    sensing: SensingModel,
    params: LocalizerParams,
    members: ArrayLike | None,
    X_start: ArrayLike | None,
) -> Estimate:
    if X_start is None or params.divide_and_conquer:
        return localize(measurements, prior, world, sensing, params, members=members)
    from tetherswarm.estimation.joint import localize_joint

    return localize_joint(measurements, prior, world, sensing, params, members, X_start)


def localize_checked(
    measurements: Measurements,
    prior: Belief,
    world: World,
    sensing: SensingModel,
    params: LocalizerParams | None = None,
    integrity: IntegrityParams | None = None,
    *,
    members: ArrayLike | None = None,
    seed: int = 0,
) -> Estimate:
    """:func:`localize`, tested for consistency and re-solved when the test fails.

    The solution is tested against its readings and prior
    (:func:`~tetherswarm.estimation.integrity.check`). A failing one is never returned
    as if it were good: the problem is solved again from other starts and with other
    methods — the other estimator, a robust (Huber) loss with outlier rejection, the joint
    solver started from the other estimator's solution, from the last fix, and from two
    perturbations of the dead-reckoned belief drawn (with ``seed``) from its covariance —
    and the best solution that passes is kept. If none passes, the members the best one
    names may have been pushed or slipped without knowing (their prior no longer holds while
    their readings do): the problem is solved again with their priors dropped
    (:data:`LOOSE_PRIOR`), and such a solution is kept if it passes. Otherwise those
    members are left out (they keep their prior, ``localized`` False) and the others are
    localized without their readings; the report then lists them in ``failed``
    (``integrity.ok`` False) so the caller can say so.

    Returns
    -------
    Estimate
        With :attr:`~tetherswarm.estimation.types.Estimate.integrity` set; its ``source``
        names the attempt kept.
    """
    params = LocalizerParams() if params is None else params
    integrity = IntegrityParams() if integrity is None else integrity

    valid = valid_readings(measurements, sensing)

    def attempt(lp: LocalizerParams, X_start: ArrayLike | None, source: str,
                who: ArrayLike | None = members, pr: Belief = prior,
                ) -> tuple[Estimate, IntegrityReport]:  # fmt: skip
        readings = measurements if source == "primary" else valid
        est = _solve(readings, pr, world, sensing, lp, who, X_start)
        rep = check(est, measurements, pr, world, sensing, lp, integrity,
                    members=None if who is None else np.asarray(who, dtype=np.int64))  # fmt: skip
        return est, replace(rep, source=source)

    est, rep = attempt(params, None, "primary")
    if rep.ok or not integrity.resolve:
        return replace(est, integrity=rep)
    Attempt = tuple[Estimate, IntegrityReport]

    def again(lp: LocalizerParams, X_start: ArrayLike | None, source: str,
              who: ArrayLike | None = members, pr: Belief = prior) -> Attempt | None:  # fmt: skip
        try:
            return attempt(lp, X_start, source, who, pr)
        except np.linalg.LinAlgError:  # a start or subset the solver cannot handle
            return None

    tried: list[Attempt | None] = [(est, rep)]
    if len(valid) < len(measurements):
        tried.append(again(params, None, "without coincident readings"))
    other: Literal["paper", "joint"] = "joint" if params.method == "paper" else "paper"
    lp_other = replace(params, method=other)
    res_other = again(lp_other, None, other)
    tried.append(res_other)
    lp_joint = replace(params, method="joint")
    lp_robust = replace(lp_joint, robust=True)
    paper_X = est.X_GM
    if params.method != "paper":
        paper_X = res_other[0].X_GM if res_other is not None else prior.X_GM
    starts: list[tuple[LocalizerParams, ArrayLike | None, str]] = [
        (replace(params, robust=True), None, "robust"),
        (lp_joint, paper_X, "joint from paper"),
        (lp_robust, paper_X, "robust joint from paper"),
    ]
    if prior.fix is not None:
        X_fix = prior.X_GM.copy()
        X_fix[prior.fix.members] = prior.fix.X_GM
        starts.append((lp_robust, X_fix, "robust joint from the last fix"))
    rng = np.random.default_rng(seed)
    sd = np.sqrt(np.maximum(np.diagonal(prior.cov, axis1=1, axis2=2), 0.0))
    for k in range(2):
        X_pert = prior.X_GM + sd * rng.standard_normal(prior.X_GM.shape)
        X_pert[HOME] = 0.0
        starts.append((lp_robust, X_pert, f"robust joint from perturbation {k + 1}"))
    # A start equal to one already tried (same method and options, same start, same
    # readings; e.g. "robust" when the primary was robust already) gives the same solution.
    seen: list[tuple[LocalizerParams, ArrayLike | None]] = (
        [(params, None)] if valid is measurements else []
    )
    for lp, X_start, source in starts:
        if any(lp == lp_seen and X_start is X_seen for lp_seen, X_seen in seen):
            continue
        seen.append((lp, X_start))
        tried.append(again(lp, X_start, source))
    done = [t for t in tried if t is not None]
    passing = [(e, r) for e, r in done if r.ok]
    if passing:
        e, r = min(passing, key=lambda er: er[1].chi2_total / er[1].threshold_total)
        return replace(e, integrity=r)
    # A member pushed or slipped without knowing has a prior that no longer holds while its
    # readings do: solve again with the named members' priors dropped (made uninformative).
    e, r = min(done, key=lambda er: er[1].score)
    if len(r.failed):
        loose = prior.replace(r.failed, prior.X_GM[r.failed],
                              np.tile(np.diag(LOOSE_PRIOR), (len(r.failed), 1, 1)))  # fmt: skip
        dropped = f"without the prior of {len(r.failed)} member(s)"
        loose_starts = ((params, None, dropped), (lp_robust, paper_X, f"robust joint {dropped}"))
        for lp, X_start, source in loose_starts:
            res_loose = again(lp, X_start, source, members, loose)
            if res_loose is not None and res_loose[1].ok:
                return replace(res_loose[0], integrity=res_loose[1])
            if res_loose is not None:
                done.append(res_loose)
    e, r = min(done, key=lambda er: er[1].score)
    failing = r.failed
    n = len(prior.X_GM)
    base = np.arange(n) if members is None else np.asarray(members, dtype=np.int64)
    keep = np.setdiff1d(base, failing)
    lp_best = params if r.source == "primary" else (lp_other if r.source == other else lp_robust)
    res = again(lp_best, None, f"{r.source}, without {len(failing)} member(s)", keep)
    if res is None:  # the others alone cannot be solved: the best attempt, failing part named
        return replace(e, integrity=r)
    e2, r2 = res
    failed = np.union1d(failing, r2.failed).astype(np.int64)
    return replace(e2, integrity=replace(r2, failed=failed))
