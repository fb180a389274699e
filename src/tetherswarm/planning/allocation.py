"""Sensor allocation (eqs. 3, 4, 15 and the heuristic of IV.A.2).

Sensors stand at their waypoints, starting at ``p_start`` (the origin). The tethers are
processed in execution order (a *stage* each); at every stage each node gets one sensor
(eq. 3) and the unallocated sensors ride at the swarm centroid of that stage (the centroid of
``C_i`` for its final tether, of ``C_{i-1}`` for an intermediate tether of ``C_i``, which is
formed while the swarm is still there).

The paper's heuristic decides which stages are optimised:

- a tether to the *same* connectivity point as the previous one keeps the order: node ``j``
  keeps its sensor; extra nodes take riders, chosen by the exact bottleneck assignment below
  among the riders only; sensors of dropped nodes become riders;
- every other tether (an intermediate tether, i.e. a switch, and the first tether) is
  optimised over all available sensors by an exact **bottleneck assignment**: minimise the
  largest accumulated travel ``travel so far + leg`` (legs are shortest obstacle-free path
  lengths), riders included, by threshold search over the sorted costs with a perfect
  bipartite matching test; among the bottleneck-optimal assignments the one of least total
  travel (``linear_sum_assignment``).

This stage-wise method (:func:`allocate_exact`, ``"stagewise"``) is exact *per stage*; eq. (4)
over the whole plan (the max over sensors of the summed travel) is not in general minimised by
optimising stages greedily in turn. :func:`allocate_optimal` minimises eq. (4) over the whole
plan exactly, in the heuristic's space (``"optimal"``) or in all of eq. (15)
(``"optimal-full"``), by branch and bound (:mod:`~tetherswarm.planning.allocation_exact`;
docs/ALLOCATION.md). The GA (:func:`allocate_ga`, the paper's engine, ``ga`` extra) searches
the switch stages jointly on the whole-plan objective, seeded from the stage-wise solution.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

from tetherswarm.errors import InfeasibleError
from tetherswarm.planning.allocation_exact import (
    SPACES,
    allowed_moves,
    optimality_gap,
    root_lower_bound,
    search_allocation,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: ``(p_A (n_A, 2), p_B (n_B, 2)) -> (n_A, n_B)`` shortest obstacle-free path lengths [mm].
DistanceFunction = Callable[[FloatArray, FloatArray], FloatArray]


@dataclass(frozen=True, eq=False)
class Stage:
    """One tether to be formed: its nodes, where riders wait, whether the order is kept.

    Parameters
    ----------
    p_GN : (n_N, 2) ndarray
        Nodes [mm], first nearest the connectivity point.
    p_rider : (2,) ndarray
        Swarm centroid at which unallocated sensors ride during this stage [mm].
    keep_order : bool
        The previous tether has the same connectivity point (the heuristic applies).
    label : str
        Names the stage in error messages (default ``"tether <t>"``).
    """

    p_GN: FloatArray
    p_rider: FloatArray
    keep_order: bool
    label: str = ""


@dataclass(frozen=True, eq=False)
class Allocation:
    """Result of sensor allocation.

    Parameters
    ----------
    sensors : tuple of tuple of int
        Per stage, the sensor index at each node (eq. 3).
    waypoints : (n_S, n_stages + 1, 2) ndarray
        Eq. (5): where every sensor stands, waypoint 0 the start.
    travel : (n_S,) ndarray
        Total travel of each sensor over the plan [mm].
    objective : float
        Eq. (4): ``max(travel)`` [mm].
    method : str
        What produced it (see :data:`METHODS`): ``"optimal"`` / ``"optimal-full"`` (proven
        optimal in the heuristic's space / in all of eq. 15), ``"bounded"`` /
        ``"bounded-full"`` (the search budget ran out: the best plan found), ``"stagewise"``,
        ``"ga"``.
    lower_bound : float
        Proven lower bound on the optimum of eq. (4) in the method's space [mm] (equal to
        ``objective`` when optimal; nan if not computed).
    """

    sensors: tuple[tuple[int, ...], ...]
    waypoints: FloatArray
    travel: FloatArray
    objective: float
    method: str = "stagewise"
    lower_bound: float = float("nan")

    @property
    def gap(self) -> float:
        """Optimality gap ``objective / lower_bound - 1`` (0 when proven optimal)."""
        return optimality_gap(self.objective, self.lower_bound)


def bottleneck_assignment(cost: ArrayLike) -> tuple[IntArray, float]:
    """Exact bottleneck assignment of a square cost matrix, ties by least total cost.

    Finds the smallest threshold ``t`` among the sorted finite costs for which the bipartite
    graph ``{cost <= t}`` has a perfect matching (binary search, Hopcroft–Karp via
    ``maximum_bipartite_matching``), then the least-total assignment within it
    (``linear_sum_assignment``).

    Parameters
    ----------
    cost : (n, n) array_like
        ``inf`` marks a forbidden pair.

    Returns
    -------
    col : (n,) int ndarray
        Column assigned to each row.
    bottleneck : float
        The largest cost used (``inf`` if no finite perfect assignment exists; then
        ``col`` is all ``-1``).

    >>> col, b = bottleneck_assignment([[1, 9], [2, 8]])
    >>> col.tolist(), float(b)
    ([0, 1], 8.0)
    >>> col, b = bottleneck_assignment([[4, 1], [4, 4]])  # both have bottleneck 4
    >>> col.tolist(), float(b)
    ([1, 0], 4.0)
    """
    C = np.asarray(cost, dtype=float)
    n = C.shape[0]
    if C.shape != (n, n):
        raise ValueError(f"bottleneck_assignment: cost must be square, got {C.shape}")
    if n == 0:
        return np.zeros(0, dtype=np.int64), 0.0
    values = np.unique(C[np.isfinite(C)])

    def perfect(t: float) -> bool:
        graph = csr_matrix((C <= t).astype(np.int8))
        match = maximum_bipartite_matching(graph, perm_type="column")
        return bool(np.all(match >= 0))

    if len(values) == 0 or not perfect(values[-1]):
        return np.full(n, -1, dtype=np.int64), float("inf")
    lo, hi = 0, len(values) - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if perfect(values[mid]):
            hi = mid
        else:
            lo = mid + 1
    t = float(values[lo])
    W = np.where(C <= t, C, np.inf)
    rows, cols = linear_sum_assignment(W)
    col = np.empty(n, dtype=np.int64)
    col[rows] = cols
    return col, t


def _assign_to_slots(
    acc: FloatArray, legs_nodes: FloatArray, legs_rider: FloatArray
) -> tuple[IntArray, float]:
    """Bottleneck-assign ``m`` sensors to ``k`` nodes and ``m - k`` rider slots.

    Returns, per sensor, the node index or ``k`` for a rider, and the bottleneck.
    """
    m, k = legs_nodes.shape
    if k > m:
        raise InfeasibleError(f"a tether needs {k} sensors, {m} available")
    C = np.empty((m, m))
    C[:, :k] = acc[:, None] + legs_nodes
    C[:, k:] = (acc + legs_rider)[:, None]
    col, b = bottleneck_assignment(C)
    if not np.isfinite(b):
        raise InfeasibleError("no obstacle-free path takes the sensors to the tether's nodes")
    return np.minimum(col, k), b


#: ``(stage index, accumulated travel (m,), legs (m, n_N + 1)) -> slot per sensor``.
SwitchChooser = Callable[[int, FloatArray, FloatArray], IntArray]


def _exact_switch(t: int, acc: FloatArray, legs: FloatArray) -> IntArray:
    slot, _ = _assign_to_slots(acc, legs[:, :-1], legs[:, -1])
    return slot


def run_allocation(
    stages: Sequence[Stage],
    p_start: ArrayLike,
    available: Sequence[int],
    distance: DistanceFunction,
    choose_switch: SwitchChooser = _exact_switch,
) -> Allocation:
    """Allocate stage by stage; switch stages are decided by ``choose_switch``.

    Parameters
    ----------
    stages : sequence of Stage
        The tethers in execution order.
    p_start : (n_S, 2) array_like
        Where every sensor starts [mm].
    available : sequence of int
        Sensors that take part; the others stay at their start.
    distance : callable
        Shortest obstacle-free path lengths between point sets.
    choose_switch : callable
        Slot per available sensor for a stage that is not order-keeping (default: exact
        bottleneck assignment).
    """
    pos = np.array(p_start, dtype=float).reshape(-1, 2)
    n_S = len(pos)
    avail = np.asarray(sorted(available), dtype=np.int64)
    acc = np.zeros(n_S)
    waypoints = [pos.copy()]
    allocated: list[tuple[int, ...]] = []
    prev: tuple[int, ...] | None = None
    for t, st in enumerate(stages):
        name = st.label or f"tether {t + 1}"
        nodes = np.asarray(st.p_GN, dtype=float).reshape(-1, 2)
        n_N = len(nodes)
        if n_N > len(avail):
            raise InfeasibleError(f"{name} needs {n_N} sensors, {len(avail)} available")
        targets = np.vstack([nodes, np.asarray(st.p_rider, dtype=float).reshape(1, 2)])
        legs = distance(pos[avail], targets)
        assign = np.full(n_N, -1, dtype=np.int64)
        new_pos = pos.copy()
        step = np.zeros(n_S)
        try:
            if st.keep_order and prev is not None:
                kept = [s for s in prev[:n_N] if s in set(avail.tolist())]
                assign[: len(kept)] = kept
                rest_rows = np.array(
                    [r for r, s in enumerate(avail) if s not in set(kept)], dtype=np.int64
                )
                extra = np.arange(len(kept), n_N)
                if len(rest_rows):
                    slot, _ = _assign_to_slots(
                        acc[avail[rest_rows]],
                        legs[np.ix_(rest_rows, extra)],
                        legs[rest_rows, -1],
                    )
                    for r, sl in zip(rest_rows, slot, strict=True):
                        if sl < len(extra):
                            assign[extra[sl]] = avail[r]
                slots = np.full(len(avail), n_N, dtype=np.int64)
                for j, s in enumerate(assign):
                    slots[np.searchsorted(avail, s)] = j
            else:
                slots = np.asarray(choose_switch(t, acc[avail], legs), dtype=np.int64)
                for r, sl in enumerate(slots):
                    if sl < n_N:
                        assign[sl] = avail[r]
        except InfeasibleError as exc:
            raise InfeasibleError(f"{name}: {exc}") from None
        if np.any(assign < 0):
            raise InfeasibleError(f"{name}: not every node received a sensor")
        for r, s in enumerate(avail):
            new_pos[s] = targets[slots[r]]
            step[s] = legs[r, slots[r]]
        if not np.all(np.isfinite(step)):
            raise InfeasibleError(
                f"{name}: no obstacle-free path takes the sensors to their places"
            )
        acc = acc + step
        pos = new_pos
        waypoints.append(pos.copy())
        prev = tuple(int(s) for s in assign)
        allocated.append(prev)
    return Allocation(
        sensors=tuple(allocated),
        waypoints=np.stack(waypoints, axis=1),
        travel=acc,
        objective=float(acc.max()) if n_S else 0.0,
    )


def allocate_exact(
    stages: Sequence[Stage],
    p_start: ArrayLike,
    available: Sequence[int],
    distance: DistanceFunction,
) -> Allocation:
    """Stage-wise allocation: the heuristic with exact bottleneck assignment at every switch.

    Optimal per stage, not over the whole plan (see :func:`allocate_optimal`). Its
    ``lower_bound`` is the root bound of the whole-plan search in the heuristic's space.
    """
    alloc = run_allocation(stages, p_start, available, distance)
    bound = allocation_lower_bound(stages, p_start, available, distance)
    return replace(alloc, method="stagewise", lower_bound=bound)


#: Allocation methods of :func:`allocate` (``"exact"`` is the old name of ``"stagewise"``).
METHODS = ("optimal", "optimal-full", "stagewise", "exact", "ga")


def _check_sizes(stages: Sequence[Stage], m: int) -> None:
    for t, st in enumerate(stages):
        n_N = len(np.asarray(st.p_GN).reshape(-1, 2))
        if n_N > m:
            name = st.label or f"tether {t + 1}"
            raise InfeasibleError(f"{name} needs {n_N} sensors, {m} available")


def _search_problem(
    stages: Sequence[Stage], p_start: FloatArray, avail: IntArray, distance: DistanceFunction
) -> tuple[list[FloatArray], list[FloatArray], list[int], IntArray]:
    """Places per stage, raw legs between consecutive places, ``n_k``, start classes."""
    P0 = p_start[avail]
    places = [P0] + [
        np.vstack(
            [
                np.asarray(st.p_GN, dtype=float).reshape(-1, 2),
                np.asarray(st.p_rider, dtype=float).reshape(1, 2),
            ]
        )
        for st in stages
    ]
    legs = [np.asarray(distance(places[k], places[k + 1]), dtype=float) for k in range(len(stages))]
    n_nodes = [len(p) - 1 for p in places[1:]]
    cls = np.array(
        [next(j for j in range(len(P0)) if np.array_equal(P0[j], P0[i])) for i in range(len(P0))],
        dtype=np.int64,
    )
    return places, legs, n_nodes, cls


def _masked(
    legs: list[FloatArray], n_nodes: list[int], stages: Sequence[Stage], space: str
) -> list[FloatArray]:
    moves = allowed_moves(n_nodes, [st.keep_order for st in stages], space)
    return [legs[0]] + [np.where(mv, D, np.inf) for mv, D in zip(moves, legs[1:], strict=True)]


def allocation_lower_bound(
    stages: Sequence[Stage],
    p_start: ArrayLike,
    available: Sequence[int],
    distance: DistanceFunction,
    space: str = "heuristic",
) -> float:
    """Lower bound on the optimum of eq. (4) in ``space`` (the whole-plan search's root bound).

    Every sensor's shortest trip through the stages, and for every node the cheapest trip of
    any sensor through it (docs/ALLOCATION.md); nan if there are no stages.
    """
    if not len(stages):
        return float("nan")
    pos = np.array(p_start, dtype=float).reshape(-1, 2)
    avail = np.asarray(sorted(available), dtype=np.int64)
    _check_sizes(stages, len(avail))
    _, legs, n_nodes, cls = _search_problem(stages, pos, avail, distance)
    return root_lower_bound(_masked(legs, n_nodes, stages, space), n_nodes, len(cls))


def allocate_optimal(
    stages: Sequence[Stage],
    p_start: ArrayLike,
    available: Sequence[int],
    distance: DistanceFunction,
    *,
    space: str = "heuristic",
    budget: int = 20_000,
    tie_budget: int = 1_000,
) -> Allocation:
    """Whole-plan optimal allocation: eq. (4) over all stages, ties by least total travel.

    Branch and bound (:mod:`~tetherswarm.planning.allocation_exact`) over the heuristic's
    space (default) or all of eq. (15) (``space="full"``), started from the stage-wise
    allocation (for ``"full"``, from the best allocation in the heuristic's space). Within
    ``budget`` search nodes the result is proven optimal (``method`` ``"optimal"`` /
    ``"optimal-full"``, ``lower_bound == objective``); otherwise it is the best plan found,
    never worse than the stage-wise one, with the root lower bound (``method`` ``"bounded"`` /
    ``"bounded-full"``).
    """
    if space not in SPACES:
        raise ValueError(f"space: must be one of {SPACES}, got {space!r}")
    pos = np.array(p_start, dtype=float).reshape(-1, 2)
    n_S = len(pos)
    avail = np.asarray(sorted(available), dtype=np.int64)
    _check_sizes(stages, len(avail))
    places, legs, n_nodes, cls = _search_problem(stages, pos, avail, distance)
    incumbent: list[IntArray] | None = None
    failure: InfeasibleError | None = None
    try:
        if space == "full":  # the heuristic's space is part of eq. (15)'s: start from its best
            start = allocate_optimal(
                stages, pos, avail.tolist(), distance, budget=budget, tie_budget=tie_budget
            )
        else:
            start = run_allocation(stages, pos, avail.tolist(), distance)
    except InfeasibleError as exc:
        failure = exc
    else:
        incumbent = []
        for k, on_nodes in enumerate(start.sensors):
            sl = np.full(len(avail), n_nodes[k], dtype=np.int64)
            sl[np.searchsorted(avail, on_nodes)] = np.arange(len(on_nodes))
            incumbent.append(sl)
    res = search_allocation(
        _masked(legs, n_nodes, stages, space) if stages else [],
        n_nodes,
        cls,
        incumbent=incumbent,
        budget=budget,
        tie_budget=tie_budget,
    )
    if stages and not res.slots:
        raise failure or InfeasibleError(
            "no allocation takes the sensors to the tethers' nodes along obstacle-free paths"
        )
    acc = np.zeros(n_S)
    waypoints = [pos.copy()]
    sensors: list[tuple[int, ...]] = []
    prev = np.arange(len(avail))
    for k, sl in enumerate(res.slots):
        acc[avail] += legs[k][prev, sl]
        cur = waypoints[-1].copy()
        cur[avail] = places[k + 1][sl]
        waypoints.append(cur)
        node_of = np.full(n_nodes[k], -1, dtype=np.int64)
        on = sl < n_nodes[k]
        node_of[sl[on]] = avail[on]
        sensors.append(tuple(int(s) for s in node_of))
        prev = sl
    suffix = "-full" if space == "full" else ""
    return Allocation(
        sensors=tuple(sensors),
        waypoints=np.stack(waypoints, axis=1),
        travel=acc,
        objective=float(acc.max()) if n_S else 0.0,
        method=("optimal" if res.optimal else "bounded") + suffix,
        lower_bound=res.lower_bound if stages else float("nan"),
    )


def switch_stages(stages: Sequence[Stage]) -> list[int]:
    """Return the indices of the stages optimised by assignment (not order-keeping)."""
    return [t for t, st in enumerate(stages) if not (st.keep_order and t > 0)]


def allocate_ga(
    stages: Sequence[Stage],
    p_start: ArrayLike,
    available: Sequence[int],
    distance: DistanceFunction,
    *,
    rng: np.random.Generator,
    population: int = 40,
    generations: int = 60,
    crossover_rate: float = 0.7,
    mutation_rate: float = 0.3,
) -> Allocation:
    """Allocate with the paper's GA over the switch stages (``ga`` extra: deap).

    The GA is seeded from the exact solution.

    A genome holds one permutation of the available sensors per switch stage (the first
    ``n_N`` entries take the nodes in order, the rest ride); order-keeping stages follow the
    heuristic. Fitness is eq. (4) over the whole plan. Operators (ordered crossover per
    stage, swap mutation, tournament selection) draw from ``rng`` only — deap's own operators
    use the global ``random`` module, so they are not used. The exact solution is in the
    initial population and the hall of fame keeps the best, so the result is never worse.
    """
    from deap import base, tools  # lazy: the ``ga`` extra

    avail = np.asarray(sorted(available), dtype=np.int64)
    m = len(avail)
    sw = switch_stages(stages)
    exact = allocate_exact(stages, p_start, avail.tolist(), distance)

    def genome_of(alloc: Allocation) -> list[list[int]]:
        genes = []
        for t in sw:
            on = [int(np.searchsorted(avail, s)) for s in alloc.sensors[t]]
            rest = [r for r in range(m) if r not in set(on)]
            genes.append(on + rest)
        return genes

    def decode(genes: list[list[int]]) -> SwitchChooser:
        where = {t: g for t, g in zip(sw, genes, strict=True)}

        def choose(t: int, acc: FloatArray, legs: FloatArray) -> IntArray:
            n_N = legs.shape[1] - 1
            slots = np.full(m, n_N, dtype=np.int64)
            for j, r in enumerate(where[t][:n_N]):
                slots[r] = j
            return slots

        return choose

    cache: dict[tuple[tuple[int, ...], ...], float] = {}

    def fitness(genes: list[list[int]]) -> float:
        key = tuple(tuple(g) for g in genes)
        if key not in cache:
            try:
                cache[key] = run_allocation(
                    stages, p_start, avail.tolist(), distance, decode(genes)
                ).objective
            except InfeasibleError:
                cache[key] = float("inf")
        return cache[key]

    class _Fitness(base.Fitness):
        weights = (-1.0,)

    class _Individual(list):
        def __init__(self, genes: list[list[int]]) -> None:
            super().__init__([list(g) for g in genes])
            self.fitness = _Fitness()

    def evaluate(ind: _Individual) -> tuple[float]:
        return (fitness(list(ind)),)

    def ordered_cx(a: list[int], b: list[int]) -> tuple[list[int], list[int]]:
        if len(a) < 2:
            return list(a), list(b)
        i, j = sorted(rng.choice(len(a), size=2, replace=False).tolist())

        def child(p: list[int], q: list[int]) -> list[int]:
            middle = p[i : j + 1]
            fill = [x for x in q if x not in set(middle)]
            return fill[:i] + middle + fill[i:]

        return child(a, b), child(b, a)

    def mutate(g: list[int]) -> list[int]:
        g = list(g)
        if len(g) >= 2:
            i, j = rng.choice(len(g), size=2, replace=False)
            g[i], g[j] = g[j], g[i]
        return g

    seed_genes = genome_of(exact)
    pop = [_Individual(seed_genes)]
    while len(pop) < population:
        if len(pop) % 2:
            pop.append(_Individual([mutate(g) for g in seed_genes]))
        else:
            pop.append(_Individual([rng.permutation(m).tolist() for _ in sw]))
    for ind in pop:
        ind.fitness.values = evaluate(ind)
    hof = tools.HallOfFame(1)
    hof.update(pop)
    for _ in range(generations):
        # Tournament selection (size 3) from rng.
        picks = [
            min(rng.choice(len(pop), size=3, replace=False), key=lambda k: pop[k].fitness.values[0])
            for _ in range(len(pop))
        ]
        off = [_Individual(list(pop[k])) for k in picks]
        for a, b in zip(off[::2], off[1::2], strict=False):
            if rng.random() < crossover_rate:
                for s in range(len(sw)):
                    a[s], b[s] = ordered_cx(a[s], b[s])
        for ind in off:
            if rng.random() < mutation_rate and sw:
                s = int(rng.integers(len(sw)))
                ind[s] = mutate(ind[s])
            ind.fitness.values = evaluate(ind)
        pop = off
        hof.update(pop)
    best = list(hof[0])
    alloc = run_allocation(stages, p_start, avail.tolist(), distance, decode(best))
    return replace(alloc, method="ga", lower_bound=exact.lower_bound)


def allocate(
    stages: Sequence[Stage],
    p_start: ArrayLike,
    available: Sequence[int],
    distance: DistanceFunction,
    method: str = "optimal",
    *,
    rng: np.random.Generator | None = None,
) -> Allocation:
    """Allocate with one of :data:`METHODS` (``rng`` is used by ``"ga"`` only)."""
    if method == "optimal":
        return allocate_optimal(stages, p_start, available, distance)
    if method == "optimal-full":
        return allocate_optimal(stages, p_start, available, distance, space="full")
    if method in ("stagewise", "exact"):
        return allocate_exact(stages, p_start, available, distance)
    if method == "ga":
        return allocate_ga(
            stages, p_start, available, distance, rng=rng or np.random.default_rng(0)
        )
    raise ValueError(f"allocation: must be one of {', '.join(METHODS)}, got {method!r}")
