"""Sensing: the noise model, ``expected`` round trips, and which readings exist.

Which readings exist is decided by the simulator (``SimulatedSwarm.sense``): every ordered pair
of live members in range and in sight, every member-landmark pair in range and in sight,
nothing else. It is checked here against a per-pair shapely reference over random worlds.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from tetherswarm.geometry.se2 import relative_range_bearing, transform_points, wrap_angle
from tetherswarm.interface.swarm_io import Roster
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel, range_bearing_jacobian
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Landmark, Obstacle, World, WorldError

R = 200.0  # sensing range of these tests [mm]
# Pairs this close to the range limit may fall either way by rounding (KD-tree vs hypot).
EDGE = 1e-9


def test_default_sigmas_are_square_roots_of_the_variances() -> None:
    s = SensingModel()
    assert s.sigma_distance == pytest.approx(np.sqrt(2.0))
    assert s.sigma_bearing == pytest.approx(np.deg2rad(np.sqrt(2.0)))
    sd, sb = s.sigmas([1.0, 4.0])
    assert sd == pytest.approx([np.sqrt(2.0), 2 * np.sqrt(2.0)])
    assert sb == pytest.approx([s.sigma_bearing, 2 * s.sigma_bearing])


@pytest.mark.parametrize("scale", [1.0, 3.0])
def test_noise_means_and_stds(scale: float) -> None:
    rng = np.random.default_rng(42)
    s = SensingModel()
    n = 20_000
    X_GA = np.tile([10.0, -20.0, 2.0], (n, 1))
    p_GB = np.tile([100.0, 90.0], (n, 1))
    d0, b0 = s.expected(X_GA[:1], p_GB[:1])
    d, b = s.sample(X_GA, p_GB, rng=rng, variance_scale=scale)
    for err, sigma in [
        (d - d0, s.sigma_distance * np.sqrt(scale)),
        (wrap_angle(b - b0), s.sigma_bearing * np.sqrt(scale)),
    ]:
        assert abs(err.mean()) <= 4 * sigma / np.sqrt(n)
        assert abs(err.std(ddof=1) - sigma) <= 4 * sigma / np.sqrt(n)
    assert abs(np.corrcoef(d, b)[0, 1]) <= 4 / np.sqrt(n)


def test_outliers_have_the_configured_fraction() -> None:
    rng = np.random.default_rng(1)
    s = SensingModel(outlier_fraction=0.1, outlier_scale=30.0)
    n = 20_000
    d, _ = s.sample(np.tile([0.0, 0.0, 0.0], (n, 1)), np.tile([150.0, 0.0], (n, 1)), rng=rng)
    far = np.abs(d - 150.0) > 6 * s.sigma_distance
    # An outlier is 30 sigma wide: it lands beyond 6 sigma with probability P(|z| > 0.2).
    p = 0.1 * 0.8415
    assert abs(far.mean() - p) <= 4 * np.sqrt(p * (1 - p) / n)


def test_distance_readings_are_never_negative() -> None:
    rng = np.random.default_rng(0)
    d, _ = SensingModel().sample(np.zeros((1000, 3)), np.full((1000, 2), 0.5), rng=rng)
    assert np.all(d >= 0.0)


@settings(max_examples=80, deadline=None)
@given(
    st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-10, 10)),
    st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
)
def test_expected_inverts_to_the_relative_position(X, p) -> None:
    X_GA = np.array(X)
    d, b = SensingModel().expected(X_GA, np.array(p))
    p_GB = transform_points(X_GA, [float(d) * np.cos(b), float(d) * np.sin(b)])
    assert np.allclose(p_GB, p, atol=1e-9 * max(1.0, *np.abs(p), *np.abs(X_GA[:2])))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(sensing_range=0.0), "SensingModel.sensing_range: must be > 0, got 0.0"),
        (dict(var_distance=-1.0), "SensingModel.var_distance: must be >= 0"),
        (dict(dropout=1.0), "SensingModel.dropout: must be in [0, 1)"),
        (dict(outlier_fraction=-0.1), "SensingModel.outlier_fraction: must be in [0, 1)"),
    ],
)
def test_sensing_parameters_are_validated(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError) as info:
        SensingModel(**kwargs)
    assert str(info.value) == message


# --- which readings exist -------------------------------------------------------------------

xy = st.tuples(st.floats(-450, 450), st.floats(-450, 450))
# Members and obstacles crowd the middle, so that many pairs are in range and many are cut.
near = st.tuples(st.floats(-220, 220), st.floats(-220, 220))


def _rectangle(corner: tuple[float, float], w: float, h: float) -> np.ndarray:
    x, y = corner
    return np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]])


rectangles = st.builds(_rectangle, near, st.floats(5, 150), st.floats(5, 150))
triangles = st.tuples(near, xy, xy).map(np.array).filter(lambda v: Polygon(v).area > 1.0)
obstacle_sets = st.lists(st.one_of(rectangles, triangles), max_size=5)


def make_world(polys: list[np.ndarray], landmarks: list[tuple[float, float]]) -> World:
    union = shapely.union_all([Polygon(p) for p in polys]) if polys else Polygon()
    lms = tuple(
        Landmark(f"L{k + 1}", np.array(p), 1.0)
        for k, p in enumerate(q for q in landmarks if not union.contains(Point(q)))
    )
    try:
        return World.create(
            (-500.0, -500.0, 750.0, 750.0),
            landmarks=lms,
            obstacles=tuple(Obstacle(p, known=bool(k % 2)) for k, p in enumerate(polys)),
        )
    except WorldError:
        assume(False)
        raise


def reference_visible(union, a: np.ndarray, b: np.ndarray) -> bool:
    if np.array_equal(a, b):
        return not union.contains(Point(a))
    return not union.relate_pattern(LineString([a, b]), "T********")


@settings(
    max_examples=120,
    deadline=None,
    suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow],
)
@given(
    polys=obstacle_sets,
    landmarks=st.lists(near, max_size=3),
    members=st.lists(st.tuples(near, st.floats(-4, 4)), min_size=1, max_size=13),
    n_failed=st.integers(0, 2),
    seed=st.integers(0, 2**16),
)
def test_readings_exist_exactly_for_pairs_in_range_and_sight(
    polys, landmarks, members, n_failed, seed
) -> None:
    world = make_world(polys, landmarks)
    n = len(members)
    roster = Roster(n_robots=(n + 1) // 2, n_sensors=n // 2)
    X = np.vstack([[0.0, 0.0, 0.0], [[p[0], p[1], h] for p, h in members]])
    sim = SimulatedSwarm(
        world, roster, X, motion=MotionModel(), sensing=SensingModel(sensing_range=R),
        rng=np.random.default_rng(seed),
    )  # fmt: skip
    failed = set(range(1, n + 1)[:n_failed])
    for f in failed:
        sim.fail_member(f)
    z = sim.sense()

    union = world.region(known_only=False).geometry
    P = X[:, :2]
    alive = [i for i in range(n + 1) if i not in failed]
    got = set(zip(z.observer.tolist(), z.target.tolist(), strict=True))
    assert len(got) == len(z.observer)  # no pair twice
    must, may = set(), set()
    for i in alive:
        for j in alive:
            if i == j:
                continue
            dist = np.hypot(*(P[i] - P[j]))
            if dist <= R + EDGE:
                if reference_visible(union, P[i], P[j]):
                    (must if dist <= R - EDGE else may).add((i, j))
                    event("an in-range pair is visible")
                else:
                    event("an in-range pair is blocked")
    assert must <= got <= must | may
    # Readings are noisy versions of the truth (a loose 8-sigma sanity band).
    d_true = np.hypot(*(P[z.observer] - P[z.target]).T)
    assert np.all(np.abs(z.distance - d_true) <= 8 * sim.sensing.sigma_distance)

    p_GL = world.p_GL
    got_lm = set(zip(z.lm_observer.tolist(), z.lm_index.tolist(), strict=True))
    assert len(got_lm) == len(z.lm_observer)
    must, may = set(), set()
    for i in alive:
        for k in range(len(p_GL)):
            dist = np.hypot(*(P[i] - p_GL[k]))
            if dist <= R + EDGE and reference_visible(union, P[i], p_GL[k]):
                (must if dist <= R - EDGE else may).add((i, k))
    assert must <= got_lm <= must | may


def team_in_open_world(n_members: int, sensing: SensingModel, seed: int, landmarks=()):
    """``n_members - 1`` mobile members within 60 mm of (50, 0): every pair in range."""
    world = World.create((-500.0, -500.0, 500.0, 500.0), landmarks=tuple(landmarks))
    rng = np.random.default_rng(seed)
    X = np.zeros((n_members, 3))
    X[1:, :2] = np.array([50.0, 0.0]) + rng.uniform(-40, 40, size=(n_members - 1, 2))
    X[1:, 2] = rng.uniform(-np.pi, np.pi, size=n_members - 1)
    roster = Roster(n_robots=n_members - 1, n_sensors=0)
    return SimulatedSwarm(world, roster, X, motion=MotionModel(), sensing=sensing, rng=rng)


def test_dropout_fraction() -> None:
    sensing = SensingModel(dropout=0.3)
    lm = Landmark("L1", np.array([60.0, 60.0]), 1.0)
    sim = team_in_open_world(9, sensing, seed=4, landmarks=[lm])
    n_sense = 200
    inter = [len(sim.sense().observer) for _ in range(n_sense)]
    zs = [sim.sense() for _ in range(n_sense)]
    n_pairs, n_lm = 9 * 8, 9
    kept = np.sum(inter) / (n_pairs * n_sense)
    kept_lm = sum(len(z.lm_observer) for z in zs) / (n_lm * n_sense)
    p = 0.7
    assert abs(kept - p) <= 4 * np.sqrt(p * (1 - p) / (n_pairs * n_sense))
    assert abs(kept_lm - p) <= 4 * np.sqrt(p * (1 - p) / (n_lm * n_sense))
    # Without dropout every pair is there, every time.
    sim0 = team_in_open_world(9, SensingModel(), seed=4, landmarks=[lm])
    z0 = sim0.sense()
    assert len(z0.observer) == n_pairs and len(z0.lm_observer) == n_lm


def test_landmark_readings_use_the_landmark_variance_scale() -> None:
    scale = 4.0
    lm = Landmark("L1", np.array([50.0, 0.0]), scale)
    sim = team_in_open_world(30, SensingModel(), seed=9, landmarks=[lm])
    X = sim.truth_X_GM()
    s = sim.sensing
    res_lm_d, res_lm_b, res_d, res_b = [], [], [], []
    for _ in range(100):
        z = sim.sense()
        assert np.all(z.lm_index == 0)
        d0, b0 = s.expected(X[z.lm_observer], np.broadcast_to(lm.p_GL, (len(z.lm_index), 2)))
        res_lm_d.append(z.lm_distance - d0)
        res_lm_b.append(wrap_angle(z.lm_bearing - b0))
        d0, b0 = s.expected(X[z.observer], X[z.target, :2])
        res_d.append(z.distance - d0)
        res_b.append(wrap_angle(z.bearing - b0))
    k = np.sqrt(scale)
    for res, sigma in [
        (res_lm_d, k * s.sigma_distance),
        (res_lm_b, k * s.sigma_bearing),
        (res_d, s.sigma_distance),
        (res_b, s.sigma_bearing),
    ]:
        r = np.concatenate(res)
        assert abs(r.mean()) <= 4 * sigma / np.sqrt(len(r))
        assert abs(r.std(ddof=1) - sigma) <= 4 * sigma / np.sqrt(len(r))


def _finite_difference_jacobian(X_GA: np.ndarray, p_GB: np.ndarray, step: float) -> np.ndarray:
    """Central differences of the geometric model (se2.relative_range_bearing), (k, 2, 5)."""
    z = np.concatenate([X_GA, p_GB], axis=1)  # (k, 5): x_A, y_A, theta_A, x_B, y_B
    J = np.zeros((len(z), 2, 5))
    for j in range(5):
        hi, lo = z.copy(), z.copy()
        hi[:, j] += step
        lo[:, j] -= step
        d_hi, b_hi = relative_range_bearing(hi[:, :3], hi[:, 3:])
        d_lo, b_lo = relative_range_bearing(lo[:, :3], lo[:, 3:])
        J[:, 0, j] = (d_hi - d_lo) / (2 * step)
        J[:, 1, j] = wrap_angle(b_hi - b_lo) / (2 * step)
    return J


def test_range_bearing_jacobian_matches_finite_differences_of_the_model() -> None:
    rng = np.random.default_rng(11)
    X_GA = np.column_stack([rng.uniform(-300, 300, (50, 2)), rng.uniform(-np.pi, np.pi, 50)])
    p_GB = X_GA[:, :2] + rng.uniform(20, 200, (50, 1)) * np.column_stack(
        [np.cos(a := rng.uniform(-np.pi, np.pi, 50)), np.sin(a)]
    )
    sd, sb = rng.uniform(0.5, 3.0, 50), rng.uniform(0.01, 0.05, 50)
    d, b, H = range_bearing_jacobian(X_GA, p_GB, sigma_distance=sd, sigma_bearing=sb)
    d_ref, b_ref = relative_range_bearing(X_GA, p_GB)
    assert np.allclose(d, d_ref, rtol=1e-12)
    assert np.allclose(wrap_angle(b - b_ref), 0.0, atol=1e-12)
    J = _finite_difference_jacobian(X_GA, p_GB, step=1e-4)
    whitened = J / np.stack([sd, sb], axis=1)[:, :, None]
    assert np.allclose(H, whitened, rtol=1e-6, atol=1e-9)
    # The plain Jacobian (sigma 1) is the finite-difference one, signs and all.
    _, _, H1 = range_bearing_jacobian(X_GA, p_GB)
    assert np.allclose(H1, J, rtol=1e-6, atol=1e-9)
