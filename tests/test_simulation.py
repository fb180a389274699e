"""The simulator: noisy execution, guards, obstacle contact, faults, the chain condition, logs.

Every test reads the truth only through the ``truth_*`` accessors, as the experiment layer does.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from tetherswarm.experiments.recording import RunRecorder
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.observer import Tags
from tetherswarm.interface.swarm_io import Commands, Roster, SwarmIO
from tetherswarm.models.motion import MotionModel, MotionNoise, command_to
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Landmark, Obstacle, World

BOUNDS = (-1000.0, -1000.0, 1000.0, 1000.0)
OPEN = World.create(BOUNDS)
R = 200.0


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def poses(rows) -> np.ndarray:
    """``(x, y)`` or ``(x, y, theta)`` rows as ``(n, 3)`` poses."""
    a = np.atleast_2d(np.asarray(rows, dtype=float))
    if a.shape[1] == 2:
        a = np.column_stack([a, np.zeros(len(a))])
    return a


def make_sim(
    world: World,
    robots,
    sensors=None,
    *,
    noise: MotionNoise | None = None,
    sensing: SensingModel | None = None,
    seed: int = 0,
    **kwargs,
) -> SimulatedSwarm:
    """A simulator with robots (and sensors) at the given rows; home base at the origin."""
    robots = poses(robots)
    sensors = np.zeros((0, 3)) if sensors is None else poses(sensors)
    X = np.vstack([np.zeros((1, 3)), robots, sensors])
    return SimulatedSwarm(
        world, Roster(len(robots), len(sensors)), X, motion=MotionModel(noise or MotionNoise()),
        sensing=sensing or SensingModel(sensing_range=R), rng=np.random.default_rng(seed),
        **kwargs,
    )  # fmt: skip


def aim(sim: SimulatedSwarm, members, goals, **kwargs) -> Commands:
    """Commands from the *true* poses to goals (a test's exact aim; controllers use beliefs)."""
    members = np.asarray(members)
    turn, dist = command_to(sim.truth_X_GM()[members], goals)
    return Commands(members, turn, dist, **kwargs)


def test_simulated_swarm_is_a_swarm_io() -> None:
    sim = make_sim(OPEN, [[10.0, 0.0]], [[0.0, 0.0]])
    assert isinstance(sim, SwarmIO)
    assert sim.roster.n_members == 3


def test_constructor_validates_poses() -> None:
    roster = Roster(1, 0)
    kw = dict(motion=MotionModel(), sensing=SensingModel(), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"^X_GM: expected shape \(2, 3\), got \(3, 3\)$"):
        SimulatedSwarm(OPEN, roster, np.zeros((3, 3)), **kw)
    with pytest.raises(ValueError, match=r"^X_GM\[0\]: the home-base sensor must be at the origin"):
        SimulatedSwarm(OPEN, roster, np.array([[1.0, 0, 0], [5, 5, 0]]), **kw)


def test_home_base_cannot_move_or_fail() -> None:
    sim = make_sim(OPEN, [[10.0, 0.0]])
    with pytest.raises(ValueError, match="member 0"):
        sim.execute(Commands([0], [0.0], [10.0]))
    with pytest.raises(ValueError, match="home-base sensor cannot fail"):
        sim.fail_member(0)


# --- execution --------------------------------------------------------------------------------


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_noiseless_execution_lands_exactly_on_goals(seed: int) -> None:
    rng = np.random.default_rng(seed)
    robots = np.column_stack([rng.uniform(-300, 300, (6, 2)), rng.uniform(-np.pi, np.pi, 6)])
    sensors = robots[:2] + np.array([5.0, 5.0, 0.0])
    sim = make_sim(OPEN, robots, sensors, noise=MotionNoise.noiseless(), seed=seed)
    X0 = sim.truth_X_GM()
    members = np.array([1, 2, 3, 5, 7])
    goals = rng.uniform(-400, 400, (len(members), 2))
    goals[1] = X0[2, :2]  # a zero-length move
    ex = sim.execute(aim(sim, members, goals))
    X = sim.truth_X_GM()
    assert np.allclose(X[members, :2], goals, atol=1e-9)
    assert np.allclose(ex.distance, np.hypot(*(goals - X0[members, :2]).T), atol=1e-9)
    assert not ex.guarded.any() and not ex.contact.any() and not ex.failed.any()
    # Members that were not commanded did not move at all.
    others = np.setdiff1d(np.arange(sim.roster.n_members), members)
    assert np.array_equal(X[others], X0[others])


def test_uncommanded_members_do_not_move_under_noise() -> None:
    rng = np.random.default_rng(3)
    sim = make_sim(OPEN, rng.uniform(-200, 200, (5, 2)), rng.uniform(-200, 200, (3, 2)), seed=3)
    X0 = sim.truth_X_GM()
    members = np.array([2, 4, 7])
    sim.execute(aim(sim, members, X0[members, :2] + [100.0, -50.0]))
    X = sim.truth_X_GM()
    others = np.setdiff1d(np.arange(sim.roster.n_members), members)
    assert np.array_equal(X[others], X0[others])
    assert np.all(np.hypot(*(X[members, :2] - X0[members, :2]).T) > 50.0)


def test_failed_members_do_not_move_and_are_not_sensed() -> None:
    sim = make_sim(OPEN, [[50.0, 0.0, 0.0], [100.0, 0.0, 1.0], [150.0, 0.0, 0.0]], seed=1)
    sim.fail_member(2)
    X0 = sim.truth_X_GM()
    ex = sim.execute(aim(sim, [1, 2, 3], [[50.0, 80.0], [100.0, 80.0], [150.0, 80.0]]))
    X = sim.truth_X_GM()
    assert ex.failed.tolist() == [False, True, False]
    assert ex.distance[1] == 0.0 and ex.turn[1] == 0.0
    assert np.array_equal(X[2], X0[2])  # not even the turn noise of a zero turn
    assert not np.allclose(X[[1, 3]], X0[[1, 3]])
    assert sim.truth_alive().tolist() == [True, True, False, True]
    z = sim.sense()
    assert 2 not in z.observer and 2 not in z.target and 2 not in z.lm_observer
    assert len(z.observer) == 3 * 2  # the three live members all see each other


def test_guarded_move_stops_where_the_measured_distance_reaches_the_threshold() -> None:
    # 40 sensors leave the home base along +x, each guarded on the home base at 100 mm.
    n = 40
    heading = np.linspace(-np.pi, np.pi, n, endpoint=False)
    sensors = np.column_stack([np.zeros((n, 2)), heading])
    sim = make_sim(OPEN, [[0.0, -500.0]], sensors, seed=7, guard_step=2.0)
    members = sim.roster.sensors
    thr = 100.0
    cmd = Commands(
        members, np.zeros(n), np.full(n, 180.0),
        guard_member=np.zeros(n, dtype=int), guard_distance=np.full(n, thr),
    )  # fmt: skip
    ex = sim.execute(cmd)
    d = np.hypot(*sim.truth_X_GM()[members, :2].T)
    sigma = sim.sensing.sigma_distance
    # The guard fires at the first sample whose reading reaches thr: at most a few sigma early,
    # at most one odometer step (with its distance error) plus a few sigma late.
    step = 2.0 * (1 + 4 * sim.motion.noise.k_dist)
    assert ex.guarded.all() and not ex.contact.any()
    assert np.all(ex.distance < 180.0)
    assert np.all(d >= thr - 4 * sigma) and np.all(d <= thr + step + 4 * sigma)
    assert abs(np.mean(d) - thr) <= 2.0  # not biased by more than a step


def test_guard_fires_when_the_guard_member_is_lost_from_range() -> None:
    n = 10
    sensors = np.column_stack([np.zeros((n, 2)), np.linspace(-3, 3, n)])
    sim = make_sim(OPEN, [[0.0, -500.0]], sensors, seed=2)
    members = sim.roster.sensors
    # A threshold beyond the sensing range never reads: the guard fires at loss of sight.
    cmd = Commands(
        members, np.zeros(n), np.full(n, 400.0),
        guard_member=np.zeros(n, dtype=int), guard_distance=np.full(n, 10 * R),
    )  # fmt: skip
    ex = sim.execute(cmd)
    d = np.hypot(*sim.truth_X_GM()[members, :2].T)
    assert ex.guarded.all()
    assert np.all(d > R) and np.all(d <= R + 2.0 * (1 + 4 * sim.motion.noise.k_dist))


def test_unreached_guard_lets_the_move_finish() -> None:
    sim = make_sim(OPEN, [[0.0, -500.0]], [[0.0, 0.0]], noise=MotionNoise.noiseless())
    m = sim.roster.sensors
    ex = sim.execute(Commands(m, [0.0], [120.0], guard_member=[0], guard_distance=[150.0]))
    assert not ex.guarded[0] and ex.distance[0] == pytest.approx(120.0)
    assert np.allclose(sim.truth_X_GM()[m[0], :2], [120.0, 0.0])


WALL = box(150.0, -400.0, 170.0, 400.0)


@pytest.mark.parametrize(
    "noise",
    [
        pytest.param(MotionNoise.noiseless(), id="noiseless"),
        pytest.param(MotionNoise(), id="default-noise"),
        # Strong heading drift: the straight leg is a visibly curved arc.
        pytest.param(MotionNoise(k_drift=np.deg2rad(20.0) / 100.0), id="strong-drift"),
    ],
)
def test_contact_stops_outside_an_unknown_obstacle_and_reveals_it(noise: MotionNoise) -> None:
    world = World.create(BOUNDS, obstacles=(Obstacle(WALL, known=False, name="wall"),))
    region = world.region(known_only=False)
    n = 30
    robots = np.column_stack([np.zeros(n), np.linspace(-150, 150, n), np.linspace(-0.6, 0.6, n)])
    sim = make_sim(world, robots, noise=noise, seed=11, record_frames=True)
    members = sim.roster.robots
    ex = sim.execute(Commands(members, -robots[:, 2], np.full(n, 300.0)))
    X = sim.truth_X_GM()
    assert not ex.guarded.any()
    assert ex.contact.sum() >= n // 2
    if noise.k_drift <= MotionNoise().k_drift:
        assert ex.contact.all()
    assert np.all(ex.distance[ex.contact] < 300.0)
    assert np.allclose(ex.distance[~ex.contact], 300.0)
    assert not region.contains_interior(X[members, :2]).any()
    # Stopped at the wall: 1 mm of odometer (with its distance error) before contact.
    wall = Polygon(WALL)
    gap = np.array([wall.distance(Point(p)) for p in X[members[ex.contact], :2]])
    assert np.all(gap > 0.0) and np.all(gap <= 1.0 * (1 + 5 * noise.k_dist) + 1e-9)
    # Never inside at any recorded instant of the move.
    for _, _, frame in sim.log.frames:
        assert not region.contains_interior(frame[members, :2]).any()
    # Revealed once, with the obstacle's vertices.
    assert len(ex.revealed) == 1 and np.array_equal(ex.revealed[0], WALL)
    again = sim.execute(aim(sim, members, X[members, :2] + [50.0, 0.0]))
    assert again.revealed == ()
    assert again.contact[ex.contact].all()
    assert not region.contains_interior(sim.truth_X_GM()[members, :2]).any()


def test_contact_with_a_known_obstacle_reveals_nothing() -> None:
    world = World.create(BOUNDS, obstacles=(Obstacle(WALL, known=True),))
    sim = make_sim(world, [[0.0, 0.0]], noise=MotionNoise.noiseless())
    ex = sim.execute(Commands([1], [0.0], [300.0]))
    assert ex.contact[0] and ex.revealed == ()
    assert sim.truth_X_GM()[1, 0] == pytest.approx(149.0)


def test_only_the_obstacle_touched_is_revealed() -> None:
    near, far = box(100.0, -50.0, 120.0, 50.0), box(200.0, -50.0, 220.0, 50.0)
    world = World.create(
        BOUNDS, obstacles=(Obstacle(far, known=False), Obstacle(near, known=False))
    )
    sim = make_sim(world, [[0.0, 0.0]], noise=MotionNoise.noiseless())
    ex = sim.execute(Commands([1], [0.0], [300.0]))
    assert ex.contact[0]
    assert len(ex.revealed) == 1 and np.array_equal(ex.revealed[0], near)


def test_a_guard_that_stops_short_of_an_obstacle_reveals_nothing() -> None:
    world = World.create(BOUNDS, obstacles=(Obstacle(WALL, known=False),))
    sim = make_sim(world, [[0.0, -500.0]], [[0.0, 0.0]], noise=MotionNoise.noiseless(),
                   sensing=SensingModel(var_distance=0.0))  # fmt: skip
    m = sim.roster.sensors
    ex = sim.execute(Commands(m, [0.0], [300.0], guard_member=[0], guard_distance=[80.0]))
    assert ex.guarded[0] and not ex.contact[0] and ex.revealed == ()
    assert sim.truth_X_GM()[m[0], 0] == pytest.approx(80.0, abs=2.0)


def test_a_tether_link_cut_by_an_unknown_obstacle_reveals_it() -> None:
    post = box(140.0, -10.0, 160.0, 10.0)
    world = World.create(BOUNDS, obstacles=(Obstacle(post, known=False),))
    sim = make_sim(world, [[300.0, 100.0]], [[100.0, 0.0], [200.0, 0.0]])
    # No chain declared: the simulator finds the cut link S1-S2 from the true poses.
    ex = sim.execute(Commands([1], [0.0], [5.0]))
    assert len(ex.revealed) == 1 and np.array_equal(ex.revealed[0], post)


def test_link_cuts_come_from_the_true_poses_not_from_the_declared_chain() -> None:
    post = box(140.0, 42.0, 160.0, 60.0)
    far = box(315.0, 40.0, 335.0, 60.0)
    world = World.create(
        BOUNDS, obstacles=(Obstacle(post, known=False), Obstacle(far, known=False))
    )
    # S1-S2: 100 mm apart across the post. S2-S3: 250 mm apart (beyond the 200 mm range)
    # across the far box. The home base sees S1 clear; S2 and S3 are out of its range.
    sensors = [[100.0, 50.0], [200.0, 50.0], [450.0, 50.0]]
    sim = make_sim(world, [[300.0, 150.0]], sensors)
    _, s2, s3 = sim.roster.sensors
    # The declared chain names only the out-of-range S2-S3 and omits the link S1-S2 that
    # exists: only the post, which cuts a link that exists, is perceived.
    ex = sim.execute(
        Commands([1], [0.0], [5.0], stage="initial", configuration=1,
                 connectivity_point="L0", chain=(s2, s3))
    )  # fmt: skip
    assert len(ex.revealed) == 1 and np.array_equal(ex.revealed[0], post)
    # A failed sensor forms no link.
    sim2 = make_sim(world, [[300.0, 150.0]], sensors[:2])
    sim2.fail_member(int(sim2.roster.sensors[1]))
    assert sim2.execute(Commands([1], [0.0], [5.0])).revealed == ()


# --- the chain condition ----------------------------------------------------------------------


def chain_world(landmark: bool = False, cut: bool = False) -> World:
    lms = (Landmark("L1", np.array([600.0, 300.0]), 1.0),) if landmark else ()
    obs = (Obstacle(box(230.0, -50.0, 270.0, 50.0), known=False),) if cut else ()
    return World.create(BOUNDS, landmarks=lms, obstacles=obs)


# Sensors S1..S3 at 150 mm steps along +x; robots around x = 550.
SENSORS = [[150.0, 0.0], [300.0, 0.0], [450.0, 0.0]]
ROBOTS = [[550.0, 0.0], [600.0, 50.0], [600.0, -50.0]]


@pytest.mark.parametrize(
    ("world", "robots", "sensors", "chain", "cp", "holds"),
    [
        pytest.param(chain_world(), ROBOTS, SENSORS, (4, 5, 6), "L0", True, id="straight-chain"),
        pytest.param(chain_world(), ROBOTS, SENSORS, (6, 5, 4), "L0", False, id="reversed"),
        pytest.param(chain_world(), ROBOTS, SENSORS, (4, 6), "L0", False, id="gap-of-300"),
        pytest.param(chain_world(), ROBOTS, SENSORS, (), "L0", False, id="empty-chain"),
        pytest.param(chain_world(cut=True), ROBOTS, SENSORS, (4, 5, 6), "L0", False,
                     id="obstacle-cuts-a-link"),
        pytest.param(chain_world(), [[550.0, 0.0], [900.0, 0.0]], SENSORS, (3, 4, 5), "L0",
                     False, id="robot-out-of-reach"),
        pytest.param(chain_world(), [[550.0, 0.0], [700.0, 0.0]], SENSORS, (3, 4, 5), "L0",
                     True, id="robot-via-robot"),
        pytest.param(chain_world(landmark=True), ROBOTS, [[600.0, 150.0]], (4,), "L1", True,
                     id="landmark"),
        pytest.param(chain_world(landmark=True), ROBOTS, [[600.0, 150.0]], (4,), "L0", False,
                     id="landmark-chain-to-home"),
        # S3 (300, 180) hangs off S2; S4 (450, 0) is out of S3's reach but within S2's.
        pytest.param(chain_world(), ROBOTS, [[150.0, 0.0], [300.0, 0.0], [300.0, 180.0],
                     [450.0, 0.0]], (4, 5, 6, 7), "L0", True, id="node-linked-to-earlier"),
        pytest.param(chain_world(), ROBOTS, [[150.0, 0.0], [300.0, 180.0], [300.0, 0.0],
                     [450.0, 0.0]], (4, 5, 6, 7), "L0", False, id="node-before-its-link"),
    ],
)  # fmt: skip
def test_chain_holds_on_hand_built_chains(world, robots, sensors, chain, cp, holds) -> None:
    sim = make_sim(world, robots, sensors)
    assert sim.chain_holds(chain, cp) is holds


def test_chain_fails_with_a_failed_node() -> None:
    sim = make_sim(chain_world(), ROBOTS, SENSORS)
    assert sim.chain_holds((4, 5, 6), "L0")
    sim.fail_member(5)
    assert not sim.chain_holds((4, 5, 6), "L0")


def test_chain_holds_at_given_poses() -> None:
    sim = make_sim(chain_world(), ROBOTS, SENSORS)
    X = sim.truth_X_GM()
    X[5, :2] = [300.0, 500.0]
    assert sim.chain_holds((4, 5, 6), "L0")
    assert not sim.chain_holds((4, 5, 6), "L0", X)


def reference_chain_holds(sim: SimulatedSwarm, world: World, chain, cp: str) -> bool:
    """The chain condition by brute force over all pairs."""
    X = sim.truth_X_GM()
    alive = sim.truth_alive()
    region = world.region(known_only=False)
    p_L = np.zeros(2) if cp == "L0" else world.p_GL[world.landmark_index(cp)]

    def link(a, b) -> bool:
        return bool(np.hypot(*(a - b)) <= R and region.line_of_sight(a[None], b[None])[0])

    if not chain or not all(alive[c] for c in chain):
        return False
    ok: list[int] = []
    for c in chain:
        if link(p_L, X[c, :2]) or any(link(X[o, :2], X[c, :2]) for o in ok):
            ok.append(c)
        else:
            return False
    reached = list(ok)
    todo = [r for r in sim.roster.robots if alive[r]]
    grew = True
    while grew:
        grew = False
        for r in list(todo):
            if any(link(X[q, :2], X[r, :2]) for q in reached):
                reached.append(r)
                todo.remove(r)
                grew = True
    return not todo


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_chain_holds_equals_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    obstacles = tuple(
        Obstacle(box(x, y, x + w, y + h), known=bool(rng.random() < 0.5))
        for x, y, w, h in zip(
            rng.uniform(200, 700, 3), rng.uniform(-300, 300, 3), rng.uniform(10, 80, 3),
            rng.uniform(10, 200, 3), strict=True,
        )
    )  # fmt: skip
    world = World.create(
        BOUNDS, landmarks=(Landmark("L1", np.array([120.0, -160.0]), 1.0),), obstacles=obstacles
    )
    n_s = int(rng.integers(1, 6))
    step = rng.uniform(100, 220)
    sensors = np.column_stack([step * np.arange(1, n_s + 1), rng.normal(0, 40, n_s)])
    centre = sensors[-1] + [100.0, 0.0]
    robots = centre + rng.normal(0, rng.uniform(20, 150), (int(rng.integers(1, 40)), 2))
    sim = make_sim(world, robots, sensors, seed=seed)
    if rng.random() < 0.2:
        sim.fail_member(int(rng.choice(np.arange(1, sim.roster.n_members))))
    chain = tuple(int(c) for c in sim.roster.sensors)
    for cp in ("L0", "L1"):
        holds = sim.chain_holds(chain, cp)
        event(f"{cp}: {holds}")
        assert holds == reference_chain_holds(sim, world, chain, cp)


def test_connectivity_is_sampled_for_the_announced_chain_not_the_commanded_one() -> None:
    sim = make_sim(chain_world(), ROBOTS, SENSORS, noise=MotionNoise.noiseless(),
                   samples_per_command=8)  # fmt: skip
    recorder = RunRecorder(sim)
    chain = (4, 5, 6)
    # The commands carry no tags at all: the announcement alone names the chain.
    recorder.announce(Tags("initial", 1, "L0", chain))
    sim.execute(Commands([1, 2, 3], np.zeros(3), np.full(3, 30.0)))
    samples = recorder.connectivity
    assert len(samples) == 8
    assert all(s.connected for s in samples)
    assert {(s.stage, s.configuration, s.connectivity_point) for s in samples} == {
        ("initial", 1, "L0")
    }
    # The robots drive out of reach of S3 (at x = 450): the chain breaks during the move.
    recorder.announce(Tags("correction", 2, "L0", chain))
    sim.execute(Commands([1, 2, 3], np.zeros(3), np.full(3, 300.0)))
    samples = [s for s in recorder.connectivity if s.configuration == 2]
    assert len(samples) == 8
    flags = [s.connected for s in samples]
    assert flags[0] and not flags[-1]
    assert flags[-1] == sim.chain_holds(chain, "L0")
    assert recorder.connectivity_fraction(1) == 1.0
    assert recorder.connectivity_fraction(2) == pytest.approx(np.mean(flags))
    assert recorder.connectivity_fraction(2, ("initial",)) is None
    assert recorder.connectivity_fraction(3) is None
    # A move announced without a chain records nothing, whatever its commands claim.
    recorder.announce(Tags("initial", 3))
    sim.execute(Commands([1], [0.0], [10.0], stage="correction", configuration=2,
                         connectivity_point="L0", chain=chain))  # fmt: skip
    assert recorder.connectivity_fraction(3) is None
    assert len(recorder.connectivity) == 16


def test_record_frames() -> None:
    sim = make_sim(OPEN, ROBOTS, SENSORS, record_frames=True, samples_per_command=5)
    X0 = sim.truth_X_GM()
    assert len(sim.log.frames) == 1
    stage, conf, frame = sim.log.frames[0]
    assert (stage, conf) == ("start", 0) and np.array_equal(frame, X0)
    # Frames carry the log's label, not the commands' tags.
    sim.label("tether", 4)
    sim.execute(Commands([1, 2], [0.3, -0.2], [50.0, 80.0], stage="initial", configuration=9))
    assert len(sim.log.frames) == 1 + 5
    assert {(s, c) for s, c, _ in sim.log.frames[1:]} == {("tether", 4)}
    assert np.array_equal(sim.log.frames[-1][2], sim.truth_X_GM())
    # Frames are snapshots, not views of the live state.
    sim.execute(Commands([1], [0.0], [10.0]))
    assert not np.array_equal(sim.log.frames[5][2], sim.truth_X_GM())
    assert not make_sim(OPEN, ROBOTS).log.frames


def test_an_unlabelled_log_says_so() -> None:
    world = World.create(BOUNDS, obstacles=(Obstacle(box(150.0, -50.0, 170.0, 50.0), known=True),))
    sim = make_sim(world, [[100.0, 0.0]])
    sim.execute(Commands([1], [0.0], [100.0], stage="initial", configuration=3))
    assert [(c.stage, c.configuration, c.member) for c in sim.log.contacts] == [("", -1, 1)]


# --- determinism and independent streams ------------------------------------------------------


def scripted_run(seed: int, extra_senses: int = 0):
    world = World.create(
        BOUNDS,
        landmarks=(Landmark("L1", np.array([300.0, 100.0]), 2.0),),
        obstacles=(Obstacle(box(200.0, -300.0, 220.0, -100.0), known=False),),
    )
    sim = make_sim(world, ROBOTS, SENSORS, seed=seed)
    recorder = RunRecorder(sim)
    readings = []
    for k in range(3):
        cmd = Commands(
            [1, 2, 3, 4], [0.5, -0.4, 0.2, 0.0], [40.0, 60.0, 30.0, 90.0],
            guard_member=[-1, -1, -1, 0], guard_distance=[np.inf, np.inf, np.inf, 190.0],
        )  # fmt: skip
        recorder.announce(Tags("initial", k, "L0", (4, 5, 6)))
        sim.execute(cmd)
        readings.append(sim.sense())
        for _ in range(extra_senses):
            sim.sense()
    return sim, readings, recorder


def test_same_seed_same_run_different_seed_different_run() -> None:
    a, za, ra = scripted_run(5)
    b, zb, rb = scripted_run(5)
    c, zc, _ = scripted_run(6)
    assert np.array_equal(a.truth_X_GM(), b.truth_X_GM())
    for x, y in zip(za, zb, strict=True):
        for f in ("observer", "target", "distance", "bearing", "lm_observer", "lm_distance"):
            assert np.array_equal(getattr(x, f), getattr(y, f))
    flags_a = [s.connected for s in ra.connectivity]
    assert flags_a == [s.connected for s in rb.connectivity] and len(flags_a) >= 3 * 10
    assert not np.allclose(a.truth_X_GM(), c.truth_X_GM())
    assert any(
        len(x.distance) != len(y.distance) or not np.array_equal(x.distance, y.distance)
        for x, y in zip(za, zc, strict=True)
    )


def test_motion_noise_does_not_depend_on_how_often_the_team_senses() -> None:
    a, _, _ = scripted_run(9)
    b, _, _ = scripted_run(9, extra_senses=4)
    assert np.array_equal(a.truth_X_GM(), b.truth_X_GM())


def test_noiseless_readings_satisfy_the_heading_identity() -> None:
    # docs/ARCHITECTURE.md, "Belief of a member": phi_j = phi_i + b_ij - b_ji + pi.
    exact = SensingModel(sensing_range=R, var_distance=0.0, var_bearing_deg2=0.0)
    rng = np.random.default_rng(4)
    robots = np.column_stack([rng.uniform(-60, 60, (6, 2)), rng.uniform(-np.pi, np.pi, 6)])
    sim = make_sim(OPEN, robots, sensing=exact)
    z = sim.sense()
    X = sim.truth_X_GM()
    b = {(i, j): v for i, j, v in zip(z.observer, z.target, z.bearing, strict=True)}
    assert len(b) == 7 * 6
    for (i, j), b_ij in b.items():
        phi_j = X[i, 2] + b_ij - b[(j, i)] + np.pi
        assert abs(wrap_angle(phi_j - X[j, 2])) <= 1e-9
    d = np.hypot(*(X[z.observer, :2] - X[z.target, :2]).T)
    assert np.allclose(z.distance, d)
