"""Swarm-motion strategies behind one signature (registry kind ``"strategy"``).

A strategy drives the robots through the configurations ``C_1..C_nc`` through
:class:`~tetherswarm.interface.swarm_io.SwarmIO` only, keeping its own belief. Every
strategy is called the same way, ``drive(io, task, on_checkpoint=..., observer=...) -> RunLog``
(:class:`Drive`): the :class:`Task` holds everything it may know (the path, the *known*
world, the models and the settings, a tether plan when it executes one); the
:class:`~tetherswarm.control.log.RunLog` is its record. A :class:`Strategy` is what the
registry names: the drive and the three facts the experiment layer needs before the robots
move (which team it drives, whether it executes a tether plan, whether it localizes).

The built-in strategies below are thin adapters of their modules' entry points:
``tether`` (paper IV.B, :func:`~tetherswarm.control.controller.run_tether_strategy`),
``open-loop`` and ``static`` (the baselines of paper VI, :mod:`tetherswarm.control.baselines`)
and ``inchworm`` (:func:`~tetherswarm.control.inchworm.run_inchworm`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from tetherswarm.control.baselines import run_open_loop, run_static, static_drop_points
from tetherswarm.control.controller import run_tether_strategy
from tetherswarm.control.inchworm import run_inchworm
from tetherswarm.interface.swarm_io import Roster, SwarmIO

if TYPE_CHECKING:
    from tetherswarm.control.controller import Replanner
    from tetherswarm.control.inchworm import InchwormParams
    from tetherswarm.control.log import Checkpoint, RunLog
    from tetherswarm.control.params import ControllerParams
    from tetherswarm.interface.observer import RunObserver
    from tetherswarm.models.motion import MotionModel
    from tetherswarm.models.sensing import SensingModel
    from tetherswarm.models.swarm import SwarmConfiguration
    from tetherswarm.planning.types import Plan, PlannerParams
    from tetherswarm.world import World


@dataclass(frozen=True, eq=False)
class Task:
    """What a strategy is asked to do, and all it may know (no truth).

    Parameters
    ----------
    configurations : sequence of SwarmConfiguration
        ``C_0`` (where the robots stand) and the desired ``C_1..C_nc``.
    world : World
        The known world: the obstacles the map shows, the home base and the landmarks.
    roster : Roster
        The members the scenario provides; a strategy may drive another team
        (:attr:`Strategy.team`), and the robot interface's ``roster`` is the one it drives.
    motion : MotionModel
    sensing : SensingModel
    planner : PlannerParams
        Tether planning and node spacing (``z_max / sf``).
    controller : ControllerParams
        Algorithm 1's settings and the localizer's.
    inchworm : InchwormParams
        Settings of the inchworm strategy.
    plan : Plan or None
        The tether plan to execute (strategies with :attr:`Strategy.plans`).
    replan : Replanner or None
        Online re-planning (paper IV.C) of the plan; None: events are only recorded.
    """

    configurations: Sequence[SwarmConfiguration]
    world: World
    roster: Roster
    motion: MotionModel
    sensing: SensingModel
    planner: PlannerParams
    controller: ControllerParams
    inchworm: InchwormParams
    plan: Plan | None = None
    replan: Replanner | None = None


class Drive(Protocol):
    """The one signature of a strategy: drive ``io`` through ``task``, return the record.

    ``on_checkpoint`` is called at the checkpoints of every configuration (the experiment
    layer scores the run there, against the truth it alone holds); ``observer`` is told,
    before every command, what the command is for
    (:class:`~tetherswarm.interface.observer.Tags`).
    """

    def __call__(
        self,
        io: SwarmIO,
        task: Task,
        *,
        on_checkpoint: Callable[[Checkpoint], None] | None = None,
        observer: RunObserver | None = None,
    ) -> RunLog:
        """Run the strategy and return its :class:`~tetherswarm.control.log.RunLog`."""
        ...


def scenario_team(task: Task) -> Roster:
    """Return the team of most strategies: the members the scenario provides."""
    return task.roster


@dataclass(frozen=True)
class Strategy:
    """A registered swarm-motion strategy.

    Parameters
    ----------
    drive : Drive
        The strategy itself.
    plans : bool
        It executes a tether plan: the experiment layer plans one on the known world
        (unless given one), re-plans it online, and times switch failures on it.
    localizes : bool
        It runs the estimator (``LocalizerParams.method``); the result names the estimator.
    team : callable
        ``team(task) -> Roster``: the members it drives (the backend is built for them).

    >>> OPEN_LOOP.plans, OPEN_LOOP.localizes, TETHER.plans
    (False, False, True)
    """

    drive: Drive
    plans: bool = False
    localizes: bool = True
    team: Callable[[Task], Roster] = scenario_team


# --- the built-in strategies -------------------------------------------------------------------
def drive_tether(
    io: SwarmIO,
    task: Task,
    *,
    on_checkpoint: Callable[[Checkpoint], None] | None = None,
    observer: RunObserver | None = None,
) -> RunLog:
    """Drive the tether strategy (paper IV.B) on ``task.plan``."""
    if task.plan is None:
        raise ValueError("task.plan: the tether strategy needs a plan, got None")
    return run_tether_strategy(io, task.plan, motion=task.motion, sensing=task.sensing,
                               params=task.controller, on_checkpoint=on_checkpoint,
                               replan=task.replan, observer=observer)  # fmt: skip


def drive_open_loop(
    io: SwarmIO,
    task: Task,
    *,
    on_checkpoint: Callable[[Checkpoint], None] | None = None,
    observer: RunObserver | None = None,
) -> RunLog:
    """Drive the open-loop baseline: dead reckoning only (paper V)."""
    return run_open_loop(io, task.configurations, motion=task.motion,
                         on_checkpoint=on_checkpoint, world=task.world,
                         observer=observer)  # fmt: skip


def drive_static(
    io: SwarmIO,
    task: Task,
    *,
    on_checkpoint: Callable[[Checkpoint], None] | None = None,
    observer: RunObserver | None = None,
) -> RunLog:
    """Drive the static-sensor baseline (paper VI.A)."""
    return run_static(io, task.configurations, task.world, motion=task.motion,
                      sensing=task.sensing, planner=task.planner, params=task.controller,
                      on_checkpoint=on_checkpoint, observer=observer)  # fmt: skip


def static_team(task: Task) -> Roster:
    """Return the static baseline's team: the robots and one sensor per drop point."""
    n_drops = len(static_drop_points(task.configurations, task.planner.spacing)[0])
    return Roster(task.roster.n_robots, n_drops)


def drive_inchworm(
    io: SwarmIO,
    task: Task,
    *,
    on_checkpoint: Callable[[Checkpoint], None] | None = None,
    observer: RunObserver | None = None,
) -> RunLog:
    """Drive the anchor-based (inchworm) strategy."""
    return run_inchworm(io, task.configurations, task.world, motion=task.motion,
                        sensing=task.sensing, params=task.controller, inchworm=task.inchworm,
                        on_checkpoint=on_checkpoint, observer=observer)  # fmt: skip


def robots_only(task: Task) -> Roster:
    """Return the inchworm's team: the robots, no mobile sensor (it uses no home base either)."""
    return Roster(task.roster.n_robots, 0)


TETHER = Strategy(drive_tether, plans=True)
OPEN_LOOP = Strategy(drive_open_loop, localizes=False)
STATIC = Strategy(drive_static, team=static_team)
INCHWORM = Strategy(drive_inchworm, team=robots_only)
