"""Routed motion: moves go around known obstacles; clear straight legs stay exactly as before."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from tetherswarm.control.log import RunLog
from tetherswarm.control.params import ControllerParams
from tetherswarm.control.routing import BACK_OFF_MARGIN, MAX_CLEARANCE, Router
from tetherswarm.control.stages import Tags, Team, move_round
from tetherswarm.estimation.belief import Belief
from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.experiments.single_run import run_scenario
from tetherswarm.interface.swarm_io import Commands, Executed, Measurements, Roster
from tetherswarm.models.motion import MotionModel, MotionNoise, command_to
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Obstacle, World

BOX = np.array([[150.0, -75.0], [300.0, -75.0], [300.0, 75.0], [150.0, 75.0]])


class Recorder:
    """A SwarmIO in front of the simulator that keeps every command."""

    def __init__(self, sim: SimulatedSwarm) -> None:
        self.sim = sim
        self.commands: list[Commands] = []

    @property
    def roster(self) -> Roster:
        return self.sim.roster

    def execute(self, commands: Commands) -> Executed:
        self.commands.append(commands)
        return self.sim.execute(commands)

    def sense(self) -> Measurements:
        return self.sim.sense()


def _team(
    world: World, X0: np.ndarray, *, routing: bool = True, body_radius: float = 0.0
) -> tuple[Team, Recorder]:
    roster = Roster(len(X0) - 1, 0)
    motion = MotionModel(MotionNoise.noiseless())
    sim = SimulatedSwarm(world, roster, X0, motion=motion, sensing=SensingModel(),
                         rng=np.random.default_rng(0))  # fmt: skip
    io = Recorder(sim)
    params = ControllerParams(routing=routing, body_radius=body_radius)
    team = Team(io, Belief.exact(X0), motion, SensingModel(), params, RunLog("test"),
                world.known())  # fmt: skip
    return team, io


def test_a_move_blocked_by_a_known_box_goes_around_it_and_arrives() -> None:
    world = World.create((-500, -500, 800, 500), obstacles=(Obstacle(BOX, True, "box"),))
    X0 = np.zeros((2, 3))
    X0[1] = [0.0, 10.0, 0.0]
    team, io = _team(world, X0, body_radius=10.0)
    goal = np.array([450.0, 0.0])
    executed = move_round(team, {1: goal}, predecessor={}, tags=Tags("initial", 1))
    assert executed is not None and not executed.contact.any()
    assert len(io.commands) >= 3  # two corners of the box, then the goal
    # (re-localized at the corners: arrives within the localization error)
    np.testing.assert_allclose(io.sim.truth_X_GM()[1, :2], goal, atol=2.0)
    # Every leg the member drove kept its body radius from the box (independent geometry).
    box = Polygon(BOX)
    track = [X0[1, :2]]
    X = X0[1].copy()
    for c in io.commands:
        X[2] += c.turn[0]
        X[:2] += c.distance[0] * np.array([np.cos(X[2]), np.sin(X[2])])
        track.append(X[:2].copy())
    assert box.distance(LineString(track)) >= 10.0 - 1e-6


def test_a_clear_straight_leg_is_exactly_the_straight_command() -> None:
    world = World.create((-500, -500, 800, 500), obstacles=(Obstacle(BOX, True, "box"),))
    X0 = np.zeros((3, 3))
    X0[1] = [0.0, 200.0, 0.3]
    X0[2] = [0.0, -200.0, -0.2]
    goals = {1: np.array([450.0, 220.0]), 2: np.array([400.0, -260.0])}
    team, io = _team(world, X0)
    move_round(team, goals, predecessor={}, tags=Tags("initial", 1))
    assert len(io.commands) == 1
    turn, distance = command_to(X0[[1, 2]], np.array([goals[1], goals[2]]))
    assert np.array_equal(io.commands[0].turn, turn)
    assert np.array_equal(io.commands[0].distance, distance)


@pytest.mark.parametrize(("name", "seed"), [("table1", 3), ("fig8", 1),
                                            ("fig11", 2)])  # fmt: skip
def test_scenarios_with_clear_straight_legs_give_identical_runs(name: str, seed: int) -> None:
    setup = load_scenario(builtin_scenario_path(name)).setup()
    straight = dataclasses.replace(
        setup, controller=dataclasses.replace(setup.controller, routing=False)
    )
    for strategy in ("tether", "open-loop"):
        a = run_scenario(setup, strategy=strategy, seed=seed).to_dict()
        b = run_scenario(straight, strategy=strategy, seed=seed).to_dict()
        a.pop("timings")
        b.pop("timings")
        assert a == b


def _cov(sigma: float) -> np.ndarray:
    return np.diag([sigma**2, sigma**2, 0.0])[None]


@pytest.mark.parametrize("start", [[148.0, 0.0], [152.0, 0.0]], ids=["against", "inside"])
def test_a_member_against_or_believed_inside_an_obstacle_backs_off_first(start: list) -> None:
    world = World.create((-500, -500, 800, 500), obstacles=(Obstacle(BOX, True, "box"),))
    router = Router()
    p_start = np.array([start])
    goal = np.array([[450.0, 0.0]])  # behind the box: the straight leg runs into it
    p_next, routed = router.next_waypoints(world, [], p_start, goal, _cov(2.5))
    c = float(router.clearance(_cov(2.5), [np.hypot(*(goal - p_start)[0])])[0])
    assert routed.tolist() == [True]
    box = Polygon(BOX)
    assert box.distance(Point(p_next[0])) == pytest.approx(c + BACK_OFF_MARGIN)
    assert p_next[0, 0] < 150.0  # straight out through the near face, not across the box


def test_a_member_against_an_obstacle_may_leave_it_straight() -> None:
    world = World.create((-500, -500, 800, 500), obstacles=(Obstacle(BOX, True, "box"),))
    p_next, routed = Router().next_waypoints(
        world, [], np.array([[148.0, 0.0]]), np.array([[-200.0, 30.0]]), _cov(2.5)
    )
    assert routed.tolist() == [False]
    assert p_next.tolist() == [[-200.0, 30.0]]


def test_the_clearance_grows_with_uncertainty_and_leg_length() -> None:
    router = Router(body_radius=3.0, sigma_turn0=np.deg2rad(3.4), k_drift=np.deg2rad(34) / 1000)
    c = router.clearance(np.vstack([_cov(0.0), _cov(4.0), _cov(0.0)]), [0.0, 0.0, 200.0])
    assert c[0] == 5.0  # the body, rounded up to 5 mm
    assert c[0] < c[1] and c[0] < c[2] <= MAX_CLEARANCE


def test_a_goal_next_to_a_wall_is_approached_head_on_not_along_the_wall() -> None:
    world = World.create((-500, -500, 800, 500), obstacles=(Obstacle(BOX, True, "box"),))
    router = Router()
    box = Polygon(BOX)
    p = np.array([[100.0, 90.0]])  # above-left of the box, 15 mm above the top's height
    goal = np.array([[250.0, 85.0]])  # 10 mm above the top face
    cov = _cov(5.0)
    c = float(router.clearance(cov, [np.hypot(*(goal - p)[0])])[0])
    assert c > 10.0
    track = [p[0]]
    for _ in range(6):
        p_next, routed = router.next_waypoints(world, [], track[-1][None], goal, cov)
        track.append(p_next[0])
        if not routed[0]:
            break
    assert np.allclose(track[-1], goal[0])
    # Every leg but the last keeps the clearance (independent geometry); the last meets the
    # goal within 45 degrees of head-on: no point of it is nearer the box than the goal.
    for a, b in zip(track[:-2], track[1:-1], strict=True):
        assert box.distance(LineString([a, b])) >= c - 1e-6
    last = LineString([track[-2], track[-1]])
    assert box.distance(last) >= box.distance(Point(goal[0])) - 1e-6
    assert last.length < c + 2.0


def test_a_member_between_two_equal_routes_keeps_its_side() -> None:
    world = World.create((-500, -500, 800, 500), obstacles=(Obstacle(BOX, True, "box"),))
    router = Router()
    goal = np.array([[450.0, 0.0]])
    members = np.array([1])
    first, _ = router.next_waypoints(world, [], np.array([[0.0, 0.5]]), goal, _cov(1.0), members)
    # A re-localization puts it a millimetre on the other side of the box's axis.
    again, _ = router.next_waypoints(world, [], np.array([[0.0, -0.5]]), goal, _cov(1.0), members)
    fresh, _ = Router().next_waypoints(world, [], np.array([[0.0, -0.5]]), goal, _cov(1.0))
    assert np.sign(first[0, 1]) == np.sign(again[0, 1]) != np.sign(fresh[0, 1])


def test_a_leg_needing_more_clearance_than_the_cap_is_cut_to_the_longest_that_fits() -> None:
    world = World.create((-500, -500, 800, 500), obstacles=(Obstacle(BOX, True, "box"),))
    router = Router(sigma_turn0=np.deg2rad(3.4), k_drift=np.deg2rad(34) / 1000, k_turn=0.17)
    p = np.array([[-100.0, 130.0]])  # above the box, 55 mm clear of its top
    goal = np.array([[600.0, 130.0]])
    cov = np.diag([1.0, 1.0, np.deg2rad(1.0) ** 2])[None]
    p_next, routed = router.next_waypoints(world, [], p, goal, cov, heading=np.zeros(1))
    length = router.longest_leg(cov[0], 0.0)
    assert routed.tolist() == [True]
    assert np.hypot(*(p_next - p)[0]) == pytest.approx(length)
    need = router.needed(cov, [length], [0.0])[0]
    assert need == pytest.approx(MAX_CLEARANCE)
    # Without the headings (open loop's routing is unchanged) nothing is cut.
    p_open, _ = router.next_waypoints(world, [], p, goal, cov)
    assert p_open.tolist() == goal.tolist()


def test_a_body_radius_changes_nothing_where_no_obstacle_is_known() -> None:
    setup = load_scenario(builtin_scenario_path("fig11")).setup()
    assert setup.controller.body_radius == 0.0  # the default: points
    bodies = dataclasses.replace(
        setup, controller=dataclasses.replace(setup.controller, body_radius=20.0)
    )
    a = run_scenario(setup, strategy="tether", seed=2).to_dict()
    b = run_scenario(bodies, strategy="tether", seed=2).to_dict()
    a.pop("timings")
    b.pop("timings")
    assert a == b
