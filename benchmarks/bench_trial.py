"""Table I: one trial split by stage (serially and two at a time), and the 500-run study.

A ``table1`` trial is one random 5-configuration PTP path run by the open-loop baseline and
by the tether strategy with each estimator (``paper``, ``joint``), as ``tetherswarm
experiment table1`` runs it. Per trial, wall-clock seconds in planning, simulation (moves,
guards and the connectivity samples), sensing, localization and the rest of the controller
(``control``), from :attr:`RunResult.timings`; measured on the same paths in this process
and in two worker processes at once (what ``--jobs 2`` does; on two cores the workers
compete for memory bandwidth and with anything else running). Then the study itself through
the Monte Carlo runner: ``runs`` trials with 2 jobs, and the speed-up over 1 job on a subset.
Prints; never asserts.

    python benchmarks/bench_trial.py [--quick] [--runs 500] [--speedup-runs N]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

STAGES = ("planning", "simulation", "sensing", "localization", "control")
STRATEGIES = (("open-loop", None), ("tether", "paper"), ("tether", "joint"))


def one_trial(index: int) -> dict[str, Any]:
    """Run trial ``index`` (its own path and noise); seconds per stage and strategy."""
    from tetherswarm.errors import InfeasibleError, RunAborted
    from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
    from tetherswarm.experiments.single_run import run_scenario

    scenario = load_scenario(builtin_scenario_path("table1"))
    path_ss, noise_ss = np.random.SeedSequence(2022, spawn_key=(index,)).spawn(2)
    w0, c0 = time.perf_counter(), time.process_time()
    setup = scenario.setup(rng=np.random.default_rng(path_ss))
    out: dict[str, Any] = {"setup": time.perf_counter() - w0}
    for strategy, estimator in STRATEGIES:
        label = strategy if estimator is None else f"{strategy}:{estimator}"
        t0 = time.perf_counter()
        try:
            r = run_scenario(setup, strategy=strategy, estimator=estimator,
                             rng=np.random.default_rng(noise_ss))  # fmt: skip
            t = dict(r.timings)
        except (InfeasibleError, RunAborted):
            t = {"total": time.perf_counter() - t0}
        stages = {k: float(t.get(k, 0.0)) for k in STAGES[:-1]}
        stages["control"] = float(t.get("run", 0.0)) - sum(stages[k] for k in STAGES[1:-1])
        stages["total"] = float(t.get("total", time.perf_counter() - t0))
        out[label] = stages
    out["wall"] = time.perf_counter() - w0
    out["cpu"] = time.process_time() - c0
    return out


def summarise(trials: list[dict[str, Any]], wall: float) -> dict[str, Any]:
    n = len(trials)
    per_stage = {s: float(np.mean([sum(t[lab][s] for lab in _labels()) for t in trials]))
                 for s in (*STAGES, "total")}  # fmt: skip
    per_strategy = {lab: float(np.mean([t[lab]["total"] for t in trials])) for lab in _labels()}
    return {
        "trials": n,
        "wall_s": wall,
        "trials_per_s": n / wall,
        "per_trial_s": float(np.mean([t["wall"] for t in trials])),
        "per_trial_cpu_s": float(np.mean([t["cpu"] for t in trials])),
        "per_trial_by_stage_s": per_stage,
        "per_trial_by_strategy_s": per_strategy,
    }


def _labels() -> list[str]:
    return [s if e is None else f"{s}:{e}" for s, e in STRATEGIES]


def trial_split(n_trials: int) -> dict[str, Any]:
    """The same ``n_trials`` trials serially and with 2 worker processes."""
    one_trial(n_trials)  # imports and first-call costs, not counted
    t0 = time.perf_counter()
    serial = [one_trial(i) for i in range(n_trials)]
    wall_serial = time.perf_counter() - t0
    ctx = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        list(pool.map(one_trial, [n_trials, n_trials + 1]))  # warm both workers
        t0 = time.perf_counter()
        parallel = list(pool.map(one_trial, range(n_trials)))
        wall_parallel = time.perf_counter() - t0
    return {"serial": summarise(serial, wall_serial),
            "jobs2": summarise(parallel, wall_parallel),
            "speedup": wall_serial / wall_parallel}  # fmt: skip


def study(runs: int, jobs: int, estimator: str | None) -> dict[str, Any]:
    """``tetherswarm experiment table1 --runs R --jobs J`` through the runner (fresh store)."""
    from tetherswarm.experiments.monte_carlo import StudyOptions, run_study

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = run_study("table1", StudyOptions(runs=runs, seed=2022, estimator=estimator),
                           store=Path(tmp) / "s.sqlite", jobs=jobs, progress=False)  # fmt: skip
        wall = time.perf_counter() - t0
    rows = {r["strategy"]: r["mean"] for r in result.summary["rows"]
            if r["configuration"] is None and r["metric"] == "p_m"}  # fmt: skip
    return {"runs": runs, "jobs": jobs, "estimator": estimator or "paper+joint",
            "wall_s": wall, "trials_per_s": runs / wall, "p_m": rows}  # fmt: skip


def run(quick: bool = False, runs: int = 500, speedup_runs: int | None = None) -> dict[str, Any]:
    """All measurements of this module, as a JSON-ready dict.

    ``runs`` trials of the study with open loop + tether (``paper``) with 2 jobs and
    ``speedup_runs`` (default: the same ``runs``) with 1 and 2 jobs for the speed-up; then the
    default study (both estimators) with 2 jobs.
    """
    n_split = 6 if quick else 20
    if quick:
        runs, speedup_runs = 40, 20
    sub = runs if speedup_runs is None else speedup_runs
    out: dict[str, Any] = {"cores": os.cpu_count(), "trial": trial_split(n_split)}
    s2 = study(runs, 2, "paper")
    s1_sub = study(sub, 1, "paper")
    s2_sub = s2 if sub == runs else study(sub, 2, "paper")
    out["study"] = {
        "paper": {"jobs2": s2, "subset_jobs2": s2_sub, "subset_jobs1": s1_sub,
                  "speedup_2_over_1": s1_sub["wall_s"] / s2_sub["wall_s"]},
        "both_estimators": {"jobs2": study(runs, 2, None)},
    }  # fmt: skip
    return out


def report(res: dict[str, Any]) -> None:
    tr = res["trial"]
    for mode in ("serial", "jobs2"):
        s = tr[mode]
        stages = ", ".join(f"{k} {1e3 * v:.0f}" for k, v in s["per_trial_by_stage_s"].items())
        print(f"table1 trial ({mode}, {s['trials']} trials): {s['per_trial_s']:.3f} s wall "
              f"per trial ({s['per_trial_cpu_s']:.3f} s CPU), {s['trials_per_s']:.2f} trials/s; "
              f"by stage [ms]: {stages}")  # fmt: skip
    print(f"  two jobs / serial throughput: {tr['speedup']:.2f}x")
    st = res["study"]["paper"]
    s2 = st["jobs2"]
    print(f"table1 study, {s2['runs']} runs, open loop + tether (paper), 2 jobs: "
          f"{s2['wall_s']:.1f} s; speed-up 2 jobs over 1 on {st['subset_jobs1']['runs']} runs: "
          f"{st['speedup_2_over_1']:.2f}x ({st['subset_jobs1']['wall_s']:.1f} s -> "
          f"{st['subset_jobs2']['wall_s']:.1f} s); p_m "
          f"{', '.join(f'{k} {v:.3f}' for k, v in s2['p_m'].items())}")  # fmt: skip
    b = res["study"]["both_estimators"]["jobs2"]
    print(f"table1 study as `tetherswarm experiment table1` runs it (open loop + tether with "
          f"both estimators), {b['runs']} runs, 2 jobs: {b['wall_s']:.1f} s; p_m "
          f"{', '.join(f'{k} {v:.3f}' for k, v in b['p_m'].items())}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--runs", type=int, default=500)
    parser.add_argument("--speedup-runs", type=int, default=None,
                        help="runs timed with 1 job for the speed-up (default: --runs)")
    a = parser.parse_args()
    report(run(a.quick, a.runs, a.speedup_runs))


if __name__ == "__main__":
    main()
