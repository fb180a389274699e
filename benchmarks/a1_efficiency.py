"""Joint estimator against the Cramér-Rao bound on the Appendix A tethers, with tight intervals.

500 mm, 5 sensors driven open loop from the home base, calibrated noise; per trial the joint
estimate with the exact motion prior (default) and with the second-moment Gaussian prior,
and the bound of the exact-prior problem at the truth. Printed over connected tethers:
MSE / CRLB (sums over the nodes) with a 99 % delta-method interval, for both priors. The
squared errors are heavy-tailed: ~1,000 trials leave a half-width of ~0.18, so use many.
Run: ``python benchmarks/a1_efficiency.py [--trials N] [--seed S]``. Prints, does not assert.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy import stats
from sequential_fusion import placed_tether

from tetherswarm.estimation.crlb import crlb
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.models.sensing import SensingModel

PRIORS = {
    "exact": LocalizerParams(method="joint"),
    "gaussian": LocalizerParams(method="joint", motion_prior="gaussian"),
}


def ratio_ci(se: np.ndarray, bound: np.ndarray) -> tuple[float, float]:
    """``mean(se) / mean(bound)`` and its 99 % half-width (delta method)."""
    r = se.mean() / bound.mean()
    g = np.array([1.0 / bound.mean(), -se.mean() / bound.mean() ** 2])
    return float(r), float(stats.norm.ppf(0.995) * np.sqrt(g @ (np.cov(se, bound) / len(se)) @ g))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=11)
    a = ap.parse_args()
    se: dict[str, list[float]] = {k: [] for k in PRIORS}
    bound: list[float] = []
    for ss in np.random.SeedSequence(a.seed).spawn(a.trials):
        sim, world, prior, truth = placed_tether(np.random.default_rng(ss))
        readings = sim.sense()
        ests = {k: localize(readings, prior, world, SensingModel(), p) for k, p in PRIORS.items()}
        if not ests["exact"].localized[1:].all():
            continue
        for k, est in ests.items():
            se[k].append(float(np.sum((est.X_GM[1:, :2] - truth[1:, :2]) ** 2)))
        b = crlb(truth, readings, prior.cov, world, SensingModel(), prior=prior)[1:]
        bound.append(float(np.trace(b[:, :2, :2], axis1=1, axis2=2).sum()))
    B = np.array(bound)
    print(f"{len(B)} of {a.trials} tethers connected (seed {a.seed})")
    for k in PRIORS:
        r, h = ratio_ci(np.array(se[k]), B)
        print(f"joint, {k:8s} motion prior: MSE / CRLB {r:.3f} ± {h:.3f} (99 %)")


if __name__ == "__main__":
    main()
