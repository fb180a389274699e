"""Scale: planning and localization against swarm size, and the 1,000-robot scenario.

- **Planning** (the paper's claim that it does not depend on swarm size): ``plan_tethers`` on
  the path, world and sensors of ``large_swarm.yaml`` with random topologies of 10, 100 and
  1,000 robots (same configuration poses), timed in interleaved rounds (best of each) so a
  change of machine load hits all sizes alike; the ratio 1,000 / 10 and whether the three
  plans are identical.
- **Localization**: ``localize`` on teams of 10, 100, 1,000 and 3,000 members (the grid teams
  of ``bench_localization.py``), ``joint`` and ``paper``; the log-log slope of time against
  team size from 100 to 3,000 members; and GTSAM (Levenberg-Marquardt, same readings and
  priors) on the same problems when the ``gtsam`` extra is installed: time ratio and both
  optima's cost under GTSAM's error.
- **The scenario**: one ``tetherswarm run``-equivalent tether run of ``large_swarm.yaml``
  (1,000 robots, 4 configurations), time split by stage.

Prints; never asserts.

    python benchmarks/bench_large_swarm.py [--quick] [--no-run]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.models.swarm import SwarmConfiguration, random_topology
from tetherswarm.planning.serialize import plan_to_dict
from tetherswarm.planning.tether_plan import plan_tethers


def slope(sizes: list[int], times: list[float]) -> float:
    """Least-squares slope of log(time) against log(size)."""
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


# --- planning --------------------------------------------------------------------------------
def planning(sizes: tuple[int, ...] = (10, 100, 1000), rounds: int = 7) -> dict[str, Any]:
    setup = load_scenario(builtin_scenario_path("large_swarm")).setup()
    world = setup.world.known()
    configs = {}
    for n in sizes:
        rng = np.random.default_rng(n)
        radius = 22.0 * np.sqrt(n)
        configs[n] = [SwarmConfiguration(c.X_GC, random_topology(n, rng=rng, radius=radius,
                                                                 min_spacing=20.0))
                      for c in setup.configurations]  # fmt: skip
    plans = {n: plan_tethers(world, c, setup.planner) for n, c in configs.items()}  # warm-up
    wall: dict[int, list[float]] = {n: [] for n in sizes}
    cpu: dict[int, list[float]] = {n: [] for n in sizes}
    for _ in range(rounds):
        for n in sizes:
            w0, c0 = time.perf_counter(), time.process_time()
            plan_tethers(world, configs[n], setup.planner)
            wall[n].append(time.perf_counter() - w0)
            cpu[n].append(time.process_time() - c0)
    dicts = []
    for p in plans.values():
        d = plan_to_dict(p)
        d.pop("configurations", None)
        dicts.append(d)
    lo, hi = min(sizes), max(sizes)
    return {
        "sizes": list(sizes),
        "best_s": {n: min(wall[n]) for n in sizes},
        "best_cpu_s": {n: min(cpu[n]) for n in sizes},
        "median_s": {n: float(np.median(wall[n])) for n in sizes},
        "ratio": min(wall[hi]) / min(wall[lo]),
        "ratio_cpu": min(cpu[hi]) / min(cpu[lo]),
        "identical_plans": all(d == dicts[0] for d in dicts),
        "tethers": len(plans[lo].tethers),
    }


# --- localization ----------------------------------------------------------------------------
def _best(fn: Any, repeats: int) -> tuple[float, float, Any]:
    wall, cpu, out = [], [], None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu), out


def localization(sizes: tuple[int, ...] = (10, 100, 1000, 3000)) -> dict[str, Any]:
    from bench_localization import grid_team

    try:
        import gtsam  # noqa: F401
        from bench_localization import gtsam_error, gtsam_solve, joint_lm_only

        have_gtsam = True
    except ImportError:
        have_gtsam = False
    methods = {"joint": LocalizerParams(method="joint"), "paper": LocalizerParams(method="paper")}
    warm = grid_team(10)
    for p in methods.values():
        localize(warm[0], warm[1], warm[3], warm[4], p)
    rows = []
    for n in sizes:
        meas, prior, X_true, world, sensing = grid_team(n)
        reps = 5 if n <= 100 else (3 if n <= 1000 else 2)
        row: dict[str, Any] = {"members": n, "readings": len(meas)}
        est_joint = None
        for name, p in methods.items():
            def call(p: LocalizerParams = p, team: tuple = (meas, prior, world, sensing)) -> Any:
                return localize(*team, p)

            w, c, est = _best(call, reps)
            err = float(np.sqrt(np.mean(np.sum((est.X_GM[:, :2] - X_true[:, :2]) ** 2, axis=1))))
            row[name] = {"s": w, "cpu_s": c, "iterations": est.iterations, "rms_error_mm": err}
            if name == "joint":
                est_joint = est
        if have_gtsam and est_joint is not None:
            Xg, graph, _ = gtsam_solve(meas, prior, sensing, methods["joint"])
            t_g = min(gtsam_solve(meas, prior, sensing, methods["joint"])[2] for _ in range(reps))
            t_lm = min(joint_lm_only(meas, prior, world, sensing) for _ in range(reps))
            ours, theirs = gtsam_error(graph, est_joint.X_GM), gtsam_error(graph, Xg)
            row["gtsam"] = {
                "s": t_g,
                "joint_lm_only_s": t_lm,
                "time_ratio_lm": t_lm / t_g,
                "time_ratio_with_marginals": row["joint"]["s"] / t_g,
                "cost_ours": ours,
                "cost_gtsam": theirs,
                "cost_rel_diff": (ours - theirs) / max(abs(theirs), 1e-300),
                "max_dp_mm": float(np.abs(Xg[:, :2] - est_joint.X_GM[:, :2]).max()),
                "max_dtheta_rad": float(np.abs(wrap_angle(Xg[:, 2] - est_joint.X_GM[:, 2])).max()),
            }
        rows.append(row)
        print(f"  localization n = {n}: joint {row['joint']['s']:.3f} s, paper "
              f"{row['paper']['s']:.3f} s", flush=True)  # fmt: skip
    fit = [r for r in rows if r["members"] >= 100]
    out: dict[str, Any] = {"rows": rows, "gtsam": have_gtsam}
    if len(fit) >= 2:
        ns = [r["members"] for r in fit]
        out["slope_100_up"] = {m: slope(ns, [r[m]["s"] for r in fit]) for m in methods}
        out["slope_100_up_cpu"] = {m: slope(ns, [r[m]["cpu_s"] for r in fit]) for m in methods}
        out["slope_range"] = [min(ns), max(ns)]
    return out


# --- the scenario ----------------------------------------------------------------------------
def scenario_run(estimator: str | None = None) -> dict[str, Any]:
    """One tether run of large_swarm.yaml (what ``tetherswarm run`` does, without files)."""
    from tetherswarm.experiments.single_run import run_scenario

    w0, c0 = time.perf_counter(), time.process_time()
    scenario = load_scenario(builtin_scenario_path("large_swarm"))
    setup = scenario.setup()
    t_setup = time.perf_counter() - w0
    r = run_scenario(setup, strategy="tether", estimator=estimator)
    return {
        "robots": setup.roster.n_robots,
        "sensors": setup.roster.n_sensors,
        "configurations": len(setup.configurations) - 1,
        "estimator": r.estimator,
        "wall_s": time.perf_counter() - w0,
        "cpu_s": time.process_time() - c0,
        "setup_s": t_setup,
        "timings_s": dict(r.timings),
        "p_m": r.p_m,
        "per_configuration": [
            {"index": c.index, "connectivity_point": c.connectivity_point,
             "e_m_initial": c.e_m_initial, "e_m_final": c.e_m_final, "e_l": c.e_l,
             "corrections": c.corrections, "tether_connected": c.tether_connected}
            for c in r.configurations
        ],
    }


def run(quick: bool = False, scenario: bool = True) -> dict[str, Any]:
    """All measurements of this module, as a JSON-ready dict."""
    out: dict[str, Any] = {"planning": planning(rounds=3 if quick else 7)}
    out["localization"] = localization((10, 100, 1000) if quick else (10, 100, 1000, 3000))
    if scenario:
        out["large_swarm_run"] = scenario_run()
    return out


def report_planning(p: dict[str, Any]) -> None:
    best = ", ".join(f"{n} robots {1e3 * t:.1f} ms" for n, t in p["best_s"].items())
    print(f"planning on the large_swarm path ({p['tethers']} tethers): {best}; ratio "
          f"{max(p['sizes'])}/{min(p['sizes'])} = {p['ratio']:.2f} (CPU {p['ratio_cpu']:.2f}); "
          f"identical plans {p['identical_plans']}")  # fmt: skip


def report_localization(loc: dict[str, Any]) -> None:
    for r in loc["rows"]:
        line = (f"  {r['members']:5d} members ({r['readings']:6d} readings): joint "
                f"{r['joint']['s']:.4f} s, paper {r['paper']['s']:.4f} s")  # fmt: skip
        if "gtsam" in r:
            g = r["gtsam"]
            line += (f"; GTSAM {g['s']:.4f} s (ours/GTSAM: LM {g['time_ratio_lm']:.2f}x, "
                     f"with marginals {g['time_ratio_with_marginals']:.2f}x; cost ours "
                     f"{g['cost_ours']:.4f} GTSAM {g['cost_gtsam']:.4f}, rel. diff "
                     f"{g['cost_rel_diff']:+.1e})")  # fmt: skip
        print(line)
    if "slope_100_up" in loc:
        lo, hi = loc["slope_range"]
        print(f"  log-log slope {lo}-{hi} members: " + ", ".join(
            f"{m} {s:.2f} (CPU {loc['slope_100_up_cpu'][m]:.2f})"
            for m, s in loc["slope_100_up"].items()))  # fmt: skip


def report_run(s: dict[str, Any]) -> None:
    stages = ", ".join(f"{k} {v:.1f}" for k, v in s["timings_s"].items())
    print(f"large_swarm.yaml ({s['robots']} robots, {s['configurations']} configurations, "
          f"{s['estimator']}): {s['wall_s']:.1f} s wall, {s['cpu_s']:.1f} s CPU; by stage "
          f"[s]: {stages}; p_m {s['p_m']:.3f}")  # fmt: skip


def report(res: dict[str, Any]) -> None:
    report_planning(res["planning"])
    report_localization(res["localization"])
    if "large_swarm_run" in res:
        report_run(res["large_swarm_run"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--no-run", action="store_true", help="skip the large_swarm.yaml run")
    a = parser.parse_args()
    report(run(a.quick, not a.no_run))


if __name__ == "__main__":
    main()
