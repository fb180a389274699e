"""The Appendix A set-up: a straight tether of sensors driven open loop from the origin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetherswarm.control.interfaces import Commands, Measurements, Roster
from tetherswarm.estimation.belief import Belief, propagate
from tetherswarm.models.motion import MotionModel, command_to
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Landmark, World


@dataclass(frozen=True, eq=False)
class Trial:
    measurements: Measurements
    prior: Belief
    truth: np.ndarray
    world: World
    sensing: SensingModel
    sim: SimulatedSwarm


def tether_trial(
    *,
    rng: np.random.Generator,
    n_nodes: int = 5,
    length: float = 500.0,
    landmark_scale: float | None = None,
    sensing: SensingModel | None = None,
    motion: MotionModel | None = None,
) -> Trial:
    """Sensors start at the origin and drive open loop to their nodes; then sense.

    ``landmark_scale``: connect to a landmark at the origin with this variance scale instead
    of the home base (the home-base sensor is moved far away so it senses nothing).
    """
    sensing = SensingModel() if sensing is None else sensing
    motion = MotionModel() if motion is None else motion
    if landmark_scale is None:
        world = World.create((-1000, -1000, 1000, 1000))
        origin = np.zeros(2)
    else:
        # The connectivity point is a landmark at G's origin; the home base (member 0) must
        # sit at the origin too in the simulator, so the tether is shifted instead: the
        # landmark and the sensors' start lie far from the home base.
        origin = np.array([5000.0, 0.0])
        world = World.create((-1000, -7000, 11000, 7000), (Landmark("L1", origin, landmark_scale),))
    roster = Roster(n_robots=0, n_sensors=n_nodes)
    X0 = np.zeros((roster.n_members, 3))
    X0[1:, :2] = origin
    sim = SimulatedSwarm(world, roster, X0, motion=motion, sensing=sensing, rng=rng)
    gamma = rng.uniform(-np.pi, np.pi)
    u = np.array([np.cos(gamma), np.sin(gamma)])
    spacing = length / n_nodes
    p_goal = origin + np.outer(spacing * np.arange(1, n_nodes + 1), u)
    turn, dist = command_to(X0[1:], p_goal)
    executed = sim.execute(Commands(np.arange(1, n_nodes + 1), turn, dist))
    prior = propagate(Belief.exact(X0), executed, motion)
    meas = sim.sense()
    return Trial(meas, prior, sim.truth_X_GM(), world, sensing, sim)
