"""A random connected team on a grid, home base at a corner (tests and benchmarks)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetherswarm.estimation.belief import Belief
from tetherswarm.interface.swarm_io import Measurements, Roster
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import World


@dataclass(frozen=True, eq=False)
class Team:
    measurements: Measurements
    prior: Belief
    truth: np.ndarray
    world: World
    sensing: SensingModel


def grid_team(
    n: int,
    *,
    rng: np.random.Generator,
    spacing: float = 100.0,
    jitter: float = 10.0,
    prior_sd: tuple[float, float] = (15.0, 0.1),
    sensing: SensingModel | None = None,
) -> Team:
    """``n`` members on a square grid (member 0, the home base, at the corner (0, 0)).

    True poses: grid points plus uniform jitter, random headings. The prior is the truth
    plus a draw from ``N(0, diag(sd_p^2, sd_p^2, sd_theta^2))`` with that covariance.
    """
    sensing = SensingModel() if sensing is None else sensing
    side = int(np.ceil(np.sqrt(n)))
    ij = np.stack(np.unravel_index(np.arange(n), (side, side)), axis=1).astype(float)
    X = np.zeros((n, 3))
    X[:, :2] = ij * spacing
    X[1:, :2] += rng.uniform(-jitter, jitter, size=(n - 1, 2))
    X[1:, 2] = rng.uniform(-np.pi, np.pi, n - 1)
    ext = side * spacing + 500.0
    world = World.create((-500.0, -500.0, ext, ext))
    sim = SimulatedSwarm(world, Roster(n - 1, 0), X, motion=MotionModel(), sensing=sensing, rng=rng)
    meas = sim.sense()
    sp_, sh = prior_sd
    cov = np.tile(np.diag([sp_**2, sp_**2, sh**2]), (n, 1, 1))
    cov[0] = 0.0
    Xp = X + rng.normal(size=(n, 3)) * np.array([sp_, sp_, sh])
    Xp[0] = 0.0
    return Team(meas, Belief(Xp, cov, np.full(n, 100.0)), X, world, sensing)
