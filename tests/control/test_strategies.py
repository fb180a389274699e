"""Every registered strategy through its one signature: replayed without truth, the same run."""

from __future__ import annotations

import pytest

from tetherswarm import registry
from tetherswarm.control.strategies import Task

from .helpers import Recorder, make_sim, packaged
from .test_controller import Replay


@pytest.mark.parametrize("name", registry.names("strategy"))
def test_every_strategy_replayed_without_truth_gives_the_identical_log(name: str) -> None:
    setup, plan = packaged("fig11")
    strategy = registry.make("strategy", name)
    task = Task(configurations=setup.configurations, world=setup.world.known(),
                roster=setup.roster, motion=setup.motion, sensing=setup.sensing,
                planner=setup.planner, controller=setup.controller, inchworm=setup.inchworm,
                plan=plan if strategy.plans else None)  # fmt: skip
    team = strategy.team(task)
    sim = Recorder(make_sim(setup, seed=3, roster=team))
    log = strategy.drive(sim, task)
    assert sum(kind == "execute" for kind, _, _ in sim.calls) >= len(setup.configurations) - 1
    replay = Replay(team, sim.calls)  # answers with the recorded replies: no truth at all
    again = strategy.drive(replay, task)
    assert replay.exhausted
    assert again.to_dict() == log.to_dict()
