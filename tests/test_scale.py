"""Scale (issue 8): the 1,000-robot scenario, neighbour search, connectivity and estimation.

Functional checks only, no timing (timing lives in ``benchmarks/``):

- ``large_swarm.yaml`` loads, every configuration is a connected 1,000-robot swarm clear of
  the obstacles, and its tether plan is exactly the plan of a 10-robot swarm on the same
  path (the planner sees only configuration poses: the paper's scalability claim);
- the simulator's spatial-index neighbour search returns exactly the readings of a brute-force
  all-pairs search (range, obstacle interiors by an independent DE-9IM test, failed members);
- the simulator's chain condition equals a brute-force breadth-first search over all pairs;
- the joint estimator's answer on a 1,000-member team equals a dense Gauss-Newton reference
  solve written independently here, and its covariances the dense inverse of the information.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
import shapely
from scipy.sparse.csgraph import connected_components

from tetherswarm.estimation.belief import Belief
from tetherswarm.estimation.localization import localize
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.geometry.se2 import relative_range_bearing, wrap_angle
from tetherswarm.interface.swarm_io import HOME, Measurements, Roster
from tetherswarm.models.motion import MotionModel
from tetherswarm.models.sensing import SensingModel
from tetherswarm.models.swarm import SwarmConfiguration, random_topology
from tetherswarm.planning.serialize import plan_to_dict
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Landmark, Obstacle, World

NOISE_FREE = SensingModel(var_distance=0.0, var_bearing_deg2=0.0)


# --- the 1,000-robot scenario --------------------------------------------------------------
@pytest.fixture(scope="module")
def large_setup():
    return load_scenario(builtin_scenario_path("large_swarm")).setup()


def _brute_connected(p: np.ndarray, radius: float) -> bool:
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    n, _ = connected_components(d <= radius, directed=False)
    return n == 1


def test_large_swarm_configurations_are_connected_1000_robot_swarms(large_setup):
    setup = large_setup
    z_max = setup.sensing.sensing_range
    assert setup.roster.n_robots == 1000
    assert len(setup.world.landmarks) >= 2 and len(setup.world.obstacles) >= 2
    xmin, ymin, xmax, ymax = setup.world.bounds
    region = setup.world.region(known_only=False)
    for c in setup.configurations:
        p = c.p_GR
        assert p.shape == (1000, 2)
        assert np.allclose(p.mean(axis=0), c.centroid)
        assert _brute_connected(p, z_max)
        assert not region.contains_interior(p).any()
        assert ((p >= [xmin, ymin]) & (p <= [xmax, ymax])).all()


def test_large_swarm_plan_equals_the_plan_of_a_ten_robot_swarm(large_setup):
    setup = large_setup
    known = setup.world.known()
    plan = plan_tethers(known, setup.configurations, setup.planner)
    small = [
        SwarmConfiguration(c.X_GC, random_topology(10, rng=np.random.default_rng(k)))
        for k, c in enumerate(setup.configurations)
    ]
    plan_small = plan_tethers(known, small, setup.planner)
    a, b = plan_to_dict(plan), plan_to_dict(plan_small)
    a.pop("configurations", None)
    b.pop("configurations", None)
    assert a == b
    # The scenario exercises the outer loop: more than one connectivity point, a switch.
    assert len({t.connectivity_point for t in plan.tethers}) >= 2
    assert any(t.kind == "intermediate" for t in plan.tethers)
    assert max(t.n_nodes for t in plan.tethers) <= setup.planner.n_sensors


# --- neighbour search ----------------------------------------------------------------------
def _blocked(geometry, a: np.ndarray, b: np.ndarray) -> bool:
    """Independent sight test: the segment's interior meets the obstacles' interior (DE-9IM)."""
    if geometry.is_empty:
        return False
    if np.array_equal(a, b):
        return bool(shapely.contains_xy(geometry, *a))
    return bool(shapely.LineString([a, b]).relate_pattern(geometry, "T********"))


def _random_team(seed: int, n: int):
    """A random team among a few random boxes, two landmarks, some members failed."""
    rng = np.random.default_rng(seed)
    boxes = []
    for _ in range(3):
        x0, y0 = rng.uniform(-600, 500, size=2)
        w, h = rng.uniform(20, 200, size=2)
        boxes.append(Obstacle(np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]])))
    world = None
    while world is None:
        lms = tuple(Landmark(f"L{k + 1}", rng.uniform(-700, 700, size=2)) for k in range(2))
        try:
            world = World.create(
                (-800.0, -800.0, 800.0, 800.0), landmarks=lms, obstacles=tuple(boxes)
            )
        except ValueError:
            world = None
    region = world.region(known_only=False)
    X = np.zeros((n, 3))
    k = 1
    while k < n:  # members outside the obstacles, random headings
        p = rng.uniform(-780, 780, size=2)
        if not region.contains_interior(p[None])[0]:
            X[k] = [p[0], p[1], rng.uniform(-np.pi, np.pi)]
            k += 1
    if seed % 2:  # a dense clump, so that many pairs are in range
        X[1 : n // 2, :2] = rng.normal(0.0, 60.0, size=(n // 2 - 1, 2))
        inside = region.contains_interior(X[:, :2])
        X[inside, :2] = [700.0, 700.0]
        X[HOME] = 0.0
    sim = SimulatedSwarm(
        world,
        Roster(n - 1, 0),
        X,
        motion=MotionModel(),
        sensing=NOISE_FREE,
        rng=np.random.default_rng(seed),
    )
    failed = rng.choice(np.arange(1, n), size=n // 10, replace=False)
    for m in failed:
        sim.fail_member(int(m))
    return sim, world, X, failed


@pytest.mark.parametrize("seed", range(6))
def test_sense_equals_all_pairs_search(seed):
    n = 300
    sim, world, X, failed = _random_team(seed, n)
    z_max = NOISE_FREE.sensing_range
    geometry = world.region(known_only=False).geometry
    alive = np.ones(n, dtype=bool)
    alive[failed] = False
    expected_pairs = set()
    for i in range(n):
        for j in range(n):
            if i == j or not (alive[i] and alive[j]):
                continue
            if np.hypot(*(X[j, :2] - X[i, :2])) <= z_max and not _blocked(
                geometry, X[i, :2], X[j, :2]
            ):
                expected_pairs.add((i, j))
    expected_lm = set()
    for i in np.flatnonzero(alive):
        for k, lm in enumerate(world.landmarks):
            if np.hypot(*(lm.p_GL - X[i, :2])) <= z_max and not _blocked(
                geometry, X[i, :2], lm.p_GL
            ):
                expected_lm.add((int(i), k))
    m: Measurements = sim.sense()
    got_pairs = list(zip(m.observer.tolist(), m.target.tolist(), strict=True))
    got_lm = list(zip(m.lm_observer.tolist(), m.lm_index.tolist(), strict=True))
    assert len(got_pairs) == len(set(got_pairs))  # each ordered pair once
    assert set(got_pairs) == expected_pairs
    assert set(got_lm) == expected_lm
    assert len(expected_pairs) > 100  # the case is not trivial
    # Noise-free readings are exactly the model's.
    d, b = relative_range_bearing(X[m.observer], X[m.target, :2])
    assert np.array_equal(m.distance, d) and np.array_equal(m.bearing, b)
    ld, lb = relative_range_bearing(X[m.lm_observer], world.p_GL[m.lm_index])
    assert np.array_equal(m.lm_distance, ld) and np.array_equal(m.lm_bearing, lb)


# --- chain condition -----------------------------------------------------------------------
def _brute_chain_holds(X, chain, p_L, robots, geometry, r) -> bool:
    """Chain condition of IV.A.1.ii by breadth-first search over all pairs."""
    P = X[list(chain), :2]

    def link(a, b):
        return np.hypot(*(b - a)) <= r and not _blocked(geometry, a, b)

    ok = [False] * len(P)
    for j in range(len(P)):
        ok[j] = link(p_L, P[j]) or any(ok[i] and link(P[i], P[j]) for i in range(j))
        if not ok[j]:
            return False
    reached = np.zeros(len(robots), dtype=bool)
    frontier = list(P)
    while frontier:
        new = []
        for k in np.flatnonzero(~reached):
            q = X[robots[k], :2]
            if any(link(f, q) for f in frontier):
                reached[k] = True
                new.append(q)
        frontier = new
    return bool(reached.all())


@pytest.mark.parametrize(
    ("n_r", "radius0", "growth"),
    [(120, 250.0, 40.0), (20, 120.0, 35.0)],  # a swarm searched by nearest candidates; all pairs
)
def test_chain_holds_equals_brute_force(n_r, radius0, growth):
    outcomes = set()
    world = World.create(
        (-1000.0, -1000.0, 1500.0, 1000.0),
        obstacles=(
            Obstacle(np.array([[250.0, -60.0], [300.0, -60.0], [300.0, 200.0], [250.0, 200.0]])),
        ),
    )
    region = world.region(known_only=False)
    for seed in range(10):
        rng = np.random.default_rng(100 + seed)
        n_s = 4
        # Sparser swarms as the seed grows, so that some robots are cut off in some seeds.
        p_R = np.array([520.0, 0.0]) + random_topology(
            n_r, rng=rng, radius=radius0 + growth * seed, min_spacing=8.0
        )
        p_S = np.column_stack([np.linspace(150.0, 450.0, n_s), rng.normal(-120.0, 20.0, n_s)])
        X = np.zeros((1 + n_r + n_s, 3))
        X[1 : 1 + n_r, :2] = p_R
        X[1 + n_r :, :2] = p_S
        X[1:, :2][region.contains_interior(X[1:, :2])] += [0.0, 300.0]
        roster = Roster(n_r, n_s)
        sim = SimulatedSwarm(
            world, roster, X, motion=MotionModel(), sensing=SensingModel(), rng=rng
        )
        chain = tuple(int(s) for s in roster.sensors)
        want = _brute_chain_holds(X, chain, np.zeros(2), roster.robots, region.geometry, 200.0)
        assert sim.chain_holds(chain, "L0") == want, seed
        outcomes.add(want)
    assert outcomes == {True, False}


# --- joint estimator against a dense reference ---------------------------------------------
def _grid_team(n: int, seed: int):
    """``n`` members on a jittered 100 mm grid (about 8-12 neighbours each), home base at a
    corner, one landmark; correlated prior covariances as dead reckoning gives them."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    ij = np.stack(np.unravel_index(np.arange(n), (side, side)), axis=1).astype(float)
    X = np.zeros((n, 3))
    X[:, :2] = 100.0 * ij
    X[1:, :2] += rng.uniform(-10.0, 10.0, size=(n - 1, 2))
    X[1:, 2] = rng.uniform(-np.pi, np.pi, n - 1)
    ext = 100.0 * side + 500.0
    world = World.create(
        (-500.0, -500.0, ext, ext), landmarks=(Landmark("L1", np.array([1550.0, 1450.0]), 2.0),)
    )
    sensing = SensingModel()
    sim = SimulatedSwarm(world, Roster(n - 1, 0), X, motion=MotionModel(), sensing=sensing, rng=rng)
    meas = sim.sense()
    sd = np.array([12.0, 12.0, 0.08])
    c = rng.uniform(-0.5, 0.5, n - 1)
    cov = np.zeros((n, 3, 3))
    cov[1:] = np.diag(sd**2)
    cov[1:, 1, 2] = cov[1:, 2, 1] = c * sd[1] * sd[2]
    Xp = X.copy()
    Xp[1:] += np.einsum("nij,nj->ni", np.linalg.cholesky(cov[1:]), rng.standard_normal((n - 1, 3)))
    return meas, Belief(Xp, cov, np.full(n, 100.0)), X, world, sensing


def _dense_reference(meas: Measurements, prior: Belief, world: World, sensing: SensingModel):
    """Dense Gauss-Newton on the joint MAP problem, from the prior; returns X, cost, cov."""
    n = len(prior.X_GM)
    var = 3 * (n - 1)
    Xbar = prior.X_GM
    W = np.linalg.inv(np.linalg.cholesky(prior.cov[1:]))  # whitening of each prior
    o = np.concatenate([meas.observer, meas.lm_observer])
    t_pos_lm = world.p_GL[meas.lm_index]
    z_d = np.concatenate([meas.distance, meas.lm_distance])
    z_b = np.concatenate([meas.bearing, meas.lm_bearing])
    s_lm = np.sqrt([world.landmarks[k].variance_scale for k in meas.lm_index])
    sd = np.concatenate(
        [np.full(len(meas.observer), sensing.sigma_distance), sensing.sigma_distance * s_lm]
    )
    sb = np.concatenate(
        [np.full(len(meas.observer), sensing.sigma_bearing), sensing.sigma_bearing * s_lm]
    )
    n_in = len(meas.observer)

    def col(member: np.ndarray, k: int) -> np.ndarray:
        return np.where(member > 0, 3 * (member - 1) + k, -1)

    def residuals_and_normal(X):
        tp = np.vstack([X[meas.target, :2], t_pos_lm])
        dx, dy = tp[:, 0] - X[o, 0], tp[:, 1] - X[o, 1]
        rho = np.hypot(dx, dy)
        r_d = (rho - z_d) / sd
        r_b = wrap_angle(np.arctan2(dy, dx) - X[o, 2] - z_b) / sb
        e = X[1:] - Xbar[1:]
        e[:, 2] = wrap_angle(e[:, 2])
        r_p = np.einsum("nij,nj->ni", W, e)
        cost = 0.5 * (r_d @ r_d + r_b @ r_b + (r_p * r_p).sum())
        tgt = np.concatenate([meas.target, np.zeros(len(meas.lm_observer), dtype=np.int64)])
        is_member = np.arange(len(o)) < n_in
        cols = np.stack(
            [
                col(o, 0),
                col(o, 1),
                col(o, 2),
                np.where(is_member, col(tgt, 0), -1),
                np.where(is_member, col(tgt, 1), -1),
            ],
            axis=1,
        )
        Jd = np.stack([-dx, -dy, 0 * dx, dx, dy], axis=1) / (rho * sd)[:, None]
        Jb = np.stack([dy, -dx, -(rho**2), -dy, dx], axis=1) / (rho**2 * sb)[:, None]
        # Measurement Jacobian (2e, var), rows (distance, bearing) per reading; fixed
        # coordinates (home base, landmarks: column -1) have no column.
        e_rows = np.repeat(np.arange(len(o)), 5).reshape(-1, 5)
        keep = cols >= 0
        J = sp.coo_matrix(
            (
                np.concatenate([Jd[keep], Jb[keep]]),
                (
                    np.concatenate([2 * e_rows[keep], 2 * e_rows[keep] + 1]),
                    np.concatenate([cols[keep], cols[keep]]),
                ),
            ),
            shape=(2 * len(o), var),
        ).tocsr()
        r_m = np.stack([r_d, r_b], axis=1).reshape(-1)
        H = (J.T @ J).toarray()
        g = J.T @ r_m
        idx = np.arange(var).reshape(-1, 3)
        H[idx[:, :, None], idx[:, None, :]] += np.einsum("nki,nkj->nij", W, W)
        g[idx] += np.einsum("nki,nk->ni", W, r_p)
        return cost, H, g

    X = Xbar.copy()
    X[HOME] = 0.0
    for _ in range(30):
        cost, H, g = residuals_and_normal(X)
        step = -sla.cho_solve(sla.cho_factor(H), g)
        X[1:] += step.reshape(-1, 3)
        X[1:, 2] = wrap_angle(X[1:, 2])
        if np.abs(step).max() < 1e-10:
            break
    cost, H, _ = residuals_and_normal(X)
    c, info = sla.lapack.dpotrf(H, lower=1)
    Hinv, info2 = sla.lapack.dpotri(c, lower=1)  # the lower triangle of H^-1
    assert info == info2 == 0
    idx = np.arange(var).reshape(-1, 3)
    lo = np.maximum(idx[:, :, None], idx[:, None, :])
    hi = np.minimum(idx[:, :, None], idx[:, None, :])
    return X, cost, Hinv[lo, hi]


def test_joint_estimate_of_a_1000_member_team_equals_dense_reference():
    meas, prior, X_true, world, sensing = _grid_team(1000, seed=3)
    assert len(prior.X_GM) == 1000 and len(meas.lm_observer) > 0
    est = localize(meas, prior, world, sensing, LocalizerParams(method="joint"))
    X_ref, cost_ref, cov_ref = _dense_reference(meas, prior, world, sensing)
    dX = est.X_GM - X_ref
    dX[:, 2] = wrap_angle(dX[:, 2])
    assert np.abs(dX[:, :2]).max() < 1e-6
    assert np.abs(dX[:, 2]).max() < 1e-9
    assert est.cost == pytest.approx(cost_ref, rel=1e-9)
    assert np.allclose(est.cov[1:], cov_ref, rtol=1e-6, atol=1e-12)
    assert est.localized.all()
    # ... and it is a good estimate: the errors are of the size of its own covariances.
    err = (est.X_GM - X_true)[1:, :2]
    mahal = np.einsum("ni,nij,nj->n", err, np.linalg.inv(est.cov[1:, :2, :2]), err)
    assert 1.6 < mahal.mean() < 2.4  # chi-square with 2 degrees of freedom: mean 2
