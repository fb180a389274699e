"""The IR-SIM backend: a SwarmIO whose truth is IR-SIM's, with our surface and sensing."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import shapely

from tetherswarm.adapters.irsim import (
    MM_PER_M,
    ROBOT_RADIUS,
    IrSimSwarm,
    irsim_noise_alpha,
)
from tetherswarm.experiments.recording import RunRecorder
from tetherswarm.geometry.se2 import wrap_angle
from tetherswarm.interface.ground_truth import Backend, GroundTruth
from tetherswarm.interface.observer import Tags
from tetherswarm.interface.swarm_io import Commands, Roster, SwarmIO
from tetherswarm.models.motion import MotionModel, MotionNoise, command_to
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Landmark, Obstacle, World

NOISELESS = MotionModel(MotionNoise.noiseless())
WALL = np.array([[100.0, -50.0], [120.0, -50.0], [120.0, 50.0], [100.0, 50.0]])


def wall_world(*, known: bool = True) -> World:
    return World.create(
        (-1000.0, -1000.0, 1000.0, 1000.0),
        landmarks=(Landmark("L1", np.array([0.0, 150.0])),),
        obstacles=(Obstacle(WALL, known=known, name="wall"),),
    )


def make_swarm(world, roster, X, *, motion=NOISELESS, seed=0, **kw) -> IrSimSwarm:
    return IrSimSwarm(
        world, roster, X, motion=motion, sensing=SensingModel(), rng=np.random.default_rng(seed),
        **kw,
    )  # fmt: skip


def irsim_poses(swarm: IrSimSwarm) -> np.ndarray:
    """Poses read straight from IR-SIM's robots [mm, rad], bypassing the adapter's copy."""
    S = np.array([r.state[:3, 0] for r in swarm.env.robot_list])
    return np.column_stack([S[:, :2] * MM_PER_M, S[:, 2]])


# --- interface ----------------------------------------------------------------------------------


def test_both_backends_implement_swarmio_and_ground_truth_by_composition():
    world, roster = wall_world(), Roster(2, 1)
    swarm = make_swarm(world, roster, np.zeros((4, 3)))
    sim = SimulatedSwarm(
        world, roster, np.zeros((4, 3)), motion=NOISELESS, sensing=SensingModel(),
        rng=np.random.default_rng(0),
    )  # fmt: skip
    for backend in (swarm, sim):
        assert isinstance(backend, SwarmIO)
        assert isinstance(backend, GroundTruth)
        assert isinstance(backend, Backend)
    # Shared by composition: neither backend is a subclass of the other.
    assert not issubclass(IrSimSwarm, SimulatedSwarm)
    assert not issubclass(SimulatedSwarm, IrSimSwarm)
    # The hand-offs to the truth core are written once (HoldsTeamTruth), in neither backend.
    for name in ("roster", "sense", "truth_X_GM", "truth_alive", "chain_holds", "fail_member",
                 "label", "watch"):  # fmt: skip
        assert name not in vars(IrSimSwarm) and name not in vars(SimulatedSwarm)
        assert getattr(IrSimSwarm, name) is getattr(SimulatedSwarm, name)
    # The truth side answers from the backend's own poses.
    np.testing.assert_array_equal(swarm.truth_X_GM(), irsim_poses(swarm))
    assert swarm.roster == Roster(2, 1)
    with pytest.raises(ValueError, match="home-base sensor"):
        swarm.execute(Commands([0], [0.0], [10.0]))


def test_import_is_lazy_quiet_and_keeps_the_matplotlib_backend():
    script = textwrap.dedent(
        """
        import sys
        import matplotlib
        matplotlib.use("svg")
        import numpy as np
        import tetherswarm.adapters.irsim as a
        from tetherswarm.interface.swarm_io import Roster
        from tetherswarm.models.motion import MotionModel
        from tetherswarm.models.sensing import SensingModel
        from tetherswarm.world import World
        assert "irsim" not in sys.modules, "ir-sim imported eagerly"
        a.IrSimSwarm(World.create((-100, -100, 100, 100)), Roster(1, 1), np.zeros((3, 3)),
                     motion=MotionModel(), sensing=SensingModel(), rng=np.random.default_rng(0))
        assert "irsim" in sys.modules
        sys.stderr.write("backend=" + matplotlib.get_backend())
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout == ""
    assert out.stderr.strip().endswith("backend=svg")


# --- motion -------------------------------------------------------------------------------------


def test_noiseless_commands_land_on_their_goals():
    rng = np.random.default_rng(4)
    roster = Roster(4, 2)
    X = np.zeros((roster.n_members, 3))
    X[1:, :2] = rng.uniform(-300, -200, (roster.n_members - 1, 2))
    X[1:, 2] = rng.uniform(-np.pi, np.pi, roster.n_members - 1)
    swarm = make_swarm(World.create((-1000, -1000, 1000, 1000)), roster, X)
    members = np.arange(1, roster.n_members)
    for _ in range(2):  # two legs, so the second starts from IR-SIM's end of the first
        goal = rng.uniform(-400, 400, (len(members), 2))
        turn, dist = command_to(swarm.truth_X_GM()[members], goal)
        ex = swarm.execute(Commands(members, turn, dist))
        X_now = swarm.truth_X_GM()
        # Pure turns and straight legs are exact in IR-SIM's Euler step; the last step of each
        # leg is shortened, so what is left is rounding.
        np.testing.assert_allclose(X_now[members, :2], goal, atol=1e-6)
        np.testing.assert_allclose(ex.distance, dist, atol=1e-9)
        np.testing.assert_allclose(ex.turn, turn, atol=1e-12)
        assert not ex.guarded.any() and not ex.contact.any()
        np.testing.assert_allclose(X_now, irsim_poses(swarm), atol=1e-9)
    assert np.all(swarm.truth_X_GM()[0] == 0.0)  # the home base never moves


def test_irsim_noise_matches_the_motion_model_at_the_reference_command():
    noise = MotionNoise()
    n = 120
    roster = Roster(2 * n, 0)
    X = np.zeros((roster.n_members, 3))
    X[1:, 1] = np.arange(roster.n_robots) * 30.0  # rows of robots driving along +x
    world = World.create((-1000, -1000, 10000, 10000))
    swarm = make_swarm(world, roster, X, motion=MotionModel(noise), seed=11)
    straight = np.arange(1, n + 1)
    turning = np.arange(n + 1, 2 * n + 1)
    d_ref, turn_ref = 250.0, np.pi / 2
    members = np.concatenate([straight, turning])
    turn = np.concatenate([np.zeros(n), np.full(n, turn_ref)])
    dist = np.concatenate([np.full(n, d_ref), np.zeros(n)])
    swarm.execute(Commands(members, turn, dist))
    X1 = swarm.truth_X_GM()
    # The chord of the driven path: its length error is the along-track error, up to the
    # (small, negative) chord-versus-arc difference of the heading drift.
    along = np.hypot(*(X1[straight, :2] - X[straight, :2]).T) - d_ref
    drift = wrap_angle(X1[straight, 2])
    turn_err = wrap_angle(X1[turning, 2] - turn_ref)
    # Sample standard deviations within ~3.5 of their standard errors (1/sqrt(2n) = 6.5 %).
    for sample, sigma in [
        (along, noise.k_dist * d_ref),
        (drift, noise.k_drift * d_ref),
        (turn_err, noise.k_turn * turn_ref + noise.sigma_turn0),
    ]:
        assert abs(np.std(sample) / sigma - 1.0) < 0.23
    for sample, sigma in [(drift, noise.k_drift * d_ref), (turn_err, turn_ref * noise.k_turn)]:
        assert abs(np.mean(sample)) < 4 * sigma / np.sqrt(n)  # unbiased
    np.testing.assert_allclose(X1[turning, :2], X[turning, :2], atol=1e-9)  # turns in place


def test_noise_alpha_is_off_for_a_noiseless_model_and_scales_with_the_step():
    assert irsim_noise_alpha(MotionNoise.noiseless(), step_time=0.01) == (0.0, 0.0, 0.0, 0.0)
    a = irsim_noise_alpha(MotionNoise(), step_time=0.01)
    b = irsim_noise_alpha(MotionNoise(), step_time=0.02)
    # Per-step variance ~ alpha dt^2 and steps ~ 1/dt: the same total needs alpha ~ 1/dt.
    np.testing.assert_allclose(np.array(a), 2.0 * np.array(b))
    assert a[1] == 0.0


def test_contact_stops_the_member_outside_the_obstacle_and_reveals_it():
    world = wall_world(known=False)
    roster = Roster(2, 0)
    X = np.array([[0, 0, 0], [0.0, -200.0, 0.0], [0.0, 0.0, 0.0]])
    swarm = make_swarm(world, roster, X)
    ex = swarm.execute(Commands([1, 2], [0.0, 0.0], [300.0, 300.0]))
    assert ex.contact.tolist() == [False, True]
    assert len(ex.revealed) == 1
    np.testing.assert_allclose(ex.revealed[0], WALL)
    p = swarm.truth_X_GM()[2, :2]
    gap = shapely.Polygon(WALL).distance(shapely.Point(p))
    assert ROBOT_RADIUS - 1e-9 < gap <= ROBOT_RADIUS + swarm._guard_step
    assert ex.distance[1] == pytest.approx(p[0])  # odometry up to where it stopped
    assert swarm.truth_X_GM()[1, 0] == pytest.approx(300.0)  # the other passed below the wall
    # Not stuck: it can turn away and drive off; the wall is not revealed twice.
    ex2 = swarm.execute(Commands([2], [np.pi], [50.0]))
    assert not ex2.contact.any() and ex2.revealed == ()
    assert swarm.truth_X_GM()[2, 0] == pytest.approx(p[0] - 50.0)


def test_guarded_move_stops_where_the_measured_distance_reaches_the_threshold():
    world = World.create((-1000, -1000, 1000, 1000))
    roster = Roster(0, 3)
    sigma = SensingModel().sigma_distance
    for seed in range(3):
        swarm = make_swarm(world, roster, np.zeros((4, 3)), motion=MotionModel(), seed=seed)
        members = np.array([1, 2, 3])
        ex = swarm.execute(
            Commands(
                members, [0.0, 2.0, -2.0], [300.0, 300.0, 300.0],
                guard_member=[0, 0, 0], guard_distance=[100.0, 60.0, 150.0],
            )
        )  # fmt: skip
        assert ex.guarded.all()
        d_true = np.hypot(*swarm.truth_X_GM()[members, :2].T)
        # Stops at the first step whose reading reaches the threshold: never more than a few
        # sigma below it, at most one step (plus noise) beyond it.
        assert np.all(d_true > np.array([100.0, 60.0, 150.0]) - 5 * sigma)
        assert np.all(d_true < np.array([100.0, 60.0, 150.0]) + 5 * sigma + 2 * swarm._guard_step)
        assert np.all(ex.distance < 200.0)


def test_failed_member_does_not_move():
    swarm = make_swarm(World.create((-500, -500, 500, 500)), Roster(2, 0), np.zeros((3, 3)),
                       motion=MotionModel())  # fmt: skip
    swarm.fail_member(2)
    ex = swarm.execute(Commands([1, 2], [0.3, 0.3], [80.0, 80.0]))
    assert ex.failed.tolist() == [False, True]
    assert ex.distance[1] == 0.0 and ex.turn[1] == 0.0
    assert np.all(swarm.truth_X_GM()[2] == 0.0)
    assert not swarm.truth_alive()[2]
    assert 2 not in swarm.sense().observer and 2 not in swarm.sense().target


def test_same_generator_same_run_different_generator_different_run():
    def run(seed):
        roster = Roster(3, 1)
        swarm = make_swarm(World.create((-500, -500, 500, 500)), roster,
                           np.zeros((5, 3)), motion=MotionModel(), seed=seed)  # fmt: skip
        swarm.execute(Commands([1, 2, 3, 4], [0.5, 1.0, -1.0, 2.0], [60.0, 80.0, 40.0, 90.0]))
        return swarm.truth_X_GM(), swarm.sense().distance

    (Xa, da), (Xb, db), (Xc, _) = run(1), run(1), run(2)
    np.testing.assert_array_equal(Xa, Xb)
    np.testing.assert_array_equal(da, db)
    assert not np.allclose(Xa, Xc)


# --- sensing ------------------------------------------------------------------------------------


def test_sensing_has_no_reading_beyond_range_or_through_an_obstacle():
    world = wall_world()
    roster = Roster(3, 2)
    X = np.zeros((roster.n_members, 3))
    X[1] = [50.0, 0.0, 0.0]  # near the home base, left of the wall
    X[2] = [200.0, 0.0, np.pi]  # right of the wall: 150 mm from R1 but occluded
    X[3] = [50.0, 160.0, 0.0]  # above the wall: sees R1 (160 mm), and R2 (212 mm: out of range)
    X[4] = [-260.0, 0.0, 0.0]  # 310 mm from R1: out of range of everyone but S2
    X[5] = [-120.0, 0.0, 0.0]
    swarm = make_swarm(world, roster, X, motion=MotionModel(), seed=3)
    # Move everyone a little, with noise, so the readings are taken at IR-SIM's poses.
    members = np.arange(1, roster.n_members)
    swarm.execute(Commands(members, np.full(5, 0.1), np.full(5, 5.0)))
    P = irsim_poses(swarm)
    z_max = swarm.sensing.sensing_range
    region = world.region(known_only=False)
    expected = set()
    for i in range(roster.n_members):
        for j in range(roster.n_members):
            if i != j and np.hypot(*(P[i, :2] - P[j, :2])) <= z_max:
                if region.line_of_sight(P[i, :2][None], P[j, :2][None])[0]:
                    expected.add((i, j))
    meas = swarm.sense()
    got = set(zip(meas.observer.tolist(), meas.target.tolist(), strict=True))
    assert got == expected
    assert (1, 2) not in got and (2, 1) not in got  # occluded by the wall
    assert (1, 4) not in got and (2, 3) not in got  # out of range
    assert {(1, 0), (3, 1), (4, 5)} <= got
    d_true = np.hypot(*(P[meas.observer, :2] - P[meas.target, :2]).T)
    assert np.all(np.abs(meas.distance - d_true) < 5 * swarm.sensing.sigma_distance)
    # Landmark L1 at (0, 150): in view of the home base, R1 and R3; R2 is out of range.
    lm_seen = set(meas.lm_observer.tolist())
    d_lm = np.hypot(*(P[:, :2] - world.p_GL[0]).T)
    vis_lm = region.line_of_sight(P[:, :2], np.broadcast_to(world.p_GL[0], (len(P), 2)))
    assert lm_seen == set(np.flatnonzero((d_lm <= z_max) & vis_lm).tolist())
    assert 2 not in lm_seen and {0, 1, 3} <= lm_seen


def test_connectivity_is_sampled_along_the_move_and_sees_the_chain_break():
    world = World.create((-1000, -1000, 1000, 1000))
    roster = Roster(1, 1)
    X = np.array([[0.0, 0.0, 0.0], [150.0, 0.0, 0.0], [100.0, 0.0, 0.0]])
    swarm = make_swarm(world, roster, X, samples_per_command=10, record_frames=True)
    recorder = RunRecorder(swarm)
    # S1 is the tether's only node; R1 drives away from it, so the chain breaks mid-move.
    # The announcement names the chain; the commands' own tags (garbage here) are not read.
    recorder.announce(Tags("initial", 3, "L0", (2,)))
    swarm.execute(Commands([1], [0.0], [200.0], stage="tether", configuration=7, chain=(1,)))
    samples = recorder.connectivity
    assert 10 <= len(samples) <= 11
    assert all(s.stage == "initial" and s.configuration == 3 for s in samples)
    flags = [s.connected for s in samples]
    assert flags[0] and not flags[-1]
    assert flags == sorted(flags, reverse=True)  # connected, then broken for good
    assert recorder.connectivity_fraction(3) == pytest.approx(np.mean(flags))
    assert len(swarm.log.frames) == 1 + len(samples)
    assert {(s, c) for s, c, _ in swarm.log.frames[1:]} == {("initial", 3)}
    np.testing.assert_allclose(swarm.log.frames[-1][2], swarm.truth_X_GM())


# --- the controller does not know which robots it talks to -------------------------------------


def _control_sources():
    import ast
    from pathlib import Path

    import tetherswarm.control as control

    for path in sorted(Path(control.__file__).parent.glob("*.py")):
        yield path.name, ast.parse(path.read_text(encoding="utf-8"))


def _docstring_nodes(tree):
    import ast

    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                yield body[0].value


FORBIDDEN_MODULES = (
    "irsim",
    "tetherswarm.adapters",
    "tetherswarm.simulation",
    "tetherswarm.experiments",
)
FORBIDDEN_WORDS = ("irsim", "ir-sim", "simulatedswarm", "backend")
IO_SURFACE = {"roster", "execute", "sense"}


def backend_branches(tree) -> list[str]:
    """Every way a module could tell one SwarmIO implementation from another."""
    import ast

    found = []
    # Nothing below the robot interface is imported: no simulator, adapter or experiment.
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mods = [node.module or ""]
        else:
            continue
        found += [f"import {m}" for m in mods if m.startswith(FORBIDDEN_MODULES)]
    # No identifier or string (docstrings aside) names a backend.
    docs = {id(n) for n in _docstring_nodes(tree)}
    for node in ast.walk(tree):
        text = None
        if isinstance(node, ast.Name):
            text = node.id
        elif isinstance(node, ast.Attribute):
            text = node.attr
        elif isinstance(node, ast.arg | ast.keyword):
            text = node.arg
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            text = None if id(node) in docs else node.value
        if text is not None and any(w in text.lower() for w in FORBIDDEN_WORDS):
            found.append(f"names {text!r}")
    # The robots (anything annotated SwarmIO) are used through the interface only and never
    # inspected for their type.
    io_names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.arg | ast.AnnAssign) and node.annotation is not None:
            if "SwarmIO" in ast.unparse(node.annotation):
                io_names.add(node.arg if isinstance(node, ast.arg) else ast.unparse(node.target))
    io_names = {n.split(".")[-1] for n in io_names}
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name | ast.Attribute):
            base = node.value.id if isinstance(node.value, ast.Name) else node.value.attr
            if base in io_names and node.attr not in IO_SURFACE:
                found.append(f"uses {base}.{node.attr}")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            if node.func.id in ("isinstance", "issubclass", "type", "hasattr", "getattr"):
                if node.args and ast.unparse(node.args[0]).split(".")[-1] in io_names:
                    found.append(f"inspects {ast.unparse(node)}")
    return found


def test_the_backend_check_sees_branches():
    import ast

    code = textwrap.dedent(
        """
        from tetherswarm.adapters.irsim import IrSimSwarm
        def run(io: SwarmIO, backend="irsim"):
            if isinstance(io, IrSimSwarm):
                return io.env
            return type(io), io.sense()
        """
    )
    found = backend_branches(ast.parse(code))
    assert "import tetherswarm.adapters.irsim" in found
    assert "uses io.env" in found and "names 'IrSimSwarm'" in found
    assert "inspects isinstance(io, IrSimSwarm)" in found and "inspects type(io)" in found
    assert "names 'backend'" in found and "names 'irsim'" in found
    assert not any("io.sense" in f for f in found)


def test_control_package_has_no_branch_on_the_backend():
    sources = dict(_control_sources())
    assert {"controller.py", "stages.py", "baselines.py"} <= set(sources)
    for name, tree in sources.items():
        assert backend_branches(tree) == [], name


class HiddenRobots:
    """The robots as a controller on real hardware would see them: the interface, nothing else."""

    def __init__(self, swarm):
        self._execute, self._sense, self._roster = swarm.execute, swarm.sense, swarm.roster

    @property
    def roster(self):
        return self._roster

    def execute(self, commands):
        return self._execute(commands)

    def sense(self):
        return self._sense()


def test_controller_runs_identically_behind_a_bare_interface():
    from dataclasses import replace

    from tetherswarm.control.controller import initial_poses, run_tether_strategy
    from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
    from tetherswarm.planning.tether_plan import plan_tethers

    setup = load_scenario(builtin_scenario_path("fig11")).setup()
    setup = replace(setup, configurations=setup.configurations[:3])  # C_0..C_2: quick
    plan = plan_tethers(setup.world.known(), setup.configurations, setup.planner)
    X0 = initial_poses(setup.configurations[0], setup.roster)

    def run(wrap):
        swarm = IrSimSwarm(setup.world, setup.roster, X0, motion=setup.motion,
                           sensing=setup.sensing, rng=np.random.default_rng(5))  # fmt: skip
        log = run_tether_strategy(wrap(swarm), plan, motion=setup.motion, sensing=setup.sensing,
                                  params=setup.controller)  # fmt: skip
        return log.to_dict(), swarm.truth_X_GM()

    (log_a, X_a), (log_b, X_b) = run(lambda s: s), run(HiddenRobots)
    assert log_a == log_b
    np.testing.assert_array_equal(X_a, X_b)
    assert log_a["n_execute"] > 0 and log_a["n_localize"] > 0


# --- the Fig. 11 set-up in IR-SIM ---------------------------------------------------------------

FIG11_RUNS = 3


@pytest.fixture(scope="module")
def fig11_in_irsim():
    from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
    from tetherswarm.experiments.single_run import run_scenario

    scenario = load_scenario(builtin_scenario_path("fig11"))
    setup = scenario.setup()
    out = {"tether": [], "open-loop": []}
    for child in np.random.SeedSequence(scenario.seed).spawn(FIG11_RUNS):
        for strategy in out:
            rng = np.random.default_rng(child)  # both strategies face the same noise stream
            out[strategy].append(run_scenario(setup, strategy=strategy, rng=rng, backend="irsim"))
    return out


def _errors(runs, field):
    return np.array([[getattr(c, field) for c in r.configurations] for r in runs])


def test_fig11_in_irsim_tether_keeps_the_corrected_error_bounded(fig11_in_irsim):
    tether = fig11_in_irsim["tether"]
    assert all(r.backend == "irsim" and r.strategy == "tether" for r in tether)
    corrected = _errors(tether, "e_m_final")
    initial = _errors(tether, "e_m_initial")
    loose = _errors(fig11_in_irsim["open-loop"], "e_m_final")
    assert corrected.shape == (FIG11_RUNS, 8)
    # Bounded: over 1.76 m of travel the mean corrected error stays within centimetres, at
    # every configuration under half of what open loop has accumulated by then (open loop
    # grows by about a leg's error per leg), and the corrections remove most of the error of
    # the initial motion.
    assert np.all(corrected.mean(axis=0) < 100.0)
    assert np.all(corrected.mean(axis=0) < 0.5 * loose.mean(axis=0))
    assert corrected.mean() < 0.6 * initial.mean()
    # The tethers held: every final tether's chain was connected at the end of its placement
    # in most configurations.
    connected = np.array([[bool(c.tether_connected) for c in r.configurations] for r in tether])
    assert connected.mean() > 0.5


def test_fig11_in_irsim_tether_beats_open_loop(fig11_in_irsim):
    tether = _errors(fig11_in_irsim["tether"], "e_m_final")
    loose = _errors(fig11_in_irsim["open-loop"], "e_m_final")
    # Open loop accumulates the error of every leg; the tether strategy does not.
    assert np.all(np.diff(loose.mean(axis=0)) > 0.0)
    assert np.all(tether[:, 1:] < loose[:, 1:])  # paired by seed, from C_2 on
    p_t = np.array([r.p_m for r in fig11_in_irsim["tether"]])
    p_o = np.array([r.p_m for r in fig11_in_irsim["open-loop"]])
    assert np.all(p_t < 0.5 * p_o)
    assert p_t.mean() < 0.25 * p_o.mean()


def test_displacing_a_member_moves_it_in_irsim():
    swarm = make_swarm(wall_world(), Roster(1, 1), np.zeros((3, 3)))
    swarm.displace_member(2, np.array([30.0, -40.0]))
    np.testing.assert_allclose(irsim_poses(swarm)[2, :2], [30.0, -40.0], atol=1e-9)
    np.testing.assert_allclose(swarm.truth_X_GM(), irsim_poses(swarm), atol=1e-9)
    meas = swarm.sense()
    d = meas.distance[(meas.observer == 0) & (meas.target == 2)]
    assert abs(d[0] - 50.0) < 5 * swarm.sensing.sigma_distance
    swarm.execute(Commands([2], [0.0], [10.0]))  # moves on from where it was put
    np.testing.assert_allclose(swarm.truth_X_GM()[2, :2], [40.0, -40.0], atol=1e-6)
    with pytest.raises(ValueError, match="inside an obstacle"):
        swarm.displace_member(2, np.array([70.0, 40.0]))
