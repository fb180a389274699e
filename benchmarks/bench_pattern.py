"""The cached Jacobian pattern: linearize + normal equations with and without it.

:func:`~tetherswarm.estimation.solver.solve` indexes the Jacobian's sparsity once per
problem (:class:`~tetherswarm.estimation.factors.Pattern`) and then computes values only.
This times one linearization with its normal equations, at a perturbed point, indexing anew
(as every iteration did before) and with the problem's pattern, on the grid teams of
``bench_localization.py`` (joint prior over none, Huber weights), best of ``rounds``, and
prints the ratio and one whole joint solve for scale. Prints, never asserts.

Run: ``python benchmarks/bench_pattern.py [sizes ...]`` (default 30 100 300 1000).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from bench_localization import grid_team

from tetherswarm.estimation.factors import (
    Layout,
    huber_weights,
    linearize,
    linearize_pattern,
    normal_equations,
)
from tetherswarm.estimation.problem import prepare, split_priors
from tetherswarm.estimation.solver import DENSE_LIMIT, solve
from tetherswarm.estimation.types import LocalizerParams


def best_of(f, rounds: int) -> float:
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def one_size(n: int, rounds: int) -> str:
    params = LocalizerParams()
    meas, prior, _, world, sensing = grid_team(n)
    prep = prepare(meas, n, world, sensing, None)
    free = np.ones(len(prep.part), dtype=bool)
    free[prep.home] = False
    fidx = np.flatnonzero(free)
    pri, _, _, _ = split_priors(prior, prep.part, fidx, None, params)
    layout = Layout.create(free, np.zeros(len(prep.landmarks), dtype=bool))
    X = prior.X_GM[prep.part].copy()
    X[prep.home] = 0.0
    Q = np.zeros((0, 2))
    dense = layout.n_var <= DENSE_LIMIT
    _, _, _, pattern = linearize_pattern(X, Q, prep.graph, pri, layout)
    X2 = X + np.random.default_rng(1).normal(size=X.shape) * np.array([3.0, 3.0, 0.03])

    def anew() -> None:
        r, rows, cols, vals, nm = linearize(X2, Q, prep.graph, pri, layout)
        normal_equations(r, rows, cols, vals, layout.n_var, huber_weights(r, nm, 1.5), dense)

    def cached() -> None:
        r, rows, cols, vals, nm = linearize(X2, Q, prep.graph, pri, layout, pattern=pattern)
        w = huber_weights(r, nm, 1.5)
        normal_equations(r, rows, cols, vals, layout.n_var, w, dense, pattern)

    anew(), cached()  # warm up
    t_a = best_of(anew, rounds)
    t_c = best_of(cached, rounds)
    t0 = time.perf_counter()
    sol = solve(X, Q, prep.graph, pri, layout, huber_threshold=1.5)
    t_s = time.perf_counter() - t0
    return (f"{n:>6} {dense!s:>5} {1e3 * t_a:>10.2f} {1e3 * t_c:>13.2f} {t_a / t_c:>6.2f} "
            f"{1e3 * t_s:>11.1f} {sol.iterations:>4}")  # fmt: skip


def main(sizes: list[int], rounds: int = 7) -> None:
    print(f"{'n':>6} {'dense':>5} {'anew [ms]':>10} {'pattern [ms]':>13} {'ratio':>6} "
          f"{'solve [ms]':>11} {'its':>4}")  # fmt: skip
    for n in sizes:
        print(one_size(n, rounds))


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [30, 100, 300, 1000])
