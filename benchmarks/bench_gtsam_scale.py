"""Batch localization of 1,000- and 10,000-member teams: our LM against GTSAM's, and marginals.

The grid teams of ``bench_localization.py`` (member 0, the home base, at a corner; readings of
the simulator; a prior of truth + ``N(0, diag(15^2, 15^2, 0.1^2))``). For each size, repeated
``--repeats`` times (median and range printed):

- ``ours``: ``solver.solve`` of the joint problem alone (no marginal covariances), wall and
  process CPU;
- ``gtsam``: GTSAM's Levenberg-Marquardt on the same factors (``bench_localization.gtsam_solve``,
  optimizer only, wall and process CPU), and both optima's cost under GTSAM's error;
- ``marginals``: ``solver.marginal_blocks`` of the optimum's information (every member's 3x3
  block) — banded Takahashi within the band budget, the supernodal selected inverse beyond it.

Prints the ratios ours / GTSAM and the log-log exponent of each time between the sizes. One
process, one run per repeat: quote it with the machine's load. Never asserts.

    python benchmarks/bench_gtsam_scale.py [--sizes 1000 10000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def ours(meas, prior, world, sensing):
    """Our LM alone: (wall s, CPU s, Solution, Layout)."""
    from tetherswarm.estimation.factors import GaussPrior, Layout
    from tetherswarm.estimation.problem import floor_cov, prepare
    from tetherswarm.estimation.solver import solve
    from tetherswarm.estimation.types import LocalizerParams

    params = LocalizerParams(method="joint")
    n = len(prior.X_GM)
    w0, c0 = time.perf_counter(), time.process_time()
    prep = prepare(meas, n, world, sensing, None)
    free = np.ones(n, dtype=bool)
    free[0] = False
    X0 = prior.X_GM.copy()
    X0[0] = 0.0
    pri = GaussPrior.from_cov(np.arange(1, n), X0[1:], floor_cov(prior.cov[1:], params))
    layout = Layout.create(free, np.zeros(0, dtype=bool))
    sol = solve(X0, np.zeros((0, 2)), prep.graph, pri, layout,
                max_iterations=params.max_iterations)  # fmt: skip
    return time.perf_counter() - w0, time.process_time() - c0, sol, layout


def spread(v: list[float]) -> str:
    return f"{np.median(v):.2f} s [{min(v):.2f}, {max(v):.2f}]"


def main() -> None:
    import bench_localization
    from bench_localization import grid_team, gtsam_error, gtsam_solve

    from tetherswarm.estimation.solver import marginal_blocks
    from tetherswarm.estimation.types import LocalizerParams

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    print(f"load average {os.getloadavg()}, OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS')}", flush=True)  # fmt: skip
    rows = []
    for n in a.sizes:
        meas, prior, _, world, sensing = grid_team(n)
        res: dict[str, list[float]] = {"ours": [], "ours_cpu": [], "gtsam": [], "gtsam_cpu": [],
                                       "marg": [], "marg_cpu": []}  # fmt: skip
        sol = layout = Xg = graph = None
        for _ in range(a.repeats):
            w, c, sol, layout = ours(meas, prior, world, sensing)
            res["ours"].append(w)
            res["ours_cpu"].append(c)
            Xg, graph, tg = gtsam_solve(meas, prior, sensing, LocalizerParams(method="joint"))
            res["gtsam"].append(tg)
            res["gtsam_cpu"].append(bench_localization.GTSAM_LAST_CPU_S)
            w0, c0 = time.perf_counter(), time.process_time()
            marginal_blocks(sol.info, layout.pose_cols)
            res["marg"].append(time.perf_counter() - w0)
            res["marg_cpu"].append(time.process_time() - c0)
        cost_ours, cost_g = gtsam_error(graph, sol.X), gtsam_error(graph, Xg)
        ratio = [o / g for o, g in zip(res["ours"], res["gtsam"], strict=True)]
        ratio_cpu = [o / g for o, g in zip(res["ours_cpu"], res["gtsam_cpu"], strict=True)]
        rows.append({"n": n, **{k: float(np.median(v)) for k, v in res.items()}})
        print(f"n={n:6d} ({len(meas)} readings, {sol.iterations} LM iterations): ours "
              f"{spread(res['ours'])} (CPU {spread(res['ours_cpu'])}); GTSAM "
              f"{spread(res['gtsam'])} (CPU {spread(res['gtsam_cpu'])}); ours/GTSAM wall "
              f"{np.median(ratio):.2f} [{min(ratio):.2f}, {max(ratio):.2f}], CPU "
              f"{np.median(ratio_cpu):.2f} [{min(ratio_cpu):.2f}, {max(ratio_cpu):.2f}]; cost "
              f"ours {cost_ours:.4f} GTSAM {cost_g:.4f} (rel. diff "
              f"{(cost_ours - cost_g) / abs(cost_g):+.1e}); marginals {spread(res['marg'])} "
              f"(CPU {spread(res['marg_cpu'])})", flush=True)  # fmt: skip
    for r0, r1 in itertools.pairwise(rows):
        k = math.log(r1["n"] / r0["n"])
        print(f"exponent {r0['n']}->{r1['n']}: " + "  ".join(
            f"{key} {math.log(r1[key] / r0[key]) / k:.2f}"
            for key in ("ours", "ours_cpu", "gtsam", "gtsam_cpu", "marg", "marg_cpu")))  # fmt: skip


if __name__ == "__main__":
    main()
