"""The tether-based swarm-motion controller (paper IV.B): three stages per configuration.

For every desired configuration ``C_i`` (``i = 1..n_c``) of a :class:`Plan`:

1. **tether-motion**, when the plan has an intermediate tether for ``C_i``: the sensors move
   to it while the robots stay still;
2. **initial swarm-motion**: the robots move to ``C_i`` (commands from their belief to the
   desired positions, robot ``k`` to topology row ``k``) while the sensors move, in the same
   ``execute`` calls, to their nodes on the final tether of ``C_i`` (unallocated ones ride to
   the centroid);
3. **closed-loop swarm-motion**: Algorithm 1 (:func:`~tetherswarm.control.stages.closed_loop`).

The controller sees only :class:`~tetherswarm.interface.swarm_io.SwarmIO`, the plan, the
models and its own :class:`~tetherswarm.estimation.belief.Belief` (information barrier).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from tetherswarm.control.log import Checkpoint, Event, RunLog
from tetherswarm.control.params import ControllerParams
from tetherswarm.control.recovery import IntegrityMonitor, check_lost, recover, robot_bounds
from tetherswarm.control.stages import Team, closed_loop, place_tether, tether_chain
from tetherswarm.errors import RunAborted
from tetherswarm.estimation.belief import Belief
from tetherswarm.interface.observer import RunObserver
from tetherswarm.interface.swarm_io import HOME, Roster, SwarmIO
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel
from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.planning.types import Plan

FloatArray = NDArray[np.float64]

#: Event kinds a re-planner is consulted on.
REPLAN_EVENTS = frozenset({"failed_switch", "obstacle_revealed", "member_lost"})
#: Re-plans accepted per configuration before the controller carries on with what it has.
MAX_REPLANS_PER_CONFIGURATION = 3
#: Event kinds that halt a placement at once when a re-planner will be consulted (IV.B).
HALT_EVENTS = frozenset({"obstacle_revealed", "member_lost"})


class Replanner(Protocol):
    """Online re-planning (paper IV.C), consulted after a stage that recorded an event.

    Called with the event and the :class:`~tetherswarm.control.stages.Team` (belief, lost
    members, revealed obstacles, and the door to the robots, e.g. for a search); returns a
    new plan for the remaining configurations, or None to carry on. A plan returned before
    ``C_i``'s closed-loop stage restarts ``C_i`` with it (the robots' initial motion is then
    a short move from where they are); one returned after it takes over from ``C_{i+1}``.
    """

    def __call__(self, event: Event, team: Team, /) -> Plan | None:
        """Return a re-plan for ``event`` or None."""
        ...


def initial_poses(configuration: SwarmConfiguration, roster: Roster) -> FloatArray:
    """Poses at ``t = 0``: robots at ``C_0``, all sensors at L0 (docs/ARCHITECTURE.md).

    Robots stand at their desired positions of ``C_0`` with the configuration's heading; the
    home-base sensor and every mobile sensor at the origin with heading 0. The experiment
    layer builds the simulator from these and the controller starts from
    ``Belief.exact(initial_poses(...))``: beliefs equal the truth at ``t = 0``.

    >>> from tetherswarm.models.swarm import SwarmConfiguration
    >>> c0 = SwarmConfiguration(np.array([10.0, 0.0, 0.5]), np.array([[1.0, 0.0], [-1.0, 0.0]]))
    >>> initial_poses(c0, Roster(2, 1)).round(3).tolist()
    [[0.0, 0.0, 0.0], [10.878, 0.479, 0.5], [9.122, -0.479, 0.5], [0.0, 0.0, 0.0]]
    """
    X = np.zeros((roster.n_members, 3))
    X[roster.robots, :2] = configuration.p_GR
    X[roster.robots, 2] = float(configuration.X_GC[2])
    X[HOME] = 0.0
    return X


def _consult(team: Team, replan: Replanner | None) -> Plan | None:
    """Show pending events to the re-planner; the first plan it returns wins."""
    events, team.pending = team.pending, []
    if replan is None:
        return None
    for event in events:
        if event.kind == "member_lost" and event.recovered is not None:
            continue  # the integrity monitor's (a robot out of sight): recovery handles it
        if event.kind in REPLAN_EVENTS:
            new = replan(event, team)
            if new is not None:
                team.record(Event("replanned", event.configuration, event.stage, (),
                                  f"after {event.kind}"))  # fmt: skip
                team.pending = []
                return new
    return None


def _configuration(
    team: Team, plan: Plan, configurations: tuple[SwarmConfiguration, ...], i: int,
    replan: Replanner | None,
) -> tuple[Plan | None, bool]:  # fmt: skip
    """Run the three stages of ``C_i``; return ``(new plan or None, C_i completed)``."""
    roster = team.roster
    p_GR_des = configurations[i].p_GR
    monitor = team.on_estimate if isinstance(team.on_estimate, IntegrityMonitor) else None

    def stage(name: str) -> None:
        if monitor is not None:
            monitor.configuration, monitor.stage = i, name

    indices = plan.tether_indices(i)
    final = [t for t in indices if plan.tethers[t].kind == "final"]
    if len(final) != 1:
        raise ValueError(f"plan: configuration {i} needs exactly one final tether")
    for t in indices:
        if plan.tethers[t].kind == "intermediate":
            stage("tether")
            place_tether(team, plan, t, configuration=i, stage="tether")
            halted = team.halted
            new = _consult(team, replan)
            if new is not None or halted:  # a halted placement restarts (on the same plan)
                return new if new is not None else plan, False
    stage("initial")
    place_tether(team, plan, final[0], configuration=i, stage="initial", p_GR_goal=p_GR_des)
    halted = team.halted
    new = _consult(team, replan)
    if new is not None or halted:
        return new if new is not None else plan, False
    tether = plan.tethers[final[0]]
    stage("correction")
    chain = tether_chain(tether, roster)
    closed_loop(team, i, p_GR_des, connectivity_point=tether.connectivity_point, chain=chain)
    integrity = team.params.integrity
    if monitor is not None and integrity is not None:
        lost = check_lost(team, monitor, integrity)
        if lost:
            stage("recovery")
            remaining = recover(team, monitor, lost, integrity)
            if len(remaining) < len(lost):  # some came back: Algorithm 1 again
                stage("correction")
                closed_loop(team, i, p_GR_des, connectivity_point=tether.connectivity_point,
                            chain=chain)  # fmt: skip
            team.log.abandoned.extend(m for m in remaining if m not in team.log.abandoned)
    bounds = robot_bounds(team)
    team.log.configuration(i).bound95 = bounds.tolist()
    if integrity is not None:
        # Robots the closed loop cannot vouch for: goal not within tolerance at 95 %.
        off = np.hypot(*(team.belief.p_GM[roster.robots] - p_GR_des).T) + bounds
        pairs = [(int(m), float(o)) for m, o in zip(roster.robots, off, strict=True)]
        far = [(m, o) for m, o in pairs if o > integrity.goal_tolerance]
        if far:
            names = ", ".join(f"{roster.name(m)} {o:.0f} mm" for m, o in far)
            team.log.events.append(Event("goal_not_reached", i, "correction",
                                         tuple(m for m, _ in far),
                                         f"estimated error + 95 % bound: {names}"))  # fmt: skip
    return _consult(team, replan), True


def run_tether_strategy(
    io: SwarmIO,
    plan: Plan,
    *,
    motion: MotionModel,
    sensing: SensingModel,
    params: ControllerParams | None = None,
    on_checkpoint: Callable[[Checkpoint], None] | None = None,
    initial_belief: Belief | None = None,
    replan: Replanner | None = None,
    face_first: bool = True,
    observer: RunObserver | None = None,
) -> RunLog:
    """Execute ``plan`` through ``io`` with the three-stage tether strategy (IV.B).

    Parameters
    ----------
    io : SwarmIO
        The robots (simulated or real); the controller's only source of facts.
    plan : Plan
        Tethers, allocations and sensor paths for ``C_1..C_nc`` (planned on the known world,
        which is also the map the estimator uses).
    motion, sensing : MotionModel, SensingModel
        The models; their noise parameters are known to the team (belief covariances).
    params : ControllerParams, optional
    on_checkpoint : callable, optional
        Receives every :class:`Checkpoint` (the experiment layer reads the truth there).
    initial_belief : Belief, optional
        What the team knows at ``t = 0``; default ``Belief.exact(initial_poses(C_0))``.
    replan : Replanner, optional
        Consulted on failed switches, revealed obstacles and lost members (IV.C); without
        it the events are only recorded. With it, a revealed obstacle or a lost member halts
        the tether placement under way (:data:`HALT_EVENTS`) before the re-planner is
        consulted. :class:`tetherswarm.control.replanning.TetherReplanner` is the paper's.
    face_first : bool
        Robots that must turn more than ``PRE_TURN_MIN`` for their initial motion turn in
        place first and the team is re-localized before they drive (the turn error of the
        calibrated noise grows with the turn; a heading error becomes a lateral error of the
        whole leg). False: the paper's open-loop initial motion, one command per robot.
    observer : RunObserver, optional
        Told what every command is for before it is sent
        (:class:`~tetherswarm.interface.observer.Tags`: stage, configuration, connectivity
        point and the chain the team keeps); the experiment layer labels its logs with it.

    Returns
    -------
    RunLog

    Raises
    ------
    RunAborted
        The re-planner found no way on; ``exc.partial`` is the :class:`RunLog` so far.
    """
    params = params if params is not None else ControllerParams()
    roster = io.roster
    configurations = plan.configurations
    if plan.sensor_paths.shape[0] != roster.n_sensors:
        raise ValueError(
            f"plan has {plan.sensor_paths.shape[0]} sensors, the roster {roster.n_sensors}"
        )
    belief = (
        initial_belief
        if initial_belief is not None
        else Belief.exact(initial_poses(configurations[0], roster))
    )
    log = RunLog("tether")
    team = Team(io, belief, motion, sensing, params, log, plan.world, on_checkpoint,
                face_first=face_first)  # fmt: skip
    if observer is not None:
        team.observer = observer
    if params.integrity is not None:
        team.on_estimate = IntegrityMonitor(team)
    i = 1
    replans = 0
    try:
        while i < len(configurations):
            allowed = replan if replans < MAX_REPLANS_PER_CONFIGURATION else None
            team.halt_on = HALT_EVENTS if allowed is not None else frozenset()
            new, done = _configuration(team, plan, configurations, i, allowed)
            if new is not None:
                plan = new
                team.world = new.world
            if done:
                i += 1
                replans = 0
            else:
                replans += 1
    except RunAborted as exc:
        # The run cannot continue (IV.C): keep what was done for the caller to write.
        log.sensors_used = len(team.served)
        log.belief = team.belief
        if exc.partial is None:
            exc.partial = log
        raise
    log.sensors_used = len(team.served)
    log.belief = team.belief
    return log
