"""Helpers of the controller tests: packaged set-ups and plans, a simulator, a recording SwarmIO."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np

from tetherswarm.control.controller import initial_poses
from tetherswarm.experiments.scenario import Setup, builtin_scenario_path, load_scenario
from tetherswarm.interface.swarm_io import Commands, Executed, Measurements, Roster
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import Plan
from tetherswarm.simulation import SimulatedSwarm


@cache
def packaged(name: str, overrides: tuple[str, ...] = ()) -> tuple[Setup, Plan]:
    """A packaged scenario's set-up (its own seed) and its tether plan, built once."""
    setup = load_scenario(builtin_scenario_path(name), overrides).setup()
    return setup, plan_tethers(setup.world.known(), setup.configurations, setup.planner)


def make_sim(setup: Setup, seed: int, roster: Roster | None = None) -> SimulatedSwarm:
    """The simulator of ``setup`` with all noise from ``seed``; the team starts at C_0."""
    roster = roster or setup.roster
    X0 = initial_poses(setup.configurations[0], roster)
    return SimulatedSwarm(setup.world, roster, X0, motion=setup.motion, sensing=setup.sensing,
                          rng=np.random.default_rng(seed))  # fmt: skip


@dataclass
class Recorder:
    """A SwarmIO in front of another that keeps every exchange, in order."""

    inner: Any
    calls: list[tuple[str, Any, Any]] = field(default_factory=list)

    @property
    def roster(self) -> Roster:
        return self.inner.roster

    def execute(self, commands: Commands) -> Executed:
        executed = self.inner.execute(commands)
        self.calls.append(("execute", commands, executed))
        return executed

    def sense(self) -> Measurements:
        measurements = self.inner.sense()
        self.calls.append(("sense", None, measurements))
        return measurements

    def commands(self) -> list[Commands]:
        return [c for kind, c, _ in self.calls if kind == "execute"]
