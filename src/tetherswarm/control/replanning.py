"""Online swarm-motion re-planning (paper III.C, IV.C): the controller's re-planning hook.

The controller (:func:`~tetherswarm.control.controller.run_tether_strategy`) consults a
re-planner whenever its robots report something the plan did not foresee. This module's
:class:`TetherReplanner` handles the paper's cases from the team's own knowledge only (its
belief, the robots' reports, the known map grown by what they revealed):

**Unknown obstacles** (``"obstacle_revealed"``: a member touched an obstacle, or one cut a
tether link it was commanded with). The controller halts the placement under way; the
revealed polygon is added to the map as a known obstacle; members standing closer than
:attr:`ReplanParams.clearance` to an obstacle back away from it (a leg that starts against a
face runs along it and stops at the first drift into it); and the remaining tethers are
re-planned (:func:`replan_tethers`) from where the team believes it is, with at least that
clearance, in the paper's order of preference (IV.C):

1. ``"new_tethers"``: new shortest tethers (and connectivity points) for the remaining
   configurations, formed by the sensors the current plan already uses for them;
2. ``"redundant_sensors"``: the same, bringing in the redundant (unallocated) sensors;
3. ``"respaced"``: re-spacing the sensors along the tethers. Re-spacing is needed precisely
   when the sensors at hand are too few for the new, longer tethers, so it *widens* the node
   spacing ``z_max / sf`` (a smaller safety factor ``sf``, from
   :attr:`ReplanParams.safety_factors`, one for all remaining configurations), trading
   localization accuracy and link margin for feasibility; ``sf`` never goes below
   ``min(safety_factors)`` (1.25 by default: links keep 20 % of ``z_max`` in reserve). A
   *larger* ``sf`` (tighter spacing) would need more sensors, never fewer, so it is no remedy.

The re-plan restarts ``C_i`` when the event came before its closed-loop stage (the swarm's
current believed configuration stands in for ``C_{i-1}``), and takes over at ``C_{i+1}``
after it.

**Lost sensors** (``"member_lost"``: a member did not respond to a command): the same
re-planning without them; the planner switches connectivity points where that is what makes
the plan feasible. A lost swarm robot needs no new tethers: the plan is kept (and the
controller restarts the placement it halted).

**Failed connectivity switch** (``"failed_switch"``: after the tether-motion stage no member
measures the new connectivity point). The stages module has already run the first remedy
of IV.C, sensor correction against the stationary swarm. If that did not recover the
connectivity point, :func:`search_connectivity_point` drives the tether's first sensor along
an expanding spiral around the point's map position (bounded effort), until it measures the
point or comes back within range of the team (and is localized again), then back to its node.
If the search fails, a ``"switch_failed"`` event is recorded, the sensor is treated as
stranded (its belief is no longer trusted) and the plan is redone without it (without the
connectivity point as well once a switch to it failed twice); if no such plan exists the
current plan is kept (the sensor is unlocated, not lost).

When a revealed obstacle or a lost sensor leaves no remedy, the re-planner records a
``"replan_failed"`` event and raises :class:`~tetherswarm.errors.RunAborted` with the reason;
the controller hands what was done up to then to its caller (``exc.partial``).

Every action is recorded in the run log as an :class:`~tetherswarm.control.log.Event`
(what: ``kind``; when: ``configuration`` and ``stage``; what was done: ``detail``; outcome:
``recovered``). Nothing here reads the truth: positions are beliefs, facts are reports.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from tetherswarm.control.log import Event
from tetherswarm.control.stages import (
    MIN_MOVE,
    Tags,
    Team,
    move_round,
    step_length,
    tether_chain,
)
from tetherswarm.errors import InfeasibleError, RunAborted
from tetherswarm.interface.swarm_io import HOME, Measurements
from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import Plan, PlannerParams, Tether
from tetherswarm.world import HOME_BASE_ID, Obstacle, World

FloatArray = NDArray[np.float64]

#: Remedies of IV.C for a re-plan, in the paper's order of preference.
REMEDIES = ("new_tethers", "redundant_sensors", "respaced")

#: How far outside a known obstacle a believed position inside it is moved before planning
#: [mm] (a member that stopped at contact may be believed a little inside).
_PUSH_OUT = 2.0


@dataclass(frozen=True)
class ReplanParams:
    """Settings of online re-planning (paper IV.C).

    Parameters
    ----------
    safety_factors : tuple of float
        Safety factors tried, in order, by the re-spacing remedy (only those below the
        plan's own ``sf``): node spacing ``z_max / sf`` widens step by step.
    search_rings : tuple of float
        Radii of the rings of the landmark search around the connectivity point, as
        multiples of ``z_max``, visited innermost first.
    search_chord : float
        Largest distance between consecutive points of a ring, as a multiple of ``z_max``.
    max_search_points : int
        At most this many pattern points are visited (bounded effort).
    max_return_steps : int
        Steps allowed to bring the sensor back to its node once the point is found.
    respace : bool
        Allow the re-spacing remedy.
    clearance : float
        Least clearance [mm] of re-planned tethers and sensor legs from obstacles (the plan's
        own if larger). Obstacles are revealed where members meet them, and the calibrated
        motion noise (several mm per 100 mm driven) makes a sensor that rounds a corner
        with the planner's default 10 mm clip it and stop there.
    """

    safety_factors: tuple[float, ...] = (1.6, 1.4, 1.25)
    search_rings: tuple[float, ...] = (0.5, 1.0, 1.5)
    search_chord: float = 0.75
    max_search_points: int = 24
    max_return_steps: int = 6
    respace: bool = True
    clearance: float = 30.0

    def __post_init__(self) -> None:
        if any(not sf > 1.0 for sf in self.safety_factors):
            raise ValueError(
                f"ReplanParams.safety_factors: must all be > 1, got {self.safety_factors}"
            )
        if any(not r > 0.0 for r in self.search_rings):
            raise ValueError("ReplanParams.search_rings: must all be > 0")
        if not self.search_chord > 0.0:
            raise ValueError("ReplanParams.search_chord: must be > 0")
        if not self.clearance >= 0.0:
            raise ValueError(f"ReplanParams.clearance: must be >= 0, got {self.clearance}")
        if self.max_search_points < 0 or self.max_return_steps < 1:
            raise ValueError(
                "ReplanParams: max_search_points must be >= 0 and max_return_steps >= 1"
            )


@dataclass(frozen=True, eq=False)
class Replan:
    """A successful re-plan and how it was obtained.

    Parameters
    ----------
    plan : Plan
        Tethers for ``C_first .. C_nc`` from the team's current state.
    remedy : {"new_tethers", "redundant_sensors", "respaced"}
        The first remedy of IV.C that gave a feasible plan.
    safety_factor : float
        ``sf`` of the plan.
    available : tuple of int
        Sensors (0-based) the planner could use.
    attempts : tuple of str
        Why the remedies tried before it were infeasible.
    """

    plan: Plan
    remedy: str
    safety_factor: float
    available: tuple[int, ...]
    attempts: tuple[str, ...] = ()

    def describe(self) -> str:
        """One line: remedy, configurations, connectivity sequence, sensors used."""
        finals = [t for t in self.plan.tethers if t.kind == "final"]
        seq = ", ".join(f"C{t.configuration}:{t.connectivity_point}({t.n_nodes})" for t in finals)
        used = sorted({s for t in self.plan.tethers for s in t.sensors})
        names = " ".join(f"S{s + 1}" for s in used)
        return (
            f"{self.remedy.replace('_', ' ')} (sf {self.safety_factor:g}): {seq}; sensors {names}"
        )


def push_outside(world: World, p: ArrayLike, margin: float = _PUSH_OUT) -> FloatArray:
    """Move points that lie inside a known obstacle just outside it.

    Parameters
    ----------
    world : World
        Only its known obstacles count.
    p : (n, 2) array_like
        Points [mm].
    margin : float
        Distance beyond the obstacle boundary [mm].

    Returns
    -------
    (n, 2) ndarray
        The points, those inside an obstacle replaced by the nearest boundary point moved
        ``margin`` further out.

    >>> w = World.create((-10, -10, 10, 10), obstacles=(Obstacle(
    ...     np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])),))
    >>> push_outside(w, [[1.0, 2.0], [-5.0, 0.0]], margin=1.0).tolist()
    [[-1.0, 2.0], [-5.0, 0.0]]
    """
    pts = np.array(p, dtype=float).reshape(-1, 2)
    region = world.region(known_only=True)
    inside = region.contains_interior(pts)
    if not inside.any():
        return pts
    boundary = region.geometry.boundary
    for k in np.flatnonzero(inside):
        q = shapely.Point(pts[k])
        b = np.asarray(shapely.get_coordinates(shapely.shortest_line(q, boundary))[1], float)
        d = b - pts[k]
        n = float(np.hypot(*d))
        out = d / n if n > 0 else np.array([1.0, 0.0])
        cand = b + margin * out
        if region.contains_interior(cand[None])[0]:  # a thin gap: go back the other way
            cand = b - margin * out
        pts[k] = cand
    return pts


def back_off_targets(world: World, p: ArrayLike, clearance: float) -> FloatArray:
    """Where members standing closer than ``clearance`` to a known obstacle should back off to.

    Parameters
    ----------
    world : World
        Known obstacles only.
    p : (n, 2) array_like
        Believed positions [mm].
    clearance : float
        Distance to keep from obstacles [mm].

    Returns
    -------
    (n, 2) ndarray
        ``p`` with every point nearer than ``clearance`` to an obstacle (or inside one) moved
        along the outward normal of the nearest boundary point to ``clearance`` from it.

    >>> w = World.create((-10, -10, 10, 10), obstacles=(Obstacle(
    ...     np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])),))
    >>> back_off_targets(w, [[-0.5, 2.0], [-5.0, 0.0]], 2.0).tolist()
    [[-2.0, 2.0], [-5.0, 0.0]]
    """
    pts = push_outside(world, p)
    region = world.region(known_only=True)
    if region.is_empty or not clearance > 0.0:
        return pts
    geom = region.geometry
    dist = shapely.distance(geom, shapely.points(pts))
    for k in np.flatnonzero(dist < clearance):
        line = shapely.shortest_line(geom, shapely.Point(pts[k]))
        b = np.asarray(shapely.get_coordinates(line)[0])
        d = pts[k] - b
        n = float(np.hypot(*d))
        if n <= 0.0:
            continue
        cand = b + clearance * d / n
        if not region.contains_interior(cand[None])[0]:
            pts[k] = cand
    return pts


def replan_tethers(
    world: World,
    configurations: Sequence[SwarmConfiguration],
    params: PlannerParams,
    *,
    first_configuration: int,
    initial_connectivity: str,
    sensor_start: ArrayLike,
    serving: Sequence[int],
    alive: Sequence[int],
    replan_params: ReplanParams | None = None,
    excluded_points: Sequence[str] = (),
) -> Replan:
    """Re-plan the remaining tethers, trying the remedies of IV.C in order.

    Parameters
    ----------
    world : World
        The known world as the team now knows it (revealed obstacles included).
    configurations : sequence of SwarmConfiguration
        ``C_0 .. C_nc``; ``C_{first-1}`` should be where the swarm is now.
    params : PlannerParams
        The current plan's parameters.
    first_configuration : int
        Re-plan ``C_first .. C_nc``.
    initial_connectivity : str
        Connectivity point the swarm is connected to at ``C_{first-1}``.
    sensor_start : (n_S, 2) array_like
        Where the team believes every sensor is [mm].
    serving : sequence of int
        Sensors (0-based) on the current plan's remaining tethers, still usable (remedy 1).
    alive : sequence of int
        All usable sensors (remedy 2 and 3).
    replan_params : ReplanParams, optional
    excluded_points : sequence of str
        Connectivity points not to use (kept in the returned plan's world for localization).

    Returns
    -------
    Replan

    Raises
    ------
    InfeasibleError
        No remedy gives a feasible plan; the message lists why each attempt failed.
    """
    rp = replan_params if replan_params is not None else ReplanParams()
    excluded = set(excluded_points) - {HOME_BASE_ID}
    plan_world = World(
        bounds=world.bounds,
        landmarks=tuple(lm for lm in world.landmarks if lm.id not in excluded),
        obstacles=world.obstacles,
    )
    if initial_connectivity in excluded:
        # The swarm is connected to an excluded point: the planner still needs it as the start.
        plan_world = world
    start = push_outside(world, sensor_start)
    serving_t = tuple(sorted(set(serving) & set(alive)))
    alive_t = tuple(sorted(set(alive)))
    attempts_plan: list[tuple[str, tuple[int, ...], float]] = []
    if serving_t:
        attempts_plan.append(("new_tethers", serving_t, params.safety_factor))
    if alive_t != serving_t or not serving_t:
        attempts_plan.append(("redundant_sensors", alive_t, params.safety_factor))
    if rp.respace:
        for sf in rp.safety_factors:
            if sf < params.safety_factor:
                attempts_plan.append(("respaced", alive_t, sf))
    failures: list[str] = []
    for remedy, available, sf in attempts_plan:
        label = f"{remedy.replace('_', ' ')} with {len(available)} sensor(s) at sf {sf:g}"
        if not available:
            failures.append(f"{label}: no sensors")
            continue
        p = replace(params, safety_factor=sf, clearance=max(params.clearance, rp.clearance))
        try:
            plan = plan_tethers(
                plan_world,
                configurations,
                p,
                sensor_start=start,
                available=available,
                first_configuration=first_configuration,
                initial_connectivity=initial_connectivity,
            )
        except InfeasibleError as exc:
            failures.append(f"{label}: {exc}")
            continue
        if plan_world is not world:
            plan = replace(plan, world=world)
        return Replan(plan, remedy, sf, available, tuple(failures))
    raise InfeasibleError("; ".join(failures) if failures else "nothing to try")


# --- landmark search (IV.C (ii)) -------------------------------------------------------------
def search_pattern(
    p_GL: ArrayLike,
    p_GN: ArrayLike,
    sensing_range: float,
    params: ReplanParams | None = None,
    world: World | None = None,
) -> FloatArray:
    """Points of the expanding search for a connectivity point (IV.C (ii)).

    Rings of radius ``search_rings * z_max`` around the point's map position ``p_GL``,
    innermost first, each with points at most ``search_chord * z_max`` apart, visited in one
    sense of rotation, each ring starting where the last one ended and the first at the
    direction of the node ``p_GN`` the sensor should stand on: an expanding spiral, so the
    searching sensor never turns by much (its turn error grows with the turn). Points inside
    known obstacles, outside the bounds, or without line of sight to ``p_GL`` are left out. A
    sensor whose belief is off by ``e`` stands at ``q + e`` when it believes it is at ``q``:
    some point of the ring of radius ``rho`` brings it within range as long as
    ``|e| < z_max + rho`` (up to the chord).

    Returns
    -------
    (m, 2) ndarray
        Pattern points in visiting order [mm].

    >>> pts = search_pattern([0.0, 0.0], [100.0, 0.0], 200.0, ReplanParams(search_rings=(0.5,)))
    >>> len(pts), pts[0].round(6).tolist()
    (5, [100.0, 0.0])
    """
    rp = params if params is not None else ReplanParams()
    c = np.asarray(p_GL, dtype=float)
    u = np.asarray(p_GN, dtype=float) - c
    phi = float(np.arctan2(u[1], u[0])) if np.hypot(*u) > 0 else 0.0
    out: list[FloatArray] = []
    for ring in rp.search_rings:
        rho = ring * sensing_range
        n = max(4, int(np.ceil(2.0 * np.pi * rho / (rp.search_chord * sensing_range))))
        step = 2.0 * np.pi / n
        for _ in range(n):
            out.append(c + rho * np.array([np.cos(phi), np.sin(phi)]))
            phi += step
        phi -= step  # the next ring starts beside the last point of this one
    pts = np.array(out, dtype=float).reshape(-1, 2)
    if world is not None and len(pts):
        xmin, ymin, xmax, ymax = world.bounds
        ok = (pts[:, 0] >= xmin) & (pts[:, 0] <= xmax) & (pts[:, 1] >= ymin) & (pts[:, 1] <= ymax)
        region = world.region(known_only=True)
        ok &= ~region.contains_interior(pts)
        ok &= region.line_of_sight(pts, np.broadcast_to(c, pts.shape))
        pts = pts[ok]
    return pts


def member_sees_point(measurements: Measurements, member: int, cp: str, world: World) -> bool:
    """Whether ``member`` has a reading of connectivity point ``cp`` (either way for L0)."""
    if cp == HOME_BASE_ID:
        return bool(
            np.any((measurements.observer == member) & (measurements.target == HOME))
            | np.any((measurements.observer == HOME) & (measurements.target == member))
        )
    k = world.landmark_index(cp)
    return bool(np.any((measurements.lm_observer == member) & (measurements.lm_index == k)))


@dataclass(frozen=True)
class SearchOutcome:
    """Result of :func:`search_connectivity_point`.

    Parameters
    ----------
    found : bool
        The sensor measured the connectivity point at some pattern point.
    on_node : bool
        It measures the point from (near) its node at the end.
    points_visited : int
        Pattern points driven to.
    moves : int
        ``execute`` calls used.
    ring : float or None
        Radius [mm] of the ring of the pattern point where the search ended.
    relocated : bool
        The search ended because the sensor came within range of the team (and was
        localized again) rather than of the connectivity point; it then made for its node.
    """

    found: bool
    on_node: bool
    points_visited: int
    moves: int
    ring: float | None = None
    relocated: bool = False


def _drive(team: Team, member: int, goal: FloatArray, tags: Tags, max_step: float,
           max_moves: int) -> int:  # fmt: skip
    """Drive ``member`` to ``goal`` (as it believes) in steps; return the moves used."""
    moves = 0
    while moves < max_moves:
        if float(np.hypot(*(team.belief.p_GM[member] - goal))) <= MIN_MOVE:
            break
        executed = move_round(team, {member: goal}, predecessor={}, tags=tags, max_step=max_step)
        moves += 1
        if executed is None or (len(executed.failed) and executed.failed.any()):
            break
        if executed.contact.any():
            break
    return moves


def search_connectivity_point(
    team: Team,
    tether: Tether,
    *,
    configuration: int,
    spacing: float,
    params: ReplanParams | None = None,
) -> SearchOutcome:
    """Search for the connectivity point of ``tether`` with its first sensor (IV.C (ii)).

    The rest of the team stands still (it is the sensor's temporary base whenever the sensor
    comes within range of it). The first sensor drives, from what it believes, to the points
    of :func:`search_pattern` in turn, localizing the team after each; once it measures the
    connectivity point it is localized against it and driven back to its node (at most
    ``max_return_steps`` steps of :func:`~tetherswarm.control.stages.step_length` for the
    tether's node ``spacing`` [mm]). Uses only the team's belief and readings.
    """
    rp = params if params is not None else ReplanParams()
    assert team.world is not None
    world = team.world
    member = team.roster.sensor_member(tether.sensors[0])
    cp = tether.connectivity_point
    z = team.sensing.sensing_range
    max_step = step_length(z, spacing)
    tags = Tags("search", configuration, cp, tether_chain(tether, team.roster))
    pattern = search_pattern(tether.p_GL, tether.p_GN[0], z, rp, world)[: rp.max_search_points]
    moves = 0
    visited = 0
    found_ring: float | None = None
    relocated = False
    for q in pattern:
        moves += _drive(team, member, q, tags, max_step, max_moves=8)
        visited += 1
        _, measurements = team.localize()
        if member in team.lost:
            break
        if member_sees_point(measurements, member, cp, world):
            found_ring = float(np.hypot(*(q - tether.p_GL)))
            break
        if _has_reading(measurements, member):
            # Back within range of the team: localized again, it knows where its node is.
            found_ring = float(np.hypot(*(q - tether.p_GL)))
            relocated = True
            break
    if found_ring is None:
        return SearchOutcome(False, False, visited, moves)
    on_node = False
    for _ in range(rp.max_return_steps):
        moves += _drive(team, member, tether.p_GN[0], tags, max_step, max_moves=1)
        _, measurements = team.localize()
        near = float(np.hypot(*(team.belief.p_GM[member] - tether.p_GN[0]))) <= max(3.0, 0.1 * z)
        if near and member_sees_point(measurements, member, cp, world):
            on_node = True
            break
    return SearchOutcome(not relocated or on_node, on_node, visited, moves, found_ring, relocated)


def _has_reading(measurements: Measurements, member: int) -> bool:
    """Whether ``member`` takes part in any inter-member reading."""
    return bool(np.any(measurements.observer == member) or np.any(measurements.target == member))


# --- the hook ----------------------------------------------------------------------------------
@dataclass
class TetherReplanner:
    """The controller's re-planning strategy (its ``replan`` hook), paper IV.C.

    Parameters
    ----------
    plan : Plan
        The plan the controller starts with; replaced by every re-plan this returns.
    params : ReplanParams, optional

    Attributes
    ----------
    replans : list of Replan
        Re-plans returned to the controller, in order.
    searches : list of SearchOutcome
        Landmark searches run.
    stranded : set of int
        Members whose belief is no longer trusted (a failed search): never allocated again.
    excluded : set of str
        Connectivity points no longer used (switches to them failed twice).
    """

    plan: Plan
    params: ReplanParams = field(default_factory=ReplanParams)
    replans: list[Replan] = field(default_factory=list)
    searches: list[SearchOutcome] = field(default_factory=list)
    stranded: set[int] = field(default_factory=set)
    excluded: set[str] = field(default_factory=set)
    _n_revealed: int = 0
    _switch_failures: dict[str, int] = field(default_factory=dict)

    def __call__(self, event: Event, team: Team, /) -> Plan | None:
        """Handle ``event`` (see the module notes); return a new plan or None."""
        if event.kind == "failed_switch":
            return self._failed_switch(event, team)
        if event.kind == "member_lost":
            sensors = set(team.roster.sensors.tolist())
            if not any(m in sensors for m in event.members):
                team.record(Event("no_replan", event.configuration, event.stage, event.members,
                                  "a swarm robot stopped responding: the tethers do not "
                                  "depend on it, the plan is kept"))  # fmt: skip
                return None  # the controller restarts the halted placement on the same plan
        if event.kind in ("member_lost", "obstacle_revealed"):
            return self._replan(event, team, why=event.kind)
        return None

    # --- failed switch ---------------------------------------------------------------------
    def _failed_switch(self, event: Event, team: Team) -> Plan | None:
        if event.recovered:
            return None  # sensor correction (IV.C (i)) recovered it; the event says so
        i = event.configuration
        tether = self._intermediate(i)
        if tether is None or not tether.sensors:
            return None
        outcome = search_connectivity_point(
            team, tether, configuration=i, spacing=self.plan.params.spacing, params=self.params
        )
        self.searches.append(outcome)
        member = team.roster.sensor_member(tether.sensors[0])
        name = team.roster.name(member)
        cp = tether.connectivity_point
        if outcome.on_node:
            how = (
                f"came within range of the team at the pattern point on the ring of radius "
                f"{outcome.ring:.0f} mm, was localized again and returned to its node"
                if outcome.relocated
                else f"found it at the pattern point on the ring of radius {outcome.ring:.0f} mm "
                "and returned to its node"
            )
            team.record(Event(
                "landmark_search", i, event.stage, (member,),
                f"{name} searched for {cp}: {how} after {outcome.points_visited} point(s), "
                f"{outcome.moves} move(s); connectivity recovered",
                recovered=True,
            ))  # fmt: skip
            return None
        what = (
            f"found {cp} but could not get back to its node"
            if outcome.found
            else f"did not find {cp} in {outcome.points_visited} point(s), {outcome.moves} move(s)"
        )
        team.record(Event("switch_failed", i, event.stage, (member,),
                          f"{name} searched for {cp} and {what}; {name} is stranded and the "
                          "plan is redone without it", recovered=False))  # fmt: skip
        self.stranded.add(member)
        self._switch_failures[cp] = self._switch_failures.get(cp, 0) + 1
        if self._switch_failures[cp] >= 2:
            self.excluded.add(cp)
        new = self._replan(event, team, why="failed_switch", fatal=False)
        if new is None:
            # No plan without it: the sensor is not lost, only unlocated; keep the plan.
            self.stranded.discard(member)
            self.excluded.discard(cp)
        return new

    def _intermediate(self, i: int) -> Tether | None:
        for t in self.plan.tether_indices(i):
            if self.plan.tethers[t].kind == "intermediate":
                return self.plan.tethers[t]
        return None

    # --- re-planning -----------------------------------------------------------------------
    def _replan(self, event: Event, team: Team, *, why: str, fatal: bool = True) -> Plan | None:
        """Re-plan from the team's state; on no remedy abort the run (``fatal``) or keep it."""
        roster = team.roster
        configs = list(self.plan.configurations)
        n_c = len(configs) - 1
        i = event.configuration
        # Before C_i's closed-loop stage a re-plan restarts C_i; after it, it takes over at
        # C_{i+1} (the controller's contract).
        first = i + 1 if event.stage == "correction" else i
        world = self._world(team)
        if first > n_c or first < 1:
            self.plan = replace(self.plan, world=world)
            return None
        self._back_off(team, world, i)
        connected = self._connected_to(team, first - 1)
        p_GR = team.belief.p_GM[roster.robots]
        theta = float(configs[first - 1].X_GC[2])
        configs[first - 1] = SwarmConfiguration.from_global(p_GR, theta)
        lost = set(team.lost) | self.stranded
        alive = [k for k in range(roster.n_sensors) if roster.sensor_member(k) not in lost]
        serving = {s for t in self.plan.tethers if t.configuration >= first for s in t.sensors}
        try:
            result = replan_tethers(
                world,
                configs,
                self.plan.params,
                first_configuration=first,
                initial_connectivity=connected,
                sensor_start=team.belief.p_GM[roster.sensors],
                serving=sorted(serving),
                alive=alive,
                replan_params=self.params,
                excluded_points=sorted(self.excluded),
            )
        except InfeasibleError as exc:
            message = (
                f"configuration C{i}: re-planning after {why.replace('_', ' ')} failed: "
                f"{len(alive)} usable sensor(s); {exc}"
            )
            detail = message if fatal else message + "; the current plan is kept"
            team.record(Event("replan_failed", i, event.stage, event.members, detail,
                              recovered=False))  # fmt: skip
            if not fatal:
                return None
            raise RunAborted(message) from exc
        self.plan = result.plan
        self.replans.append(result)
        team.record(Event("replan", i, event.stage, event.members,
                          f"after {why.replace('_', ' ')}: C{first}..C{n_c} re-planned with "
                          + result.describe(), recovered=True))  # fmt: skip
        return result.plan

    def _back_off(self, team: Team, world: World, i: int) -> None:
        """Members nearer than the re-planning clearance to an obstacle back away from it.

        A member that stopped at contact stands against the obstacle; a leg that starts
        there runs along its face and stops again at the first drift into it.
        """
        members = [m for m in range(1, team.roster.n_members) if m not in team.lost]
        p = team.belief.p_GM[members]
        goals = back_off_targets(world, p, self.params.clearance + _PUSH_OUT)
        moves = {m: goals[k] for k, m in enumerate(members) if np.hypot(*(goals[k] - p[k])) > 0.5}
        if moves:
            move_round(team, moves, predecessor={}, tags=Tags("replan", i))
            team.localize()

    def _world(self, team: Team) -> World:
        """Return the plan's world with the obstacles the robots revealed since (as known)."""
        world = self.plan.world
        new = team.revealed[self._n_revealed :]
        self._n_revealed = len(team.revealed)
        if not new:
            return world
        start = sum(1 for o in world.obstacles if o.name.startswith("revealed"))
        extra = tuple(
            Obstacle(np.asarray(v, dtype=float), True, f"revealed{start + k + 1}")
            for k, v in enumerate(new)
        )
        return world.with_obstacles(extra)

    @staticmethod
    def _connected_to(team: Team, index: int) -> str:
        """Return the connectivity point of the final tether the swarm used at ``C_index``."""
        if index < 1:
            return HOME_BASE_ID
        for rec in team.log.configurations:
            if rec.index == index and rec.connectivity_point is not None:
                return rec.connectivity_point
        return HOME_BASE_ID
