"""Contacts with obstacles, counted per configuration and split into known and unknown."""

from __future__ import annotations

import numpy as np

from tetherswarm.experiments.single_run import _contact_counts
from tetherswarm.interface.swarm_io import Commands, Roster
from tetherswarm.models.motion import MotionModel, MotionNoise
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Obstacle, World

KNOWN = np.array([[200.0, 50.0], [260.0, 50.0], [260.0, 150.0], [200.0, 150.0]])
UNKNOWN = np.array([[200.0, -150.0], [260.0, -150.0], [260.0, -50.0], [200.0, -50.0]])


def test_each_stop_at_an_obstacle_is_counted_once_on_the_side_of_its_obstacle() -> None:
    world = World.create(
        (-500, -500, 500, 500),
        obstacles=(Obstacle(KNOWN, True, "known"), Obstacle(UNKNOWN, False, "unknown")),
    )
    roster = Roster(3, 0)
    X0 = np.zeros((4, 3))
    X0[1:, :2] = [[0.0, 100.0], [0.0, -100.0], [0.0, 300.0]]  # the last drives clear
    sim = SimulatedSwarm(world, roster, X0, motion=MotionModel(MotionNoise.noiseless()),
                         sensing=SensingModel(), rng=np.random.default_rng(0))  # fmt: skip
    members = roster.robots
    for i in (1, 2):
        sim.label("initial", i)  # as the experiment layer does on the controller's announcement
        sim.execute(Commands(members, np.zeros(3), np.full(3, 400.0)))
    # Configuration 1: robots 1 and 2 stop at the boxes; configuration 2: pinned, again.
    counts = _contact_counts(sim, world)
    assert counts == {(1, True): 1, (1, False): 1, (2, True): 1, (2, False): 1}
    assert [c.member for c in sim.log.contacts] == [1, 2, 1, 2]
    assert [c.obstacles for c in sim.log.contacts] == [(0,), (1,), (0,), (1,)]
