"""What the controller says about itself reaches the logs through an observer, never the truth.

A backend that receives commands whose tags (stage, configuration, connectivity point, chain)
are garbage must produce the same run: the same true poses, contacts, reveals and link cuts,
the same connectivity scores, and faults at the configurations the controller *announced*.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from functools import cache
from typing import Any

import numpy as np
import pytest

from tetherswarm import registry
from tetherswarm.control.baselines import run_static, static_drop_points
from tetherswarm.control.controller import initial_poses
from tetherswarm.experiments.recording import RunRecorder
from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.experiments.single_run import RunResult, _FaultInjector, run_scenario
from tetherswarm.interface.observer import Tags
from tetherswarm.interface.swarm_io import Commands, Executed, Measurements, Roster
from tetherswarm.models.motion import MotionModel, MotionNoise
from tetherswarm.models.sensing import SensingModel
from tetherswarm.simulation import SimulatedSwarm
from tetherswarm.world import Obstacle, World


class LyingCommands:
    """Our simulator behind a door that replaces every command's tags with garbage."""

    def __init__(self, world, roster, X_GM, *, motion, sensing, rng, record_frames=False):
        self._sim = SimulatedSwarm(world, roster, X_GM, motion=motion, sensing=sensing,
                                   rng=rng, record_frames=record_frames)  # fmt: skip
        self._lies = np.random.default_rng(12345)  # its own stream: the simulator's is untouched
        self.lies: list[tuple[str, int]] = []

    def __getattr__(self, name: str) -> Any:  # the truth side: the simulator's
        return getattr(self._sim, name)

    @property
    def roster(self) -> Roster:
        return self._sim.roster

    def execute(self, commands: Commands) -> Executed:
        n = self._sim.roster.n_members
        chain = tuple(int(c) for c in self._lies.integers(1, n, size=3))
        stage = str(self._lies.choice(["tether", "initial", "correction", "nonsense"]))
        configuration = int(self._lies.integers(-5, 50))
        self.lies.append((stage, configuration))
        lie = dataclasses.replace(commands, stage=stage, configuration=configuration,
                                  connectivity_point="L9", chain=chain)  # fmt: skip
        return self._sim.execute(lie)

    def sense(self) -> Measurements:
        return self._sim.sense()


@pytest.fixture
def lying_backend() -> Iterator[str]:
    backends = registry.Entries("backend")
    backends["lying"] = LyingCommands
    yield "lying"
    del backends["lying"]


# The corridor with the unknown fin: contacts and link cuts reveal it, the controller
# re-plans; S1 fails at C2 (scheduled), and every sensor with probability 5 % per configuration.
# (The switch-failure injector is wired the same way: tests/experiments/test_faults.py.)
CORRIDOR = (
    "events=[{kind: sensor_failure, configuration: 2, member: S1}]",
    "faults.sensor_failure_rate=0.05",
)


@cache
def _corridor_setup() -> Any:
    setup = load_scenario(builtin_scenario_path("corridor_wall"), CORRIDOR).setup()
    return dataclasses.replace(setup, configurations=setup.configurations[:4])


def _comparable(result: RunResult) -> dict[str, Any]:
    d = result.to_dict()
    del d["timings"], d["backend"]
    return d


def test_garbage_command_tags_change_nothing_of_the_run(lying_backend: str) -> None:
    setup = _corridor_setup()
    honest = run_scenario(setup, seed=2, record_frames=True)
    lied_to = run_scenario(setup, seed=2, record_frames=True, backend=lying_backend)
    assert _comparable(lied_to) == _comparable(honest)
    # The run had something to lose: a revealed obstacle, connectivity scored, both faults.
    kinds = {e.kind for e in honest.events}
    assert "obstacle_revealed" in kinds and "member_lost" in kinds
    assert any(c.connectivity_fraction is not None for c in honest.configurations)
    assert (2, "S1", "sensor_failure") in honest.faults
    # Frames (true poses and their labels) are identical too.
    assert len(lied_to.frames) == len(honest.frames) > 1
    for (s1, c1, X1), (s2, c2, X2) in zip(honest.frames, lied_to.frames, strict=True):
        assert (s1, c1) == (s2, c2) and np.array_equal(X1, X2)


def _sim(n_sensors: int = 3) -> SimulatedSwarm:
    roster = Roster(1, n_sensors)
    X0 = np.zeros((roster.n_members, 3))
    X0[1, :2] = [50.0, 0.0]
    return SimulatedSwarm(World.create((-500, -500, 500, 500)), roster, X0,
                          motion=MotionModel(MotionNoise.noiseless()), sensing=SensingModel(),
                          rng=np.random.default_rng(0))  # fmt: skip


def test_scheduled_failures_fire_when_their_configuration_is_announced() -> None:
    sim = _sim()
    s1, s2, s3 = (int(m) for m in sim.roster.sensors)
    injector = _FaultInjector(sim, {2: [s1], 3: [s3]}, 0.0, np.random.default_rng(0))
    recorder = RunRecorder(sim, [injector])
    recorder.announce(Tags("initial", 1))
    # The commands claim C3; only the announcement (C1) counts.
    sim.execute(Commands([1], [0.0], [10.0], stage="initial", configuration=3))
    assert sim.truth_alive().all() and injector.injected == []
    recorder.announce(Tags("tether", 2))
    assert not sim.truth_alive()[s1] and sim.truth_alive()[[s2, s3]].all()
    recorder.announce(Tags("initial", 2))  # C2 again: nothing more
    recorder.announce(Tags("correction", 3))
    assert injector.injected == [(2, "S1"), (3, "S3")]
    assert not sim.truth_alive()[s3] and sim.truth_alive()[s2]


def test_random_failures_are_drawn_once_per_announced_configuration() -> None:
    sim = _sim(n_sensors=40)
    injector = _FaultInjector(sim, {}, 0.5, np.random.default_rng(3))
    for i in (0, 1, 1, 1):
        injector.announce(Tags("initial", i))
    lost = len(injector.injected)
    # C0 draws nothing; C1 once: a binomial(40, 0.5) count, not three draws' worth.
    assert {i for i, _ in injector.injected} == {1}
    assert 8 <= lost <= 32
    assert (~sim.truth_alive()).sum() == lost


def test_contacts_carry_the_announced_label_not_the_commanded_one() -> None:
    wall = np.array([[150.0, -50.0], [170.0, -50.0], [170.0, 50.0], [150.0, 50.0]])
    roster = Roster(1, 0)
    X0 = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]])
    sim = SimulatedSwarm(World.create((-500, -500, 500, 500), obstacles=(Obstacle(wall),)),
                         roster, X0, motion=MotionModel(MotionNoise.noiseless()),
                         sensing=SensingModel(), rng=np.random.default_rng(0))  # fmt: skip
    heard: list[Tags] = []

    class Listener:
        def announce(self, tags: Tags) -> None:
            heard.append(tags)

    recorder = RunRecorder(sim, [Listener()])
    tags = Tags("initial", 5, "L0", (1,))
    recorder.announce(tags)
    ex = sim.execute(Commands([1], [0.0], [100.0], stage="tether", configuration=1))
    assert ex.contact.tolist() == [True]
    assert [(c.stage, c.configuration, c.member) for c in sim.log.contacts] == [("initial", 5, 1)]
    assert heard == [tags]


def test_every_command_is_announced_once_just_before_it_goes_out() -> None:
    setup = load_scenario(builtin_scenario_path("fig11")).setup()
    configurations = setup.configurations[:3]
    trace: list[tuple[str, Any]] = []

    class Door:
        """The simulator; notes each command with the announcement that preceded it."""

        def __init__(self, sim: SimulatedSwarm) -> None:
            self.sim = sim

        @property
        def roster(self) -> Roster:
            return self.sim.roster

        def execute(self, commands: Commands) -> Executed:
            trace.append(("execute", commands))
            return self.sim.execute(commands)

        def sense(self) -> Measurements:
            return self.sim.sense()

    class Observer:
        def announce(self, tags: Tags) -> None:
            trace.append(("announce", tags))

    roster = Roster(setup.roster.n_robots,
                    len(static_drop_points(configurations, setup.planner.spacing)[0]))  # fmt: skip
    sim = SimulatedSwarm(setup.world, roster, initial_poses(configurations[0], roster),
                         motion=setup.motion, sensing=setup.sensing,
                         rng=np.random.default_rng(1))  # fmt: skip
    run_static(Door(sim), configurations, setup.world.known(), motion=setup.motion,
               sensing=setup.sensing, planner=setup.planner, params=setup.controller,
               observer=Observer())  # fmt: skip
    kinds = [k for k, _ in trace]
    assert kinds and kinds == ["announce", "execute"] * (len(kinds) // 2)
    for (_, tags), (_, commands) in zip(trace[::2], trace[1::2], strict=True):
        # The commands' copy (kept for drivers) agrees with what was announced.
        copy = Tags(commands.stage, commands.configuration, commands.connectivity_point,
                    commands.chain)  # fmt: skip
        assert tags == copy
    assert {t.configuration for k, t in trace if k == "announce"} == {1, 2}
    assert any(t.chain for k, t in trace if k == "announce")  # the static tether was announced
