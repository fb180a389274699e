"""Localization time versus team size: joint, paper, divide-and-conquer, and GTSAM.

A random connected team on a square grid (spacing 100 mm, jitter +-10 mm, random headings),
home base at the corner, sensing range 200 mm (each member sees ~8-12 neighbours); the prior
is the truth plus N(0, diag(15^2, 15^2, 0.1^2)). Prints times, the log-log slope of time
versus team size, and, when ``gtsam`` is installed, the same joint MAP problem in GTSAM
(``BearingRangeFactorPose2`` readings, ``PriorFactorPose2`` priors, the home base held by a
constrained prior): the cost of both optima under GTSAM's own error and the time ratio.
Prints, never asserts.

Run: ``python benchmarks/bench_localization.py [sizes ...]`` (default 10 100 1000 3000).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.swarm_io import Roster
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import World


def grid_team(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    sensing = SensingModel()
    side = int(np.ceil(np.sqrt(n)))
    ij = np.stack(np.unravel_index(np.arange(n), (side, side)), axis=1).astype(float)
    X = np.zeros((n, 3))
    X[:, :2] = ij * 100.0
    X[1:, :2] += rng.uniform(-10, 10, size=(n - 1, 2))
    X[1:, 2] = rng.uniform(-np.pi, np.pi, n - 1)
    ext = side * 100.0 + 500.0
    world = World.create((-500.0, -500.0, ext, ext))
    sim = SimulatedSwarm(world, Roster(n - 1, 0), X, motion=MotionModel(), sensing=sensing,
                         rng=rng)  # fmt: skip
    meas = sim.sense()
    cov = np.tile(np.diag([15.0**2, 15.0**2, 0.1**2]), (n, 1, 1))
    cov[0] = 0.0
    Xp = X + rng.normal(size=(n, 3)) * np.array([15.0, 15.0, 0.1])
    Xp[0] = 0.0
    return meas, Belief(Xp, cov, np.full(n, 100.0)), X, world, sensing


#: Process CPU seconds of the last :func:`gtsam_solve` optimizer run (all its threads).
GTSAM_LAST_CPU_S = float("nan")


def gtsam_solve(meas, prior: Belief, sensing: SensingModel, params: LocalizerParams):
    """The joint problem in GTSAM; returns (X (n, 3), graph, values-builder, seconds)."""
    import gtsam

    from tetherswarm.estimation.problem import floor_cov

    n = len(prior.X_GM)
    graph = gtsam.NonlinearFactorGraph()
    init = gtsam.Values()
    P = floor_cov(prior.cov, params)
    graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(0.0, 0.0, 0.0),
                                     gtsam.noiseModel.Constrained.All(3)))  # fmt: skip
    for k in range(n):
        x, y, th = prior.X_GM[k] if k else (0.0, 0.0, 0.0)
        init.insert(k, gtsam.Pose2(float(x), float(y), float(th)))
        if k:
            # GTSAM's Pose2 tangent is (x, y, theta) in the body frame: rotate the covariance.
            c, s = np.cos(th), np.sin(th)
            R = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
            Pb = R @ P[k] @ R.T
            graph.add(gtsam.PriorFactorPose2(
                k, gtsam.Pose2(float(x), float(y), float(th)),
                gtsam.noiseModel.Gaussian.Covariance(Pb),
            ))  # fmt: skip
    noise = gtsam.noiseModel.Diagonal.Sigmas(
        np.array([sensing.sigma_bearing, sensing.sigma_distance])
    )
    for a, b, d, br in zip(meas.observer, meas.target, meas.distance, meas.bearing, strict=True):
        graph.add(gtsam.BearingRangeFactorPose2(int(a), int(b), gtsam.Rot2(float(br)),
                                                float(d), noise))  # fmt: skip
    lm_params = gtsam.LevenbergMarquardtParams()
    lm_params.setRelativeErrorTol(1e-10)
    lm_params.setAbsoluteErrorTol(1e-10)
    lm_params.setMaxIterations(params.max_iterations)
    t0, c0 = time.perf_counter(), time.process_time()
    result = gtsam.LevenbergMarquardtOptimizer(graph, init, lm_params).optimize()
    seconds = time.perf_counter() - t0
    global GTSAM_LAST_CPU_S
    GTSAM_LAST_CPU_S = time.process_time() - c0
    X = np.array([[result.atPose2(k).x(), result.atPose2(k).y(), result.atPose2(k).theta()]
                  for k in range(n)])  # fmt: skip
    return X, graph, seconds


def gtsam_error(graph, X: np.ndarray) -> float:
    import gtsam

    v = gtsam.Values()
    for k, (x, y, th) in enumerate(X):
        v.insert(k, gtsam.Pose2(float(x), float(y), float(th)))
    return float(graph.error(v))


def joint_lm_only(meas, prior: Belief, world: World, sensing: SensingModel) -> float:
    """Seconds of our Levenberg-Marquardt alone (no marginal covariances), as GTSAM's."""
    from tetherswarm.estimation.factors import GaussPrior, Layout
    from tetherswarm.estimation.problem import floor_cov, prepare
    from tetherswarm.estimation.solver import solve

    params = LocalizerParams(method="joint")
    n = len(prior.X_GM)
    t0 = time.perf_counter()
    prep = prepare(meas, n, world, sensing, None)
    free = np.ones(n, dtype=bool)
    free[0] = False
    X0 = prior.X_GM.copy()
    X0[0] = 0.0
    pri = GaussPrior.from_cov(np.arange(1, n), X0[1:], floor_cov(prior.cov[1:], params))
    layout = Layout.create(free, np.zeros(0, dtype=bool))
    solve(X0, np.zeros((0, 2)), prep.graph, pri, layout, max_iterations=params.max_iterations)
    return time.perf_counter() - t0


def main(sizes: list[int]) -> None:
    try:
        import gtsam  # noqa: F401

        have_gtsam = True
    except ImportError:
        have_gtsam = False
    configs = {
        "joint": LocalizerParams(method="joint"),
        "paper": LocalizerParams(method="paper"),
        "dac50": LocalizerParams(method="joint", divide_and_conquer=50),
    }
    times: dict[str, list[float]] = {k: [] for k in configs}
    times["gtsam"] = []
    times["joint LM only"] = []
    warm = grid_team(10)
    for p in configs.values():
        localize(warm[0], warm[1], warm[3], warm[4], p)  # imports and first-call costs
    print(f"{'n':>6} {'readings':>9} " + " ".join(f"{k + ' [s]':>11}" for k in configs)
          + "   rms err joint/paper/dac [mm]")  # fmt: skip
    for n in sizes:
        meas, prior, X_true, world, sensing = grid_team(n)
        row, errs, est_joint = [], [], None
        for name, p in configs.items():
            t0 = time.perf_counter()
            est = localize(meas, prior, world, sensing, p)
            dt = time.perf_counter() - t0
            times[name].append(dt)
            row.append(dt)
            errs.append(float(np.sqrt(np.mean(np.sum((est.X_GM[:, :2] - X_true[:, :2]) ** 2,
                                                      axis=1)))))  # fmt: skip
            if name == "joint":
                est_joint = est
        print(f"{n:>6} {len(meas):>9} " + " ".join(f"{t:>11.3f}" for t in row)
              + "   " + "/".join(f"{e:.2f}" for e in errs))  # fmt: skip
        if have_gtsam and est_joint is not None:
            Xg, graph, tg = gtsam_solve(meas, prior, sensing, configs["joint"])
            times["gtsam"].append(tg)
            t_lm = joint_lm_only(meas, prior, world, sensing)
            times["joint LM only"].append(t_lm)
            ours = gtsam_error(graph, est_joint.X_GM)
            theirs = gtsam_error(graph, Xg)
            dpos = float(np.abs(Xg[:, :2] - est_joint.X_GM[:, :2]).max())
            dth = float(np.abs(wrap_angle(Xg[:, 2] - est_joint.X_GM[:, 2])).max())
            print(f"       gtsam: {tg:.3f} s (LM only, no marginals); cost ours {ours:.6f} "
                  f"gtsam {theirs:.6f} (diff {ours - theirs:+.2e}; ours reports "
                  f"{est_joint.cost:.6f}); max |dp| {dpos:.2e} mm, |dtheta| {dth:.2e} rad; "
                  f"time ratio ours / gtsam: LM only {t_lm / tg:.1f}, "
                  f"with our marginal covariances {times['joint'][-1] / tg:.1f}")
    if len(sizes) >= 2:
        x = np.log(np.asarray(sizes, dtype=float))
        for name, t in times.items():
            if len(t) == len(sizes):
                slope = np.polyfit(x, np.log(t), 1)[0]
                tail = np.polyfit(x[-2:], np.log(t[-2:]), 1)[0]
                print(f"log-log slope of time vs n, {name}: {slope:.2f} overall, "
                      f"{tail:.2f} between the two largest teams")
    if not have_gtsam:
        print("gtsam not installed: GTSAM comparison skipped")


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [10, 100, 1000, 3000])
