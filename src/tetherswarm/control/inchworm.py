"""The anchor-based ("inchworm") strategy: the swarm is its own reference (a baseline).

The authors' earlier strategy (Eshaghi, Kashino, Yoon, Nejat, Benhabib, Robotica 2021),
which the tether strategy is positioned against: no fixed reference and no separate sensors.
At every *phase* a subset of the robots, the **anchors**, stays still; the others, the
**movers**, drive toward their goals (turn-then-straight commands, at most
:attr:`InchwormParams.max_step` each) and then the team is localized from the robots'
distance-bearing readings of each other only, fused with the dead-reckoned commands. The
anchors enter that localization as priors with their own covariances (their belief), so
every reference is itself estimated and the error still grows along the path. New anchors
are then chosen among the robots that just moved and localized, and the rest move.

Only the swarm's start is known (the beliefs start exact, as for every strategy:
:func:`~tetherswarm.control.controller.initial_poses`); readings of the home-base sensor and
of landmarks are never used, nor are mobile sensors (the run's roster has none).

Anchor selection (:attr:`InchwormParams.selection`):

- ``"alternate"``: the robots are split into two fixed halves by index; the halves take
  turns moving (a half with nothing left to do passes its turn);
- ``"optimal"``: ``k`` anchors (:attr:`InchwormParams.anchor_fraction` of the swarm, or
  :attr:`InchwormParams.anchor_count`) chosen to minimise :attr:`InchwormParams.criterion`:
  :func:`drift_cost` (default), the variance a phase adds to the swarm centroid's error per
  millimetre of progress (the anchors' frame rotation times the movers' lever, and each
  mover's fix relative to the anchors), or :func:`selection_cost`, the movers' position
  variance at their planned ends with the anchors as independent references, per
  millimetre. docs/INCHWORM.md writes both out.

Per configuration ``C_i``: the approach (phases until every robot has reached its goal once,
at most :attr:`InchwormParams.max_phases`), a ``"initial"`` checkpoint, then up to
:attr:`InchwormParams.max_corrections` correction rounds while ``ê_m > e_mmax`` (Algorithm 1's
test); in a round every robot off its goal makes one corrective move, anchored by the others,
followed by a ``"correction"`` checkpoint. Nothing here reads the truth.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from tetherswarm.control.controller import initial_poses
from tetherswarm.control.log import Checkpoint, RunLog
from tetherswarm.control.params import ControllerParams
from tetherswarm.control.stages import MIN_MOVE, MIN_SEPARATION, PRE_TURN_MIN, Team
from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.metrics import estimated_motion_error
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.observer import RunObserver, Tags
from tetherswarm.interface.swarm_io import Commands, Measurements, SwarmIO
from tetherswarm.models.motion import MotionModel, command_to
from tetherswarm.models.sensing import SensingModel
from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.world import World

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

SELECTIONS = ("optimal", "alternate")
CRITERIA = ("drift", "variance")


@dataclass(frozen=True)
class InchwormParams:
    """Settings of the inchworm strategy.

    Parameters
    ----------
    selection : {"optimal", "alternate"}
        Anchor selection rule (module docstring).
    anchor_fraction : float
        ``optimal``: anchors per phase as a fraction of the robots (rounded, at least 1 and
        at most ``n_R - 1``). The speed knob: ``n_R - k`` robots move per phase.
    anchor_count : int or None
        ``optimal``: the anchor count itself (overrides ``anchor_fraction``).
    max_step : float
        Longest move of a mover between two localizations [mm].
    reach : float
        A mover's move is shortened so that it ends within ``reach * z_max`` of at least one
        anchor (believed positions), so it still reads an anchor despite its motion error;
        the criterion also counts a reading only within that distance.
    max_phases : int
        Step limit of the approach to one configuration (phases).
    max_corrections : int
        Correction rounds per configuration (``n_cormax`` of Algorithm 1).
    max_combinations : int
        ``optimal`` enumerates every admissible anchor set when there are at most this many,
        and otherwise adds movers greedily.
    cycle : bool
        ``optimal``: score a choice over the two-phase cycle it commits to (the anchors move
        next, anchored by the movers), not over its own phase only (:func:`selection_cost`).
    face_first : bool
        Movers of the approach that must turn more than ``PRE_TURN_MIN`` turn in place and are
        re-localized before they drive, as the tether strategy's robots do in their initial
        motion (corrective moves, a few millimetres long, do not).
    criterion : {"drift", "variance"}
        ``optimal``'s criterion: the swarm's expected drift per millimetre of progress
        (:func:`drift_cost`), or the movers' position variance per millimetre with the
        anchors taken as independent references (:func:`selection_cost`, the first version).
    """

    selection: Literal["optimal", "alternate"] = "optimal"
    anchor_fraction: float = 0.5
    anchor_count: int | None = None
    max_step: float = 100.0
    reach: float = 0.8
    max_phases: int = 40
    max_corrections: int = 5
    max_combinations: int = 5000
    face_first: bool = True
    cycle: bool = True
    criterion: Literal["drift", "variance"] = "drift"

    def __post_init__(self) -> None:
        if self.selection not in SELECTIONS:
            raise ValueError(
                f"InchwormParams.selection: must be one of {', '.join(SELECTIONS)}, "
                f"got {self.selection!r}"
            )
        if self.criterion not in CRITERIA:
            raise ValueError(
                f"InchwormParams.criterion: must be one of {', '.join(CRITERIA)}, "
                f"got {self.criterion!r}"
            )
        if not 0.0 < self.anchor_fraction < 1.0:
            raise ValueError(
                f"InchwormParams.anchor_fraction: must be in (0, 1), got {self.anchor_fraction}"
            )
        if self.anchor_count is not None and self.anchor_count < 1:
            raise ValueError(
                f"InchwormParams.anchor_count: must be >= 1, got {self.anchor_count}"
            )
        if not self.max_step > 0.0:
            raise ValueError(f"InchwormParams.max_step: must be > 0, got {self.max_step}")
        if not 0.0 < self.reach <= 1.0:
            raise ValueError(f"InchwormParams.reach: must be in (0, 1], got {self.reach}")
        for name in ("max_phases", "max_combinations"):
            if getattr(self, name) < 1:
                raise ValueError(f"InchwormParams.{name}: must be >= 1, got {getattr(self, name)}")
        if self.max_corrections < 0:
            raise ValueError(
                f"InchwormParams.max_corrections: must be >= 0, got {self.max_corrections}"
            )

    def n_anchors(self, n_robots: int) -> int:
        """Anchors per phase of the ``optimal`` rule for a swarm of ``n_robots``.

        >>> InchwormParams().n_anchors(10), InchwormParams(anchor_count=7).n_anchors(5)
        (5, 4)
        """
        k = self.anchor_count if self.anchor_count is not None else round(
            self.anchor_fraction * n_robots
        )
        return int(min(max(k, 1), n_robots - 1))


@dataclass(frozen=True, eq=False)
class Phase:
    """One phase: who stays (anchors) and who moves, before the move is executed."""

    configuration: int
    stage: str
    anchors: tuple[int, ...]
    movers: tuple[int, ...]


# --- the criterion ---------------------------------------------------------------------------
def reach_limit(
    p_start: FloatArray, direction: FloatArray, step: FloatArray, p_anchor: FloatArray,
    radius: float,
) -> tuple[FloatArray, BoolArray]:  # fmt: skip
    """Farthest point of each move that ends within ``radius`` of each candidate anchor.

    For mover ``i`` moving from ``p_start[..., i, :]`` along the unit ``direction[..., i, :]``
    for at most ``step[..., i]`` and anchor ``j`` at ``p_anchor[..., j, :]``, returns
    ``s[..., i, j]``, the largest ``s in [0, step_i]`` with ``|p_start_i + s direction_i -
    p_anchor_j| <= radius``, and whether one exists (``ok[..., i, j]``).

    >>> s, ok = reach_limit(np.zeros((1, 2)), np.array([[1.0, 0.0]]), np.array([100.0]),
    ...                     np.array([[0.0, 0.0], [500.0, 0.0]]), 60.0)
    >>> s.round(6).tolist(), ok.tolist()
    ([[60.0, 0.0]], [[True, False]])
    """
    w = p_start[..., :, None, :] - p_anchor[..., None, :, :]  # (..., m, a, 2)
    b = np.einsum("...mak,...mk->...ma", w, direction)
    c = np.einsum("...mak,...mak->...ma", w, w) - radius**2
    disc = b**2 - c
    root = np.sqrt(np.maximum(disc, 0.0))
    lo, hi = -b - root, -b + root
    ok = (disc >= 0.0) & (hi >= 0.0) & (lo <= step[..., :, None])
    s = np.where(ok, np.minimum(hi, step[..., :, None]), 0.0)
    return np.maximum(s, 0.0), ok


@dataclass(frozen=True, eq=False)
class PhasePlan:
    """What the criterion sees of one phase: the team's belief and the movers' intentions.

    ``p_GR (n, 2)``, ``P_pos (n, 2, 2)``, ``var_theta (n,)``, ``theta (n,)``: believed
    positions, position covariances, heading variances and headings of the ``n`` robots;
    ``direction (n, 2)`` unit vectors toward each robot's goal and ``step (n,)`` the move it
    would make (0 for robots that need not move). Every field may carry a leading axis of
    ``c`` candidates.
    """

    p_GR: FloatArray
    P_pos: FloatArray
    var_theta: FloatArray
    theta: FloatArray
    direction: FloatArray
    step: FloatArray

    def broadcast(self, c: int) -> PhasePlan:
        """Return the plan with a leading axis of ``c`` candidates (a view if it has none)."""
        def b(a: FloatArray, nd: int) -> FloatArray:
            return a if a.ndim == nd + 1 else np.broadcast_to(a, (c, *a.shape))

        return PhasePlan(b(self.p_GR, 2), b(self.P_pos, 3), b(self.var_theta, 1),
                         b(self.theta, 1), b(self.direction, 2), b(self.step, 1))  # fmt: skip


def planned_moves(plan: PhasePlan, movers: BoolArray, radius: float) -> FloatArray:
    """Length of each robot's move given the movers ``(c, n)`` of ``c`` candidate phases.

    A mover drives ``plan.step`` unless that would end farther than ``radius`` from every
    anchor (the robots that do not move), in which case it stops at the farthest point that
    is still within ``radius`` of one; with no anchor within ``radius`` anywhere along its
    move it drives the whole step. Anchors: 0.
    """
    movers = np.atleast_2d(np.asarray(movers, dtype=bool))
    pl = plan.broadcast(len(movers))
    s_ij, ok = reach_limit(pl.p_GR, pl.direction, pl.step, pl.p_GR, radius)
    valid = ok & ~movers[:, None, :]  # (c, mover i, anchor j)
    best = np.where(valid, s_ij, -1.0).max(axis=2)
    s = np.where(best >= 0.0, best, pl.step)
    return np.where(movers, s, 0.0)


def _bounds(
    plan: PhasePlan, movers: BoolArray, motion: MotionModel, sensing: SensingModel,
    radius: float, region_los: Callable[[FloatArray, FloatArray], BoolArray] | None,
    prior_floor: float,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """Planned move lengths ``(c, n)`` and the movers' position bounds ``C_i (c, n, 2, 2)``."""
    c, n = movers.shape
    pl = plan.broadcast(c)
    s = planned_moves(pl, movers, radius)  # (c, n)
    u = pl.direction
    q = pl.p_GR + s[..., None] * u  # (c, n, 2)
    # Dead-reckoned covariance of every robot at its planned end.
    h = np.arctan2(u[..., 1], u[..., 0])
    turn = wrap_angle(h - pl.theta).reshape(-1)
    Q = motion.covariance(turn, s.reshape(-1))[:, :2, :2].reshape(c, n, 2, 2)
    R = np.stack([np.stack([np.cos(h), -np.sin(h)], -1), np.stack([np.sin(h), np.cos(h)], -1)],
                 axis=-2)  # (c, n, 2, 2)  # fmt: skip
    perp = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    P = (
        pl.P_pos
        + np.einsum("cnab,cnbd,cned->cnae", R, Q, R)
        + (s**2 * pl.var_theta)[..., None, None] * (perp[..., :, None] * perp[..., None, :])
        + prior_floor**2 * np.eye(2)
    )
    info = np.linalg.inv(P)  # (c, n, 2, 2)
    # Readings of the anchors at the planned ends.
    diff = q[:, :, None, :] - pl.p_GR[:, None, :, :]  # (c, i, j, 2)
    r = np.hypot(diff[..., 0], diff[..., 1])
    reads = movers[:, :, None] & ~movers[:, None, :] & (r <= radius)
    if region_los is not None and reads.any():
        ci, ii, jj = np.nonzero(reads)
        reads[ci, ii, jj] = region_los(q[ci, ii], pl.p_GR[ci, jj])
    e = diff / np.maximum(r, MIN_MOVE)[..., None]
    v = np.stack([-e[..., 1], e[..., 0]], axis=-1)
    Pj = pl.P_pos  # (c, j, 2, 2): the anchors' own position covariances
    var_along = 0.5 * sensing.sigma_distance**2 + np.einsum("cija,cjab,cijb->cij", e, Pj, e)
    var_cross = r**2 * (sensing.sigma_bearing**2 + pl.var_theta[:, None, :]) + np.einsum(
        "cija,cjab,cijb->cij", v, Pj, v
    )
    w_a = np.where(reads, 1.0 / var_along, 0.0)
    w_c = np.where(reads, 1.0 / np.maximum(var_cross, 1e-12), 0.0)
    info = info + np.einsum("cij,cija,cijb->ciab", w_a, e, e) + np.einsum(
        "cij,cija,cijb->ciab", w_c, v, v
    )
    return s, np.linalg.inv(info)


def selection_cost(
    plan: PhasePlan,
    movers: BoolArray,
    *,
    motion: MotionModel,
    sensing: SensingModel,
    radius: float,
    region_los: Callable[[FloatArray, FloatArray], BoolArray] | None = None,
    prior_floor: float = 0.5,
    cycle: bool = False,
) -> FloatArray:
    """Return the ``optimal`` rule's criterion for ``c`` candidate phases, ``movers (c, n)``.

    For each candidate, mover ``i`` ends at ``q_i = p_i + s_i u_i`` (:func:`planned_moves`).
    Its dead-reckoned position covariance there is ``P_i + R(h_i) Q(s_i) R(h_i)^T + s_i^2
    var(theta_i) v_i v_i^T`` (``Q`` the command's along/cross covariance of the motion model,
    ``v_i`` perpendicular to ``u_i``). Anchor ``j`` within ``radius`` of ``q_i`` (and in sight)
    adds the Fisher information of the two distance readings and of its bearing reading of
    ``i``, with the anchor's own uncertainty added to the reading noise (the anchor is a prior,
    not a fixed point): along the line ``e = (q_i - p_j) / r``,
    ``e e^T / (sigma_d^2 / 2 + e^T P_j e)``, across it ``v v^T / (r^2 (sigma_b^2 +
    var(theta_j)) + v^T P_j v)``. The mover's bound is ``C_i = (prior^-1 + sum_j I_ij)^-1``
    and the cost is ``sum_i tr C_i / sum_i s_i`` [mm^2 per mm of progress]: the position
    variance the phase leaves on its movers per millimetre they advance (infinite for a phase
    that makes no progress).

    ``cycle``: the cost of the two-phase cycle the choice commits to: after the movers, the
    robots that were anchors and still have to move do, anchored by the movers at their
    planned ends with covariances ``C_i``; sums of variance and of progress over both.

    Returns
    -------
    (c,) ndarray
    """
    movers = np.atleast_2d(np.asarray(movers, dtype=bool))
    c = len(movers)
    args = (motion, sensing, radius, region_los, prior_floor)
    s, C = _bounds(plan, movers, *args)
    variance = np.where(movers, np.trace(C, axis1=-2, axis2=-1), 0.0).sum(axis=1)
    progress = s.sum(axis=1)
    if cycle:
        pl = plan.broadcast(c)
        second = ~movers & (pl.step > MIN_MOVE)
        if second.any():
            after = PhasePlan(pl.p_GR + s[..., None] * pl.direction,
                              np.where(movers[..., None, None], C, pl.P_pos), pl.var_theta,
                              pl.theta, pl.direction, np.where(second, pl.step, 0.0))  # fmt: skip
            s2, C2 = _bounds(after, second, *args)
            variance = variance + np.where(second, np.trace(C2, axis1=-2, axis2=-1), 0.0).sum(1)
            progress = progress + s2.sum(axis=1)
    return np.where(progress > MIN_MOVE, variance / np.maximum(progress, MIN_MOVE), np.inf)


def _drift_phase(
    plan: PhasePlan, movers: BoolArray, motion: MotionModel, sensing: SensingModel,
    radius: float, region_los: Callable[[FloatArray, FloatArray], BoolArray] | None,
    prior_floor: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:  # fmt: skip
    """Return drift variances ``(c,)`` [mm^2], progress ``(c,)`` [mm] and ends ``(c, n, 2)``."""
    c, n = movers.shape
    s = planned_moves(plan, movers, radius)
    u = plan.direction
    q = plan.p_GR + s[..., None] * u
    anchors = ~movers
    n_A, n_M = anchors.sum(axis=1), movers.sum(axis=1)
    var_d = 0.5 * sensing.sigma_distance**2  # per axis, from the two distance readings
    # Rotation of the anchors' frame, fitted to |A| points known to var_d each (relative).
    c_A = np.einsum("cj,cjk->ck", anchors, plan.p_GR) / np.maximum(n_A, 1)[:, None]
    d_A = plan.p_GR - c_A[:, None, :]
    spread = np.einsum("cj,cjk,cjk->c", anchors.astype(float), d_A, d_A)
    var_phi = var_d / np.maximum(spread, var_d)
    c_M = np.einsum("ci,cik->ck", movers, q) / np.maximum(n_M, 1)[:, None]
    lever2 = np.sum((c_M - c_A) ** 2, axis=-1)
    # Each mover's fix relative to the anchors (anchors exact): its move's dead-reckoned
    # covariance fused with the readings of the anchors in reach and in sight.
    h = np.arctan2(u[..., 1], u[..., 0])
    turn = wrap_angle(h - plan.theta).reshape(-1)
    Q = motion.covariance(turn, s.reshape(-1))[:, :2, :2].reshape(c, n, 2, 2)
    R = np.stack([np.stack([np.cos(h), -np.sin(h)], -1), np.stack([np.sin(h), np.cos(h)], -1)],
                 axis=-2)  # fmt: skip
    perp = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    P_move = (
        np.einsum("cnab,cnbd,cned->cnae", R, Q, R)
        + (s**2 * plan.var_theta)[..., None, None] * (perp[..., :, None] * perp[..., None, :])
        + prior_floor**2 * np.eye(2)
    )
    diff = q[:, :, None, :] - plan.p_GR[:, None, :, :]
    r = np.hypot(diff[..., 0], diff[..., 1])
    reads = movers[:, :, None] & anchors[:, None, :] & (r <= radius)
    if region_los is not None and reads.any():
        ci, ii, jj = np.nonzero(reads)
        reads[ci, ii, jj] = region_los(q[ci, ii], plan.p_GR[ci, jj])
    e = diff / np.maximum(r, MIN_MOVE)[..., None]
    w = np.stack([-e[..., 1], e[..., 0]], axis=-1)
    w_a = np.where(reads, 1.0 / var_d, 0.0)
    w_c = np.where(reads, 1.0 / np.maximum(r**2 * sensing.sigma_bearing**2, 1e-12), 0.0)
    info = (
        np.linalg.inv(P_move)
        + np.einsum("cij,cija,cijb->ciab", w_a, e, e)
        + np.einsum("cij,cija,cijb->ciab", w_c, w, w)
    )
    fix = np.where(movers, np.trace(np.linalg.inv(info), axis1=-2, axis2=-1), 0.0)
    drift = var_phi * lever2 * (n_M / n) ** 2 + fix.sum(axis=1) / n**2
    return drift, s.sum(axis=1) / n, q


def drift_cost(
    plan: PhasePlan,
    movers: BoolArray,
    *,
    motion: MotionModel,
    sensing: SensingModel,
    radius: float,
    region_los: Callable[[FloatArray, FloatArray], BoolArray] | None = None,
    prior_floor: float = 0.5,
    cycle: bool = False,
) -> FloatArray:
    """Return the ``drift`` criterion for ``c`` candidate phases, ``movers (c, n)``.

    The swarm's estimation error is almost all a common translation of the whole formation
    (docs/INCHWORM.md), which no single reading sees; the criterion is the variance that a
    phase adds to the swarm centroid's error per millimetre the centroid advances
    [mm^2 per mm]. Mover ``i`` localizes relative to the anchors ``A``, so its fix carries
    (a) the rotation error of the anchors' frame, the same for every mover: fitted to the
    anchors' ``|A|`` believed positions, each known to ``sigma_d^2 / 2`` relative to the
    others, it has variance ``var_phi = (sigma_d^2 / 2) / sum_j |p_j - c_A|^2`` and displaces
    the movers' centroid by ``var_phi |c_M - c_A|^2`` (``c_M`` the centroid of their planned
    ends, ``c_A`` the anchors'); and (b) its own fix relative to that frame, ``C_i`` (the
    move's dead-reckoned covariance fused with the distance and bearing readings of the
    anchors in reach and in sight, anchors exact), independent between movers. With ``n``
    robots the centroid's added variance is ``var_phi |c_M - c_A|^2 (|M| / n)^2 + sum_i tr
    C_i / n^2`` and its progress ``sum_i s_i / n``. The anchors' own absolute uncertainty is
    common to every candidate and left out. ``cycle``: summed with the phase that follows
    (the anchors that still have to move, anchored by the movers at their planned ends).

    Returns
    -------
    (c,) ndarray
        Infinite for a choice without progress.
    """
    movers = np.atleast_2d(np.asarray(movers, dtype=bool))
    c = len(movers)
    pl = plan.broadcast(c)
    args = (motion, sensing, radius, region_los, prior_floor)
    drift, progress, q = _drift_phase(pl, movers, *args)
    if cycle:
        second = ~movers & (pl.step > MIN_MOVE)
        if second.any():
            after = PhasePlan(q, pl.P_pos, pl.var_theta, pl.theta, pl.direction,
                              np.where(second, pl.step, 0.0))  # fmt: skip
            d2, p2, _ = _drift_phase(after, second, *args)
            drift = drift + np.where(second.any(axis=1), d2, 0.0)
            progress = progress + p2
    n = movers.shape[1]
    return np.where(progress > MIN_MOVE / n, drift / np.maximum(progress, MIN_MOVE / n), np.inf)


# --- the controller --------------------------------------------------------------------------
@dataclass
class _State:
    """What the rules remember between phases."""

    last_anchors: frozenset[int] = frozenset()
    turn: int = 0  # alternate: the half whose turn it is
    on_phase: Callable[[Phase], None] | None = None
    phases: list[int] = field(default_factory=list)  # phases per configuration


def robot_readings(measurements: Measurements, robots: IntArray) -> Measurements:
    """Only the readings between two robots: no home base, no sensors, no landmarks."""
    keep = np.isin(measurements.observer, robots) & np.isin(measurements.target, robots)
    return Measurements.from_arrays(
        measurements.observer[keep], measurements.target[keep],
        measurements.distance[keep], measurements.bearing[keep],
    )  # fmt: skip


def _localize(team: Team) -> None:
    """Localize the robots from their readings of each other; the belief becomes it."""
    assert team.world is not None
    robots = team.roster.robots
    t0 = time.perf_counter()
    measurements = robot_readings(team.io.sense(), robots)
    t1 = time.perf_counter()
    team.log.timings["sensing"] += t1 - t0
    team.log.n_sense += 1
    m = np.unique(np.concatenate([measurements.observer, measurements.target]))
    if len(m) == 0:
        return
    estimate = localize(measurements, team.belief, team.world, team.sensing,
                        team.params.localizer, members=robots)  # fmt: skip
    team.log.timings["localization"] += time.perf_counter() - t1
    team.log.n_localize += 1
    joint = None
    if estimate.info is not None and estimate.info_members is not None:
        joint = (estimate.info_members, estimate.info)
    team.belief = team.belief.replace(m, estimate.X_GM[m], estimate.cov[m], joint)


def _phase_plan(team: Team, goals: FloatArray, pending: BoolArray, max_step: float) -> PhasePlan:
    robots = team.roster.robots
    X = team.belief.X_GM[robots]
    P = team.belief.cov[robots]
    delta = goals - X[:, :2]
    length = np.hypot(delta[:, 0], delta[:, 1])
    direction = np.where(length[:, None] > MIN_MOVE, delta / np.maximum(length, MIN_MOVE)[:, None],
                         np.array([1.0, 0.0]))  # fmt: skip
    step = np.where(pending, np.minimum(length, max_step), 0.0)
    return PhasePlan(X[:, :2].copy(), P[:, :2, :2].copy(), P[:, 2, 2].copy(), X[:, 2].copy(),
                     direction, step)  # fmt: skip


def _choose_movers(
    team: Team, plan: PhasePlan, pending: BoolArray, iw: InchwormParams, state: _State
) -> BoolArray:
    """Choose the movers of the next phase (a boolean mask over the robots)."""
    robots = team.roster.robots
    n = len(robots)
    if iw.selection == "alternate":
        half = np.arange(n) >= (n + 1) // 2
        for turn in (state.turn, 1 - state.turn):
            movers = pending & (half == bool(turn))
            if movers.any():
                state.turn = 1 - turn
                return movers
        return np.zeros(n, dtype=bool)
    last = np.isin(robots, sorted(state.last_anchors))
    forced = pending & last  # anchors of the last phase must move now
    free = np.flatnonzero(pending & ~last)  # they just moved: candidates for anchors
    n_move = max(int(forced.sum()), min(n - iw.n_anchors(n), int(pending.sum())))
    extra = n_move - int(forced.sum())
    if extra <= 0 or len(free) == 0:
        return forced
    radius = iw.reach * team.sensing.sensing_range
    los = _line_of_sight(team.world)
    floor = team.params.localizer.prior_floor

    criterion = drift_cost if iw.criterion == "drift" else selection_cost

    def cost(masks: BoolArray) -> FloatArray:
        return criterion(plan, masks, motion=team.motion, sensing=team.sensing, radius=radius,
                         region_los=los, prior_floor=floor, cycle=iw.cycle)  # fmt: skip

    if _n_choose(len(free), extra) <= iw.max_combinations:
        combos = list(itertools.combinations(free.tolist(), extra))
        masks = np.repeat(forced[None], len(combos), axis=0)
        for c, combo in enumerate(combos):
            masks[c, list(combo)] = True
        return masks[int(np.argmin(cost(masks)))]
    movers = forced.copy()
    left = free.tolist()
    for _ in range(extra):
        masks = np.repeat(movers[None], len(left), axis=0)
        masks[np.arange(len(left)), left] = True
        best = int(np.argmin(cost(masks)))
        movers = masks[best]
        left.pop(best)
    return movers


def _n_choose(n: int, k: int) -> int:
    from math import comb

    return comb(n, k)


def _line_of_sight(
    world: World | None,
) -> Callable[[FloatArray, FloatArray], BoolArray] | None:
    if world is None or not any(o.known for o in world.obstacles):
        return None
    region = world.region(known_only=True)
    return region.line_of_sight


def _phase(
    team: Team, goals: FloatArray, pending: BoolArray, iw: InchwormParams, state: _State, *,
    configuration: int, stage: str,
) -> tuple[BoolArray, BoolArray]:  # fmt: skip
    """Choose anchors, move the others, localize; return (moved, reached their goal)."""
    robots = team.roster.robots
    plan = _phase_plan(team, goals, pending, iw.max_step)
    movers = _choose_movers(team, plan, pending, iw, state)
    radius = iw.reach * team.sensing.sensing_range
    s = planned_moves(plan, movers[None], radius)[0]
    p_end = plan.p_GR + s[:, None] * plan.direction
    length = np.hypot(*(goals - plan.p_GR).T)
    reached = movers & (s >= length - MIN_MOVE)
    moving = movers & (s > MIN_MOVE)
    anchors = tuple(int(m) for m in robots[~movers])
    state.last_anchors = frozenset(anchors)
    if state.on_phase is not None:
        state.on_phase(Phase(configuration, stage, anchors, tuple(int(m) for m in robots[movers])))
    if not moving.any():
        return moving, reached
    members = robots[moving]
    tags = Tags(stage, configuration)  # no tether: no connectivity point, no chain
    if iw.face_first and stage == "initial":
        X = team.belief.X_GM
        turn, _ = command_to(X[members], p_end[moving])
        p = team.belief.p_GM
        gap = np.hypot(*(p[members][:, None, :] - p[None, robots, :]).transpose(2, 0, 1))
        gap[np.arange(len(members)), np.flatnonzero(moving)] = np.inf
        big = (np.abs(turn) > PRE_TURN_MIN) & (gap.min(axis=1) > MIN_SEPARATION)
        if big.any():
            team.execute(Commands(members[big], turn[big], np.zeros(int(big.sum())),
                                  stage=stage, configuration=configuration), tags)  # fmt: skip
            _localize(team)
    turn, distance = command_to(team.belief.X_GM[members], p_end[moving])
    team.execute(Commands(members, turn, distance, stage=stage, configuration=configuration),
                 tags)
    _localize(team)
    return moving, reached


def _configuration(
    team: Team, i: int, p_GR_des: FloatArray, iw: InchwormParams, state: _State
) -> None:
    robots = team.roster.robots
    n = len(robots)
    rec = team.log.configuration(i)
    rec.connectivity_point, rec.chain = None, ()
    state.last_anchors = frozenset()  # everybody was localized at C_{i-1}
    arrived = np.zeros(n, dtype=bool)
    phases = 0
    idle = 0
    while not arrived.all() and phases < iw.max_phases and idle < 2:
        moved, reached = _phase(team, p_GR_des, ~arrived, iw, state, configuration=i,
                                stage="initial")  # fmt: skip
        arrived |= reached
        phases += 1
        idle = 0 if moved.any() else idle + 1

    def score(stage: Literal["initial", "correction"], step: int) -> float:
        X_GR = team.belief.X_GM[robots]
        e_hat = estimated_motion_error(X_GR[:, :2], p_GR_des)
        rec.e_m_hat.append(e_hat)
        team.checkpoint(Checkpoint(i, stage, step, X_GR.copy(), e_hat))
        return e_hat

    e_hat = score("initial", 0)
    n_cor = 1
    while e_hat > team.params.max_error and n_cor <= iw.max_corrections:
        left = np.hypot(*(p_GR_des - team.belief.p_GM[robots]).T) > MIN_MOVE
        for _ in range(n):
            if not left.any():
                break
            moved, _ = _phase(team, p_GR_des, left, iw, state, configuration=i,
                              stage="correction")  # fmt: skip
            phases += 1
            if not moved.any():
                break
            left &= ~moved
        e_hat = score("correction", n_cor)
        n_cor += 1
    rec.corrections = n_cor - 1
    rec.X_GR_est = team.belief.X_GM[robots].copy()
    state.phases.append(phases)


def run_inchworm(
    io: SwarmIO,
    configurations: Sequence[SwarmConfiguration],
    world: World,
    *,
    motion: MotionModel,
    sensing: SensingModel,
    params: ControllerParams | None = None,
    inchworm: InchwormParams | None = None,
    on_checkpoint: Callable[[Checkpoint], None] | None = None,
    on_phase: Callable[[Phase], None] | None = None,
    initial_belief: Belief | None = None,
    observer: RunObserver | None = None,
) -> RunLog:
    """Move the swarm through ``C_1..C_nc`` with the inchworm strategy.

    Parameters
    ----------
    io : SwarmIO
        The robots; its roster's mobile sensors, if any, are never commanded nor read.
    configurations : sequence of SwarmConfiguration
        ``C_0`` (the start) to ``C_nc``.
    world : World
        The known world: known obstacles hide anchors from the criterion; the landmark map
        is not used.
    motion, sensing : MotionModel, SensingModel
    params : ControllerParams, optional
        ``max_error`` (e_mmax) and the localizer.
    inchworm : InchwormParams, optional
    on_checkpoint : callable, optional
        Receives every :class:`Checkpoint` (the experiment layer reads the truth there).
    on_phase : callable, optional
        Receives every :class:`Phase` before its move is executed.
    initial_belief : Belief, optional
        Default ``Belief.exact(initial_poses(C_0))``.
    observer : RunObserver, optional
        Told what every command is for (as in the tether strategy).
    """
    params = params if params is not None else ControllerParams()
    iw = inchworm if inchworm is not None else InchwormParams()
    configs = tuple(configurations)
    roster = io.roster
    if roster.n_robots < 2:
        raise ValueError(f"inchworm: needs at least 2 robots, got {roster.n_robots}")
    belief = (
        initial_belief
        if initial_belief is not None
        else Belief.exact(initial_poses(configs[0], roster))
    )
    log = RunLog("inchworm")
    team = Team(io, belief, motion, sensing, params, log, world, on_checkpoint)
    if observer is not None:
        team.observer = observer
    state = _State(on_phase=on_phase)
    for i in range(1, len(configs)):
        _configuration(team, i, configs[i].p_GR, iw, state)
    log.belief = team.belief
    return log
