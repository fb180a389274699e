"""The offline tether-planning stage (III.A, IV.A) in one call.

Formation, intermediate tethers, allocation and sensor paths.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tetherswarm.errors import InfeasibleError
from tetherswarm.geometry.shortest_path import VisibilityGraph
from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.planning.allocation import Stage, allocate
from tetherswarm.planning.connectivity import Unreachable, solve_exact, solve_tabu
from tetherswarm.planning.sensor_motion import sensor_legs
from tetherswarm.planning.tether_formation import (
    PathFunction,
    TetherCandidate,
    delta_table,
    form_tether,
)
from tetherswarm.planning.types import Plan, PlannerParams, Tether
from tetherswarm.world import World

FloatArray = NDArray[np.float64]

#: ``auto`` uses dynamic programming up to this many transitions ``n_c * (n_L + 1)^2``.
AUTO_EXACT_LIMIT = 10_000_000


def candidate_table(
    world: World,
    centroids: ArrayLike,
    params: PlannerParams,
    *,
    path_function: PathFunction,
) -> list[list[TetherCandidate]]:
    """Inner loop for every centroid and every connectivity point.

    Returns
    -------
    list of list of TetherCandidate
        ``table[r][k]``: tether from connectivity point ``k`` (in the order of
        ``world.connectivity_points``) to centroid ``r``.
    """
    deltas = delta_table(world, params)
    region = world.region(known_only=True)
    points = world.connectivity_points
    return [
        [
            form_tether(
                lid,
                p_GL,
                c,
                path_function=path_function,
                region=region,
                params=params,
                delta=deltas[lid],
            )
            for lid, p_GL in points.items()
        ]
        for c in np.asarray(centroids, dtype=float).reshape(-1, 2)
    ]


def _infeasible_message(
    table: list[list[TetherCandidate]],
    fail: Unreachable,
    seq_cost: FloatArray,
    first: int,
    n_available: int,
) -> str:
    i = first - 1 + fail.row
    row = table[fail.row]
    if not fail.finals_feasible:
        ok = [c for c in row if c.geometric_ok]
        if not ok:
            reasons = "; ".join(f"{c.connectivity_point}: {c.problem}" for c in row)
            return f"configuration C{i}: no connectivity point gives a feasible tether ({reasons})"
        best = min(ok, key=lambda c: (c.n_nodes, c.cost))
        return (
            f"configuration C{i}: best connectivity point {best.connectivity_point} needs "
            f"{best.n_nodes} sensors, {n_available} available"
        )
    # Finals exist but no intermediate tether reaches them from C_{i-1}.
    k = int(np.argmin(seq_cost[fail.row]))
    best = row[k]
    inter = table[fail.row - 1][k]
    if not inter.geometric_ok:
        why = inter.problem
    else:
        why = f"needs {inter.n_nodes} sensors, {n_available} available"
    return (
        f"configuration C{i}: best connectivity point {best.connectivity_point} needs an "
        f"intermediate tether from C{i - 1}, which {why}"
    )


def _to_tether(
    c: TetherCandidate, configuration: int, kind: str, sensors: tuple[int, ...] = ()
) -> Tether:
    return Tether(
        configuration=configuration,
        kind=kind,  # type: ignore[arg-type]
        connectivity_point=c.connectivity_point,
        p_GL=c.p_GL,
        path=c.path,
        p_GN=c.p_GN,
        sensors=sensors,
        length=c.length,
        cost=c.cost,
    )


def plan_tethers(
    world: World,
    configurations: Sequence[SwarmConfiguration],
    params: PlannerParams | None = None,
    *,
    sensor_start: ArrayLike | None = None,
    available: Sequence[int] | None = None,
    first_configuration: int = 1,
    initial_connectivity: str = "L0",
) -> Plan:
    """Plan the tethers, the allocation and the sensor paths for a PTP path.

    Parameters
    ----------
    world : World
        The *known* world (only its known obstacles are used).
    configurations : sequence of SwarmConfiguration
        ``C_0 .. C_{n_c}``.
    params : PlannerParams, optional
    sensor_start : (n_S, 2) array_like, optional
        Where every sensor stands now [mm] (default: all at the origin). ``n_S`` is
        ``params.n_sensors``; sensors that are not ``available`` stay where they are.
    available : sequence of int, optional
        0-based indices of the sensors that take part (default: all).
    first_configuration : int
        Plan ``C_first .. C_{n_c}``; the swarm is at ``C_{first-1}``.
    initial_connectivity : str
        Connectivity point the swarm is connected to at ``C_{first-1}`` (``L_0`` at start).

    Returns
    -------
    Plan

    Raises
    ------
    InfeasibleError
        No sequence of connectivity points is feasible; the message names the configuration,
        the best connectivity point and the sensors it needs against those available.
    ValueError
        Malformed arguments.

    Notes
    -----
    Outer loop: the connectivity sequence minimising the sum of eq. (10) over the final
    tethers (ties: fewer switches), where a switch at ``C_i`` is allowed only if the
    intermediate tether from ``C_{i-1}`` to the new point is feasible (IV.A.1.iv). Dynamic
    programming (``exhaustive``, and ``auto`` unless huge) or Tabu search (``tabu``).
    The intermediate tether of ``C_i`` is the candidate tether of ``C_{i-1}`` to the new
    point, so the inner loop runs once per (configuration, connectivity point).

    Allocation (:mod:`~tetherswarm.planning.allocation`, ``params.allocation``): the order
    heuristic (order kept between consecutive tethers to the same point) with the switches
    chosen per stage by exact bottleneck assignment (``"stagewise"``, old name ``"exact"``),
    jointly on eq. (4) by the GA (``"ga"``), or by the whole-plan search of eq. (4)
    (``"optimal"``; ``"optimal-full"`` over all of eq. 15). When re-planning, the first tether
    is always free (the planner does not know the current tether's order).
    Sensor legs follow the visibility graph whatever ``path_method`` is.
    """
    params = params or PlannerParams()
    configs = tuple(configurations)
    n_c = len(configs) - 1
    first = int(first_configuration)
    if not 1 <= first <= n_c:
        raise ValueError(
            f"first_configuration: must be in 1..{n_c} for {len(configs)} configurations, "
            f"got {first}"
        )
    n_S = params.n_sensors
    if sensor_start is None:
        p_start = np.zeros((n_S, 2))
    else:
        p_start = np.asarray(sensor_start, dtype=float)
        if p_start.shape != (n_S, 2):
            raise ValueError(f"sensor_start: must have shape ({n_S}, 2), got {p_start.shape}")
    avail = list(range(n_S)) if available is None else sorted({int(s) for s in available})
    if any(not 0 <= s < n_S for s in avail):
        raise ValueError(f"available: sensor indices must be in 0..{n_S - 1}, got {avail}")
    ids = list(world.connectivity_points)
    if initial_connectivity not in ids:
        raise ValueError(
            f"initial_connectivity: unknown connectivity point {initial_connectivity!r}"
        )
    k0 = ids.index(initial_connectivity)

    graph = VisibilityGraph(
        world.region(known_only=True), clearance=params.clearance, bounds=world.bounds
    )
    path_function: PathFunction
    if params.path_method == "rrtstar":
        from tetherswarm.planning.rrtstar import RRTStarPlanner

        path_function = RRTStarPlanner(world, clearance=params.clearance, seed=params.seed).path
    else:
        path_function = graph.path

    centroids = np.array([configs[i].centroid for i in range(first - 1, n_c + 1)])
    table = candidate_table(world, centroids, params, path_function=path_function)
    cost = np.array([[c.cost if c.fits(len(avail)) else np.inf for c in row] for row in table])
    K = len(ids)
    search = params.connectivity_search
    if search == "auto":
        search = "exhaustive" if (n_c - first + 1) * K * K <= AUTO_EXACT_LIMIT else "tabu"
    if search == "tabu":
        seq = solve_tabu(cost, k0, rng=np.random.default_rng(params.seed))
    else:
        seq = solve_exact(cost, k0)
    if isinstance(seq, Unreachable):
        raise InfeasibleError(_infeasible_message(table, seq, cost, first, len(avail)))

    # H*: for each configuration an optional intermediate tether, then the final one.
    pending: list[tuple[TetherCandidate, int, str, FloatArray]] = []
    prev = k0
    for r, k in enumerate(seq.tolist(), start=1):
        i = first - 1 + r
        if k != prev:
            pending.append((table[r - 1][k], i, "intermediate", centroids[r - 1]))
        pending.append((table[r][k], i, "final", centroids[r]))
        prev = k
    stages = [
        Stage(
            p_GN=c.p_GN,
            p_rider=rider,
            keep_order=t > 0 and pending[t - 1][0].connectivity_point == c.connectivity_point,
            label=f"configuration C{i}: {kind} tether to {c.connectivity_point}",
        )
        for t, (c, i, kind, rider) in enumerate(pending)
    ]
    alloc = allocate(
        stages,
        p_start,
        avail,
        graph.distances,
        params.allocation,
        rng=np.random.default_rng(params.seed),
    )
    tethers = tuple(
        _to_tether(c, i, kind, alloc.sensors[t]) for t, (c, i, kind, _) in enumerate(pending)
    )
    legs = sensor_legs(alloc.waypoints, graph)
    formation_cost = float(sum(h.cost for h in tethers if h.kind == "final"))
    return Plan(
        world=world,
        params=params,
        configurations=configs,
        tethers=tethers,
        sensor_paths=alloc.waypoints,
        sensor_legs=legs,
        allocation_objective=alloc.objective,
        formation_cost=formation_cost,
        allocation_method=alloc.method,
        allocation_lower_bound=alloc.lower_bound,
    )
