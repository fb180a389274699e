"""Integrity of a closed-loop run: the monitor of every estimate, lost members, recovery.

:class:`IntegrityMonitor` is the tether strategy's :attr:`Team.on_estimate
<tetherswarm.control.stages.Team.on_estimate>`: it sees every localization's consistency test
(:mod:`tetherswarm.estimation.integrity`) and

- records ``"localization_inconsistent"`` when no solution of a localization passed, naming
  the members (whose beliefs were then left as they were: no correction comes from them),
  and marks it resolved once every member named passed a consistent, anchored localization;
- keeps the per-configuration summary of the tests (:attr:`ConfigurationLog.integrity`).

:func:`check_lost` follows Algorithm 1 of every configuration: a robot that no reading
reaches, that no chain of readings ties to the home base or a landmark (its estimate is its
propagated prior), or whose 95 % position bound exceeds ``IntegrityParams.lost_bound``, is
lost: ``"member_lost"``. :func:`recover` then has it search for the team by dead reckoning
in growing steps (an expanding square), localizing after each, while a free sensor goes to
look beyond the team's rim, until a reading reaches it and it is anchored; then the closed
loop of the configuration is run again. If it does not come back within
``IntegrityParams.recovery_steps`` legs the run goes on without it (:attr:`RunLog.abandoned`)
and its event stays unresolved.

Everything here uses the belief, the readings and the estimates only (information barrier).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from tetherswarm.control.log import Event
from tetherswarm.control.stages import Tags, Team, move_round
from tetherswarm.estimation.integrity import IntegrityParams, position_bound
from tetherswarm.estimation.types import Estimate
from tetherswarm.interface.swarm_io import Measurements

FloatArray = NDArray[np.float64]


def has_reading(measurements: Measurements, member: int) -> bool:
    """Whether any reading (inter-member or of a landmark) involves ``member``."""
    return bool(
        np.any(measurements.observer == member)
        or np.any(measurements.target == member)
        or np.any(measurements.lm_observer == member)
    )


@dataclass
class IntegrityMonitor:
    """Watches every estimate of a run (see the module docstring).

    ``configuration`` and ``stage`` are set by the controller before each stage, so the
    events name where they were seen.
    """

    team: Team
    configuration: int = 0
    stage: str = ""
    #: Index in ``team.log.events`` -> members not yet resolved.
    open: dict[int, set[int]] = field(default_factory=dict)
    #: Members anchored and consistent in the latest estimate.
    good: NDArray[np.bool_] | None = None
    last: tuple[Estimate, Measurements] | None = None

    def __call__(self, estimate: Estimate, measurements: Measurements) -> None:
        """Take a new estimate (``Team.on_estimate``)."""
        self.last = (estimate, measurements)
        report = estimate.integrity
        rec = self.team.log.configuration(self.configuration)
        summary = rec.integrity or {"localizations": 0, "resolved": 0, "inconsistent": 0,
                                    "worst": 0.0}  # fmt: skip
        summary["localizations"] += 1
        good = np.asarray(estimate.localized, dtype=bool).copy()
        if report is not None:
            ratio = report.chi2 / np.maximum(report.threshold, 1e-12)
            worst = float(ratio.max()) if len(ratio) else 0.0
            summary["worst"] = max(summary["worst"], worst)
            if report.ok and report.source != "primary":
                summary["resolved"] += 1
            failed = [int(m) for m in report.failed]
            good[failed] = False
            if not report.ok:
                summary["inconsistent"] += 1
                known = set().union(*self.open.values()) if self.open else set()
                new = [m for m in failed if m not in known]
                if new:
                    names = ", ".join(self.team.roster.name(m) for m in new)
                    self.team.log.events.append(
                        Event("localization_inconsistent", self.configuration, self.stage,
                              tuple(new), f"no solution passed the consistency test ({names});"
                              f" best: {report.source}", recovered=False)
                    )  # fmt: skip
                    self.open[len(self.team.log.events) - 1] = set(new)
        rec.integrity = summary
        self.good = good
        self._resolve(good)

    def _resolve(self, good: NDArray[np.bool_]) -> None:
        events = self.team.log.events
        for k in list(self.open):
            self.open[k] = {m for m in self.open[k] if not good[m]}
            if not self.open[k]:
                events[k] = replace(events[k], recovered=True)
                del self.open[k]

    def raise_event(self, event: Event) -> None:
        """Record an integrity event (unresolved) and queue it for the re-planner."""
        self.team.record(replace(event, recovered=False))
        self.open[len(self.team.log.events) - 1] = set(event.members)


def robot_bounds(team: Team) -> FloatArray:
    """Each robot's 95 % position bound [mm] from the belief's covariance."""
    return position_bound(team.belief.cov[team.roster.robots])


def check_lost(team: Team, monitor: IntegrityMonitor, params: IntegrityParams) -> list[int]:
    """Robots lost after a stage (see the module docstring); records ``"member_lost"``."""
    if monitor.last is None or monitor.good is None:
        return []
    _, measurements = monitor.last
    robots = team.roster.robots
    bounds = robot_bounds(team)
    known = set().union(*monitor.open.values()) if monitor.open else set()
    lost: list[int] = []
    why: list[str] = []
    for k, m in enumerate(robots.tolist()):
        if m in team.lost or m in team.log.abandoned:
            continue
        if not has_reading(measurements, m):
            reason = "no reading reaches it"
        elif not monitor.good[m]:
            reason = "not tied to the home base or a landmark, or inconsistent"
        elif bounds[k] > params.lost_bound:
            reason = f"95 % bound {bounds[k]:.0f} mm"
        else:
            continue
        lost.append(m)
        if m not in known:
            why.append(f"{team.roster.name(m)}: {reason}")
    fresh = [m for m in lost if m not in known]
    if fresh:
        monitor.raise_event(
            Event("member_lost", monitor.configuration, monitor.stage, tuple(fresh),
                  "; ".join(why))
        )  # fmt: skip
    return lost


def free_sensors(team: Team, monitor: IntegrityMonitor) -> list[int]:
    """Sensors not on the configuration's tether chain, alive, anchored and consistent.

    They carry no link of the tether, so they can leave their place to look for a lost
    robot without breaking the chain of the robots that are not lost.
    """
    rec = team.log.configuration(monitor.configuration)
    on_chain = set(rec.chain)
    good = monitor.good
    return [
        int(s) for s in team.roster.sensors
        if int(s) not in on_chain and int(s) not in team.lost
        and good is not None and bool(good[int(s)])
    ]  # fmt: skip


def lookout(team: Team, monitor: IntegrityMonitor, leg: int, searchers: set[int]) -> FloatArray:
    """Where a free sensor looks on search leg ``leg`` [mm]: beyond the team's rim.

    The direction turns by 3/8 of a turn per leg (eight legs visit eight directions), seen
    from the centroid of the anchored, consistent members; the point lies ``0.9 z_max``
    beyond the member farthest along that direction, so the sensor stays in range of it
    (and anchored) while it extends the team's reach there by almost a sensing range.
    """
    good = monitor.good
    members = [
        m for m in range(1, team.roster.n_members)
        if good is not None and good[m] and m not in searchers and m not in team.lost
    ]  # fmt: skip
    p = team.belief.p_GM[members] if members else team.belief.p_GM[[0]]
    centre = p.mean(axis=0)
    angle = 0.75 * np.pi * leg
    u = np.array([np.cos(angle), np.sin(angle)])
    far = p[int(np.argmax((p - centre) @ u))]
    return np.asarray(far + 0.9 * team.sensing.sensing_range * u, dtype=float)


def recover(
    team: Team, monitor: IntegrityMonitor, lost: list[int], params: IntegrityParams
) -> list[int]:
    """Search for the team with the lost robots; return those still lost.

    A lost robot's belief is wrong by an unknown amount (it was pushed, or drifted, without
    knowing), so driving to where it believes the team is need not help. Each lost robot
    drives, by dead reckoning, an expanding square around where it believes it is: legs of
    ``0.75 z_max``, ``0.75 z_max``, ``1.5 z_max``, ``1.5 z_max``, ... turning 90 degrees
    after each, the team localized after every leg (``params.recovery_steps`` legs at most).
    A robot is back when a reading reaches it and it is anchored and consistent with its
    bound within ``params.lost_bound``; it then stops searching.

    Meanwhile one free sensor (:func:`free_sensors`, off the tether chain) goes to look: on
    every leg it drives to a :func:`lookout` beyond the team's rim, a new direction each
    leg, so that a reading of it can reach the robot from there; when the search ends it
    drives back to where it started.
    """
    robots = team.roster.robots
    remaining = list(lost)
    spacing = 0.75 * team.sensing.sensing_range
    tags = Tags("recovery", monitor.configuration)
    free = free_sensors(team, monitor)
    scout = free[0] if free else None
    home_point = team.belief.p_GM[scout].copy() if scout is not None else None
    for leg in range(params.recovery_steps):
        if not remaining:
            break
        length = spacing * (leg // 2 + 1)
        angle = 0.5 * np.pi * leg
        step = length * np.array([np.cos(angle), np.sin(angle)])
        goals = {m: team.belief.p_GM[m] + step for m in remaining}
        if scout is not None:
            goals[scout] = lookout(team, monitor, leg, {scout, *remaining})
        move_round(team, goals, predecessor={}, tags=tags)
        team.localize()
        bounds = dict(zip(robots.tolist(), robot_bounds(team).tolist(), strict=True))
        good = monitor.good
        remaining = [
            m for m in remaining
            if good is None or not good[m] or bounds[m] > params.lost_bound
        ]  # fmt: skip
    if scout is not None and home_point is not None:
        move_round(team, {scout: home_point}, predecessor={}, tags=tags)
        team.localize()
    return remaining
