"""The Appendix A set-up: a straight tether of sensors driven open loop from the origin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetherswarm.estimation.belief import Belief, propagate
from tetherswarm.interface.swarm_io import Commands, Measurements, Roster
from tetherswarm.models.motion import MotionModel, MotionNoise, command_to
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Landmark, World


@dataclass(frozen=True, eq=False)
class Trial:
    measurements: Measurements
    prior: Belief
    truth: np.ndarray
    world: World
    sensing: SensingModel
    sim: SimulatedSwarm
    direction: float  # tether direction gamma [rad]
    p_goal: np.ndarray  # node positions (n_nodes, 2)


def tether_trial(
    *,
    rng: np.random.Generator,
    n_nodes: int = 5,
    length: float = 500.0,
    landmark_scale: float | None = None,
    sensing: SensingModel | None = None,
    motion: MotionModel | None = None,
) -> Trial:
    """Sensors start at the origin and drive open loop to their nodes; then sense.

    ``landmark_scale``: connect to a landmark at the origin with this variance scale instead
    of the home base (the home-base sensor is moved far away so it senses nothing).
    """
    sensing = SensingModel() if sensing is None else sensing
    motion = MotionModel() if motion is None else motion
    if landmark_scale is None:
        world = World.create((-1000, -1000, 1000, 1000))
        origin = np.zeros(2)
    else:
        # The connectivity point is a landmark at G's origin; the home base (member 0) must
        # sit at the origin too in the simulator, so the tether is shifted instead: the
        # landmark and the sensors' start lie far from the home base.
        origin = np.array([5000.0, 0.0])
        world = World.create((-1000, -7000, 11000, 7000), (Landmark("L1", origin, landmark_scale),))
    roster = Roster(n_robots=0, n_sensors=n_nodes)
    X0 = np.zeros((roster.n_members, 3))
    X0[1:, :2] = origin
    sim = SimulatedSwarm(world, roster, X0, motion=motion, sensing=sensing, rng=rng)
    gamma = rng.uniform(-np.pi, np.pi)
    u = np.array([np.cos(gamma), np.sin(gamma)])
    spacing = length / n_nodes
    p_goal = origin + np.outer(spacing * np.arange(1, n_nodes + 1), u)
    turn, dist = command_to(X0[1:], p_goal)
    executed = sim.execute(Commands(np.arange(1, n_nodes + 1), turn, dist))
    prior = propagate(Belief.exact(X0), executed, motion)
    meas = sim.sense()
    return Trial(meas, prior, sim.truth_X_GM(), world, sensing, sim, float(gamma), p_goal)


def first_order_terms(t: Trial) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``M = H^-1``, the readings' information ``J`` and the prior gradient ``g`` at the truth.

    The problem is the joint estimator's (default parameters: the exact motion prior, start
    poses known, so the unknowns are the sensors' poses); ``g = D^T r_p`` with ``r_p`` the
    prior residuals at the true poses and ``D`` their Jacobian.
    """
    from tetherswarm.estimation.factors import Layout, linearize
    from tetherswarm.estimation.problem import prepare, split_priors
    from tetherswarm.estimation.types import LocalizerParams

    n = len(t.truth)
    prep = prepare(t.measurements, n, t.world, t.sensing, None)
    free = np.ones(n, dtype=bool)
    free[prep.home] = False
    fidx = np.flatnonzero(free)
    pri, motion, S, _ = split_priors(t.prior, prep.part, fidx, None, LocalizerParams())
    layout = Layout.create(free, np.zeros(len(prep.landmarks), bool), len(motion), ~motion.known)
    Q = t.world.p_GL[prep.landmarks] if len(prep.landmarks) else np.zeros((0, 2))
    r, rows, cols, vals, nm = linearize(t.truth.copy(), Q, prep.graph, pri, layout, motion, S)
    A = np.zeros((len(r), layout.n_var))
    A[rows, cols] = vals
    H = A.T @ A
    J_meas = A[:nm].T @ A[:nm]
    g = A[nm:].T @ r[nm:]
    return np.linalg.inv(H), J_meas, g


def scaled_motion(factor: float) -> MotionModel:
    """The default motion noise with every coefficient scaled by ``factor``."""
    d = MotionNoise()
    return MotionModel(
        MotionNoise(d.k_turn * factor, d.sigma_turn0 * factor, d.k_dist * factor,
                    d.k_drift * factor)
    )  # fmt: skip


@dataclass
class Study:
    """Per-trial, per-node results of an Appendix A study (tether frame: along, cross)."""

    err: dict[str, np.ndarray]  # method -> (N, nodes, 3) along, cross, heading errors
    dist: dict[str, np.ndarray]  # method -> (N, nodes) Euclidean position errors [mm]
    nees: dict[str, np.ndarray]  # method -> (N, nodes) with the estimator's own covariance
    localized: np.ndarray  # (N, nodes) joint's flags
    crlb: np.ndarray | None  # (N, nodes, 3, 3) at the truth, in G
    prior_err: np.ndarray  # (N, nodes, 3) G frame
    prior_err_tf: np.ndarray  # (N, nodes, 3) tether frame: along, cross, heading
    prior_nees: np.ndarray  # (N, nodes)
    extra: dict[str, np.ndarray]

    @property
    def connected(self) -> np.ndarray:
        """Trials whose whole tether was localized."""
        return self.localized.all(axis=1)


def _params(name: str):
    """Estimator settings by name: ``"paper"``, ``"joint"`` (exact motion prior) or
    ``"joint-gaussian"`` (the joint estimator with the second-moment prior)."""
    from tetherswarm.estimation.types import LocalizerParams

    if name == "joint-gaussian":
        return LocalizerParams(method="joint", motion_prior="gaussian")
    return LocalizerParams(method=name)  # type: ignore[arg-type]


def run_study(
    n_trials: int,
    seed: int,
    *,
    methods: tuple[str, ...] = ("joint", "paper"),
    with_crlb: bool = True,
    ml: bool = False,
    **trial_kw: object,
) -> Study:
    """Seeded Appendix A trials; each trial has its own spawned stream.

    ``ml``: also run the joint estimator with a prior inflated 1e8 times (maximum
    likelihood from the readings alone) and the matching bound, under ``extra``.
    """
    from tetherswarm.estimation.crlb import crlb
    from tetherswarm.estimation.localization import localize
    from tetherswarm.estimation.types import LocalizerParams
    from tetherswarm.geometry.se2 import rot2, wrap_angle

    out_err: dict[str, list] = {m: [] for m in methods}
    out_dist: dict[str, list] = {m: [] for m in methods}
    out_nees: dict[str, list] = {m: [] for m in methods}
    loc, bounds, perr, pnees, perr_tf = [], [], [], [], []
    extra: dict[str, list] = {"ml_se": [], "ml_crlb": [], "pred_bias": [], "pred_se": []}
    for ss in np.random.SeedSequence(seed).spawn(n_trials):
        t = tether_trial(rng=np.random.default_rng(ss), **trial_kw)  # type: ignore[arg-type]
        R = rot2(-t.direction)
        for m in methods:
            p = _params(m)
            est = localize(t.measurements, t.prior, t.world, t.sensing, p)
            e = est.X_GM[1:] - t.truth[1:]
            e[:, 2] = wrap_angle(e[:, 2])
            out_err[m].append(np.column_stack([e[:, :2] @ R.T, e[:, 2]]))
            out_dist[m].append(np.hypot(e[:, 0], e[:, 1]))
            out_nees[m].append(
                np.einsum("ki,ki->k", e, np.linalg.solve(est.cov[1:], e[..., None])[..., 0])
            )
            if m == "joint":
                loc.append(est.localized[1:])
        ep = t.prior.X_GM[1:] - t.truth[1:]
        ep[:, 2] = wrap_angle(ep[:, 2])
        perr.append(ep)
        perr_tf.append(np.column_stack([ep[:, :2] @ R.T, ep[:, 2]]))
        pnees.append(
            np.einsum("ki,ki->k", ep, np.linalg.solve(t.prior.cov[1:], ep[..., None])[..., 0])
        )
        if with_crlb:
            bounds.append(
                crlb(t.truth, t.measurements, t.prior.cov, t.world, t.sensing, prior=t.prior)[1:]
            )
            # Mean error the prior's own error causes through the MAP gain (linearised), and
            # the MAP's squared position error predicted to first order for this trial's
            # prior error: M J M + (M g)(M g)^T, M = H^-1 at the truth, J the readings'
            # information, g = D^T r_p the prior residuals' gradient at the truth (for a
            # Gaussian prior P^-1 e; for the exact motion prior D^T z with the true draws z).
            M, J_meas, g = first_order_terms(t)
            pred = (M @ g)[: 3 * (len(t.truth) - 1)].reshape(-1, 3)
            extra["pred_bias"].append(np.column_stack([pred[:, :2] @ R.T, pred[:, 2]]))
            MJM = np.diag(M @ J_meas @ M)[: 3 * (len(t.truth) - 1)].reshape(-1, 3)
            extra["pred_se"].append(MJM[:, :2].sum(axis=1) + (pred[:, :2] ** 2).sum(axis=1))
        if ml:
            wide = Belief(t.prior.X_GM, t.prior.cov * 1e8, t.prior.moved)
            est = localize(t.measurements, wide, t.world, t.sensing,
                           LocalizerParams(method="joint"))  # fmt: skip
            e = est.X_GM[1:, :2] - t.truth[1:, :2]
            extra["ml_se"].append((e**2).sum(axis=1))
            b = crlb(t.truth, t.measurements, wide.cov, t.world, t.sensing)[1:]
            extra["ml_crlb"].append(np.trace(b[:, :2, :2], axis1=1, axis2=2))
    return Study(
        err={m: np.array(v) for m, v in out_err.items()},
        dist={m: np.array(v) for m, v in out_dist.items()},
        nees={m: np.array(v) for m, v in out_nees.items()},
        localized=np.array(loc) if loc else np.zeros((n_trials, 0), bool),
        crlb=np.array(bounds) if with_crlb else None,
        prior_err=np.array(perr),
        prior_err_tf=np.array(perr_tf),
        prior_nees=np.array(pnees),
        extra={k: np.array(v) for k, v in extra.items() if v},
    )
