"""The registries: names, lazy entry points, refusals and the messages built from them."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tetherswarm import registry
from tetherswarm.experiments.studies import STUDIES


def test_built_in_names() -> None:
    assert registry.names("strategy") == ("inchworm", "open-loop", "static", "tether")
    assert registry.names("estimator") == ("joint", "paper")
    assert registry.names("backend") == ("irsim", "sim")
    assert {"fig8", "fig11", "fig16", "table1", "faults"} <= set(registry.names("study"))


def test_entries_are_the_objects_their_modules_define() -> None:
    from tetherswarm.estimation.joint import localize_joint
    from tetherswarm.experiments.faults import FAULTS
    from tetherswarm.simulation import SimulatedSwarm

    assert registry.make("estimator", "joint") is localize_joint
    assert registry.make("backend", "sim") is SimulatedSwarm
    assert registry.make("study", "faults") is FAULTS is STUDIES["faults"]


def test_running_a_scenario_does_not_import_an_adapter() -> None:
    code = (
        "import sys; import tetherswarm.experiments.single_run, tetherswarm.cli; "
        "from tetherswarm import registry; registry.make('backend', 'sim'); "
        "print(any(m.startswith('tetherswarm.adapters') for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_a_name_is_not_registered_twice_and_unknown_names_are_listed() -> None:
    def mine(*args: object) -> None: ...

    registry.register("estimator", "test-mine", mine)
    try:
        assert registry.register("estimator", "test-mine", mine) is mine  # same object: fine
        with pytest.raises(ValueError, match="estimator 'test-mine': already registered"):
            registry.register("estimator", "test-mine", lambda: None)
        assert "test-mine" in registry.names("estimator")
    finally:
        del registry.Entries("estimator")["test-mine"]
    with pytest.raises(KeyError, match=r"estimator: unknown 'kalman'; known: joint, paper"):
        registry.make("estimator", "kalman")
    with pytest.raises(ValueError, match="registry kind: must be one of estimator, backend, "
                                         "study, strategy, got 'planner'"):  # fmt: skip
        registry.names("planner")


def test_bad_choices_are_reported_with_the_registered_names() -> None:
    from tetherswarm.estimation.types import LocalizerParams

    with pytest.raises(ValueError, match=r"LocalizerParams.method: must be one of joint, paper, "
                                         r"got 'kalman'"):  # fmt: skip
        LocalizerParams(method="kalman")


@pytest.mark.parametrize("name", registry.names("backend"))
def test_every_backend_is_a_swarm_io_with_a_truth_side(name: str) -> None:
    import numpy as np

    from tetherswarm.interface.ground_truth import Backend, GroundTruth
    from tetherswarm.interface.swarm_io import Roster, SwarmIO
    from tetherswarm.models.motion import MotionModel
    from tetherswarm.models.sensing import SensingModel
    from tetherswarm.world import World

    cls = registry.make("backend", name)
    X0 = np.zeros((3, 3))
    X0[1:, 0] = [50.0, 100.0]
    world = World.create((-300, -300, 300, 300))
    swarm = cls(world, Roster(1, 1), X0, motion=MotionModel(), sensing=SensingModel(),
                rng=np.random.default_rng(0), record_frames=False)  # fmt: skip
    assert isinstance(swarm, SwarmIO) and isinstance(swarm, GroundTruth)
    assert isinstance(swarm, Backend)
    assert np.array_equal(swarm.truth_X_GM(), X0)
    assert swarm.truth_alive().all() and swarm.roster.n_members == 3


def test_every_strategy_is_driven_through_one_signature() -> None:
    import inspect

    from tetherswarm.control.strategies import Drive, Strategy

    want = inspect.signature(Drive.__call__).parameters
    for name in registry.names("strategy"):
        entry = registry.make("strategy", name)
        assert isinstance(entry, Strategy), name
        got = inspect.signature(entry.drive).parameters
        assert [(p.name, p.kind) for p in got.values()] == [
            (p.name, p.kind) for p in want.values() if p.name != "self"
        ], name
    assert [n for n in registry.names("strategy") if registry.make("strategy", n).plans] == [
        "tether"
    ]
    assert [n for n in registry.names("strategy")
            if not registry.make("strategy", n).localizes] == ["open-loop"]  # fmt: skip


def test_unknown_strategy_is_refused_with_the_registered_names() -> None:
    from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
    from tetherswarm.experiments.single_run import run_scenario

    setup = load_scenario(builtin_scenario_path("fig8")).setup()
    with pytest.raises(ValueError, match=r"^strategy: must be one of inchworm, open-loop, "
                                         r"static, tether, got 'teleport'$"):  # fmt: skip
        run_scenario(setup, strategy="teleport")
