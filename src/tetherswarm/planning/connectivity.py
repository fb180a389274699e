"""Outer loop of tether formation (eq. 1, IV.A.1.iii–iv): the connectivity point per configuration.

The choices are coupled: switching from ``L_a`` at ``C_{i-1}`` to ``L_b`` at ``C_i`` needs an
intermediate tether from ``C_{i-1}``'s centroid to ``L_b`` — which is exactly the candidate
tether of ``C_{i-1}`` to ``L_b`` — so the switch is allowed only if that tether is feasible.

Input of both solvers is a cost table ``cost`` of shape ``(n + 1, K)``: row 0 is the
configuration the swarm starts from (``C_{first-1}``, used only for the intermediate tether of
the first step), rows ``1..n`` the configurations to plan, columns the candidate connectivity
points; ``inf`` marks an infeasible tether. The objective is the sum of eq. (10) over the
final tethers, ties broken by fewer switches.

- :func:`solve_exact`: dynamic programming (Viterbi) over states = connectivity points,
  ``O(n K^2)``; exact.
- :func:`solve_tabu`: the paper's Tabu search over whole sequences, seeded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Unreachable:
    """No feasible sequence: the first planned row (1-based) at which every state is dead.

    ``finals_feasible`` tells whether some final tether of that row was feasible (then the
    failure is that no intermediate tether leads to it).
    """

    row: int
    finals_feasible: bool


def _tol(a: float) -> float:
    return 1e-9 * (1.0 + abs(a))


def sequence_objective(cost: FloatArray, k0: int, seq: IntArray) -> tuple[float, int]:
    """``(sum of final costs, switches)`` of a sequence; ``(inf, switches)`` if infeasible."""
    prev = k0
    total = 0.0
    switches = 0
    for r, k in enumerate(seq, start=1):
        if k != prev:
            switches += 1
            if not np.isfinite(cost[r - 1, k]):
                return float("inf"), switches
        total += float(cost[r, k])
        prev = int(k)
    return total, switches


def solve_exact(cost: FloatArray, k0: int) -> IntArray | Unreachable:
    """Optimal connectivity sequence by dynamic programming.

    Parameters
    ----------
    cost : (n + 1, K) ndarray
        See the module notes.
    k0 : int
        Column of the initial connectivity point (the swarm is connected to it at row 0).

    Returns
    -------
    (n,) int ndarray or Unreachable
        Column chosen for each planned row.

    Switching to column 1 at row 1 is cheaper and its intermediate tether (row 0) exists;
    switching back at row 2 needs the row-1 tether to column 0, which exists too:

    >>> c = np.array([[1.0, 9.0], [5.0, 1.0], [5.0, np.inf]])
    >>> solve_exact(c, 0).tolist()
    [1, 0]
    """
    n1, K = cost.shape
    n = n1 - 1
    finite = np.isfinite(cost)
    # Value of state k at row r: (cost so far, switches); backpointers per row.
    val = np.full(K, np.inf)
    sw = np.zeros(K, dtype=np.int64)
    val_prev = np.full(K, np.inf)
    val_prev[k0] = 0.0
    sw_prev = np.zeros(K, dtype=np.int64)
    back = np.zeros((n, K), dtype=np.int64)
    for r in range(1, n + 1):
        val = np.full(K, np.inf)
        sw = np.zeros(K, dtype=np.int64)
        alive = np.flatnonzero(np.isfinite(val_prev))
        for b in range(K):
            if not finite[r, b]:
                continue
            best, best_sw, best_a = np.inf, 0, -1
            for a in alive:
                if a != b and not finite[r - 1, b]:
                    continue
                v = val_prev[a]
                s = sw_prev[a] + (a != b)
                if (
                    best_a < 0
                    or v < best - _tol(best)
                    or (abs(v - best) <= _tol(best) and s < best_sw)
                ):
                    best, best_sw, best_a = v, int(s), int(a)
            if best_a >= 0:
                val[b] = best + cost[r, b]
                sw[b] = best_sw
                back[r - 1, b] = best_a
        if not np.isfinite(val).any():
            return Unreachable(row=r, finals_feasible=bool(finite[r].any()))
        val_prev, sw_prev = val, sw
    # Best final state, then follow the back-pointers.
    order = np.lexsort((sw, val))
    k = int(order[0])
    best = val[k]
    for cand in order:
        if abs(val[cand] - best) <= _tol(best) and sw[cand] < sw[k]:
            k = int(cand)
    seq = np.zeros(n, dtype=np.int64)
    for r in range(n, 0, -1):
        seq[r - 1] = k
        k = int(back[r - 1, k])
    return seq


def _batch_objective(
    cost: FloatArray, k0: int, S: IntArray
) -> tuple[IntArray, FloatArray, IntArray]:
    """Violations, cost sum (finite parts) and switches of a batch of sequences ``(m, n)``."""
    m, n = S.shape
    rows = np.arange(1, n + 1)
    finals = cost[rows[None, :], S]
    prev = np.concatenate([np.full((m, 1), k0), S[:, :-1]], axis=1)
    switch = S != prev
    inter = cost[(rows - 1)[None, :], S]
    bad_inter = switch & ~np.isfinite(inter)
    bad_final = ~np.isfinite(finals)
    viol = bad_inter.sum(axis=1) + bad_final.sum(axis=1)
    total = np.where(bad_final, 0.0, finals).sum(axis=1)
    return viol.astype(np.int64), total, switch.sum(axis=1).astype(np.int64)


def _key(viol: int, total: float, switches: int) -> tuple[int, float, int]:
    return (viol, round(total, 9), switches)


def solve_tabu(
    cost: FloatArray,
    k0: int,
    *,
    rng: np.random.Generator,
    max_iter: int = 200,
    tenure: int = 7,
    patience: int = 40,
    restarts: int = 3,
) -> IntArray | Unreachable:
    """Find the connectivity sequence by Tabu search (the paper's outer-loop engine, [82]).

    A solution is a whole sequence; a move sets one configuration's connectivity point, or
    one configuration and all after it (a switch that is kept). The objective is
    lexicographic: violations (infeasible final or intermediate tethers), then the sum of
    eq. (10), then switches. Recently changed (configuration, old value) pairs are tabu for
    ``tenure`` iterations unless the move beats the best known (aspiration). The start is
    the greedy per-configuration choice, then ``restarts - 1`` random starts.

    Returns
    -------
    (n,) int ndarray or Unreachable
        The best sequence found; :class:`Unreachable` if none was feasible (the reported row
        is the first whose finals are all infeasible, or the first violated row of the best).
    """
    n1, K = cost.shape
    n = n1 - 1
    finite = np.isfinite(cost)
    best_seq: IntArray | None = None
    best_key = (n * 2 + 1, np.inf, n + 1)
    for attempt in range(restarts):
        if attempt == 0:
            noisy = np.where(finite[1:], cost[1:], np.inf)
            cur = np.where(finite[1:].any(axis=1), np.argmin(noisy, axis=1), k0).astype(np.int64)
        else:
            cur = rng.integers(0, K, size=n).astype(np.int64)
        v, t, s = _batch_objective(cost, k0, cur[None, :])
        cur_key = _key(int(v[0]), float(t[0]), int(s[0]))
        if cur_key < best_key:
            best_key, best_seq = cur_key, cur.copy()
        tabu: dict[tuple[int, int], int] = {}
        stale = 0
        for it in range(max_iter):
            # Neighbourhood: single-position and suffix moves to every other value.
            pos = np.repeat(np.arange(n), K)
            val = np.tile(np.arange(K), n)
            keep = val != cur[pos]
            pos, val = pos[keep], val[keep]
            m = len(pos)
            if m == 0:
                break
            single = np.repeat(cur[None, :], m, axis=0)
            single[np.arange(m), pos] = val
            suffix = np.repeat(cur[None, :], m, axis=0)
            mask = np.arange(n)[None, :] >= pos[:, None]
            suffix = np.where(mask, val[:, None], suffix)
            cand = np.vstack([single, suffix])
            cpos = np.concatenate([pos, pos])
            v, t, s = _batch_objective(cost, k0, cand)
            order = np.lexsort((rng.random(len(cand)), s, np.round(t, 9), v))
            moved = False
            for c in order:
                key = _key(int(v[c]), float(t[c]), int(s[c]))
                p = int(cpos[c])
                is_tabu = tabu.get((p, int(cand[c, p])), -1) >= it
                if is_tabu and not key < best_key:
                    continue
                tabu[(p, int(cur[p]))] = it + tenure
                cur = cand[c].copy()
                cur_key = key
                moved = True
                break
            if not moved:
                break
            if cur_key < best_key:
                best_key, best_seq = cur_key, cur.copy()
                stale = 0
            else:
                stale += 1
                if stale >= patience:
                    break
    assert best_seq is not None
    if best_key[0] > 0:
        dead = np.flatnonzero(~finite[1:].any(axis=1))
        if len(dead):
            return Unreachable(row=int(dead[0]) + 1, finals_feasible=False)
        # Tabu found no feasible sequence: report the first violated row of its best.
        rows = np.arange(1, n + 1)
        prev = np.concatenate([[k0], best_seq[:-1]])
        bad = ~finite[rows, best_seq] | ((best_seq != prev) & ~finite[rows - 1, best_seq])
        return Unreachable(row=int(np.argmax(bad)) + 1, finals_feasible=True)
    return best_seq
