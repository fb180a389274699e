"""Run every benchmark in one process; print the ratios and scaling exponents measured in this
run and, with ``--out FILE``, write them with the raw measurements to ``FILE``.

    python benchmarks/run_all.py              # everything (about 15-30 min on 2 cores)
    python benchmarks/run_all.py --quick      # smaller sizes and studies, no large_swarm run
                                              # and no allocation gap (a few minutes)
    python benchmarks/run_all.py --only planning localization --out /tmp/r.json
    python benchmarks/run_all.py --out benchmarks/results.json --force   # the committed record

Nothing is written without ``--out``, and an existing file is replaced only with ``--force``
(``benchmarks/results.json`` is the committed record the README quotes).

Sections (each also runs alone as its own script):

- ``planning``     planning time for 10 / 100 / 1,000 robots on the same paths
                   (``bench_large_swarm.py``; also the path of ``bench_planning.py``);
- ``localization`` joint and paper localization of 10 ... 3,000 members, log-log slope from
                   100 members up, GTSAM on the same problems (``bench_large_swarm.py``);
- ``sensing``      neighbour search, line of sight and the chain condition vs all pairs
                   (``bench_sensing.py``);
- ``paths``        visibility graph vs RRT* (``bench_paths.py``);
- ``table1``       a table1 trial split by stage, serial and with 2 jobs; the 500-run study
                   with 2 jobs and its speed-up over 1 job (``bench_trial.py``);
- ``large_swarm``  one run of ``scenarios/large_swarm.yaml`` (1,000 robots), by stage;
- ``allocation``   ``allocation_gap.py`` (planning's allocation optimality gap), its output.

Every figure is measured, none is asserted: machine load changes times, so each section
records wall-clock and CPU seconds and the load average is stored with the results. BLAS
runs one thread per process (``OPENBLAS_NUM_THREADS=1`` etc., unless already set): the
study's parallelism is by processes, and the single-thread figures are the stable ones.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

#: One BLAS thread per process unless the caller chose otherwise (before numpy is imported,
#: and inherited by the study's worker processes). With OpenBLAS's default of one thread
#: per core, threads of concurrent processes (the 2-job study, other jobs on the machine)
#: busy-wait on each other: measured here, that made a 1,000-member localization 6x slower
#: in wall and CPU time and turned a log-log slope of 1.2 into 1.8.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
for _name in BLAS_THREAD_VARIABLES:
    os.environ.setdefault(_name, "1")

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

SECTIONS = ("planning", "localization", "sensing", "paths", "table1", "large_swarm",
            "allocation")  # fmt: skip

#: Sections --quick leaves out unless named with --only (minutes each).
QUICK_SKIPS = ("large_swarm", "allocation")

#: The issue's targets: (section, figure) -> (description, test).
TARGETS: dict[str, tuple[str, Callable[[float], bool]]] = {
    "planning_ratio_1000_over_10": ("<= 1.5", lambda x: x <= 1.5),
    "localization_slope_joint": ("<= 1.3", lambda x: x <= 1.3),
    "localization_slope_paper": ("<= 1.3", lambda x: x <= 1.3),
    "table1_500_runs_2_jobs_s": ("< 120", lambda x: x < 120.0),
    "table1_speedup_2_over_1_jobs": (">= 1.8 (aim)", lambda x: x >= 1.8),
}


def clean(obj: Any) -> Any:
    """JSON-ready copy: numpy scalars and arrays to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return clean(obj.tolist())
    if isinstance(obj, np.generic):
        return clean(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def machine() -> dict[str, Any]:
    info: dict[str, Any] = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "load_average_start": list(os.getloadavg()),
        "blas_threads": {v: os.environ.get(v) for v in BLAS_THREAD_VARIABLES},
    }
    for mod in ("numpy", "scipy", "shapely", "gtsam", "ompl"):
        try:
            m = __import__(mod)
            info[mod] = getattr(m, "__version__", "installed")
        except ImportError:
            info[mod] = None
    try:
        info["git_commit"] = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True, text=True,
            check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        info["git_commit"] = None
    return info


# --- sections --------------------------------------------------------------------------------
def section_planning(quick: bool) -> dict[str, Any]:
    import bench_large_swarm

    from tetherswarm.models.swarm import SwarmConfiguration
    from tetherswarm.planning.tether_plan import plan_tethers
    from tetherswarm.planning.types import PlannerParams

    out = {"large_swarm_path": bench_large_swarm.planning(rounds=3 if quick else 7)}
    # The path of bench_planning.py (3 landmarks, 2 obstacles, 8 configurations).
    from bench_planning import WORLD, configurations

    params = PlannerParams(n_sensors=6)
    sizes = (10, 100, 1000)
    configs: dict[int, list[SwarmConfiguration]] = {n: configurations(n) for n in sizes}
    for c in configs.values():
        plan_tethers(WORLD, c, params)
    best = {n: math.inf for n in sizes}
    for _ in range(3 if quick else 7):
        for n in sizes:
            t0 = time.perf_counter()
            plan_tethers(WORLD, configs[n], params)
            best[n] = min(best[n], time.perf_counter() - t0)
    out["bench_planning_path"] = {"best_s": best, "ratio": best[1000] / best[10]}
    return out


def section_localization(quick: bool) -> dict[str, Any]:
    import bench_large_swarm

    return bench_large_swarm.localization((10, 100, 1000) if quick else (10, 100, 1000, 3000))


def section_sensing(quick: bool) -> dict[str, Any]:
    import bench_sensing

    return bench_sensing.run(quick)


def section_paths(quick: bool) -> dict[str, Any]:
    import bench_paths

    return bench_paths.run(quick)


def section_table1(quick: bool, runs: int, speedup_runs: int | None) -> dict[str, Any]:
    import bench_trial

    return bench_trial.run(quick, runs, speedup_runs)


def section_large_swarm(quick: bool) -> dict[str, Any]:
    import bench_large_swarm

    return bench_large_swarm.scenario_run()


def section_allocation(quick: bool) -> dict[str, Any]:
    import allocation_gap

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        allocation_gap.main()
    return {"output": buf.getvalue().splitlines()}


# --- summary ---------------------------------------------------------------------------------
def headline(results: dict[str, Any]) -> dict[str, Any]:
    """The figures the issue asks for, from this run's measurements."""
    h: dict[str, Any] = {}
    p = results.get("planning")
    if p:
        h["planning_ratio_1000_over_10"] = p["large_swarm_path"]["ratio"]
        h["planning_ratio_1000_over_10_cpu"] = p["large_swarm_path"]["ratio_cpu"]
        h["planning_ratio_bench_planning_path"] = p["bench_planning_path"]["ratio"]
        h["planning_identical_for_all_sizes"] = p["large_swarm_path"]["identical_plans"]
    loc = results.get("localization")
    if loc and "slope_100_up" in loc:
        h["localization_slope_range"] = loc["slope_range"]
        for m in ("joint", "paper"):
            h[f"localization_slope_{m}"] = loc["slope_100_up"][m]
            h[f"localization_slope_{m}_cpu"] = loc["slope_100_up_cpu"][m]
        g = [r["gtsam"] for r in loc["rows"] if "gtsam" in r]
        if g:
            big = loc["rows"][-1]
            h["gtsam_members"] = big["members"]
            h["gtsam_time_ratio_ours_over_gtsam_lm"] = big["gtsam"]["time_ratio_lm"]
            h["gtsam_time_ratio_with_marginals"] = big["gtsam"]["time_ratio_with_marginals"]
            h["gtsam_max_abs_cost_rel_diff"] = max(abs(x["cost_rel_diff"]) for x in g)
    s = results.get("sensing")
    if s:
        h["sense_index_speedup_largest"] = s["sense"][-1]["speedup"]
        h["sense_identical_to_all_pairs"] = all(r["identical"] for r in s["sense"])
        h["line_of_sight_vectorised_speedup"] = s["line_of_sight"]["speedup"]
        h["chain_condition_identical"] = all(r["identical"] for r in s["chain_condition"])
    pa = results.get("paths")
    if pa and "skipped" not in pa:
        h["rrtstar_over_visibility_length_ratio_mean"] = pa["length_ratio_mean"]
        h["rrtstar_over_visibility_time_ratio"] = pa["time_ratio"]
    t = results.get("table1")
    if t:
        h["table1_trial_serial_s"] = t["trial"]["serial"]["per_trial_s"]
        h["table1_trial_serial_cpu_s"] = t["trial"]["serial"]["per_trial_cpu_s"]
        h["table1_trial_by_stage_serial_s"] = t["trial"]["serial"]["per_trial_by_stage_s"]
        h["table1_trial_by_stage_jobs2_s"] = t["trial"]["jobs2"]["per_trial_by_stage_s"]
        st = t["study"]["paper"]
        h["table1_study_runs"] = st["jobs2"]["runs"]
        h["table1_500_runs_2_jobs_s"] = st["jobs2"]["wall_s"]
        h["table1_speedup_2_over_1_jobs"] = st["speedup_2_over_1"]
        h["table1_both_estimators_2_jobs_s"] = t["study"]["both_estimators"]["jobs2"]["wall_s"]
    ls = results.get("large_swarm")
    if ls:
        h["large_swarm_run_s"] = ls["wall_s"]
        h["large_swarm_run_cpu_s"] = ls["cpu_s"]
    return h


def print_headline(h: dict[str, Any], quick: bool) -> None:
    print("\n=== measured in this run" + (" (--quick: smaller sizes)" if quick else "") + " ===")
    for key, value in h.items():
        mark = ""
        if key in TARGETS and isinstance(value, int | float):
            text, ok = TARGETS[key]
            mark = f"   target {text}: {'met' if ok(value) else 'NOT met'}"
        if isinstance(value, float):
            value = f"{value:.4g}"
        elif isinstance(value, dict):
            value = ", ".join(f"{k} {v:.3f}" for k, v in value.items())
        print(f"{key:45s} {value}{mark}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes and studies")
    parser.add_argument("--only", nargs="+", choices=SECTIONS, help="run only these sections")
    parser.add_argument("--skip", nargs="+", choices=SECTIONS, default=[], help="skip these")
    parser.add_argument("--runs", type=int, default=500, help="table1 study runs (2 jobs)")
    parser.add_argument("--speedup-runs", type=int, default=None,
                        help="table1 runs timed with 1 job for the speed-up (default: --runs)")
    parser.add_argument("--out", type=Path, default=None,
                        help="write the results (JSON) here; default: print only")
    parser.add_argument("--force", action="store_true", help="replace an existing --out file")
    args = parser.parse_args(argv)
    if args.out is not None and args.out.exists() and not args.force:
        print(f"error: --out {args.out} exists; pass --force to replace it", file=sys.stderr)
        return 2
    default = [s for s in SECTIONS if not (args.quick and s in QUICK_SKIPS)]
    sections = [s for s in (args.only or default) if s not in args.skip]
    runners: dict[str, Callable[[], dict[str, Any]]] = {
        "planning": lambda: section_planning(args.quick),
        "localization": lambda: section_localization(args.quick),
        "sensing": lambda: section_sensing(args.quick),
        "paths": lambda: section_paths(args.quick),
        "table1": lambda: section_table1(args.quick, args.runs, args.speedup_runs),
        "large_swarm": lambda: section_large_swarm(args.quick),
        "allocation": lambda: section_allocation(args.quick),
    }
    reporters: dict[str, Callable[[dict[str, Any]], None]] = {}
    import bench_large_swarm
    import bench_paths
    import bench_sensing
    import bench_trial

    reporters["sensing"] = bench_sensing.report
    reporters["paths"] = bench_paths.report
    reporters["table1"] = bench_trial.report
    reporters["localization"] = bench_large_swarm.report_localization
    reporters["large_swarm"] = bench_large_swarm.report_run
    info = machine()
    started = datetime.now(UTC).isoformat(timespec="seconds")
    results: dict[str, Any] = {}
    seconds: dict[str, float] = {}
    t_all = time.perf_counter()
    for name in sections:
        print(f"--- {name}", flush=True)
        t0 = time.perf_counter()
        results[name] = runners[name]()
        seconds[name] = time.perf_counter() - t0
        if name == "planning":
            pl = results[name]
            bench_large_swarm.report_planning(pl["large_swarm_path"])
            print(f"planning on bench_planning.py's path: ratio 1000/10 = "
                  f"{pl['bench_planning_path']['ratio']:.2f}")  # fmt: skip
        elif name == "allocation":
            print("\n".join(results[name]["output"]))
        else:
            reporters[name](results[name])
        print(f"({seconds[name]:.1f} s)", flush=True)
    info["load_average_end"] = list(os.getloadavg())
    h = headline(results)
    print_headline(h, args.quick)
    doc = {
        "started": started,
        "quick": args.quick,
        "machine": info,
        "section_seconds": seconds,
        "total_seconds": time.perf_counter() - t_all,
        "headline": h,
        "targets": {
            k: {"target": TARGETS[k][0], "value": h[k], "met": TARGETS[k][1](h[k])}
            for k in TARGETS
            if isinstance(h.get(k), int | float)
        },
        "results": results,
    }
    if args.out is None:
        print("\nresults not written (pass --out FILE to keep them)")
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(clean(doc), indent=1) + "\n")
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
