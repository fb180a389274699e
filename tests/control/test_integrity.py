"""Integrity of closed-loop runs: clean runs raise nothing, lost members are flagged, unanchored
members are never taken as localized and their uncertainty grows with their motion."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pytest

from tetherswarm.control.controller import run_tether_strategy
from tetherswarm.control.log import INTEGRITY_EVENTS, RunLog
from tetherswarm.control.params import ControllerParams
from tetherswarm.control.recovery import IntegrityMonitor, check_lost, robot_bounds
from tetherswarm.control.stages import Tags, Team, move_round
from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.integrity import IntegrityParams
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.experiments.single_run import run_scenario
from tetherswarm.interface.swarm_io import Commands, Executed, Measurements, Roster
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import World

from .helpers import make_sim, packaged


@pytest.mark.parametrize("estimator", ["paper", "joint"])
def test_clean_fig11_run_raises_nothing(estimator: str) -> None:
    setup, plan = packaged("fig11")
    result = run_scenario(setup, estimator=estimator, plan=plan)
    assert [e.kind for e in result.events if e.kind in INTEGRITY_EVENTS] == []
    out = result.to_dict()["integrity"]
    assert out["clean"] and out["unresolved"] == [] and out["silent_failures"] == 0
    # Every configuration was tested, and every robot has a bound.
    for c in result.configurations:
        assert c.integrity["localizations"] >= 1
        assert len(c.bound95) == setup.roster.n_robots and np.all(c.bound95 > 0.0)


@dataclass
class Pusher:
    """A SwarmIO that pushes one robot far away (truth only) before configuration ``at``."""

    sim: SimulatedSwarm
    at: int
    member: int
    delta: np.ndarray
    done: bool = False
    searchers: set[int] = field(default_factory=set)  # members moved by a recovery

    @property
    def roster(self) -> Roster:
        return self.sim.roster

    def execute(self, commands: Commands) -> Executed:
        if not self.done and commands.configuration == self.at:
            self.sim.displace_member(self.member, self.delta)
            self.done = True
        if commands.stage == "recovery":
            self.searchers.update(int(m) for m in commands.members)
        return self.sim.execute(commands)

    def sense(self) -> Measurements:
        return self.sim.sense()


def _run_pushed(estimator: str) -> tuple[RunLog, Pusher, Any]:
    setup, plan = packaged("fig11")
    sim = make_sim(setup, seed=4)
    member = int(sim.roster.robots[0])
    # At C_3 (x ~ 660 mm, y ~ 0) the tether runs up to L1 (770, 335): pushed to y = -550 the
    # robot is 400+ mm from every member and landmark (L2 is at (1440, -345)).
    io = Pusher(sim, at=3, member=member, delta=np.array([0.0, -550.0]))
    params = replace(setup.controller,
                     localizer=replace(setup.controller.localizer, method=estimator))  # fmt: skip
    log = run_tether_strategy(io, plan, motion=setup.motion, sensing=setup.sensing,
                              params=params)  # fmt: skip
    return log, io, setup


@pytest.mark.parametrize("estimator", ["paper", "joint"])
def test_pushed_robot_is_flagged_never_silent(estimator: str) -> None:
    """A robot pushed ~550 mm out of range of everyone is named by an integrity event at the
    configuration of the push and is reported lost; at the end it is either back (its true
    error small, the events resolved) or the run says it is not (an event unresolved, the
    robot abandoned)."""
    log, io, setup = _run_pushed(estimator)
    assert io.done
    named = [e for e in log.events if e.kind in INTEGRITY_EVENTS and io.member in e.members]
    assert named and named[0].configuration == io.at
    lost = [e for e in named if e.kind == "member_lost"]
    assert lost
    p_true = io.sim.truth_X_GM()[io.member, :2]
    p_des = setup.configurations[-1].p_GR[io.member - 1]
    if float(np.hypot(*(p_true - p_des))) > 30.0:
        assert any(io.member in e.members for e in log.unresolved)
        assert io.member in log.abandoned
    else:
        assert all(e.recovered is True for e in named)


@pytest.mark.parametrize("method", ["paper", "joint"])
def test_unanchored_pair_keeps_a_growing_covariance(method: str) -> None:
    """Two robots that read each other but nothing anchored: never localized, their
    covariance grows with every move, and they are reported lost."""
    world = World.create((-500.0, -500.0, 3000.0, 1000.0))
    roster = Roster(2, 0)
    X0 = np.array([[0.0, 0.0, 0.0], [1500.0, 0.0, 0.0], [1600.0, 0.0, 0.0]])
    motion, sensing = MotionModel(), SensingModel()
    sim = SimulatedSwarm(world, roster, X0, motion=motion, sensing=sensing,
                         rng=np.random.default_rng(2))  # fmt: skip
    params = ControllerParams(localizer=LocalizerParams(method=method),
                              integrity=IntegrityParams())  # fmt: skip
    team = Team(sim, Belief.exact(X0), motion, sensing, params, RunLog("tether"), world)
    monitor = IntegrityMonitor(team)
    team.on_estimate = monitor
    traces, bounds = [], []
    for step in range(1, 5):
        x = 100.0 * step
        goals = {1: np.array([1500.0 + x, 0.0]), 2: np.array([1600.0 + x, 0.0])}
        move_round(team, goals, predecessor={}, tags=Tags("test", 1))
        estimate, measurements = team.localize()
        assert len(measurements.observer) > 0  # they do read each other
        assert not estimate.localized[1:].any()
        traces.append(float(np.trace(team.belief.cov[1:, :2, :2], axis1=1, axis2=2).min()))
        bounds.append(float(robot_bounds(team).min()))
    assert np.all(np.diff(traces) > 0.0) and np.all(np.diff(bounds) > 0.0)
    assert sorted(check_lost(team, monitor, params.integrity)) == [1, 2]
    assert [e.kind for e in team.log.events] == ["member_lost"]



def test_a_free_sensor_goes_to_look_and_the_pushed_robot_is_found() -> None:
    """Fig. 11 at C_3 has sensors off the chain; one of them looks beyond the team's rim
    while the pushed robot searches, and the robot is found: its events resolved, it is
    not abandoned, and it ends the run near its goal."""
    log, io, setup = _run_pushed("joint")
    assert [e.configuration for e in log.events if e.kind == "member_lost"] == [io.at]
    scouts = io.searchers & set(setup.roster.sensors.tolist())
    assert len(scouts) == 1 and io.member in io.searchers
    assert not scouts & set(log.configuration(io.at).chain)  # a sensor off the chain
    named = [e for e in log.events if e.kind in INTEGRITY_EVENTS and io.member in e.members]
    assert named and all(e.recovered is True for e in named)
    assert io.member not in log.abandoned
    p_true = io.sim.truth_X_GM()[io.member, :2]
    p_des = setup.configurations[-1].p_GR[io.member - 1]
    assert float(np.hypot(*(p_true - p_des))) < 30.0
