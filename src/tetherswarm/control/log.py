"""What a controller run records: checkpoints, placements, events and the run log.

Everything here is the controller's own knowledge (its belief and estimates, the commands it
sent, what the robots reported); nothing is truth. The experiment layer scores a run by
reading the simulator's truth inside the :class:`Checkpoint` callback.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from tetherswarm.estimation.belief import Belief

FloatArray = NDArray[np.float64]

CheckpointStage = Literal["initial", "correction", "tether"]

#: Events by which a closed-loop run says it does not know where members are.
INTEGRITY_EVENTS = frozenset({"localization_inconsistent", "member_lost"})


@dataclass(frozen=True, eq=False)
class Checkpoint:
    """An instant at which the experiment layer may read the truth.

    Parameters
    ----------
    configuration : int
        Index ``i`` of the configuration being executed.
    stage : {"initial", "correction", "tether"}
        ``"initial"``: the swarm finished its initial motion and was localized (``step`` 0);
        ``"correction"``: after corrective step ``step`` of Algorithm 1 and its localization;
        ``"tether"``: a tether's placement finished (sensor corrections included).
    step : int
        Correction number (0 after the initial motion); for ``"tether"`` the sensor
        correction rounds used.
    X_GR_est : (n_R, 3) ndarray
        The controller's belief of the robots' poses at this instant [mm, rad].
    e_m_hat : float or None
        Estimated motion error, eq. (18) [mm]; None where nothing was localized.
    connectivity_point : str or None
        The point the active tether connects to (``None`` without a tether).
    chain : tuple of int
        The active tether's member indices in node order.
    tether_kind : {"final", "intermediate"} or None
        For ``"tether"`` checkpoints: which tether was placed.
    """

    configuration: int
    stage: CheckpointStage
    step: int
    X_GR_est: FloatArray
    e_m_hat: float | None
    connectivity_point: str | None = None
    chain: tuple[int, ...] = ()
    tether_kind: Literal["final", "intermediate"] | None = None


@dataclass(frozen=True)
class Event:
    """Something the plan did not foresee, seen through the robots' own reports.

    Parameters
    ----------
    kind : str
        ``"failed_switch"`` (after the tether-motion stage no member measures the new
        connectivity point), ``"obstacle_revealed"``, ``"member_lost"`` (a member stopped
        responding, or — integrity — no reading reaches a robot after a stage or its 95 %
        bound exceeds the threshold), ``"localization_inconsistent"`` (no solution of a
        localization passed its consistency test), ``"goal_not_reached"`` (after Algorithm 1 a
        robot's estimated error plus its 95 % bound exceeds the tolerance), ``"contact"``,
        ``"replanned"``.
    configuration : int
        Configuration being executed.
    stage : str
        Stage in which it was seen.
    members : tuple of int
        Members concerned (may be empty).
    detail : str
        Human-readable detail.
    recovered : bool or None
        For ``"failed_switch"``: whether the sensor corrections (IV.C (i)) recovered it;
        for the integrity events (:data:`INTEGRITY_EVENTS`): False while unresolved, True
        once every member named passed a consistent, anchored localization again.
    """

    kind: str
    configuration: int
    stage: str
    members: tuple[int, ...] = ()
    detail: str = ""
    recovered: bool | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "kind": self.kind,
            "configuration": self.configuration,
            "stage": self.stage,
            "members": list(self.members),
            "detail": self.detail,
            "recovered": self.recovered,
        }


@dataclass
class PlacementRecord:
    """How one tether was placed (tether-motion or initial-motion stage).

    Parameters
    ----------
    configuration : int
    tether_kind : {"final", "intermediate"}
    connectivity_point : str
    chain : tuple of int
        Member indices of the tether's nodes, from the connectivity point outward.
    guarded : int
        Guarded moves whose guard fired (sensors dropped by local feedback).
    correction_rounds : int
        Sensor-correction rounds used (at most ``max_sensor_corrections``).
    corrected : int
        Sensor moves commanded in those rounds.
    off_after : tuple of int
        Chain members still off their node or without a predecessor reading at the end.
    connectivity_seen : bool or None
        Whether some member measured the connectivity point at the end (None: not checked).
    """

    configuration: int
    tether_kind: str
    connectivity_point: str
    chain: tuple[int, ...]
    guarded: int = 0
    correction_rounds: int = 0
    corrected: int = 0
    off_after: tuple[int, ...] = ()
    connectivity_seen: bool | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "configuration": self.configuration,
            "tether_kind": self.tether_kind,
            "connectivity_point": self.connectivity_point,
            "chain": list(self.chain),
            "guarded": self.guarded,
            "correction_rounds": self.correction_rounds,
            "corrected": self.corrected,
            "off_after": list(self.off_after),
            "connectivity_seen": self.connectivity_seen,
        }


@dataclass
class ConfigurationLog:
    """The controller's record of one configuration ``C_i``.

    Parameters
    ----------
    index : int
    connectivity_point : str or None
        Where the final tether of ``C_i`` connects (None: no tether, open loop).
    chain : tuple of int
        Its member indices in node order.
    e_m_hat : list of float
        Estimated motion error (eq. 18) after each localization of Algorithm 1: index 0
        after the initial motion, index ``k`` after correction ``k``.
    corrections : int
        Corrective steps executed (``n_cor - 1`` at the end of Algorithm 1).
    X_GR_est : (n_R, 3) ndarray
        Final belief of the robots.
    placements : list of PlacementRecord
    bound95 : list of float
        Each robot's 95 % position bound [mm] from the final belief's covariance
        (:func:`~tetherswarm.estimation.integrity.position_bound`); empty without one.
    integrity : dict
        Consistency tests of the localizations made for ``C_i``: ``localizations``,
        ``resolved`` (failed, then re-solved consistently), ``inconsistent`` (no solution
        passed), ``worst`` (largest statistic over its threshold).
    """

    index: int
    connectivity_point: str | None = None
    chain: tuple[int, ...] = ()
    e_m_hat: list[float] = field(default_factory=list)
    corrections: int = 0
    X_GR_est: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    placements: list[PlacementRecord] = field(default_factory=list)
    bound95: list[float] = field(default_factory=list)
    integrity: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "index": self.index,
            "bound95": [float(b) for b in self.bound95],
            "integrity": dict(self.integrity),
            "connectivity_point": self.connectivity_point,
            "chain": list(self.chain),
            "e_m_hat": [float(e) for e in self.e_m_hat],
            "corrections": self.corrections,
            "X_GR_est": np.asarray(self.X_GR_est, dtype=float).tolist(),
            "placements": [p.to_dict() for p in self.placements],
        }


@dataclass
class RunLog:
    """Everything a strategy run recorded, from the controller's side of the barrier.

    Parameters
    ----------
    strategy : str
        ``"tether"``, ``"open-loop"`` or ``"static"``.
    configurations : list of ConfigurationLog
    events : list of Event
    sensors_used : int
        Distinct mobile sensors that served on a tether.
    belief : Belief or None
        The team's belief at the end.
    n_execute, n_sense, n_localize : int
        Calls made through :class:`~tetherswarm.interface.swarm_io.SwarmIO` and to the
        estimator.
    timings : dict of str to float
        Wall-clock seconds spent in ``simulation`` (execute), ``sensing`` and
        ``localization``; not part of :meth:`to_dict` unless asked, since it is not
        reproducible.
    abandoned : list of int
        Robots the controller gave up on (a lost member whose recovery failed); the run went
        on without them (they are still scored).
    """

    strategy: str
    configurations: list[ConfigurationLog] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    sensors_used: int = 0
    belief: Belief | None = None
    n_execute: int = 0
    n_sense: int = 0
    n_localize: int = 0
    timings: dict[str, float] = field(
        default_factory=lambda: {"simulation": 0.0, "sensing": 0.0, "localization": 0.0}
    )
    abandoned: list[int] = field(default_factory=list)

    @property
    def unresolved(self) -> list[Event]:
        """Integrity events not resolved by the end of the run."""
        return [e for e in self.events if e.kind in INTEGRITY_EVENTS and e.recovered is False]

    def configuration(self, index: int) -> ConfigurationLog:
        """Return the record of configuration ``index`` (created on first use)."""
        for c in self.configurations:
            if c.index == index:
                return c
        rec = ConfigurationLog(index)
        self.configurations.append(rec)
        return rec

    def to_dict(self, *, timings: bool = False) -> dict[str, Any]:
        """JSON-ready form; reproducible unless ``timings`` is set."""
        out: dict[str, Any] = {
            "strategy": self.strategy,
            "configurations": [c.to_dict() for c in self.configurations],
            "events": [e.to_dict() for e in self.events],
            "sensors_used": self.sensors_used,
            "n_execute": self.n_execute,
            "n_sense": self.n_sense,
            "n_localize": self.n_localize,
            "abandoned": list(self.abandoned),
            "unresolved_events": len(self.unresolved),
        }
        if self.belief is not None:
            out["belief_X_GM"] = self.belief.X_GM.tolist()
        if timings:
            out["timings"] = dict(self.timings)
        return out
