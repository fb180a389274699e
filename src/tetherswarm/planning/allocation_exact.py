"""Whole-plan optimal sensor allocation (eq. 4) by depth-first branch and bound.

The problem (docs/ALLOCATION.md): stages ``k = 0..T-1`` (the tethers in execution order),
``m`` available sensors; at stage ``k`` each of the ``n_k`` nodes holds one sensor and the
others ride at the stage's rider point. A sensor's travel is the sum of its legs (shortest
obstacle-free path lengths between consecutive places). Minimise the largest travel (eq. 4),
ties broken by the smallest total travel. Two search spaces:

``"heuristic"`` (the paper's order heuristic, IV.A.2)
    Stage 0 and every stage that is not order-keeping are free (any one-to-one map of the
    nodes to the sensors). At an order-keeping stage ``k``: node ``j < min(n_k, n_{k-1})``
    keeps the sensor it had at ``k - 1``; nodes ``j >= n_{k-1}`` (the tether grew) take
    distinct sensors that rode at ``k - 1``; all other sensors ride.
``"full"``
    Every stage free: the space of eq. (15).

Both are searched exactly. The search walks the stages in order and, inside a stage, fills
the node whose best possible sensor is worst first (fail-first), trying sensors cheapest first.
A branch is cut when a lower bound on its best completion is not better than the best plan
found (seeded with a given plan, e.g. the stage-wise one). The lower bound is the largest of

- every sensor's travel so far plus the shortest completion of its trip through the remaining
  stages (every sensor has a place at every stage), and
- for every node still to be filled (this stage or later), the least over the sensors of their
  travel so far plus the shortest trip through that node to the end (someone must stand
  there),

with the matching sums for the total-travel tie-break. Sensors in the same place with the same
travel so far are interchangeable, so only one of them is tried per choice, and a state (the
multiset of (place, travel)) met again at the same stage is not searched again. Both are
exact reductions: they drop only branches equivalent to one already searched.

The search runs in two phases: the bottleneck (largest travel) first, then the least total
travel among the plans with that bottleneck. Each phase has a budget of search nodes; a phase
that exhausts it returns the best plan found and a lower bound: the larger of the root's bound
and the least bound of the branches it left unsearched, so the caller can report the
optimality gap.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: The search spaces of :func:`search_allocation`.
SPACES = ("heuristic", "full")


@dataclass(frozen=True)
class SearchResult:
    """Outcome of :func:`search_allocation`.

    Parameters
    ----------
    slots : tuple of (m,) int ndarray
        Per stage, the place of every available sensor (``0..n_k - 1`` a node, ``n_k`` riding);
        empty if no feasible plan was found.
    objective : float
        Largest travel of the best plan found [mm] (``inf`` if none).
    total : float
        Its total travel [mm].
    lower_bound : float
        Proven lower bound on the optimal largest travel [mm]: ``objective`` when the
        bottleneck phase finished, else the larger of the root bound and the least bound of the
        branches left unsearched.
    optimal : bool
        The bottleneck phase finished: ``objective`` is the optimum of eq. (4) in the space.
    total_optimal : bool
        The tie-break phase finished too: ``total`` is the least among the optima.
    nodes : int
        Search nodes visited (both phases).
    """

    slots: tuple[IntArray, ...]
    objective: float
    total: float
    lower_bound: float
    optimal: bool
    total_optimal: bool
    nodes: int


def allowed_moves(
    n_nodes: Sequence[int], keep_order: Sequence[bool], space: str
) -> list[BoolArray]:
    """Return the moves allowed between consecutive stages in a search space.

    Parameters
    ----------
    n_nodes : sequence of int
        ``n_k`` per stage.
    keep_order : sequence of bool
        Whether stage ``k`` is order-keeping (ignored for stage 0).
    space : {"heuristic", "full"}

    Returns
    -------
    list of (n_{k-1} + 1, n_k + 1) bool ndarray
        Entry ``k - 1`` for stage ``k >= 1``: ``[a, b]`` is true if a sensor at place ``a`` of
        stage ``k - 1`` may take place ``b`` of stage ``k`` (the last index is riding).

    >>> [m.astype(int).tolist() for m in allowed_moves([1, 2], [False, True], "heuristic")]
    [[[1, 0, 0], [0, 1, 1]]]
    """
    if space not in SPACES:
        raise ValueError(f"space: must be one of {SPACES}, got {space!r}")
    out = []
    for k in range(1, len(n_nodes)):
        n_prev, n = int(n_nodes[k - 1]), int(n_nodes[k])
        if space == "full" or not keep_order[k]:
            out.append(np.ones((n_prev + 1, n + 1), dtype=bool))
            continue
        M = np.zeros((n_prev + 1, n + 1), dtype=bool)
        for a in range(n_prev):
            M[a, a if a < n else n] = True
        M[n_prev, n] = True
        M[n_prev, n_prev:n] = True
        out.append(M)
    return out


def optimality_gap(objective: float, lower_bound: float) -> float:
    """``objective / lower_bound - 1``; 0 if they are equal, nan if the bound is unknown.

    >>> optimality_gap(110.0, 100.0) == 0.1, optimality_gap(5.0, 5.0)
    (True, 0.0)
    """
    if not np.isfinite(lower_bound) or not np.isfinite(objective):
        return float("nan")
    if objective <= lower_bound:
        return 0.0
    return float(objective / lower_bound - 1.0) if lower_bound > 0 else float("inf")


def _minplus(A: FloatArray, B: FloatArray) -> FloatArray:
    """``C[a, f] = min_b A[a, b] + B[b, f]``."""
    if B.shape[1] == 0:
        return np.zeros((A.shape[0], 0))
    return np.min(A[:, :, None] + B[None, :, :], axis=1)


class _Budget(Exception):
    pass


class _Search:
    """Branch and bound over the stages; see the module docstring."""

    def __init__(
        self, legs: list[FloatArray], n_nodes: list[int], start_class: IntArray, tol: float
    ) -> None:
        self.D = legs  # D[k]: (places before stage k, n_k + 1), inf where not allowed
        self.n = n_nodes
        self.T = len(legs)
        self.m = len(start_class)
        self.start_class = start_class
        self.tol = tol
        T = self.T
        # rem[k][b]: shortest completion from place b of stage k to the end.
        self.rem: list[FloatArray] = [np.zeros(0)] * T
        if T:
            self.rem[T - 1] = np.zeros(n_nodes[T - 1] + 1)
        for k in range(T - 2, -1, -1):
            self.rem[k] = np.min(legs[k + 1] + self.rem[k + 1][None, :], axis=1)
        # remL[k][a]: shortest completion from place a before stage k (remL[T] = 0).
        self.remL = [np.min(legs[k] + self.rem[k][None, :], axis=1) for k in range(T)]
        # cover[k][a, f]: from place a before stage k, the shortest trip through node f of a
        # stage >= k to the end.
        self.cover: list[FloatArray] = [np.zeros((0, 0))] * (T + 1)
        self.cover[T] = np.zeros((n_nodes[T - 1] + 1 if T else self.m, 0))
        for k in range(T - 1, -1, -1):
            here = legs[k][:, : n_nodes[k]] + self.rem[k][None, : n_nodes[k]]
            self.cover[k] = np.hstack([here, _minplus(legs[k], self.cover[k + 1])])
        # Column groups of cover[k] by stage (for the distinct-sensors bound).
        self.groups = [
            np.cumsum([0] + [n_nodes[u] for u in range(k, T - 1)]).astype(np.intp) for k in range(T)
        ]
        self.need = [np.array([n_nodes[u] - 1 for u in range(k, T)]) for k in range(T)]
        self.best_max = np.inf
        self.best_tot = np.inf
        self.best_slots: tuple[IntArray, ...] = ()
        self.phase = 1
        self.nodes = 0
        self.budget = 0
        self.seen: set[tuple[object, ...]] = set()
        self.stack: list[IntArray] = []
        self.open: list[list[float]] = []
        self.interrupted_bound = -np.inf

    # --- bounds and comparisons -------------------------------------------------------
    def prune(self, lb_max: float, lb_tot: float) -> bool:
        if self.phase == 1:
            return lb_max >= self.best_max - self.tol
        return lb_max > self.best_max + self.tol or lb_tot >= self.best_tot - self.tol

    def better(self, mx: float, tot: float) -> bool:
        if self.phase == 1:
            return mx < self.best_max - self.tol
        return mx <= self.best_max + self.tol and tot < self.best_tot - self.tol

    def boundary_bound(self, k: int, slot: IntArray, acc: FloatArray) -> tuple[float, float]:
        if k == self.T:
            return float(acc.max(initial=0.0)), float(acc.sum())
        own = acc + self.remL[k][slot]
        lb = float(own.max(initial=0.0))
        C = self.cover[k]
        if C.shape[1]:
            M = acc[:, None] + C[slot]
            lb = max(lb, float(M.min(axis=0).max()))
            # The n_u nodes of stage u need n_u distinct sensors: the n_u-th smallest of the
            # sensors' cheapest covers of stage u bounds it from below.
            R = np.sort(np.minimum.reduceat(M, self.groups[k], axis=1), axis=0)
            lb = max(lb, float(R[self.need[k], np.arange(R.shape[1])].max()))
        return lb, float(own.sum())

    def root_bound(self) -> float:
        """Lower bound on eq. (4) before any choice."""
        return self.boundary_bound(0, np.arange(self.m, dtype=np.int64), np.zeros(self.m))[0]

    # --- search ----------------------------------------------------------------------------
    def run(self, phase: int, budget: int) -> bool:
        """Run one phase; return whether it finished within ``budget`` search nodes."""
        self.phase = phase
        self.budget = self.nodes + budget
        self.seen = set()
        self.stack = []
        self.open = []
        slot = np.arange(self.m, dtype=np.int64)
        acc = np.zeros(self.m)
        try:
            self.stage(0, slot, acc)
        except _Budget:
            self.interrupted_bound = self.open_bound()
            return False
        return True

    def stage(self, k: int, slot: IntArray, acc: FloatArray) -> None:
        if k == self.T:
            mx, tot = float(acc.max(initial=0.0)), float(acc.sum())
            if self.better(mx, tot):
                self.best_max, self.best_tot = mx, tot
                self.best_slots = tuple(s.copy() for s in self.stack)
            return
        lb, lt = self.boundary_bound(k, slot, acc)
        if self.prune(lb, lt):
            return
        if k > 0:
            key = (k, *sorted(zip(slot.tolist(), acc.tolist(), strict=True)))
            if key in self.seen:
                return
            self.seen.add(key)
        n = self.n[k]
        base = acc[:, None] + self.D[k][slot]  # (m, n + 1): travel after going to place b
        cls = self.start_class if k == 0 else slot
        own = acc + self.remL[k][slot]
        self.fill(
            k,
            base,
            cls,
            acc,
            np.full(self.m, -1, dtype=np.int64),
            list(range(n)),
            0.0,
            float(own.sum()),
            own,
        )

    def fill(
        self,
        k: int,
        base: FloatArray,
        cls: IntArray,
        acc: FloatArray,
        new_slot: IntArray,
        free: list[int],
        lb_assigned: float,
        lb_tot: float,
        own: FloatArray,
    ) -> None:
        self.nodes += 1
        if self.nodes > self.budget:
            raise _Budget
        n = self.n[k]
        rem = self.rem[k]
        un = np.flatnonzero(new_slot < 0)
        if not free:
            ride = base[un, n]
            if not np.all(np.isfinite(ride)):
                return
            slot2 = new_slot.copy()
            slot2[un] = n
            acc2 = base[np.arange(self.m), slot2]
            self.stack.append(slot2)
            self.stage(k + 1, slot2, acc2)
            self.stack.pop()
            return
        if len(un) == 0:
            return
        cols = np.asarray(free, dtype=np.intp)
        C = base[np.ix_(un, cols)] + rem[cols][None, :]
        mins = C.min(axis=0)
        col = int(np.argmax(mins))
        lb_un = float(own[un].max(initial=0.0))
        node_lb = max(lb_assigned, float(mins[col]), lb_un)
        if self.prune(node_lb, lb_tot):
            return
        b = free[col]
        order = np.argsort(C[:, col], kind="stable")
        tried: set[tuple[int, float]] = set()
        choices: list[tuple[int, float]] = []  # (sensor, cost), cheapest first, one per class
        for r in order:
            c = float(C[r, col])
            if not np.isfinite(c):
                break
            s = int(un[r])
            key = (int(cls[s]), float(acc[s]))
            if key not in tried:
                tried.add(key)
                choices.append((s, c))
        rest = free[:col] + free[col + 1 :]
        # Open branches for the bound of an interrupted search: [node bound, cost of the
        # branch being searched, cost of the cheapest branch not yet searched].
        entry = [node_lb, np.inf, np.inf]
        self.open.append(entry)
        for i, (s, c) in enumerate(choices):
            entry[1] = c
            entry[2] = choices[i + 1][1] if i + 1 < len(choices) else np.inf
            new_slot[s] = b
            self.fill(
                k,
                base,
                cls,
                acc,
                new_slot,
                rest,
                max(lb_assigned, c),
                lb_tot - own[s] + c,
                own,
            )
            new_slot[s] = -1
        self.open.pop()

    def open_bound(self) -> float:
        """Lower bound on eq. (4) over what an interrupted phase-1 search left unsearched.

        Every branch not yet searched lies under an open entry: its bound is at least the
        larger of its node's bound and its own cost; the branch searched last (under the
        deepest entry) was interrupted, so it counts too.
        """
        lb = self.best_max
        for e in self.open:
            lb = min(lb, max(e[0], e[2]))
        if self.open:
            lb = min(lb, max(self.open[-1][0], self.open[-1][1]))
        return float(lb)


def root_lower_bound(legs: Sequence[FloatArray], n_nodes: Sequence[int], m: int) -> float:
    """Lower bound on eq. (4) before any choice (arguments as :func:`search_allocation`)."""
    D = [np.asarray(x, dtype=float) for x in legs]
    return _Search(D, [int(x) for x in n_nodes], np.zeros(m, dtype=np.int64), 0.0).root_bound()


def search_allocation(
    legs: Sequence[FloatArray],
    n_nodes: Sequence[int],
    start_class: ArrayLike,
    *,
    incumbent: Sequence[IntArray] | None = None,
    budget: int = 20_000,
    tie_budget: int = 1_000,
) -> SearchResult:
    """Minimise eq. (4), ties by least total travel, over the moves allowed in ``legs``.

    Parameters
    ----------
    legs : sequence of ndarray
        ``legs[k]``: (places before stage ``k``, ``n_k + 1``) leg lengths [mm] from each place
        of the previous stage (for stage 0, from each sensor's start) to each node of stage
        ``k`` and to its rider point (last column); ``inf`` marks a move that is not allowed
        or has no obstacle-free path.
    n_nodes : sequence of int
        ``n_k``.
    start_class : sequence of int
        Per sensor, the index of the first sensor with the same start (sensors with the same
        start are interchangeable).
    incumbent : sequence of (m,) int ndarray, optional
        A feasible plan (places per stage) to start from, e.g. the stage-wise one.
    budget : int
        Search nodes allowed for the bottleneck phase.
    tie_budget : int
        Search nodes allowed for the tie-break phase (least total travel).
    """
    D = [np.asarray(x, dtype=float) for x in legs]
    n = [int(x) for x in n_nodes]
    cls = np.asarray(start_class, dtype=np.int64)
    m = len(cls)
    scale = max((float(np.max(x[np.isfinite(x)], initial=0.0)) for x in D), default=0.0)
    search = _Search(D, n, cls, tol=1e-9 * (1.0 + scale * max(len(D), 1)))
    if incumbent is not None and len(incumbent) == len(D):
        prev = np.arange(m, dtype=np.int64)
        acc = np.zeros(m)
        for k, sl in enumerate(incumbent):
            acc = acc + D[k][prev, sl]
            prev = np.asarray(sl, dtype=np.int64)
        if np.all(np.isfinite(acc)):
            search.best_max = float(acc.max(initial=0.0))
            search.best_tot = float(acc.sum())
            search.best_slots = tuple(np.asarray(s, dtype=np.int64).copy() for s in incumbent)
    root = search.root_bound()
    optimal = search.run(1, budget)
    lower = search.best_max
    if not optimal:
        lower = min(max(root, search.interrupted_bound), search.best_max)
        # The unsearched branches cannot beat the best plan: it is optimal all the same.
        optimal = bool(lower >= search.best_max - search.tol)
        lower = search.best_max if optimal else lower
    total_optimal = False
    if optimal and np.isfinite(search.best_max):
        total_optimal = search.run(2, tie_budget)
    return SearchResult(
        slots=search.best_slots,
        objective=search.best_max,
        total=search.best_tot,
        lower_bound=float(lower),
        optimal=optimal,
        total_optimal=total_optimal,
        nodes=search.nodes,
    )
