"""The run set-up a scenario describes: its dataclasses and the drawing of configurations."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from tetherswarm.control.inchworm import InchwormParams
from tetherswarm.control.params import ControllerParams
from tetherswarm.experiments.scenario.messages import ScenarioFileError
from tetherswarm.geometry.se2 import transform_points
from tetherswarm.interface.swarm_io import Roster
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel
from tetherswarm.models.swarm import SwarmConfiguration, random_ptp_path, random_topology
from tetherswarm.planning.types import PlannerParams
from tetherswarm.world import World

if TYPE_CHECKING:
    from tetherswarm.experiments.scenario.schema import Scenario

FloatArray = NDArray[np.float64]

#: Draws of a random topology / path before giving up on one clear of obstacles.
MAX_DRAWS = 200


@dataclass(frozen=True)
class FaultEvent:
    """A scheduled fault.

    Parameters
    ----------
    kind : str
        ``"sensor_failure"`` (the sensor stops responding) or ``"switch_failure"`` (the
        sensor slips off its node of the intermediate tether of ``C_i``, out of range of the
        new connectivity point: :class:`tetherswarm.experiments.faults.SwitchFailure`).
    configuration : int
        The fault happens while the swarm serves ``C_i`` (``1 <= i <= n_c``).
    member : str
        ``"S3"``: the sensor concerned.
    """

    kind: str
    configuration: int
    member: str


@dataclass(frozen=True)
class FaultRates:
    """Random fault rates.

    Parameters
    ----------
    sensor_failure_rate : float
        Probability that a given mobile sensor fails during a given configuration.
    """

    sensor_failure_rate: float = 0.0


@dataclass(frozen=True, eq=False)
class Setup:
    """Everything a run needs, built from a :class:`Scenario`.

    Parameters
    ----------
    name, seed
        From the scenario.
    world : World
        The TRUE world including unknown obstacles; planners must use ``world.known()``.
    configurations : tuple of SwarmConfiguration
        ``C_0 .. C_{n_c}``; the swarm starts at ``C_0``.
    roster : Roster
    motion : MotionModel
    sensing : SensingModel
    planner : PlannerParams
        ``sensing_range`` from ``noise.sensing``, ``n_sensors`` from ``sensors``.
    controller : ControllerParams
    events : tuple of FaultEvent
    faults : FaultRates
    inchworm : InchwormParams
        ``controller.inchworm``: settings of the anchor-based strategy.
    """

    name: str
    seed: int
    world: World
    configurations: tuple[SwarmConfiguration, ...]
    roster: Roster
    motion: MotionModel
    sensing: SensingModel
    planner: PlannerParams
    controller: ControllerParams
    events: tuple[FaultEvent, ...]
    faults: FaultRates
    inchworm: InchwormParams = field(default_factory=InchwormParams)


def draw_configurations(
    scenario: Scenario, world: World, *, rng: np.random.Generator
) -> tuple[SwarmConfiguration, ...]:
    """Draw the configurations ``C_0 .. C_{n_c}`` (random topologies and paths from ``rng``)."""
    swarm = scenario.swarm
    z_max = scenario.noise.sensing.sensing_range
    gen = scenario.path.generator
    if gen is not None:
        for _ in range(MAX_DRAWS):
            path = random_ptp_path(
                gen.n_configurations,
                swarm.n_robots,
                rng=rng,
                step_min=gen.step_min,
                step_max=gen.step_max,
                bound_radius=gen.bound_radius,
                start=gen.start,
                topology_radius=swarm.topology_radius,
                min_spacing=swarm.min_spacing,
            )
            if all(_placeable(world, c.p_GR, z_max, swarm.body_radius) for c in path):
                return tuple(path)
        raise ScenarioFileError(
            scenario.source,
            [f"path.generator: no random path clear of the obstacles in {MAX_DRAWS} draws"],
        )
    assert scenario.path.configurations is not None
    out = []
    for i, spec in enumerate(scenario.path.configurations):
        X_GC = np.array([*spec.centroid, np.deg2rad(spec.theta_deg)])
        if spec.robots is not None:
            p_CR = np.array(spec.robots, dtype=float)
            out.append(SwarmConfiguration(X_GC, p_CR - p_CR.mean(axis=0)))
            continue
        for _ in range(MAX_DRAWS):
            p_CR = random_topology(
                swarm.n_robots,
                rng=rng,
                radius=swarm.topology_radius,
                min_spacing=swarm.min_spacing,
            )
            if _placeable(world, transform_points(X_GC, p_CR), z_max, swarm.body_radius):
                break
        else:
            raise ScenarioFileError(
                scenario.source,
                [
                    f"path.configurations[{i}]: no random topology clear of the obstacles "
                    f"and inside world.bounds in {MAX_DRAWS} draws"
                ],
            )
        out.append(SwarmConfiguration(X_GC, p_CR))
    return tuple(out)


def _placeable(
    world: World, p_GR: FloatArray, sensing_range: float, body_radius: float = 0.0
) -> bool:
    """Robots inside the bounds, outside every obstacle, and connected within range.

    With a ``body_radius`` [mm] > 0 each robot stands at least that far from every obstacle.
    """
    xmin, ymin, xmax, ymax = world.bounds
    inside = (
        (p_GR[:, 0] >= xmin) & (p_GR[:, 0] <= xmax) & (p_GR[:, 1] >= ymin) & (p_GR[:, 1] <= ymax)
    )
    if not inside.all():
        return False
    region = world.region(known_only=False)
    if region.contains_interior(p_GR).any():
        return False
    if body_radius > 0.0 and not region.is_empty:
        if np.any(shapely.distance(region.geometry, shapely.points(p_GR)) < body_radius):
            return False
    return _connected(p_GR, sensing_range)


def _connected(p: FloatArray, radius: float) -> bool:
    """Whether the disc graph of the points with the given radius is connected."""
    if len(p) <= 1:
        return True
    pairs = cKDTree(p).query_pairs(radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(p),) * 2)
    n, _ = connected_components(graph, directed=False)
    return bool(n == 1)
