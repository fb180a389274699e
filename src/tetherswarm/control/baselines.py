"""The two strategies the tether strategy is compared with (paper VI), on the same machinery.

- :func:`run_open_loop`: dead reckoning only; no tether, no localization (docs/ARCHITECTURE.md,
  "Open-loop baseline"). The sensors stay at the origin.
- :func:`run_static`: sensors ride with the swarm and are dropped every ``z_max / sf`` along
  the path its centroid travels from L0, and never move again; the tether is the chain of
  dropped sensors back to L0; Algorithm 1 as in the tether strategy (paper VI.A;
  docs/ARCHITECTURE.md, "Static-sensor baseline").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from tetherswarm.control.controller import initial_poses
from tetherswarm.control.log import Checkpoint, Event, PlacementRecord, RunLog
from tetherswarm.control.params import ControllerParams
from tetherswarm.control.stages import (
    Tags,
    Team,
    chain_predecessors,
    closed_loop,
    face_goals,
    move_round,
)
from tetherswarm.estimation.belief import Belief
from tetherswarm.interface.observer import RunObserver
from tetherswarm.interface.swarm_io import SwarmIO
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel
from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.planning.types import PlannerParams
from tetherswarm.world import HOME_BASE_ID, World

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def run_open_loop(
    io: SwarmIO,
    configurations: Sequence[SwarmConfiguration],
    *,
    motion: MotionModel,
    on_checkpoint: Callable[[Checkpoint], None] | None = None,
    initial_belief: Belief | None = None,
    world: World | None = None,
    observer: RunObserver | None = None,
) -> RunLog:
    """Open-loop swarm motion: one turn-then-straight command per robot per configuration.

    Each command goes from the robot's dead-reckoned belief to its desired position in
    ``C_i``; nothing is ever sensed. With the known ``world`` a robot whose straight leg
    would pass too close to a known obstacle drives the shortest route instead (leg by leg,
    :func:`~tetherswarm.control.stages.move_round`), on dead reckoning alone. A
    ``"initial"`` checkpoint (``e_m_hat`` None) follows every configuration. ``observer``
    is told what every command is for (as in
    :func:`~tetherswarm.control.controller.run_tether_strategy`).
    """
    configs = tuple(configurations)
    roster = io.roster
    belief = (
        initial_belief
        if initial_belief is not None
        else Belief.exact(initial_poses(configs[0], roster))
    )
    log = RunLog("open-loop")
    team = Team(io, belief, motion, SensingModel(), ControllerParams(), log, world, on_checkpoint,
                face_waypoints=False)  # fmt: skip
    if observer is not None:
        team.observer = observer
    robots = roster.robots
    for i in range(1, len(configs)):
        p_GR_des = configs[i].p_GR
        goals = {int(m): p_GR_des[k] for k, m in enumerate(robots)}
        move_round(team, goals, predecessor={}, tags=Tags("initial", i))
        rec = log.configuration(i)
        rec.X_GR_est = team.belief.X_GM[robots].copy()
        team.checkpoint(Checkpoint(i, "initial", 0, rec.X_GR_est.copy(), None))
    log.belief = team.belief
    return log


def static_drop_points(
    configurations: Sequence[SwarmConfiguration], spacing: float
) -> tuple[FloatArray, IntArray]:
    """Where the static strategy drops its sensors: every ``spacing`` along the travelled path.

    The path is the polyline the sensors travel with the swarm: from L0 (where they start)
    through the centroids of ``C_1..C_nc``.

    Returns
    -------
    p_GD : (n_D, 2) ndarray
        Drop points [mm], at arc lengths ``spacing, 2 spacing, ...`` from L0.
    segment : (n_D,) int ndarray
        The configuration ``i`` during whose initial motion each is dropped (it lies on the
        leg from the centroid of ``C_{i-1}`` to that of ``C_i``).

    >>> from tetherswarm.models.swarm import SwarmConfiguration
    >>> cs = [SwarmConfiguration(np.array([x, 0.0, 0.0]), np.zeros((1, 2))) for x in (0, 250, 420)]
    >>> p, seg = static_drop_points(cs, 100.0)
    >>> p[:, 0].tolist(), seg.tolist()
    ([100.0, 200.0, 300.0, 400.0], [1, 1, 2, 2])
    """
    if not spacing > 0.0:
        raise ValueError(f"spacing: must be > 0, got {spacing}")
    pts = np.vstack([np.zeros((1, 2))] + [c.centroid[None] for c in configurations[1:]])
    seg_len = np.hypot(*np.diff(pts, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    n = int(np.floor(cum[-1] / spacing + 1e-9))
    s = spacing * np.arange(1, n + 1)
    seg = np.searchsorted(cum, s - 1e-9, side="left")  # leg index + 1 = configuration
    seg = np.clip(seg, 1, len(pts) - 1)
    a, b = pts[seg - 1], pts[seg]
    frac = np.where(seg_len[seg - 1] > 0, (s - cum[seg - 1]) / np.where(seg_len[seg - 1] > 0,
                    seg_len[seg - 1], 1.0), 0.0)  # fmt: skip
    return a + frac[:, None] * (b - a), seg.astype(np.int64)


def run_static(
    io: SwarmIO,
    configurations: Sequence[SwarmConfiguration],
    world: World,
    *,
    motion: MotionModel,
    sensing: SensingModel,
    planner: PlannerParams,
    params: ControllerParams | None = None,
    on_checkpoint: Callable[[Checkpoint], None] | None = None,
    initial_belief: Belief | None = None,
    face_first: bool = True,
    observer: RunObserver | None = None,
) -> RunLog:
    """Static-sensor tethers (paper VI.A) with closed-loop corrections (Algorithm 1).

    All sensors start at L0 and ride at the swarm centroid; during the initial motion to
    ``C_i`` every drop point of :func:`static_drop_points` on the leg to ``C_i`` takes the
    next rider, whose move there is guarded against its predecessor (the previous dropped
    sensor, or the home base) with the planned distance, when ``params.sensor_feedback``.
    Dropped sensors never move again. Needs as many sensors as drop points; with fewer, the
    last drop points stay empty and a ``"sensors_exhausted"`` event is recorded. Members turn
    first and are re-localized before driving as in the tether strategy (``face_first`` for
    the robots, ``params.sensor_feedback`` for the sensors). ``observer`` is told what every
    command is for (as in :func:`~tetherswarm.control.controller.run_tether_strategy`).
    """
    params = params if params is not None else ControllerParams()
    configs = tuple(configurations)
    roster = io.roster
    belief = (
        initial_belief
        if initial_belief is not None
        else Belief.exact(initial_poses(configs[0], roster))
    )
    log = RunLog("static")
    team = Team(io, belief, motion, sensing, params, log, world, on_checkpoint,
                face_first=face_first)  # fmt: skip
    if observer is not None:
        team.observer = observer
    p_GD, segment = static_drop_points(configs, planner.spacing)
    sensors = roster.sensors.tolist()
    dropped: list[int] = []  # members, in drop order
    exhausted = False
    robots = roster.robots
    for i in range(1, len(configs)):
        p_GR_des = configs[i].p_GR
        here = np.flatnonzero(segment == i)
        riders = sensors[len(dropped):]
        if len(here) > len(riders) and not exhausted:
            exhausted = True
            team.record(Event("sensors_exhausted", i, "initial", (),
                              f"{len(p_GD)} drop points, {len(sensors)} sensors"))  # fmt: skip
        new = riders[: len(here)]
        chain = tuple(dropped + new)
        goals: dict[int, FloatArray] = {int(m): p_GR_des[k] for k, m in enumerate(robots)}
        for m, d in zip(new, here, strict=False):
            goals[m] = p_GD[d]
        for m in riders[len(new):]:
            goals[m] = configs[i].centroid
        predecessor = chain_predecessors(chain, HOME_BASE_ID) if params.sensor_feedback else {}
        tags = Tags("initial", i, HOME_BASE_ID if chain else None, chain)
        facing = {m: g for m, g in goals.items()
                  if (m in robots and face_first) or (m not in robots and params.sensor_feedback)}
        face_goals(team, facing, tags=tags)
        executed = move_round(team, goals, predecessor=predecessor, tags=tags,
                              spacing=planner.spacing)
        dropped.extend(new)
        fired = int(executed.guarded.sum()) if executed is not None else 0
        rec = log.configuration(i)
        rec.placements.append(PlacementRecord(i, "final", HOME_BASE_ID, chain, guarded=fired))
        team.checkpoint(
            Checkpoint(i, "tether", 0, team.belief.X_GM[robots].copy(), None,
                       HOME_BASE_ID if chain else None, chain, "final")
        )  # fmt: skip
        closed_loop(team, i, p_GR_des, connectivity_point=HOME_BASE_ID if chain else None,
                    chain=chain)  # fmt: skip
        team.pending = []
    log.sensors_used = len(dropped)
    log.belief = team.belief
    return log
