"""Fault injectors of the experiment layer: wrappers of a SwarmIO that act on the truth.

:class:`SwitchFailure` makes a connectivity switch fail by moving a sensor's *true* pose
(paper III.C, IV.C); the controller learns of it only from its robots' reports and readings.
Used by :func:`~tetherswarm.experiments.single_run.run_scenario` (the ``switch_failure``
scenario event) and the ``faults`` study.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tetherswarm.interface.ground_truth import GroundTruth
from tetherswarm.interface.observer import Tags
from tetherswarm.interface.swarm_io import Commands, Executed, Measurements, Roster, SwarmIO
from tetherswarm.planning.types import Plan, Tether

FloatArray = NDArray[np.float64]


class SwitchFailure:
    """A :class:`SwarmIO` in front of the simulator that makes a connectivity switch fail.

    When ``member`` (default: the sensor on the first node of the intermediate tether of
    ``configuration``) arrives at its node of that tether during the tether-motion stage
    (its *true* position within ``arrive_tolerance`` of the node), it slips: its true position
    jumps to ``offset`` from the node, in the direction from the connectivity point to the
    node rotated by ``angle``; its odometry reports nothing of it. Once per run. Experiment
    layer only: it reads and moves the truth through the simulator's ``displace_member``.

    It is also a :class:`~tetherswarm.interface.observer.RunObserver`: the stage and
    configuration of a command are those the controller last announced (connect it to the
    controller's ``observer``, as :func:`~tetherswarm.experiments.single_run.run_scenario`
    does); the commands' own copy is not read.

    Parameters
    ----------
    io : SwarmIO
        What the controller talks to (the simulator, or another wrapper of it).
    sim : SimulatedSwarm
        The simulator (truth).
    plan : Plan
        The plan the run starts with (where the intermediate tether is).
    configuration : int or None
        The switch to make fail (None: the first configuration with an intermediate tether).
    member : int or None
        Member index of the sensor that slips (None: the first node's sensor).
    offset : float or None
        Distance from the node after the slip [mm] (default ``1.25 z_max``).
    angle : float
        Direction of the slip relative to the direction connectivity point -> node [rad]. The
        default ``pi / 2`` (sideways) takes the first node's sensor out of range of the point
        and of its neighbours, so that only a search finds the point again; ``0`` pushes it
        straight away from the point, along the tether, where its neighbours still see it
        and sensor correction brings it back.
    arrive_tolerance : float or None
        [mm]; default ``0.4`` node spacings (a convoy step is about one spacing, so only the
        last step of the tether-motion stage ends this close to the node).
    """

    def __init__(
        self,
        io: SwarmIO,
        sim: GroundTruth,
        plan: Plan,
        *,
        configuration: int | None = None,
        member: int | None = None,
        offset: float | None = None,
        angle: float = 0.5 * np.pi,
        arrive_tolerance: float | None = None,
    ) -> None:
        self._io = io
        self._sim = sim
        self._angle = float(angle)
        self._tol = (
            0.4 * plan.params.spacing if arrive_tolerance is None else float(arrive_tolerance)
        )
        self.tether: Tether | None = _intermediate_tether(plan, configuration)
        z = float(sim.sensing.sensing_range)
        self._offset = 1.25 * z if offset is None else float(offset)
        self.member: int | None = None
        if self.tether is not None and self.tether.sensors:
            self.member = (
                io.roster.sensor_member(self.tether.sensors[0]) if member is None else member
            )
        self.fired: list[tuple[int, str, FloatArray]] = []
        self._tags: Tags | None = None

    def announce(self, tags: Tags) -> None:
        """Note what the next commands are for (stage and configuration)."""
        self._tags = tags

    @property
    def roster(self) -> Roster:
        """Member numbering."""
        return self._io.roster

    def execute(self, commands: Commands) -> Executed:
        """Execute, then make the sensor slip if it just reached its node."""
        executed = self._io.execute(commands)
        t = self.tether
        m = self.member
        tags = self._tags
        if (
            t is None
            or m is None
            or self.fired
            or tags is None
            or tags.stage != "tether"
            or tags.configuration != t.configuration
            or m not in commands.members.tolist()
        ):
            return executed
        k = int(m) - 1 - self.roster.n_robots
        j = t.sensors.index(k) if k in t.sensors else 0
        node = np.asarray(t.p_GN[j], dtype=float)
        p_true = self._sim.truth_X_GM()[m, :2]
        if float(np.hypot(*(p_true - node))) > self._tol:
            return executed
        u = node - np.asarray(t.p_GL, dtype=float)
        base = float(np.arctan2(u[1], u[0]))
        for angle in (self._angle, -self._angle):  # the mirror side if an obstacle is there
            phi = base + angle
            delta = node + self._offset * np.array([np.cos(phi), np.sin(phi)]) - p_true
            try:
                self._sim.displace_member(m, delta)
            except ValueError:
                continue
            break
        else:
            return executed
        self.fired.append((t.configuration, self.roster.name(m), delta))
        return executed

    def sense(self) -> Measurements:
        """Return the simulator's readings."""
        return self._io.sense()


def _intermediate_tether(plan: Plan, configuration: int | None) -> Tether | None:
    for t in plan.tethers:
        if t.kind == "intermediate" and (configuration is None or t.configuration == configuration):
            return t
    return None
