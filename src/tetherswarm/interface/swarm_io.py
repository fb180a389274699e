"""The robot interface: what the planner, estimator and controller may see (SwarmIO).

``SwarmIO`` is the only door between the algorithms and the robots (simulated or real). The
controller sends :class:`Commands` (turn-then-straight moves computed from its *beliefs*) and
reads back :class:`Executed` (what each member's own odometry and bumpers report) and
:class:`Measurements` (the distance-bearing readings that exist now). True positions never
cross this interface.

Members of the team are numbered by a :class:`Roster`: index 0 is the home-base static
sensor, then the ``n_R`` swarm robots, then the ``n_S`` mobile sensors.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

HOME = 0


@dataclass(frozen=True)
class Roster:
    """Member numbering: ``0`` home base, ``1..n_R`` robots, then ``n_S`` sensors.

    >>> r = Roster(n_robots=3, n_sensors=2)
    >>> r.n_members, r.robots.tolist(), r.sensors.tolist(), r.name(4)
    (6, [1, 2, 3], [4, 5], 'S1')
    """

    n_robots: int
    n_sensors: int

    @property
    def n_members(self) -> int:
        """Home base + robots + sensors."""
        return 1 + self.n_robots + self.n_sensors

    @property
    def robots(self) -> IntArray:
        """Member indices of the swarm robots."""
        return np.arange(1, 1 + self.n_robots)

    @property
    def sensors(self) -> IntArray:
        """Member indices of the mobile sensors."""
        return np.arange(1 + self.n_robots, self.n_members)

    def sensor_member(self, k: int) -> int:
        """Member index of sensor ``k`` (0-based, i.e. ``S{k+1}``)."""
        return 1 + self.n_robots + k

    def name(self, member: int) -> str:
        """``"L0"`` for the home base, ``"R3"``, ``"S2"``, ..."""
        if member == HOME:
            return "L0"
        if member <= self.n_robots:
            return f"R{member}"
        return f"S{member - self.n_robots}"


@dataclass(frozen=True, eq=False)
class Commands:
    """Turn-then-straight commands for some members, executed simultaneously.

    Parameters
    ----------
    members : (k,) int array
        Member indices commanded; all others stay still.
    turn : (k,) float array
        Turn toward the goal [rad], then
    distance : (k,) float array
        drive straight [mm].
    guard_member : (k,) int array, optional
        Guarded move (local feedback): stop as soon as the *measured* distance to this member
        reaches ``guard_distance``, or the member is no longer sensed. ``-1``: no guard.
    guard_distance : (k,) float array, optional
        Guard threshold [mm].
    stage, configuration, connectivity_point, chain
        A copy of the controller's announcement for these commands
        (:class:`~tetherswarm.interface.observer.Tags`), kept for a driver's own log and
        for code written against it. Nothing of this package reads them: backends decide
        motion, contact, reveals and link cuts from their own state, and logs are labelled
        through a :class:`~tetherswarm.interface.observer.RunObserver`.
    """

    members: IntArray
    turn: FloatArray
    distance: FloatArray
    guard_member: IntArray | None = None
    guard_distance: FloatArray | None = None
    stage: str = ""
    configuration: int = -1
    connectivity_point: str | None = None
    chain: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        members = np.asarray(self.members, dtype=np.int64).reshape(-1)
        object.__setattr__(self, "members", members)
        object.__setattr__(self, "turn", np.asarray(self.turn, dtype=float).reshape(-1))
        object.__setattr__(self, "distance", np.asarray(self.distance, dtype=float).reshape(-1))
        k = len(members)
        if self.guard_member is None:
            object.__setattr__(self, "guard_member", np.full(k, -1, dtype=np.int64))
            object.__setattr__(self, "guard_distance", np.full(k, np.inf))
        else:
            object.__setattr__(
                self, "guard_member", np.asarray(self.guard_member, dtype=np.int64).reshape(-1)
            )
            object.__setattr__(
                self, "guard_distance", np.asarray(self.guard_distance, dtype=float).reshape(-1)
            )
        if not (len(self.turn) == len(self.distance) == k == len(self.guard_member)):  # type: ignore[arg-type]
            raise ValueError("Commands: members, turn, distance and guards must have equal length")
        if len(np.unique(members)) != k:
            raise ValueError("Commands: a member is commanded twice")
        if np.any(self.distance < 0):
            raise ValueError("Commands: distances must be >= 0")

    @staticmethod
    def empty() -> Commands:
        """No member moves."""
        return Commands(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))

    def __len__(self) -> int:
        return len(self.members)


@dataclass(frozen=True, eq=False)
class Executed:
    """What the members report of a command: odometry and contacts, never true poses.

    Parameters
    ----------
    members, turn : as in :class:`Commands`.
    distance : (k,) float array
        Odometer distance actually driven [mm]: the commanded distance, or less if a guard
        fired or the member touched an obstacle.
    guarded : (k,) bool array
        The guard stopped the member.
    contact : (k,) bool array
        The member stopped at contact with an obstacle.
    revealed : tuple of (m, 2) arrays
        Vertices of obstacles newly perceived during the move (contact, or a link cut).
    failed : (k,) bool array
        The member did not respond (lost); it did not move.
    """

    members: IntArray
    turn: FloatArray
    distance: FloatArray
    guarded: NDArray[np.bool_]
    contact: NDArray[np.bool_]
    revealed: tuple[FloatArray, ...] = ()
    failed: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))


@dataclass(frozen=True, eq=False)
class Measurements:
    """Distance-bearing readings that exist at one instant (eq. 7).

    Inter-member readings: member ``observer[m]`` measured member ``target[m]`` at distance
    ``distance[m]`` [mm] and bearing ``bearing[m]`` [rad] in the observer's body frame.
    Landmark readings: member ``lm_observer[k]`` measured landmark ``lm_index[k]`` (index into
    ``World.landmarks``) at ``lm_distance[k]``, ``lm_bearing[k]``.
    """

    observer: IntArray
    target: IntArray
    distance: FloatArray
    bearing: FloatArray
    lm_observer: IntArray
    lm_index: IntArray
    lm_distance: FloatArray
    lm_bearing: FloatArray

    @staticmethod
    def from_arrays(
        observer: ArrayLike,
        target: ArrayLike,
        distance: ArrayLike,
        bearing: ArrayLike,
        lm_observer: ArrayLike = (),
        lm_index: ArrayLike = (),
        lm_distance: ArrayLike = (),
        lm_bearing: ArrayLike = (),
    ) -> Measurements:
        """Build from array-likes, with the right dtypes."""
        return Measurements(
            np.asarray(observer, dtype=np.int64).reshape(-1),
            np.asarray(target, dtype=np.int64).reshape(-1),
            np.asarray(distance, dtype=float).reshape(-1),
            np.asarray(bearing, dtype=float).reshape(-1),
            np.asarray(lm_observer, dtype=np.int64).reshape(-1),
            np.asarray(lm_index, dtype=np.int64).reshape(-1),
            np.asarray(lm_distance, dtype=float).reshape(-1),
            np.asarray(lm_bearing, dtype=float).reshape(-1),
        )

    def __len__(self) -> int:
        return len(self.observer) + len(self.lm_observer)

    @staticmethod
    def concatenate(sets: Sequence[Measurements]) -> Measurements:
        """All readings of several sensings (at least one) as one set, e.g. for a batch problem."""
        names = ("observer", "target", "distance", "bearing",
                 "lm_observer", "lm_index", "lm_distance", "lm_bearing")  # fmt: skip
        return Measurements(*(np.concatenate([getattr(m, a) for m in sets]) for a in names))

    def involving(self, members: ArrayLike) -> Measurements:
        """Only the readings whose observer and target are all in ``members``."""
        n = int(max(self.observer.max(initial=0), self.target.max(initial=0))) + 1
        keep = np.zeros(n, dtype=bool)
        m = np.asarray(members, dtype=np.int64)
        keep[m[m < len(keep)]] = True
        inter = keep[self.observer] & keep[self.target]
        lm = np.isin(self.lm_observer, m)
        return Measurements(
            self.observer[inter], self.target[inter], self.distance[inter], self.bearing[inter],
            self.lm_observer[lm], self.lm_index[lm], self.lm_distance[lm], self.lm_bearing[lm],
        )  # fmt: skip


@runtime_checkable
class SwarmIO(Protocol):
    """The robots, as the controller sees them.

    Implementations: :class:`tetherswarm.simulation.SimulatedSwarm` (ours),
    :class:`tetherswarm.adapters.irsim.IrSimSwarm` (IR-SIM), or real robots.
    """

    @property
    def roster(self) -> Roster:
        """Member numbering."""
        ...

    def execute(self, commands: Commands) -> Executed:
        """Execute commands simultaneously; return the members' own reports."""
        ...

    def sense(self) -> Measurements:
        """All readings that exist now: pairs in range and in sight, landmarks in view."""
        ...
