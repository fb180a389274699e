"""Appendix A: localization performance of straight tethers (Fig. A1 a-c).

One simulated tether: ``n_N`` mobile sensors start at the origin of G (where the connectivity
point stands: the home base, or a landmark), each with a random heading, and drive open loop
(one turn-then-straight command, no feedback) to nodes placed at equal intervals
``l / n_N`` along a straight line of length ``l`` in a random direction ``gamma``. The
simulator then takes the readings that exist and both estimators localize the sensors from
them and the dead-reckoned prior; the error of sensor ``S_k`` is eq. (A1),
``|x_true - x_est|``. Beside it, the Cramér-Rao bound of the same problem (the same true
poses, readings pattern and prior: the joint estimator's exact motion prior) gives the
smallest RMS error any unbiased estimator can have.

When the connectivity point is a landmark, the home-base static sensor takes no part: its
readings are removed, so the tether is anchored only by the landmark readings, whose
variance is ``variance_scale * sigma_int^2``.

These functions use the simulator and the estimators directly (no planner, no controller).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tetherswarm.estimation.belief import Belief, propagate
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.experiments.monte_carlo import fresh_generator
from tetherswarm.experiments.store import Row
from tetherswarm.interface.swarm_io import Commands, Roster
from tetherswarm.models.motion import MotionModel, MotionNoise, command_to
from tetherswarm.models.sensing import SensingModel
from tetherswarm.world import HOME_BASE_ID, Landmark, World

FloatArray = NDArray[np.float64]

#: Estimators compared in every Appendix A trial.
ESTIMATORS = ("paper", "joint")

#: Landmark sets of Fig. A1(b): connectivity point id -> outer variance scale
#: (None: the home base, sensed with the inter-robot variance).
LANDMARK_SETS: tuple[tuple[str, float | None], ...] = (
    ("L0", None),
    ("L1", 1.0),
    ("L2", 2.0),
    ("L3", 3.0),
)


@dataclass(frozen=True)
class TetherTrialResult:
    """Errors of one straight tether, per sensor (node order from the connectivity point).

    Parameters
    ----------
    distance : (n_N,) ndarray
        Design distance of each node from the connectivity point [mm].
    errors : dict of str to (n_N,) ndarray
        Eq. (A1) per estimator name, plus ``"dead_reckoning"`` (the prior) [mm].
    crlb : (n_N,) ndarray
        ``sqrt(trace)`` of the position block of the Cramér-Rao bound [mm].
    localized : dict of str to (n_N,) bool ndarray
        Which sensors each estimator tied to the connectivity point.
    connected : bool
        The tether's chain condition holds at the true final poses.
    """

    distance: FloatArray
    errors: dict[str, FloatArray]
    crlb: FloatArray
    localized: dict[str, NDArray[np.bool_]]
    connected: bool


def straight_tether_trial(
    *,
    length: float,
    n_nodes: int,
    gamma: float,
    headings: FloatArray,
    variance_scale: float | None,
    rng: np.random.Generator,
    motion: MotionModel | None = None,
    sensing: SensingModel | None = None,
    estimators: Sequence[str] = ESTIMATORS,
) -> TetherTrialResult:
    """Simulate and localize one straight tether of Appendix A.

    Parameters
    ----------
    length : float
        Tether length ``l`` [mm].
    n_nodes : int
        ``n_N``; node ``j`` (1-based) is at ``j * l / n_N`` from the origin.
    gamma : float
        Tether direction [rad].
    headings : (n_N,) ndarray
        Initial headings of the sensors at the origin [rad].
    variance_scale : float or None
        None: connected to the home base; else to a landmark at the origin sensed with this
        multiple of the inter-robot variance (the home base takes no part).
    rng : numpy.random.Generator
        The simulator's noise (motion and readings).
    motion, sensing : optional
        Default: :class:`MotionModel` and :class:`SensingModel` with their defaults.
    estimators : sequence of str
        Estimators to run (``"paper"``, ``"joint"``).
    """
    from tetherswarm.estimation.crlb import crlb
    from tetherswarm.estimation.localization import localize
    from tetherswarm.simulation import SimulatedSwarm

    motion = MotionModel() if motion is None else motion
    sensing = SensingModel() if sensing is None else sensing
    landmarks: tuple[Landmark, ...] = ()
    cp = HOME_BASE_ID
    if variance_scale is not None:
        cp = "L1"
        landmarks = (Landmark(cp, np.zeros(2), float(variance_scale)),)
    half = 2.0 * length + 1000.0
    world = World.create((-half, -half, half, half), landmarks=landmarks)
    roster = Roster(n_robots=0, n_sensors=n_nodes)
    sensors = roster.sensors
    X0 = np.zeros((roster.n_members, 3))
    X0[sensors, 2] = np.asarray(headings, dtype=float)[:n_nodes]
    swarm = SimulatedSwarm(world, roster, X0, motion=motion, sensing=sensing, rng=rng)
    distance = length * np.arange(1, n_nodes + 1) / n_nodes
    p_GN = np.outer(distance, [np.cos(gamma), np.sin(gamma)])
    belief = Belief.exact(X0)
    turn, dist = command_to(belief.X_GM[sensors], p_GN)
    executed = swarm.execute(
        Commands(sensors, turn, dist, stage="tether", configuration=1, connectivity_point=cp)
    )
    prior = propagate(belief, executed, motion)
    readings = swarm.sense()
    if variance_scale is not None:
        readings = readings.involving(sensors)  # the home base takes no part
    X_true = swarm.truth_X_GM()
    errors: dict[str, FloatArray] = {
        "dead_reckoning": np.hypot(*(X_true[sensors, :2] - prior.X_GM[sensors, :2]).T)
    }
    localized: dict[str, NDArray[np.bool_]] = {}
    for name in estimators:
        est = localize(readings, prior, world, sensing, LocalizerParams(method=name))
        errors[name] = np.hypot(*(X_true[sensors, :2] - est.X_GM[sensors, :2]).T)
        localized[name] = np.asarray(est.localized, dtype=bool)[sensors]
    P = crlb(X_true, readings, prior.cov, world, sensing, prior=prior)
    bound = np.sqrt(np.maximum(P[sensors, 0, 0] + P[sensors, 1, 1], 0.0))
    chain = tuple(int(m) for m in sensors)
    connected = bool(swarm.chain_holds(chain, cp))
    return TetherTrialResult(distance, errors, bound, localized, connected)


def _draw_geometry(ss: np.random.SeedSequence, n_max: int) -> tuple[float, FloatArray, Any]:
    """Direction, headings and the noise seed of one trial (shared by all its cases)."""
    geometry, noise = ss.spawn(2)
    g = np.random.default_rng(geometry)
    gamma = float(g.uniform(-np.pi, np.pi))
    headings = g.uniform(-np.pi, np.pi, n_max)
    return gamma, headings, noise


def _motion(settings: Mapping[str, Any]) -> MotionModel:
    noise = settings.get("motion_noise")
    return MotionModel(MotionNoise(**noise)) if noise else MotionModel()


def _rows_of(
    result: TetherTrialResult,
    label: str,
    configurations: Sequence[int],
    estimators: Sequence[str],
) -> list[Row]:
    """Rows of one tether: per node, each estimator's error and the bound.

    ``e_l`` and ``crlb`` (and their squares) are reported for connected tethers only (None
    otherwise): a broken chain leaves its far sensors with nothing but dead reckoning, which
    measures the motion noise, not the tether. ``e_l_all`` includes every trial.
    """
    ok = result.connected
    rows = []
    for j, c in enumerate(configurations):
        d = float(result.distance[j])
        for name in (*estimators, "dead_reckoning"):
            e = float(result.errors[name][j])
            metrics: dict[str, float | None] = {
                "distance": d,
                "e_l": e if ok else None,
                "e_l_sq": e * e if ok else None,
                "e_l_all": e,
            }
            if name in result.localized:
                metrics["localized"] = float(result.localized[name][j])
            rows.append(Row(f"{name}:{label}" if label else name, c, metrics))
        b = float(result.crlb[j])
        rows.append(
            Row(
                f"crlb:{label}" if label else "crlb",
                c,
                {"distance": d, "crlb": b if ok else None, "crlb_sq": b * b if ok else None},
            )
        )
    rows.append(Row(f"tether:{label}" if label else "tether", None, {"connected": float(ok)}))
    return rows


def trial_a1_length(
    index: int, ss: np.random.SeedSequence, settings: Mapping[str, Any]
) -> list[Row]:
    """Fig. A1(a): error of each sensor of a 500 mm, 5-node tether to the home base."""
    n, length = int(settings["n_nodes"]), float(settings["length"])
    estimators = tuple(settings["estimators"])
    gamma, headings, noise = _draw_geometry(ss, n)
    res = straight_tether_trial(
        length=length,
        n_nodes=n,
        gamma=gamma,
        headings=headings,
        variance_scale=None,
        rng=fresh_generator(noise),
        motion=_motion(settings),
        estimators=estimators,
    )
    return _rows_of(res, "", list(range(1, n + 1)), estimators)


def trial_a1_landmark(
    index: int, ss: np.random.SeedSequence, settings: Mapping[str, Any]
) -> list[Row]:
    """Fig. A1(b): the same tether connected to L0 and to landmarks of variance 1x, 2x, 3x.

    All four cases of a trial share the direction, headings and noise draws (common random
    numbers), so their differences are due to the connectivity point alone.
    """
    n, length = int(settings["n_nodes"]), float(settings["length"])
    estimators = tuple(settings["estimators"])
    gamma, headings, noise = _draw_geometry(ss, n)
    rows: list[Row] = []
    for label, scale in LANDMARK_SETS:
        res = straight_tether_trial(
            length=length,
            n_nodes=n,
            gamma=gamma,
            headings=headings,
            variance_scale=scale,
            rng=fresh_generator(noise),
            motion=_motion(settings),
            estimators=estimators,
        )
        rows.extend(_rows_of(res, label, list(range(1, n + 1)), estimators))
    return rows


def trial_a1_nodes(
    index: int, ss: np.random.SeedSequence, settings: Mapping[str, Any]
) -> list[Row]:
    """Fig. A1(c): tip-sensor error of a 500 mm tether to L0 with ``n_N = 3..10`` nodes.

    The configuration column of a row is ``n_N``; as in :func:`_rows_of`, ``e_l_tip`` and
    ``crlb`` count connected tethers only, ``e_l_tip_all`` every trial.
    """
    length = float(settings["length"])
    counts = [int(k) for k in settings["node_counts"]]
    estimators = tuple(settings["estimators"])
    gamma, headings, noise = _draw_geometry(ss, max(counts))
    rows: list[Row] = []
    for n in counts:
        res = straight_tether_trial(
            length=length,
            n_nodes=n,
            gamma=gamma,
            headings=headings,
            variance_scale=None,
            rng=fresh_generator(noise),
            motion=_motion(settings),
            estimators=estimators,
        )
        tip = n - 1
        ok = res.connected
        for name in (*estimators, "dead_reckoning"):
            e = float(res.errors[name][tip])
            metrics: dict[str, float | None] = {
                "e_l_tip": e if ok else None,
                "e_l_tip_sq": e * e if ok else None,
                "e_l_tip_all": e,
            }
            if name in res.localized:
                metrics["localized"] = float(res.localized[name][tip])
            rows.append(Row(name, n, metrics))
        b = float(res.crlb[tip])
        rows.append(Row("crlb", n, {"crlb": b if ok else None, "crlb_sq": b * b if ok else None}))
        rows.append(Row("tether", n, {"connected": float(ok)}))
    return rows


def fit_delta(distance: Sequence[float], error: Sequence[float]) -> float:
    """Rate of error accumulation ``delta`` of eq. (10): least-squares slope through 0.

    >>> fit_delta([100.0, 200.0], [1.0, 2.0])
    0.01
    """
    d = np.asarray(distance, dtype=float)
    e = np.asarray(error, dtype=float)
    return float(d @ e / (d @ d))
