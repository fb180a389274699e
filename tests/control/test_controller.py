"""The tether-strategy controller: information barrier, Algorithm 1, stages and their tags."""

from __future__ import annotations

import ast
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tetherswarm.control.controller import initial_poses, run_tether_strategy
from tetherswarm.control.log import Checkpoint
from tetherswarm.control.stages import (
    node_tolerance,
    point_along,
    tether_chain,
)
from tetherswarm.estimation.belief import Belief
from tetherswarm.interface.swarm_io import Commands, Executed, Measurements, Roster

from .helpers import Recorder, make_sim

CONTROL = Path(__file__).parents[2] / "src" / "tetherswarm" / "control"


# --- the information barrier -----------------------------------------------------------------
def test_no_control_module_imports_the_simulator_or_reads_truth() -> None:
    files = sorted(CONTROL.glob("*.py"))
    assert {f.name for f in files} >= {"controller.py", "stages.py", "baselines.py", "log.py"}
    for f in files:
        tree = ast.parse(f.read_text(), filename=str(f))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                names = []
            for name in names:
                assert not name.startswith("tetherswarm.simulation"), f"{f.name} imports {name}"
                assert not name.startswith("tetherswarm.adapters"), f"{f.name} imports {name}"
                assert not name.startswith("tetherswarm.experiments"), f"{f.name} imports {name}"
            if isinstance(node, ast.Attribute):
                assert not node.attr.startswith("truth_"), f"{f.name} reads {node.attr}"


class Replay:
    """A SwarmIO that holds no truth at all: it answers with recorded replies, in order, and
    checks that every command it receives is the recorded one."""

    def __init__(self, roster: Roster, calls: list) -> None:
        self._roster = roster
        self._calls = list(calls)
        self._k = 0

    @property
    def roster(self) -> Roster:
        return self._roster

    def _next(self, kind: str) -> tuple:
        assert self._k < len(self._calls), "more calls than were recorded"
        call = self._calls[self._k]
        self._k += 1
        assert call[0] == kind, f"call {self._k}: expected {call[0]}, got {kind}"
        return call

    def execute(self, commands: Commands) -> Executed:
        _, recorded, executed = self._next("execute")
        assert_same_commands(commands, recorded)
        return Executed(executed.members.copy(), executed.turn.copy(), executed.distance.copy(),
                        executed.guarded.copy(), executed.contact.copy(), executed.revealed,
                        executed.failed.copy())  # fmt: skip

    def sense(self) -> Measurements:
        _, _, m = self._next("sense")
        return Measurements.from_arrays(m.observer, m.target, m.distance, m.bearing,
                                        m.lm_observer, m.lm_index, m.lm_distance, m.lm_bearing)

    @property
    def exhausted(self) -> bool:
        return self._k == len(self._calls)


def assert_same_commands(a: Commands, b: Commands) -> None:
    for name in ("members", "turn", "distance", "guard_member", "guard_distance"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.stage, a.configuration, a.connectivity_point, a.chain) == (
        b.stage, b.configuration, b.connectivity_point, b.chain)  # fmt: skip


def test_replay_without_truth_gives_the_identical_run(fig11) -> None:
    setup, plan = fig11
    sim = Recorder(make_sim(setup, seed=3))
    checkpoints: list[Checkpoint] = []
    log = run_tether_strategy(
        sim, plan, motion=setup.motion, sensing=setup.sensing, params=setup.controller,
        on_checkpoint=checkpoints.append,
    )  # fmt: skip
    assert sum(k == "sense" for k, _, _ in sim.calls) == log.n_sense > 10
    replay = Replay(setup.roster, sim.calls)
    again: list[Checkpoint] = []
    log2 = run_tether_strategy(replay, plan, motion=setup.motion, sensing=setup.sensing,
                               params=setup.controller, on_checkpoint=again.append)  # fmt: skip
    assert replay.exhausted
    assert log2.to_dict() == log.to_dict()
    assert [(c.configuration, c.stage, c.step, c.e_m_hat) for c in again] == [
        (c.configuration, c.stage, c.step, c.e_m_hat) for c in checkpoints
    ]


def test_replay_detects_a_controller_that_would_act_differently(fig8) -> None:
    # The replay check is not vacuous: a different controller setting is caught.
    setup, plan = fig8
    sim = Recorder(make_sim(setup, seed=1))
    run_tether_strategy(sim, plan, motion=setup.motion, sensing=setup.sensing,
                        params=setup.controller)  # fmt: skip
    other = replace(setup.controller, sensor_feedback=False)  # no guards: other commands
    with pytest.raises(AssertionError):
        run_tether_strategy(Replay(setup.roster, sim.calls), plan, motion=setup.motion,
                            sensing=setup.sensing, params=other)  # fmt: skip
    # A controller that stops earlier leaves recorded calls unanswered.
    replay = Replay(setup.roster, sim.calls)
    run_tether_strategy(replay, plan, motion=setup.motion, sensing=setup.sensing,
                        params=replace(setup.controller, max_error=1e9))  # fmt: skip
    assert not replay.exhausted


def test_initial_belief_is_the_callers_knowledge_not_the_simulators(fig8) -> None:
    # A belief that differs from the truth at t = 0 changes the very first command.
    setup, plan = fig8
    X0 = initial_poses(setup.configurations[0], setup.roster)
    first = []
    for shift in (0.0, 10.0):
        sim = Recorder(make_sim(setup, seed=2))
        X = X0.copy()
        X[setup.roster.robots, 0] += shift
        run_tether_strategy(sim, plan, motion=setup.motion, sensing=setup.sensing,
                            params=setup.controller, initial_belief=Belief.exact(X))  # fmt: skip
        first.append(sim.commands()[0])
    robots = np.isin(first[0].members, setup.roster.robots)
    a = np.concatenate([first[0].turn[robots], first[0].distance[robots]])
    b = np.concatenate([first[1].turn[robots], first[1].distance[robots]])
    assert not np.allclose(a, b)


# --- Algorithm 1 --------------------------------------------------------------------------------
def test_algorithm1_huge_threshold_means_no_correction(fig11) -> None:
    setup, plan = fig11
    sim = Recorder(make_sim(setup, seed=4))
    params = replace(setup.controller, max_error=1e9)
    log = run_tether_strategy(sim, plan, motion=setup.motion, sensing=setup.sensing,
                              params=params)  # fmt: skip
    assert [c.corrections for c in log.configurations] == [0] * (len(plan.configurations) - 1)
    assert all(len(c.e_m_hat) == 1 for c in log.configurations)
    assert not any(c.stage == "correction" for c in sim.commands())


@pytest.mark.parametrize("k", [1, 3])
def test_algorithm1_zero_threshold_means_exactly_max_corrections(fig11, k: int) -> None:
    setup, plan = fig11
    sim = Recorder(make_sim(setup, seed=5))
    params = replace(setup.controller, max_error=0.0, max_corrections=k)
    checkpoints: list[Checkpoint] = []
    log = run_tether_strategy(sim, plan, motion=setup.motion, sensing=setup.sensing,
                              params=params, on_checkpoint=checkpoints.append)  # fmt: skip
    n_c = len(plan.configurations) - 1
    assert [c.corrections for c in log.configurations] == [k] * n_c
    assert all(len(c.e_m_hat) == k + 1 for c in log.configurations)
    corrections = [c for c in sim.commands() if c.stage == "correction"]
    assert len(corrections) == k * n_c
    robots = set(setup.roster.robots.tolist())
    assert all(set(c.members.tolist()) <= robots for c in corrections)  # the tether is frozen
    for i in range(1, n_c + 1):
        steps = [(c.stage, c.step) for c in checkpoints if c.configuration == i
                 and c.stage != "tether"]  # fmt: skip
        assert steps == [("initial", 0)] + [("correction", s) for s in range(1, k + 1)]


def test_algorithm1_stops_exactly_by_its_two_rules(fig11) -> None:
    setup, plan = fig11
    p = setup.controller
    for seed in (6, 7):
        log = run_tether_strategy(make_sim(setup, seed), plan, motion=setup.motion,
                                  sensing=setup.sensing, params=p)  # fmt: skip
        for c in log.configurations:
            assert len(c.e_m_hat) == c.corrections + 1
            # It went on only while the estimate was above the threshold ...
            assert all(e > p.max_error for e in c.e_m_hat[:-1])
            # ... and stopped at the threshold or at the count.
            assert c.e_m_hat[-1] <= p.max_error or c.corrections == p.max_corrections
            assert c.corrections <= p.max_corrections


# --- the stages --------------------------------------------------------------------------------
def test_stages_move_the_right_members_with_the_active_tether_tags(fig11) -> None:
    setup, plan = fig11
    roster = setup.roster
    sim = Recorder(make_sim(setup, seed=8))
    run_tether_strategy(sim, plan, motion=setup.motion, sensing=setup.sensing,
                        params=setup.controller)  # fmt: skip
    robots = set(roster.robots.tolist())
    sensors = set(roster.sensors.tolist())
    seen_stages = set()
    for c in sim.commands():
        seen_stages.add(c.stage)
        assert 1 <= c.configuration < len(plan.configurations)
        kinds = {"tether": "intermediate"}.get(c.stage, "final")
        tether = [h for h in plan.tethers if h.configuration == c.configuration
                  and h.kind == kinds]  # fmt: skip
        assert len(tether) == 1
        assert c.connectivity_point == tether[0].connectivity_point
        assert c.chain == tether_chain(tether[0], roster)
        members = set(c.members.tolist())
        if c.stage == "tether":
            assert members <= sensors  # IV.B.1: the swarm stays still
        if c.stage == "correction":
            assert members <= robots  # Algorithm 1: the tether is frozen
        guarded = c.guard_member >= 0
        assert set(c.members[guarded].tolist()) <= sensors
        assert np.all(c.guard_distance[guarded] < setup.sensing.sensing_range)
    assert seen_stages == {"tether", "initial", "correction"}
    # The robots' initial motion is one driving command per configuration, to C_i (robot k
    # to row k); a turn in place toward the goal (face_goals: distance 0) may precede it.
    for i in range(1, len(plan.configurations)):
        initial = [c for c in sim.commands() if c.configuration == i and c.stage == "initial"]
        moves = [c for c in initial if robots <= set(c.members[c.distance > 0].tolist())]
        assert len(moves) == 1
        turns = [c for c in initial if robots & set(c.members.tolist()) and c not in moves]
        for c in turns:
            assert np.all(c.distance[np.isin(c.members, list(robots))] == 0.0)


def test_sensor_feedback_keeps_tethers_connected_open_loop_placement_does_not(fig11) -> None:
    # docs/ARCHITECTURE.md, "Sensor placement keeps the chain", on the calibrated noise of fig11.
    from tetherswarm.experiments.single_run import run_scenario

    # With feedback a chain may still break where a member drops out of every reading (since the
    # paper estimator carries the prior's correlations, seed 102 loses R6 at C4, recovers it,
    # and that configuration's final chain does not hold): such a break is never silent.
    setup, plan = fig11
    connected = {}
    for feedback in (True, False):
        s = replace(setup, controller=replace(setup.controller, sensor_feedback=feedback))
        flags = []
        for seed in range(6):
            result = run_scenario(s, seed=100 + seed, plan=plan)
            flagged = {e.configuration for e in result.events}
            for c in result.configurations:
                flags.append(c.tether_connected)
                if feedback and not c.tether_connected:
                    assert c.index in flagged, (seed, c.index)
        connected[feedback] = float(np.mean(flags))
    assert connected[True] >= 0.95
    assert connected[False] < 0.9


def test_helpers() -> None:
    assert node_tolerance(200.0, 100.0) == 25.0
    assert node_tolerance(200.0, 200.0) > 0.0
    line = np.array([[0.0, 0.0], [3.0, 4.0]])
    np.testing.assert_allclose(point_along(line, 2.5), [1.5, 2.0])
    np.testing.assert_allclose(point_along(line, 99.0), [3.0, 4.0])
