"""The paper's estimator (Appendix B): superimposition with headings, honest covariances."""

from __future__ import annotations

import numpy as np
import pytest

from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.paper import superimpose, weighted_procrustes
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.geometry.se2 import transform_points, wrap_angle
from tetherswarm.interface.swarm_io import Roster
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Landmark, World


def test_superimpose_recovers_a_rigid_transform_with_headings() -> None:
    rng = np.random.default_rng(0)
    a = rng.uniform(-100, 100, (6, 2))
    X = np.array([30.0, -12.0, 2.9])
    b = transform_points(X, a)
    psi = rng.uniform(-np.pi, np.pi, 6)
    s = superimpose(a, b, rng.uniform(0.5, 2, 6), wrap_angle(psi + X[2] - psi), np.ones(6))
    assert s.phi == pytest.approx(X[2], abs=1e-12)
    np.testing.assert_allclose(s.t, X[:2], atol=1e-9)
    # Without headings it is the weighted Procrustes of the positions.
    phi, _, _, _ = weighted_procrustes(a, b, np.ones(6))
    assert phi == pytest.approx(X[2], abs=1e-12)


def test_an_exact_heading_fixes_the_rotation() -> None:
    """One point and an exactly known heading (the home base) fix the whole transform;
    positions alone leave the rotation to the other points."""
    a = np.array([[0.0, 0.0], [100.0, 0.0], [200.0, 0.0]])
    b = np.array([[0.0, 0.0], [98.0, 20.0], [195.0, 41.0]])  # rotated ~0.2 rad, noisy
    w = np.array([1e8, 1.0, 1.0])
    positions_only = superimpose(a, b, w)
    assert positions_only.phi > 0.15
    with_home = superimpose(a, b, w, heading_offsets=[0.0, 0.2, 0.2],
                            heading_weights=[1e8, 10.0, 10.0])  # fmt: skip
    assert abs(with_home.phi) < 1e-3  # ~ (position information) / (heading weight)
    # A heading weight of the same order as the position terms is a compromise.
    mid = superimpose(a, b, w, heading_offsets=[-0.1], heading_weights=[5e4])
    assert -0.1 < mid.phi < positions_only.phi


def _fixed_team(kind: str) -> tuple[np.ndarray, World]:
    """Nine members on a 100 mm grid; near the home base, near two landmarks, or alone."""
    ij = np.stack(np.unravel_index(np.arange(9), (3, 3)), axis=1).astype(float)
    X = np.zeros((10, 3))
    origin = np.array([100.0, 100.0]) if kind == "home" else np.array([3000.0, 0.0])
    X[1:, :2] = ij * 100.0 + origin
    X[1:, 2] = np.linspace(-3.0, 3.0, 9)
    landmarks = ()
    if kind == "landmarks":
        landmarks = (Landmark("L1", origin + np.array([-60.0, 40.0]), 2.0),
                     Landmark("L2", origin + np.array([250.0, -70.0]), 1.0))  # fmt: skip
    return X, World.create((-5000, -5000, 5000, 5000), landmarks)


@pytest.mark.parametrize(("kind", "n_trials"), [("home", 300), ("landmarks", 300), ("alone", 1000)])
def test_paper_covariance_is_consistent(kind: str, n_trials: int) -> None:
    """Fixed true poses, Gaussian priors of known covariance, fresh readings: NEES ~3.

    Exercises every error path of the propagation: with the home base the superimposition
    is ~exact; with landmarks only its rotation and translation errors are common to all
    members; alone, the topology is superimposed on the (noisy) priors only (errors common
    to all members: few independent samples per trial, hence more trials).
    """
    X, world = _fixed_team(kind)
    sensing = SensingModel()
    n = len(X)
    rng = np.random.default_rng(5)
    sd = np.array([15.0, 15.0, 0.1])
    cov = np.tile(np.diag(sd**2), (n, 1, 1))
    cov[0] = 0.0
    nees, flags = [], None
    for trial in range(n_trials):
        sim = SimulatedSwarm(world, Roster(n - 1, 0), X, motion=MotionModel(), sensing=sensing,
                             rng=np.random.default_rng(trial))  # fmt: skip
        prior = X + rng.normal(size=X.shape) * sd
        prior[0] = 0.0
        est = localize(sim.sense(), Belief(prior, cov, np.zeros(n)), world, sensing,
                       LocalizerParams(method="paper"))  # fmt: skip
        e = est.X_GM[1:] - X[1:]
        e[:, 2] = wrap_angle(e[:, 2])
        nees.append(np.einsum("ki,ki->k", e, np.linalg.solve(est.cov[1:], e[..., None])[..., 0]))
        flags = est.localized
    assert flags is not None and flags[1:].all() == (kind != "alone")
    per_member = np.mean(nees, axis=0)
    assert 2.7 < per_member.mean() < 3.3, per_member
    assert np.all((per_member > 2.4) & (per_member < 3.6)), per_member
