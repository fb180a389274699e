"""Data types of a tether plan, shared by the planner, the controller and the CLI."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.planning.allocation_exact import optimality_gap
from tetherswarm.world import World

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PlannerParams:
    """Parameters of tether planning.

    Parameters
    ----------
    sensing_range : float
        ``z_max`` [mm].
    safety_factor : float
        ``sf``: nodes are ``sensing_range / safety_factor`` apart (eq. 11).
    n_sensors : int
        ``n_S``, mobile sensors available.
    clearance : float
        Obstacles are inflated by this much [mm] before shortest tether paths are sought.
    path_method : {"visibility", "rrtstar"}
        Exact visibility graph (default) or the paper's RRT* (``ompl`` extra).
    connectivity_search : {"auto", "exhaustive", "tabu"}
        Outer loop of tether formation; ``auto`` is exhaustive for few candidates.
    allocation : {"exact", "stagewise", "optimal", "optimal-full", "ga"}
        ``"optimal"`` (default): eq. (4) minimised over the whole plan in the order
        heuristic's space; ``"optimal-full"``: over all of eq. (15); ``"stagewise"`` (old name
        ``"exact"``): the heuristic with exact bottleneck assignment at each switch; ``"ga"``:
        the paper's GA (``ga`` extra). See docs/ALLOCATION.md.
    delta_overrides : tuple of (str, float)
        Empirical error-accumulation rates ``delta(L)`` of eq. (10), per connectivity point
        id, e.g. fitted by the Appendix A study; others come from the default formula.
    seed : int
        Seed of the randomised planners (RRT*, Tabu, GA); the exact ones ignore it.
    """

    sensing_range: float = 200.0
    safety_factor: float = 2.0
    n_sensors: int = 5
    clearance: float = 10.0
    path_method: Literal["visibility", "rrtstar"] = "visibility"
    connectivity_search: Literal["auto", "exhaustive", "tabu"] = "auto"
    allocation: Literal["exact", "stagewise", "optimal", "optimal-full", "ga"] = "optimal"
    delta_overrides: tuple[tuple[str, float], ...] = ()
    seed: int = 0

    @property
    def spacing(self) -> float:
        """Node spacing ``z_max / sf`` [mm]."""
        return self.sensing_range / self.safety_factor


@dataclass(frozen=True, eq=False)
class Tether:
    """One tether of the ordered set ``H*`` (eq. 2).

    Parameters
    ----------
    configuration : int
        Index ``i`` of the configuration it serves (an intermediate tether for ``C_i`` is
        formed at ``C_{i-1}`` before the swarm moves).
    kind : {"final", "intermediate"}
    connectivity_point : str
        ``"L0"`` (home base) or a landmark id.
    p_GL : (2,) ndarray
        Position of the connectivity point [mm].
    path : (k, 2) ndarray
        Shortest obstacle-free path from the connectivity point to the swarm centroid.
    p_GN : (n_N, 2) ndarray
        Node positions, first nearest the connectivity point, last at the centroid.
    sensors : tuple of int
        Sensor allocated to each node (0-based sensor index: 0 is ``S1``).
    length : float
        Path length ``l(H)`` [mm].
    cost : float
        Eq. (10): the approximate localization error ``delta(L) * l`` (nan if not computed).
    """

    configuration: int
    kind: Literal["final", "intermediate"]
    connectivity_point: str
    p_GL: FloatArray
    path: FloatArray
    p_GN: FloatArray
    sensors: tuple[int, ...]
    length: float
    cost: float = float("nan")

    @property
    def n_nodes(self) -> int:
        """``n_N``."""
        return len(self.p_GN)


@dataclass(frozen=True, eq=False)
class Plan:
    """A complete tether plan.

    Parameters
    ----------
    world : World
        The (known) world it was planned for.
    params : PlannerParams
    configurations : tuple of SwarmConfiguration
        ``C_0 .. C_{n_c}``.
    tethers : tuple of Tether
        ``H*`` in execution order: for each ``i = 1..n_c``, an optional intermediate tether
        then the final one.
    sensor_paths : (n_S, len(tethers) + 1, 2) ndarray
        Eq. (5): waypoint 0 is the start (the origin); waypoint ``t + 1`` is where the sensor
        stands for tether ``t`` (its node, or the swarm centroid when unallocated).
    sensor_legs : tuple of tuple of (k, 2) ndarray
        ``sensor_legs[s][t]``: the obstacle-free polyline from waypoint ``t`` to ``t + 1``.
    allocation_objective : float
        Eq. (4): the largest total travel of any sensor over the plan [mm].
    formation_cost : float
        Objective of the outer loop: the sum of eq. (10) over the final tethers (nan if not
        computed).
    allocation_method : str
        What produced the allocation: ``"optimal"``, ``"optimal-full"``, ``"bounded"``,
        ``"bounded-full"``, ``"stagewise"`` or ``"ga"`` (docs/ALLOCATION.md; empty if unknown).
    allocation_lower_bound : float
        Proven lower bound on the optimum of eq. (4) in the method's search space [mm] (nan if
        unknown).
    """

    world: World
    params: PlannerParams
    configurations: tuple[SwarmConfiguration, ...]
    tethers: tuple[Tether, ...]
    sensor_paths: FloatArray
    sensor_legs: tuple[tuple[FloatArray, ...], ...]
    allocation_objective: float
    formation_cost: float = float("nan")
    allocation_method: str = ""
    allocation_lower_bound: float = float("nan")

    @property
    def allocation_gap(self) -> float:
        """Optimality gap of the allocation, ``objective / lower_bound - 1`` (nan if unknown)."""
        return optimality_gap(self.allocation_objective, self.allocation_lower_bound)

    def tether_indices(self, configuration: int) -> list[int]:
        """Return the indices of the tethers serving configuration ``i`` (intermediate first)."""
        return [t for t, h in enumerate(self.tethers) if h.configuration == configuration]

    def final_tether(self, configuration: int) -> Tether:
        """Return the final tether of configuration ``i``."""
        for h in self.tethers:
            if h.configuration == configuration and h.kind == "final":
                return h
        raise KeyError(configuration)
