"""Why the `joint` estimator lagged in the closed loop before commit d77e9c1: its estimate
became the next prior member by member, and the members' cross-correlations were lost.

A straight tether of Appendix A (500 mm, 5 sensors, open-loop placement from the home base,
calibrated noise) stands still and senses ``K`` times, each time with fresh reading noise.
Three ways to use the readings:

- ``sequential joint``: what the controller did — localize, make the estimate the belief
  with marginal 3x3 covariances only (``Belief.replace`` without the joint information),
  localize again from it;
- ``sequential joint, fix prior``: what it does now — the estimate's joint information is
  kept (``Belief.replace(..., joint=...)``) and is the next prior;
- ``batch joint``: one joint problem over the placement prior and all readings so far (the
  exact posterior the sequential one approximates);
- ``sequential paper``: the paper estimator, used as the controller uses it.

Printed: RMS position error [mm] after each sensing, the RMS of the tether's mean error (the
common mode, what the home base alone pins), and the sequential joint's NEES (3 if its
covariances were honest). Connected tethers only. Run: ``python
benchmarks/sequential_fusion.py [--trials N]``. Prints, does not assert.
"""

from __future__ import annotations

import argparse

import numpy as np

from tetherswarm.estimation.belief import Belief, propagate
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.swarm_io import Commands, Measurements, Roster
from tetherswarm.models.motion import MotionModel, command_to
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import World

JOINT = LocalizerParams(method="joint")
MARGINAL = LocalizerParams(method="joint", fix_prior=False)
PAPER = LocalizerParams(method="paper")


def placed_tether(rng: np.random.Generator) -> tuple[SimulatedSwarm, World, Belief, np.ndarray]:
    """Appendix A: 5 sensors driven open loop from the home base to a 500 mm straight tether.

    Returns the simulator, the world, the dead-reckoned prior and the true poses.
    """
    world = World.create((-2000, -2000, 2000, 2000))
    roster = Roster(n_robots=0, n_sensors=5)
    X0 = np.zeros((6, 3))
    sim = SimulatedSwarm(world, roster, X0, motion=MotionModel(), sensing=SensingModel(), rng=rng)
    gamma = rng.uniform(-np.pi, np.pi)
    goals = np.outer(100.0 * np.arange(1, 6), [np.cos(gamma), np.sin(gamma)])
    turn, dist = command_to(X0[1:], goals)
    executed = sim.execute(Commands(np.arange(1, 6), turn, dist))
    prior = propagate(Belief.exact(X0), executed, MotionModel())
    return sim, world, prior, sim.truth_X_GM()


def trial(rng: np.random.Generator, k: int) -> dict[str, np.ndarray] | None:
    """One static tether sensed ``k`` times; None if the first estimate is not connected."""
    sim, world, prior, truth = placed_tether(rng)
    sensings = [sim.sense() for _ in range(k)]
    keys = ("seq", "fix", "batch", "paper", "cm_seq", "cm_batch", "nees", "nees_fix")
    out = {key: np.zeros(k) for key in keys}
    b_joint, b_fix, b_paper = prior, prior, prior
    members = np.arange(1, 6)
    for i in range(k):
        est = localize(sensings[i], b_joint, world, SensingModel(), MARGINAL)
        if i == 0 and not est.localized[1:].all():
            return None
        e = est.X_GM[1:] - truth[1:]
        e[:, 2] = wrap_angle(e[:, 2])
        out["seq"][i] = np.mean(np.sum(e[:, :2] ** 2, axis=1))
        out["cm_seq"][i] = np.sum(e[:, :2].mean(axis=0) ** 2)
        out["nees"][i] = np.mean(
            np.einsum("ki,ki->k", e, np.linalg.solve(est.cov[1:], e[..., None])[..., 0])
        )
        b_joint = b_joint.replace(members, est.X_GM[1:], est.cov[1:])
        est_f = localize(sensings[i], b_fix, world, SensingModel(), JOINT)
        ef = est_f.X_GM[1:] - truth[1:]
        ef[:, 2] = wrap_angle(ef[:, 2])
        out["fix"][i] = np.mean(np.sum(ef[:, :2] ** 2, axis=1))
        out["nees_fix"][i] = np.mean(
            np.einsum("ki,ki->k", ef, np.linalg.solve(est_f.cov[1:], ef[..., None])[..., 0])
        )
        joint = None if est_f.info is None else (est_f.info_members, est_f.info)
        b_fix = b_fix.replace(members, est_f.X_GM[1:], est_f.cov[1:], joint)
        est_p = localize(sensings[i], b_paper, world, SensingModel(), PAPER)
        out["paper"][i] = np.mean(np.sum((est_p.X_GM[1:, :2] - truth[1:, :2]) ** 2, axis=1))
        b_paper = b_paper.replace(members, est_p.X_GM[1:], est_p.cov[1:])
        batch = Measurements.concatenate(sensings[: i + 1])
        est_b = localize(batch, prior, world, SensingModel(), JOINT)
        eb = est_b.X_GM[1:, :2] - truth[1:, :2]
        out["batch"][i] = np.mean(np.sum(eb**2, axis=1))
        out["cm_batch"][i] = np.sum(eb.mean(axis=0) ** 2)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=300)
    ap.add_argument("--sensings", type=int, default=8)
    ap.add_argument("--seed", type=int, default=5)
    a = ap.parse_args()
    rows = [trial(np.random.default_rng(ss), a.sensings)
            for ss in np.random.SeedSequence(a.seed).spawn(a.trials)]  # fmt: skip
    ok = [r for r in rows if r is not None]
    print(f"{len(ok)} of {a.trials} tethers connected; {a.sensings} sensings each (seed {a.seed})")
    print("sensing                      " + " ".join(f"{i + 1:6d}" for i in range(a.sensings)))
    rows_out = (
        ("seq", "sequential joint, RMS [mm]"), ("fix", "seq. joint + fix prior, RMS"),
        ("batch", "batch joint, RMS [mm]"), ("paper", "sequential paper, RMS [mm]"),
        ("cm_seq", "sequential joint, common mode"), ("cm_batch", "batch joint, common mode"),
    )  # fmt: skip
    for key, label in rows_out:
        v = np.sqrt(np.mean([r[key] for r in ok], axis=0))
        print(f"{label:29s}" + " ".join(f"{x:6.2f}" for x in v))
    nees_rows = (("nees", "sequential joint, NEES (3)"), ("nees_fix", "seq. + fix prior, NEES (3)"))
    for key, label in nees_rows:
        nees = np.mean([r[key] for r in ok], axis=0)
        print(f"{label:29s}" + " ".join(f"{x:6.1f}" for x in nees))

if __name__ == "__main__":
    main()
