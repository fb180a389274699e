"""The stages of the tether strategy (paper IV.B) and sensor correction (IV.C (i)).

A :class:`Team` is the controller's side of one run: the door to the robots
(:class:`~tetherswarm.interface.swarm_io.SwarmIO`), the team's :class:`Belief`, the models
whose noise parameters the team knows, and the :class:`RunLog` being written. The stage
functions below move the team through it:

- :func:`place_tether`: the tether-motion stage (sensors to an intermediate tether, the swarm
  still) and the sensor part of the initial swarm-motion stage (sensors to the final tether in
  the same ``execute`` calls as the robots' move to ``C_i``), with local feedback: guarded
  drops, formation from the connectivity point outward, then :func:`correct_sensors`;
- :func:`closed_loop`: Algorithm 1.

Nothing here reads the truth: every position used is the belief, every fact a report.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from tetherswarm.control.log import Checkpoint, ConfigurationLog, Event, PlacementRecord, RunLog
from tetherswarm.control.params import ControllerParams
from tetherswarm.control.routing import MAX_LEGS, Router
from tetherswarm.estimation.belief import Belief, propagate
from tetherswarm.estimation.localization import localize, localize_checked
from tetherswarm.estimation.metrics import estimated_motion_error
from tetherswarm.estimation.types import Estimate
from tetherswarm.interface.observer import NullObserver, RunObserver, Tags
from tetherswarm.interface.swarm_io import (
    HOME,
    Commands,
    Executed,
    Measurements,
    Roster,
    SwarmIO,
)
from tetherswarm.models.motion import MotionModel, command_to
from tetherswarm.models.sensing import SensingModel
from tetherswarm.planning.types import Plan, Tether
from tetherswarm.world import HOME_BASE_ID, World

FloatArray = NDArray[np.float64]

#: Guard thresholds are capped at this fraction of ``z_max``: a dropped sensor stays in range
#: of its predecessor with a margin of many distance-noise standard deviations.
GUARD_CAP_FRACTION = 0.9
#: A move "extends" the chain (and is guarded) when it takes the sensor at least this much
#: farther from its predecessor [mm]; below it, noise alone would fire the guard at once.
EXTEND_MARGIN = 5.0
#: Planned moves shorter than this are not commanded [mm].
MIN_MOVE = 1e-6
#: Members that must turn more than this [rad] first turn in place and are re-localized before
#: they drive: the turn error grows with the turn, and a heading error becomes a lateral error
#: of the whole drive; after the re-localization only a small re-aim turn is left.
PRE_TURN_MIN = np.deg2rad(15.0)
#: Members believed closer than this to another [mm] do not turn first (see face_goals).
MIN_SEPARATION = 5.0
#: Smallest tolerance of "off its node" [mm]: about twice the localization error of a tether
#: node, so that sensor correction does not chase estimation noise.
MIN_NODE_TOLERANCE = 3.0


def node_tolerance(sensing_range: float, spacing: float) -> float:
    """Distance from its node at which a sensor counts as off it [mm].

    Two neighbours each off by ``m`` are at most ``spacing + 2 m`` apart; the chain breaks
    at ``m = (z_max - spacing) / 2``. Correction starts at half of that.

    >>> node_tolerance(200.0, 100.0)
    25.0
    """
    return max(0.25 * (sensing_range - spacing), MIN_NODE_TOLERANCE)


@dataclass
class Team:
    """The controller's side of a run: robots (through ``io``), belief, models and log.

    Parameters
    ----------
    io : SwarmIO
        The robots; the only source of facts.
    belief : Belief
        What the team believes of every member (updated by :meth:`execute` and
        :meth:`localize`).
    motion, sensing : MotionModel, SensingModel
        Models with the noise parameters the team knows.
    params : ControllerParams
    log : RunLog
    world : World or None
        The known world (landmark map, known obstacles) the estimator uses; None for a team
        that never localizes.
    on_checkpoint : callable or None
        Called with every :class:`Checkpoint`.
    observer : RunObserver
        Told what every ``execute`` is for (:class:`~tetherswarm.interface.observer.Tags`)
        just before the commands go out; default: nobody listens.
    """

    io: SwarmIO
    belief: Belief
    motion: MotionModel
    sensing: SensingModel
    params: ControllerParams
    log: RunLog
    world: World | None = None
    on_checkpoint: Callable[[Checkpoint], None] | None = None
    #: Estimate and readings of the latest localization, while nobody has moved since.
    fresh: tuple[Estimate, Measurements] | None = None
    #: Obstacles (vertex arrays) the robots reported, in order.
    revealed: list[FloatArray] = field(default_factory=list)
    #: Members that stopped responding.
    lost: set[int] = field(default_factory=set)
    #: Events not yet shown to a re-planner.
    pending: list[Event] = field(default_factory=list)
    #: Sensors (0-based) that served on a tether.
    served: set[int] = field(default_factory=set)
    #: Robots turn toward their goal and are re-localized before the straight leg of their
    #: initial motion (:func:`face_goals`); False: the paper's open-loop initial motion.
    face_first: bool = True
    #: Event kinds that halt a tether placement at once (IV.B: "motion execution is halted
    #: and swarm-motion re-planning is invoked"); set by the controller when it has a
    #: re-planner to consult, empty otherwise (the placement then carries on).
    halt_on: frozenset[str] = frozenset()
    #: Called with every new estimate and its readings (the controller's integrity
    #: monitor, :mod:`tetherswarm.control.recovery`); with it set, every localization is
    #: tested and re-solved when inconsistent (``params.integrity``), and members whose
    #: solution failed keep their prior.
    on_estimate: Callable[[Estimate, Measurements], None] | None = None
    #: Routes every move through the obstacles the team knows (:mod:`.routing`); None: the
    #: straight legs of the paper. Default: a router as ``params`` say.
    router: Router | None = None
    #: At each waypoint of a routed move, members that must turn more than
    #: :data:`PRE_TURN_MIN` turn first and are re-localized (:func:`face_goals`) before the
    #: next leg; False for a team that never senses (open loop: dead reckoning only).
    face_waypoints: bool = True
    #: Receives the announcement of every ``execute`` (the experiment layer labels its logs,
    #: times faults and reports progress with them).
    observer: RunObserver = field(default_factory=NullObserver)

    def __post_init__(self) -> None:
        if self.router is None and self.params.routing:
            noise = self.motion.noise
            self.router = Router(self.params.body_radius, noise.sigma_turn0, noise.k_drift,
                                 noise.k_turn)  # fmt: skip

    def next_waypoints(
        self, members: NDArray[np.int64], p_goal: FloatArray
    ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Where each member drives next toward its goal (:meth:`Router.next_waypoints`)."""
        if self.router is None:
            return np.asarray(p_goal, dtype=float), np.zeros(len(members), dtype=bool)
        return self.router.next_waypoints(
            self.world, self.revealed, self.belief.p_GM[members], p_goal,
            self.belief.cov[members], members,
            # Headings (turn errors, legs cut for the clearance) only for a team that is
            # re-localized at waypoints: cutting a dead-reckoned leg would gain nothing.
            self.belief.X_GM[members, 2] if self.face_waypoints else None,
        )  # fmt: skip

    @property
    def halted(self) -> bool:
        """Whether a pending event asks to stop the current placement and re-plan."""
        return any(e.kind in self.halt_on for e in self.pending)

    @property
    def roster(self) -> Roster:
        """Member numbering."""
        return self.io.roster

    # --- the two doors ---------------------------------------------------------------------
    def execute(self, commands: Commands, tags: Tags | None = None) -> Executed | None:
        """Announce ``tags``, send ``commands``; dead-reckon the reports; note surprises.

        ``tags`` (what the commands are for) go to :attr:`observer`, not to the robots;
        None: the copy the commands carry (``commands.stage``, ...).
        """
        if len(commands) == 0:
            return None
        if tags is None:
            tags = Tags(commands.stage, commands.configuration, commands.connectivity_point,
                        commands.chain)  # fmt: skip
        self.observer.announce(tags)
        t0 = time.perf_counter()
        executed = self.io.execute(commands)
        self.log.timings["simulation"] += time.perf_counter() - t0
        self.log.n_execute += 1
        self.belief = propagate(self.belief, executed, self.motion)
        self.fresh = None
        self._note(tags, executed)
        return executed

    def localize(self) -> tuple[Estimate, Measurements]:
        """Localize the merged team (home base, robots, sensors); the belief becomes it.

        Reuses the latest estimate while nobody has moved since it was made.
        """
        if self.fresh is not None:
            return self.fresh
        if self.world is None:
            raise ValueError("Team.localize: the team has no map (world)")
        t0 = time.perf_counter()
        measurements = self.io.sense()
        t1 = time.perf_counter()
        if self.on_estimate is not None and self.params.integrity is not None:
            estimate = localize_checked(measurements, self.belief, self.world, self.sensing,
                                        self.params.localizer, self.params.integrity,
                                        seed=self.log.n_localize)  # fmt: skip
        else:
            estimate = localize(
                measurements, self.belief, self.world, self.sensing, self.params.localizer
            )
        self.log.timings["sensing"] += t1 - t0
        self.log.timings["localization"] += time.perf_counter() - t1
        self.log.n_sense += 1
        self.log.n_localize += 1
        # Every member with a reading takes the estimate. Members of a component linked to no
        # fixed reference (``localized`` False) get it too: it fuses their readings with the
        # priors, so the still swarm is the sensors' temporary base (IV.C (i)).
        m = np.unique(
            np.concatenate([measurements.observer, measurements.target, measurements.lm_observer])
        )
        m = m[m != HOME]
        if estimate.integrity is not None and not estimate.integrity.ok:
            m = np.setdiff1d(m, estimate.integrity.failed)  # no correction from a failed part
        joint = None
        if estimate.info is not None and estimate.info_members is not None:
            joint = (estimate.info_members, estimate.info)  # the members' correlations
        self.belief = self.belief.replace(m, estimate.X_GM[m], estimate.cov[m], joint)
        self.fresh = (estimate, measurements)
        if self.on_estimate is not None:
            self.on_estimate(estimate, measurements)
        return self.fresh

    def checkpoint(self, checkpoint: Checkpoint) -> None:
        """Hand a checkpoint to the experiment layer (if it listens)."""
        if self.on_checkpoint is not None:
            self.on_checkpoint(checkpoint)

    def record(self, event: Event) -> None:
        """Log an event and queue it for the re-planner."""
        self.log.events.append(event)
        self.pending.append(event)

    def _note(self, tags: Tags, executed: Executed) -> None:
        i, stage = tags.configuration, tags.stage
        if executed.revealed:
            self.revealed.extend(np.asarray(v, dtype=float) for v in executed.revealed)
            touching: list[int] = (
                executed.members[executed.contact].tolist() if len(executed.contact) else []
            )
            self.record(
                Event(
                    "obstacle_revealed", i, stage, tuple(int(w) for w in touching),
                    f"{len(executed.revealed)} obstacle(s) perceived",
                )
            )  # fmt: skip
        if len(executed.failed) and executed.failed.any():
            new = [int(m) for m in executed.members[executed.failed] if int(m) not in self.lost]
            if new:
                self.lost.update(new)
                names = ", ".join(self.roster.name(m) for m in new)
                self.record(Event("member_lost", i, stage, tuple(new), f"{names} not responding"))
        if executed.contact.any() and not executed.revealed:
            who = tuple(int(m) for m in executed.members[executed.contact])
            self.record(Event("contact", i, stage, who, "stopped at an obstacle"))


# --- moves -----------------------------------------------------------------------------------
# Every ``execute`` below is announced with its ``Tags`` (tetherswarm.interface.observer) to the
# team's observer; the commands keep a copy for robots' drivers written against it.


def sensed_pairs(measurements: Measurements | None) -> set[tuple[int, int]] | None:
    """Unordered member pairs with a reading between them (None: no readings known)."""
    if measurements is None:
        return None
    a, b = measurements.observer.tolist(), measurements.target.tolist()
    return {(min(x, y), max(x, y)) for x, y in zip(a, b, strict=True)}


def move_round(
    team: Team,
    goals: Mapping[int, FloatArray],
    *,
    predecessor: Mapping[int, int],
    tags: Tags,
    spacing: float = np.inf,
    max_step: float = np.inf,
) -> Executed | None:
    """Move every member in ``goals`` toward its goal: one ``execute``, or one per routed leg.

    Each command goes from the member's belief to its goal, shortened to ``max_step`` [mm].
    Members listed in ``predecessor`` (member -> its chain predecessor) whose move takes them
    farther from the predecessor by more than :data:`EXTEND_MARGIN` are guarded
    (docs/ARCHITECTURE.md, "Sensor placement keeps the chain"): they stop where the
    *measured* distance to the predecessor reaches the planned one (from their goal to where
    the predecessor will be), or the node ``spacing`` if that is larger, capped at
    ``GUARD_CAP_FRACTION z_max``. No guard against a predecessor the member does not read
    now (the guard would fire at once).

    A member whose straight leg would pass closer to a known obstacle than its clearance
    drives the shortest route instead (:mod:`~tetherswarm.control.routing`): leg by leg, each
    to the route's next waypoint and re-planned from its belief there, in further
    ``execute`` calls, until it reaches its goal, is stopped (contact, guard) or has used
    :data:`~tetherswarm.control.routing.MAX_LEGS` legs; legs short of the goal are not
    guarded. At a waypoint the team is re-localized and members facing a large turn turn first
    and are re-localized again (``team.face_waypoints``, :func:`face_goals`). Members whose straight leg is clear get
    exactly the straight command. The reports of all the calls are returned as one
    :class:`Executed` (per member its last leg).
    """
    if not goals:
        return None
    pending = {int(m): np.asarray(g, dtype=float) for m, g in goals.items()}
    reports: list[Executed] = []
    for _ in range(MAX_LEGS):
        executed, routed = _move_leg(team, pending, predecessor=predecessor, tags=tags,
                                     spacing=spacing, max_step=max_step)  # fmt: skip
        if executed is None:
            break
        reports.append(executed)
        stopped = executed.guarded | executed.contact
        if len(executed.failed):
            stopped = stopped | executed.failed
        go_on = set(executed.members[~stopped].tolist()) & routed
        pending = {m: g for m, g in pending.items() if m in go_on}
        if not pending:
            break
        if team.face_waypoints and team.world is not None:
            # Re-localize at the waypoint before facing the next leg: members routed through
            # one corner all believe they stand on it (dead reckoning), and stacked beliefs
            # would not be turned first (face_goals); the estimate tells them apart.
            team.localize()
            face_goals(team, pending, tags=tags)
    return _merge_reports(reports)


def _move_leg(
    team: Team,
    goals: Mapping[int, FloatArray],
    *,
    predecessor: Mapping[int, int],
    tags: Tags,
    spacing: float,
    max_step: float,
) -> tuple[Executed | None, set[int]]:
    """One ``execute`` toward the goals or their routes' next waypoints.

    Returns the report and the members that drove to a waypoint short of their goal (and
    were not cut short by ``max_step``).
    """
    members = np.array(sorted(goals), dtype=np.int64)
    p_goal = np.array([goals[int(m)] for m in members], dtype=float).reshape(-1, 2)
    p_goal, via = team.next_waypoints(members, p_goal)
    X = team.belief.X_GM
    delta = p_goal - X[members, :2]
    length = np.hypot(delta[:, 0], delta[:, 1])
    cut = length > max_step
    scale = np.where(cut, max_step / np.maximum(length, MIN_MOVE), 1.0)
    p_goal = X[members, :2] + scale[:, None] * delta
    turn, distance = command_to(X[members], p_goal)
    keep = distance > MIN_MOVE
    members, turn, distance, p_goal = members[keep], turn[keep], distance[keep], p_goal[keep]
    via, cut = via[keep], cut[keep]
    if len(members) == 0:
        return None, set()
    cap = GUARD_CAP_FRACTION * team.sensing.sensing_range
    pairs = sensed_pairs(team.fresh[1] if team.fresh is not None else None)
    end_of = {int(m): p_goal[k] for k, m in enumerate(members)}
    guard_member = np.full(len(members), -1, dtype=np.int64)
    guard_distance = np.full(len(members), np.inf)
    for k, m in enumerate(members.tolist()):
        pred = predecessor.get(m)
        if via[k] or pred is None or (
            pairs is not None and (min(m, pred), max(m, pred)) not in pairs
        ):
            continue
        p_pred_start = X[pred, :2]
        p_pred_end = end_of.get(pred, p_pred_start)
        start = float(np.hypot(*(X[m, :2] - p_pred_start)))
        end = float(np.hypot(*(p_goal[k] - p_pred_end)))
        if end - start > EXTEND_MARGIN and start < cap:
            guard_member[k] = pred
            guard_distance[k] = min(max(end, spacing), cap)
    commands = Commands(
        members,
        turn,
        distance,
        guard_member=guard_member,
        guard_distance=guard_distance,
        stage=tags.stage,
        configuration=tags.configuration,
        connectivity_point=tags.connectivity_point,
        chain=tags.chain,
    )
    executed = team.execute(commands, tags)
    return executed, {int(m) for m in members[via & ~cut]}


def _merge_reports(reports: Sequence[Executed]) -> Executed | None:
    """One report of several ``execute`` calls: per member its last leg, flags or-ed."""
    if not reports:
        return None
    if len(reports) == 1:
        return reports[0]
    order: list[int] = []
    last: dict[int, tuple[float, float]] = {}
    flags: dict[int, list[bool]] = {}
    for ex in reports:
        failed = ex.failed if len(ex.failed) else np.zeros(len(ex.members), dtype=bool)
        for k, m in enumerate(ex.members.tolist()):
            if m not in last:
                order.append(m)
                flags[m] = [False, False, False]
            last[m] = (float(ex.turn[k]), float(ex.distance[k]))
            f = flags[m]
            f[0] |= bool(ex.guarded[k])
            f[1] |= bool(ex.contact[k])
            f[2] |= bool(failed[k])
    return Executed(
        members=np.array(order, dtype=np.int64),
        turn=np.array([last[m][0] for m in order]),
        distance=np.array([last[m][1] for m in order]),
        guarded=np.array([flags[m][0] for m in order], dtype=bool),
        contact=np.array([flags[m][1] for m in order], dtype=bool),
        revealed=tuple(v for ex in reports for v in ex.revealed),
        failed=np.array([flags[m][2] for m in order], dtype=bool),
    )


def face_goals(team: Team, goals: Mapping[int, FloatArray], *, tags: Tags) -> bool:
    """Turn members toward their goals first, then localize; True if any turned.

    Only turns larger than :data:`PRE_TURN_MIN` are made first: the first half of a
    turn-then-straight move, with feedback (headings from the mutual bearings) before the
    straight leg.
    """
    if not goals:
        return False
    members = np.array(sorted(goals), dtype=np.int64)
    p_goal = np.array([goals[int(m)] for m in members], dtype=float).reshape(-1, 2)
    p_goal, via = team.next_waypoints(members, p_goal)  # face the route's first leg
    p = team.belief.p_GM
    turn, distance = command_to(team.belief.X_GM[members], p_goal)
    big = (distance > MIN_MOVE) & (np.abs(turn) > PRE_TURN_MIN)
    # A member standing on another (all sensors start on the home base) reads no bearing
    # that could tell its heading; turning it first would gain nothing. Members routed
    # around an obstacle turn first all the same: those routed through one corner stand on
    # each other there, and the others around them give their headings.
    gap = np.hypot(*(p[members][:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    gap[np.arange(len(members)), members] = np.inf
    big &= (gap.min(axis=1) > MIN_SEPARATION) | via
    if not big.any():
        return False
    team.execute(
        Commands(members[big], turn[big], np.zeros(int(big.sum())), stage=tags.stage,
                 configuration=tags.configuration, connectivity_point=tags.connectivity_point,
                 chain=tags.chain),
        tags,
    )  # fmt: skip
    team.localize()
    return True


def tether_chain(tether: Tether, roster: Roster) -> tuple[int, ...]:
    """Member indices of a tether's nodes, from the connectivity point outward."""
    return tuple(roster.sensor_member(s) for s in tether.sensors)


def chain_predecessors(chain: Sequence[int], connectivity_point: str) -> dict[int, int]:
    """Member -> its predecessor on the chain (the home base for node 1 of an L0 tether).

    Node 1 of a landmark tether has no member predecessor (the landmark is passive).

    >>> chain_predecessors((5, 7, 6), "L0"), chain_predecessors((5, 7), "L1")
    ({5: 0, 7: 5, 6: 7}, {7: 5})
    """
    pred: dict[int, int] = {}
    for j, m in enumerate(chain):
        if j > 0:
            pred[m] = chain[j - 1]
        elif connectivity_point == HOME_BASE_ID:
            pred[m] = HOME
    return pred


def point_along(polyline: FloatArray, s: float) -> FloatArray:
    """Return the point at arc length ``s`` [mm] along ``polyline (k, 2)`` (clamped).

    >>> point_along(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]), 15.0).tolist()
    [10.0, 5.0]
    """
    seg = np.hypot(*np.diff(polyline, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if s <= 0.0 or cum[-1] == 0.0:
        return np.asarray(polyline[0], dtype=float)
    if s >= cum[-1]:
        return np.asarray(polyline[-1], dtype=float)
    j = int(np.searchsorted(cum, s, side="right")) - 1
    f = (s - cum[j]) / seg[j]
    return np.asarray(polyline[j] + f * (polyline[j + 1] - polyline[j]), dtype=float)


def _legs(plan: Plan, t: int, n_sensors: int) -> dict[int, FloatArray]:
    """Return the planned leg (polyline, eq. 5) of every sensor that moves for tether ``t``."""
    W0 = plan.sensor_paths[:, t]
    W1 = plan.sensor_paths[:, t + 1]
    legs: dict[int, FloatArray] = {}
    for s in range(n_sensors):
        if np.hypot(*(W1[s] - W0[s])) <= MIN_MOVE:
            continue
        leg = np.asarray(plan.sensor_legs[s][t], dtype=float) if plan.sensor_legs else None
        if leg is None or len(leg) < 2:
            leg = np.vstack([W0[s], W1[s]])
        if not np.allclose(leg[-1], W1[s]):
            leg = np.vstack([leg, W1[s]])
        legs[s] = leg
    return legs


def _ride_and_drop(
    team: Team,
    legs: Mapping[int, FloatArray],
    *,
    predecessor: Mapping[int, int],
    robot_goals: FloatArray | None,
    tags: Tags,
    spacing: float,
    feedback: bool,
) -> int:
    """Execute sensor legs vertex by vertex, end-aligned, robots in the last ``execute``.

    All sensors arrive together; the robots move with the sensors' last segments (one time
    parameterisation). With ``feedback`` the sensors, and with ``team.face_first`` the robots,
    face their goals first (:func:`face_goals`).

    Returns the number of guards that fired; a sensor whose guard fired is dropped there
    and skips the rest of its leg.
    """
    roster = team.roster
    n_rounds = max([len(g) - 1 for g in legs.values()], default=0)
    if robot_goals is not None:
        n_rounds = max(n_rounds, 1)
    dropped: set[int] = set()
    fired_total = 0
    for r in range(n_rounds):
        if team.halted:
            break
        goals: dict[int, FloatArray] = {}
        for s, leg in legs.items():
            j = r - (n_rounds - (len(leg) - 1))
            m = roster.sensor_member(s)
            if j >= 0 and m not in dropped:
                goals[m] = np.asarray(leg[j + 1], dtype=float)
        facing = dict(goals) if feedback else {}
        if robot_goals is not None and r == n_rounds - 1:
            for k, m in enumerate(roster.robots.tolist()):
                goals[m] = robot_goals[k]
                if team.face_first:
                    facing[m] = robot_goals[k]
        face_goals(team, facing, tags=tags)
        executed = move_round(team, goals, predecessor=predecessor, tags=tags, spacing=spacing)
        if executed is not None and executed.guarded.any():
            fired = executed.members[executed.guarded]
            dropped.update(int(m) for m in fired)
            fired_total += len(fired)
    return fired_total


def _convoy(
    team: Team,
    legs: Mapping[int, FloatArray],
    *,
    predecessor: Mapping[int, int],
    tags: Tags,
    spacing: float,
    max_step: float,
) -> int:
    """Collaborative tether motion with the swarm still (IV.B.1): steps, localized between.

    All moving sensors advance together along their legs in ``R`` rounds (round ``r`` to the
    point at ``r / R`` of each leg, so they arrive together and no step exceeds ``max_step``);
    every round is commanded from the latest estimate, made with the still swarm as the
    temporary base, so no sensor crosses the map blind. Returns the guards that fired.
    """
    roster = team.roster
    length = {s: float(np.hypot(*np.diff(leg, axis=0).T).sum()) for s, leg in legs.items()}
    n_rounds = max(1, int(np.ceil(max(length.values(), default=0.0) / max_step - 1e-9)))
    fired_total = 0
    for r in range(1, n_rounds + 1):
        if team.halted:
            break
        if r > 1:
            team.localize()
        goals = {
            roster.sensor_member(s): point_along(leg, length[s] * r / n_rounds)
            for s, leg in legs.items()
        }
        face_goals(team, goals, tags=tags)
        executed = move_round(team, goals, predecessor=predecessor, tags=tags, spacing=spacing,
                              max_step=max_step)  # fmt: skip
        if executed is not None:
            fired_total += int(executed.guarded.sum())
    return fired_total


def step_length(sensing_range: float, spacing: float) -> float:
    """Longest sensor step between two localizations [mm]: a node spacing, at most z_max / 2.

    A step's open-loop error (calibrated noise: ~5 mm along, ~5 mm across per 100 mm) then
    stays far below the chain's margin, and a stepping sensor stays in range of the team.

    >>> step_length(200.0, 100.0), step_length(200.0, 200.0)
    (100.0, 100.0)
    """
    return min(spacing, 0.5 * sensing_range)


def place_tether(
    team: Team,
    plan: Plan,
    t: int,
    *,
    configuration: int,
    stage: str,
    p_GR_goal: FloatArray | None = None,
) -> PlacementRecord:
    """Move the sensors to tether ``t`` of ``plan`` (and the robots to ``p_GR_goal``).

    With ``p_GR_goal`` None this is the tether-motion stage (IV.B.1: the swarm stays still);
    otherwise the initial swarm-motion stage (IV.B.2: the robots move to ``C_i`` in the same
    ``execute`` calls, so sensors and swarm share one time parameterisation). Sensors follow
    their planned legs (eq. 5); unallocated ones ride to the swarm centroid.

    With ``params.sensor_feedback``: in the tether-motion stage the sensors move as a convoy
    in steps of :func:`step_length`, re-localized against the still swarm between steps
    (:func:`_convoy`); in the initial stage they ride with the swarm and are dropped, the tether
    formed from the connectivity point outward (node 1 of a landmark tether first, open loop:
    a landmark cannot be a guard); moves that extend the chain are guarded against the
    predecessor (:func:`move_round`); :func:`correct_sensors` follows. Without it every
    sensor moves open loop in one go. Ends with a ``"tether"`` :class:`Checkpoint`.
    """
    roster = team.roster
    tether = plan.tethers[t]
    chain = tether_chain(tether, roster)
    cp = tether.connectivity_point
    feedback = team.params.sensor_feedback
    spacing = plan.params.spacing
    legs = _legs(plan, t, roster.n_sensors)
    predecessor = chain_predecessors(chain, cp) if feedback else {}
    tags = Tags(stage, configuration, cp, chain)
    team.served.update(tether.sensors)
    fired = 0
    if feedback and p_GR_goal is None:
        max_step = step_length(team.sensing.sensing_range, spacing)
        fired += _convoy(team, legs, predecessor=predecessor, tags=tags, spacing=spacing,
                         max_step=max_step)  # fmt: skip
    else:
        if feedback and cp != HOME_BASE_ID and chain and tether.sensors[0] in legs:
            first = {tether.sensors[0]: legs[tether.sensors[0]]}
            legs = {s: g for s, g in legs.items() if s != tether.sensors[0]}
            fired += _ride_and_drop(team, first, predecessor=predecessor, robot_goals=None,
                                    tags=tags, spacing=spacing, feedback=feedback)  # fmt: skip
        fired += _ride_and_drop(team, legs, predecessor=predecessor, robot_goals=p_GR_goal,
                                tags=tags, spacing=spacing, feedback=feedback)  # fmt: skip
    record = PlacementRecord(configuration, tether.kind, cp, chain, guarded=fired)
    if feedback and not team.halted:
        correct_sensors(team, tether, record, stage=stage, spacing=spacing,
                        switching=tether.kind == "intermediate")  # fmt: skip
    team.checkpoint(
        Checkpoint(
            configuration, "tether", record.correction_rounds,
            team.belief.X_GM[roster.robots].copy(), None, cp, chain, tether.kind,
        )
    )  # fmt: skip
    team.log.configuration(configuration).placements.append(record)
    return record


# --- sensor correction (IV.C (i)) ------------------------------------------------------------
def _predecessor_seen(
    measurements: Measurements, chain: Sequence[int], cp: str, world: World
) -> NDArray[np.bool_]:
    """Whether each chain member has a reading with its predecessor (or the landmark)."""
    pairs = set(zip(measurements.observer.tolist(), measurements.target.tolist(), strict=True))
    seen = np.zeros(len(chain), dtype=bool)
    for j, m in enumerate(chain):
        if j == 0 and cp != HOME_BASE_ID:
            k = world.landmark_index(cp)
            seen[j] = bool(np.any((measurements.lm_observer == m) & (measurements.lm_index == k)))
        else:
            p = chain[j - 1] if j > 0 else HOME
            seen[j] = (m, p) in pairs or (p, m) in pairs
    return seen


def connectivity_seen(measurements: Measurements, cp: str, world: World) -> bool:
    """Whether any member measures the connectivity point (the home base counts both ways)."""
    if cp == HOME_BASE_ID:
        return bool(np.any(measurements.observer == HOME) or np.any(measurements.target == HOME))
    return bool(np.any(measurements.lm_index == world.landmark_index(cp)))


def correct_sensors(
    team: Team,
    tether: Tether,
    record: PlacementRecord,
    *,
    stage: str,
    spacing: float,
    switching: bool,
) -> None:
    """Sensor correction against the stationary team (IV.C (i)), updating ``record``.

    Localize the merged team (the still swarm is the temporary base); sensors of the chain
    that are estimated off their node by more than :func:`node_tolerance`, or that read no
    predecessor, move back toward their node (at most :func:`step_length` per round, guarded
    where that extends the chain); repeat at most ``params.max_sensor_corrections`` times.
    A ``"failed_switch"`` event is recorded when, after a tether-motion stage, no member
    measures the new connectivity point (with whether the corrections recovered it);
    elsewhere such a loss is ``"connectivity_lost"``.
    """
    roster = team.roster
    chain = tether_chain(tether, roster)
    cp = tether.connectivity_point
    i = tether.configuration
    tol = node_tolerance(team.sensing.sensing_range, spacing)
    max_step = step_length(team.sensing.sensing_range, spacing)
    node_of = {m: tether.p_GN[j] for j, m in enumerate(chain)}
    predecessor = chain_predecessors(chain, cp)
    tags = Tags(stage, i, cp, chain)
    first_seen: bool | None = None
    off: list[int] = []
    rounds = 0
    while True:
        _, measurements = team.localize()
        assert team.world is not None  # localize() succeeded
        seen_cp = connectivity_seen(measurements, cp, team.world)
        if first_seen is None:
            first_seen = seen_cp
        pred_ok = _predecessor_seen(measurements, chain, cp, team.world)
        p = team.belief.p_GM
        off = [
            m for j, m in enumerate(chain)
            if m not in team.lost
            and (not pred_ok[j] or float(np.hypot(*(p[m] - node_of[m]))) > tol)
        ]  # fmt: skip
        if not off or rounds >= team.params.max_sensor_corrections:
            break
        goals = {m: node_of[m] for m in off}
        face_goals(team, goals, tags=tags)
        move_round(team, goals, predecessor=predecessor, tags=tags, spacing=spacing,
                   max_step=max_step)  # fmt: skip
        rounds += 1
        record.corrected += len(off)
    record.correction_rounds = rounds
    record.off_after = tuple(off)
    record.connectivity_seen = seen_cp
    if not first_seen:
        kind = "failed_switch" if switching else "connectivity_lost"
        team.record(
            Event(
                kind, i, stage, chain[:1],
                f"no member measures {cp} after placement; sensor correction "
                + ("recovered it" if seen_cp else "did not recover it")
                + f" in {rounds} round(s)",
                recovered=seen_cp,
            )
        )  # fmt: skip


# --- Algorithm 1 -------------------------------------------------------------------------------
def closed_loop(
    team: Team,
    configuration: int,
    p_GR_des: FloatArray,
    *,
    connectivity_point: str | None,
    chain: tuple[int, ...],
) -> ConfigurationLog:
    """Closed-loop swarm-motion at ``C_i``: Algorithm 1 of the paper, exactly.

    1. localize the swarm; 2. ``ê_m`` (eq. 18); 3. ``n_cor = 1``; 4. while
    ``ê_m > e_mmax`` and ``n_cor <= n_cormax``: 5. corrective turn-then-straight commands for
    the robots only, from their estimated poses to the desired positions (the tether is
    frozen), executed; 6.-7. localize, ``ê_m``; 8. ``n_cor += 1``.
    A :class:`Checkpoint` follows the first localization (step 0, stage ``"initial"``) and
    every correction (step ``k``).
    """
    params = team.params
    robots = team.roster.robots
    rec = team.log.configuration(configuration)
    rec.connectivity_point, rec.chain = connectivity_point, chain
    tags = Tags("correction", configuration, connectivity_point, chain)

    def localize_and_score(stage: str, step: int) -> float:
        team.localize()
        X_GR = team.belief.X_GM[robots]
        e_hat = estimated_motion_error(X_GR[:, :2], p_GR_des)
        rec.e_m_hat.append(e_hat)
        team.checkpoint(
            Checkpoint(configuration, stage, step, X_GR.copy(), e_hat,  # type: ignore[arg-type]
                       connectivity_point, chain)
        )  # fmt: skip
        return e_hat

    e_hat = localize_and_score("initial", 0)
    n_cor = 1
    while e_hat > params.max_error and n_cor <= params.max_corrections:
        goals = {int(m): p_GR_des[k] for k, m in enumerate(robots)}
        move_round(team, goals, predecessor={}, tags=tags)
        e_hat = localize_and_score("correction", n_cor)
        n_cor += 1
    rec.corrections = n_cor - 1
    rec.X_GR_est = team.belief.X_GM[robots].copy()
    return rec
