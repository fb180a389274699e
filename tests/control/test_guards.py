"""Guarded moves: a guard never stops a sensor short of the node spacing it was planned for.

The guard threshold of a move that extends the chain is the planned end distance to the
predecessor, floored at the node spacing (paper eq. 11, ``spacing = z_max / sf``) and capped
near the sensing range. Checked on random moves through a SwarmIO that records the commands.
"""

from __future__ import annotations

import numpy as np

from tetherswarm.control.log import RunLog
from tetherswarm.control.params import ControllerParams
from tetherswarm.control.stages import EXTEND_MARGIN, GUARD_CAP_FRACTION, Tags, Team, move_round
from tetherswarm.estimation.belief import Belief
from tetherswarm.interface.swarm_io import Commands, Executed, Measurements, Roster
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel


class _Recorder:
    """A SwarmIO whose members execute every command exactly; it keeps the commands."""

    def __init__(self, roster: Roster) -> None:
        self.roster = roster
        self.commands: list[Commands] = []

    def execute(self, commands: Commands) -> Executed:
        self.commands.append(commands)
        k = len(commands)
        return Executed(commands.members, commands.turn, commands.distance,
                        np.zeros(k, bool), np.zeros(k, bool), (), np.zeros(k, bool))  # fmt: skip

    def sense(self) -> Measurements:
        return Measurements.from_arrays([], [], [], [])


def test_a_guard_never_stops_a_sensor_short_of_the_planned_spacing() -> None:
    rng = np.random.default_rng(4)
    sensing = SensingModel()
    cap = GUARD_CAP_FRACTION * sensing.sensing_range
    checked = 0
    for trial in range(200):
        spacing = float(rng.uniform(40.0, 150.0))
        # Every other move ends short of the spacing: there the floor matters.
        far = cap - EXTEND_MARGIN - 1.0 if trial % 2 else spacing - EXTEND_MARGIN - 10.0
        start = float(rng.uniform(0.0, far))
        top = 1.5 * sensing.sensing_range if trial % 2 else spacing
        end = float(rng.uniform(start + EXTEND_MARGIN + 0.5, top))
        phi = float(rng.uniform(-np.pi, np.pi))
        # Member 1 (the predecessor) at the origin, member 2 at `start` from it, going to `end`.
        X = np.zeros((3, 3))
        X[2, :2] = start * np.array([np.cos(phi), np.sin(phi)])
        goal = end * np.array([np.cos(phi + 0.3), np.sin(phi + 0.3)])
        io = _Recorder(Roster(n_robots=0, n_sensors=2))
        team = Team(io, Belief.exact(X), MotionModel(), sensing, ControllerParams(), RunLog("t"))
        move_round(team, {2: goal}, predecessor={2: 1}, tags=Tags("tether", 1), spacing=spacing)
        (cmd,) = io.commands
        assert cmd.guard_member is not None and cmd.guard_distance is not None
        assert cmd.guard_member.tolist() == [1]  # the move extends the chain: guarded
        threshold = float(cmd.guard_distance[0])
        assert threshold <= cap + 1e-9
        assert threshold >= min(spacing, cap) - 1e-9  # never short of the spacing ...
        assert threshold >= min(end, cap) - 1e-9  # ... nor of where it was sent
        checked += end < spacing  # the cases where the floor matters
    assert checked >= 100
