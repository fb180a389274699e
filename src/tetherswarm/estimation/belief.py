"""The team's belief: dead-reckoned poses with covariances, updated from its own reports.

A belief is what the members think of themselves (docs/ARCHITECTURE.md, "Belief of a member"):
open loop, each member believes it executed its command exactly; after a localization its
belief is the estimate. The covariance grows with every executed command, exactly (second
moments of the motion noise, :func:`propagate`), and is the prior the estimators weigh. It
is the mean-square error about the believed (nominal) pose, so it also covers the
dead-reckoning bias: a member whose turn went wrong falls short of its nominal pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tetherswarm.interface.swarm_io import HOME, Executed
from tetherswarm.models.motion import ErrorMoments, MotionModel, carry_error_moments

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def gaussian_trig_moments(cov: ArrayLike) -> ComplexArray:
    """:attr:`Belief.trig` of zero-mean Gaussian errors with covariances ``cov (k, 3, 3)``.

    For jointly Gaussian zero-mean ``(x, δ)``: ``E[x exp(±i δ)] = ±i cov(x, δ)
    exp(-var δ / 2)``, so with ``z = e_x + i e_y`` and ``c = cov(z, δ)``:
    ``(E z, E[z e^{iδ}], E[z e^{-iδ}]) = (0, i c e^{-V/2}, -i c e^{-V/2})``.
    """
    P = np.asarray(cov, dtype=float).reshape(-1, 3, 3)
    c = (P[:, 0, 2] + 1j * P[:, 1, 2]) * np.exp(-0.5 * P[:, 2, 2])
    return np.stack([np.zeros(len(P), complex), 1j * c, -1j * c], axis=1)


@dataclass(frozen=True, eq=False)
class LastMove:
    """The one command each member executed since its belief was last Gaussian.

    A belief is Gaussian right after a localization (or when exact); one command later the
    error of the end pose is a known function of the start pose's Gaussian error and the
    command's three standard-normal draws (:func:`~tetherswarm.models.motion.command_noise`),
    so an estimator can weigh the prior exactly, in noise space, instead of by its second
    moments. ``valid (n,)`` marks the members for which this holds; a second command before
    the next localization, or a reset by :meth:`Belief.replace`, clears it.

    Parameters
    ----------
    start_X_GM, start_cov : (n, 3), (n, 3, 3) ndarrays
        The Gaussian belief the command started from (mean pose, covariance).
    turn, distance : (n,) ndarrays
        The executed command: turn [rad], odometer distance [mm].
    sigma_turn, k_dist, k_drift : (n,) ndarrays
        The motion model's noise of that command (turn-error standard deviation [rad],
        distance error per mm, drift per mm [rad/mm]).
    valid : (n,) bool ndarray
    """

    start_X_GM: FloatArray
    start_cov: FloatArray
    turn: FloatArray
    distance: FloatArray
    sigma_turn: FloatArray
    k_dist: FloatArray
    k_drift: FloatArray
    valid: NDArray[np.bool_]

    @staticmethod
    def empty(n: int) -> LastMove:
        """No member has a recorded command."""
        z = np.zeros(n)
        return LastMove(np.zeros((n, 3)), np.zeros((n, 3, 3)), z, z, z, z, z, np.zeros(n, bool))

    def cleared(self, members: ArrayLike) -> LastMove:
        """Return the record with ``members`` marked not valid."""
        valid = self.valid.copy()
        valid[np.asarray(members, dtype=np.int64)] = False
        return LastMove(
            self.start_X_GM, self.start_cov, self.turn, self.distance, self.sigma_turn,
            self.k_dist, self.k_drift, valid,
        )  # fmt: skip


def schur_keep(info: FloatArray, keep: NDArray[np.bool_]) -> FloatArray:
    """Marginal information of the kept 3x3 blocks of a joint information ``info``.

    ``keep (p,)`` selects pose blocks; the others are marginalized out (Schur complement).
    """
    k3 = np.repeat(np.asarray(keep, dtype=bool), 3)
    A = info[np.ix_(k3, k3)]
    if k3.all():
        return A.copy()
    Bm = info[np.ix_(k3, ~k3)]
    C = info[np.ix_(~k3, ~k3)]
    out = A - Bm @ np.linalg.solve(C, Bm.T)
    return 0.5 * (out + out.T)


@dataclass(frozen=True, eq=False)
class FixPrior:
    """The joint Gaussian of several members' poses at their last fix (a localization).

    ``members (p,)``, their estimated poses ``X_GM (p, 3)`` and the joint information
    ``info (3p, 3p)`` of those poses, cross terms included. Making an estimate the next
    prior member by member (3x3 marginals) forgets how the members' errors are correlated:
    a tether's common shift, known only as well as the home base pins it, then looks ``p``
    times better determined than it is, and the next readings can no longer correct it
    (``benchmarks/sequential_fusion.py``: RMS error stalls, NEES grows without bound).
    """

    members: NDArray[np.int64]
    X_GM: FloatArray
    info: FloatArray


#: ``Belief.fix_state`` values: at the fix; one command since; neither (not in the fix, or
#: more than one command since).
AT_FIX, ONE_COMMAND, OFF_FIX = 0, 1, 2


@dataclass(frozen=True, eq=False)
class Belief:
    """Believed poses ``X_GM (n, 3)`` and their covariances ``cov (n, 3, 3)``.

    ``cov`` is the mean-square error about ``X_GM`` (position error ``e``, heading error
    ``δ``). ``moved (n,)`` is the odometer distance each member drove since the belief was
    last reset by a localization [mm] (the size of the "command" of Appendix B.A.1).

    ``trig (n, 3)`` complex, optional: the further moments of the errors that dead reckoning
    needs to stay exact, ``(E z, E[z e^{iδ}], E[z e^{-iδ}])`` with ``z = e_x + i e_y`` [mm]
    in G. ``None`` (or a member just replaced by an estimate): the errors are taken as
    zero-mean Gaussian with covariance ``cov`` (:func:`gaussian_trig_moments`).

    ``last_move``, optional: the command each member made since its belief was last
    Gaussian (:class:`LastMove`, kept by :func:`propagate`), for estimators that weigh the
    motion prior exactly.

    ``fix``, optional: the joint Gaussian of the members localized together last
    (:class:`FixPrior`), and ``fix_state (n,)``: per member :data:`AT_FIX` (nothing
    executed since the fix), :data:`ONE_COMMAND` or :data:`OFF_FIX`.
    """

    X_GM: FloatArray
    cov: FloatArray
    moved: FloatArray
    trig: ComplexArray | None = None
    last_move: LastMove | None = None
    fix: FixPrior | None = None
    fix_state: NDArray[np.int8] | None = None

    def fix_states(self) -> NDArray[np.int8]:
        """:attr:`fix_state`, or all :data:`OFF_FIX` when there is no fix."""
        if self.fix is None or self.fix_state is None:
            return np.full(len(self.X_GM), OFF_FIX, dtype=np.int8)
        return self.fix_state

    @staticmethod
    def exact(X_GM: ArrayLike) -> Belief:
        """Return a belief equal to known poses (t = 0: beliefs equal the truth)."""
        X = np.array(X_GM, dtype=float)
        n = len(X)
        return Belief(X, np.zeros((n, 3, 3)), np.zeros(n))

    @property
    def p_GM(self) -> FloatArray:
        """Believed positions ``(n, 2)``."""
        return self.X_GM[:, :2]

    def trig_moments(self) -> ComplexArray:
        """:attr:`trig`, or its Gaussian value from :attr:`cov` when not kept."""
        return gaussian_trig_moments(self.cov) if self.trig is None else self.trig

    def centred(self) -> tuple[FloatArray, FloatArray]:
        """Mean poses ``(n, 3)`` of the belief and the covariances ``(n, 3, 3)`` about them.

        ``X_GM`` is the nominal (dead-reckoned) pose, not the mean: a member whose turn went
        wrong falls short of it, so the mean lies ``E z`` (:attr:`trig`) behind, and the
        covariance about the mean is ``cov - E z E z^T`` (positions; the heading error has
        zero mean). A Gaussian prior belongs at the mean: weighed about the nominal pose it
        passes that along-track shortfall on to an estimate (measured on the Appendix A
        tethers: 0.1-0.7 mm, up to 7 standard errors over 4,000 trials).
        """
        X = self.X_GM.copy()
        P = self.cov.copy()
        if self.trig is None:
            return X, P
        mu = self.trig[:, 0]
        m = np.stack([mu.real, mu.imag], axis=1)
        X[:, :2] += m
        P[:, :2, :2] -= m[:, :, None] * m[:, None, :]
        return X, P

    def replace(
        self,
        members: ArrayLike,
        X_GM: ArrayLike,
        cov: ArrayLike | None = None,
        joint: tuple[ArrayLike, ArrayLike] | None = None,
    ) -> Belief:
        """Return the belief with some members set to new poses (and covariances).

        Their odometers (:attr:`moved`) are reset to zero, and their errors are taken as
        zero-mean Gaussian with the (new) covariance. ``joint = (info_members, info)`` (an
        estimate's joint information, :class:`~tetherswarm.estimation.types.Estimate`)
        makes the replaced members the new :attr:`fix` (the other members of
        ``info_members`` are marginalized out; everybody else is off the fix); without it
        the replaced members leave the fix and the rest of it stays.
        """
        m = np.asarray(members, dtype=np.int64)
        X = self.X_GM.copy()
        P = self.cov.copy()
        moved = self.moved.copy()
        X[m] = np.asarray(X_GM, dtype=float)
        if cov is not None:
            P[m] = np.asarray(cov, dtype=float)
        moved[m] = 0.0
        trig = None
        if self.trig is not None:
            trig = self.trig.copy()
            trig[m] = gaussian_trig_moments(P[m])
        last = None if self.last_move is None else self.last_move.cleared(m)
        state = self.fix_states().copy()
        fix = self.fix
        if joint is None:
            state[m] = OFF_FIX
        else:
            ids = np.asarray(joint[0], dtype=np.int64)
            keep = np.isin(ids, m)
            info = schur_keep(np.asarray(joint[1], dtype=float), keep)
            kept = ids[keep]
            fix = FixPrior(kept, X[kept].copy(), info)
            state[:] = OFF_FIX
            state[kept] = AT_FIX
        if fix is not None and not np.any(state != OFF_FIX):
            fix = None
        return Belief(X, P, moved, trig, last, fix, state if fix is not None else None)


def propagate(belief: Belief, executed: Executed, motion: MotionModel) -> Belief:
    """Dead-reckon ``executed`` commands and carry the error moments through them exactly.

    The believed pose is the nominal motion (:meth:`MotionModel.nominal`), ``X' = [x + d
    cos h, y + d sin h, h]`` with ``h = theta + t``. The true pose differs by errors whose
    moments follow exactly (no linearisation), since every heading error is a sum of
    independent Gaussians: :func:`~tetherswarm.models.motion.carry_error_moments` carries
    the second moments and the moments kept in :attr:`Belief.trig` through each command.

    The covariance returned is the mean square about the believed pose; to first order it
    is the familiar ``F P F^T + R Q R^T``. It is exact for commands that do not depend on
    the errors of the same command (a guarded stop does, a little), from a belief whose
    errors are known (:attr:`Belief.trig`) or zero-mean Gaussian (after a localization).
    Failed members did not move and keep their belief.
    """
    m = executed.members
    if len(m) == 0:
        return belief
    ok = ~executed.failed if len(executed.failed) else np.ones(len(m), dtype=bool)
    m = m[ok]
    turn = np.asarray(executed.turn[ok], dtype=float)
    d = np.asarray(executed.distance[ok], dtype=float)
    if np.any(m == HOME):
        raise ValueError("propagate: the home base never moves")
    X0 = belief.X_GM[m]
    P0 = belief.cov[m]
    X1 = motion.nominal(X0, turn, d)
    before = ErrorMoments.from_mean_square(P0, belief.trig_moments()[m])
    st2 = motion.turn_sigma(turn) ** 2
    after = carry_error_moments(
        before, X0[:, 2] + turn, d, st2, motion.noise.k_dist, motion.noise.k_drift
    )
    P1 = after.mean_square()
    X = belief.X_GM.copy()
    P = belief.cov.copy()
    moved = belief.moved.copy()
    trig = belief.trig_moments().copy()
    X[m], P[m] = X1, P1
    trig[m] = np.stack([after.mean, after.rot_plus, after.rot_minus], axis=1)
    # A member whose odometer was zero started from a Gaussian belief (exact, or an estimate;
    # a turn on the spot adds Gaussian heading noise only): record this one command.
    last = LastMove.empty(len(X)) if belief.last_move is None else belief.last_move
    fresh = belief.moved[m] == 0.0
    rec = LastMove(
        last.start_X_GM.copy(), last.start_cov.copy(), last.turn.copy(), last.distance.copy(),
        last.sigma_turn.copy(), last.k_dist.copy(), last.k_drift.copy(), last.valid.copy(),
    )  # fmt: skip
    rec.start_X_GM[m], rec.start_cov[m] = X0, P0
    rec.turn[m], rec.distance[m] = turn, d
    rec.sigma_turn[m] = np.sqrt(st2)
    rec.k_dist[m], rec.k_drift[m] = motion.noise.k_dist, motion.noise.k_drift
    rec.valid[m] = fresh
    moved[m] += d
    state = None
    if belief.fix is not None:
        state = belief.fix_states().copy()
        state[m] = np.minimum(state[m] + 1, OFF_FIX)
    return Belief(X, P, moved, trig, rec, belief.fix, state)
