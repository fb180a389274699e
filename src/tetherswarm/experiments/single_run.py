"""One run of a strategy on a set-up, scored against the simulator's truth.

:func:`run_scenario` builds the simulator from a :class:`~tetherswarm.experiments.scenario.Setup`,
plans the tethers on the known world (unless given a plan), runs the strategy through the
robot interface, and reads the truth only inside the controller's checkpoint callback to
score it: per configuration the true motion error after the initial motion and after the
corrections (eq. 17), the controller's own estimate of it (eq. 18), the localization error
(eq. 6), the corrections used and the connectivity fraction; per run ``p_m`` (eqs. 19-20).
:meth:`RunResult.to_dict` is the ``result.json`` format.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from tetherswarm import registry
from tetherswarm.control.controller import initial_poses
from tetherswarm.control.inchworm import InchwormParams
from tetherswarm.control.log import INTEGRITY_EVENTS, Checkpoint, Event, RunLog
from tetherswarm.control.replanning import Replan, ReplanParams, TetherReplanner
from tetherswarm.control.strategies import Strategy, Task
from tetherswarm.errors import RunAborted
from tetherswarm.estimation.metrics import (
    localization_error,
    mean_travel,
    motion_error,
    motion_performance,
)
from tetherswarm.experiments.injectors import SwitchFailure
from tetherswarm.experiments.recording import RunRecorder
from tetherswarm.interface.ground_truth import Backend
from tetherswarm.interface.observer import RunObserver, Tags
from tetherswarm.interface.swarm_io import Roster, SwarmIO
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import Plan
from tetherswarm.world import World

if TYPE_CHECKING:
    from tetherswarm.experiments.scenario import Setup

FloatArray = NDArray[np.float64]

#: The registered strategies, name -> :class:`~tetherswarm.control.strategies.Strategy`: a
#: live view of the registry (kind ``"strategy"``).
STRATEGIES = registry.Entries("strategy")


@dataclass(frozen=True, eq=False)
class ConfigurationResult:
    """The score of one configuration ``C_i``.

    Parameters
    ----------
    index : int
    connectivity_point : str or None
        Where the final tether connects (None without a tether).
    e_m_initial : float
        True motion error after the initial motion, eq. (17) [mm].
    e_m_final : float
        True motion error at the end (after the corrections) [mm].
    e_m_hat_final : float or None
        The controller's estimate of it, eq. (18) [mm] (None: never localized).
    e_l : float
        Localization error of the final belief, eq. (6) [mm].
    corrections : int
        Corrective steps used by Algorithm 1.
    connectivity_fraction : float or None
        Fraction of the motion samples of the swarm's motion to and at ``C_i`` (initial
        motion and corrections) at which the chain condition held (None: no tether).
    switch_connectivity_fraction : float or None
        The same over the tether-motion stage (the swarm still, sensors moving to the
        intermediate tether; the condition is that of the new tether); None without a switch.
    tether_connected : bool or None
        The final tether's chain held at the end of its placement.
    e_m_steps : tuple of float
        True motion error after step 0 (initial motion) and each correction (Fig. 8).
    mean_travel : float
        Eq. (20): mean true travel of the robots from ``C_{i-1}`` [mm].
    chain : tuple of int
        Member indices of the final tether, node order.
    intermediate_connectivity_point : str or None
        Connectivity point of the intermediate tether, if there was a switch.
    intermediate_chain : tuple of int
    intermediate_connected : bool or None
    sensor_corrections : int
        Corrective sensor moves commanded while placing the tethers of ``C_i``.
    guarded_drops : int
        Guarded sensor moves whose guard fired.
    p_GR_des, p_GR_true, p_GR_est : (n_R, 2) ndarray
        Desired, final true and final believed robot positions [mm].
    p_GS_true : (n_S, 2) ndarray
        True sensor positions at the end [mm].
    bound95 : (n_R,) ndarray
        The controller's 95 % position bound of each robot at the end [mm] (empty: none).
    integrity : dict
        The consistency tests of ``C_i``'s localizations (:class:`ConfigurationLog`).
    contacts_known, contacts_unknown : int
        Times a member stopped at an obstacle the scenario's map shows / does not show,
        during the moves of ``C_i``.
    """

    index: int
    connectivity_point: str | None
    e_m_initial: float
    e_m_final: float
    e_m_hat_final: float | None
    e_l: float
    corrections: int
    connectivity_fraction: float | None
    switch_connectivity_fraction: float | None
    tether_connected: bool | None
    e_m_steps: tuple[float, ...]
    mean_travel: float
    chain: tuple[int, ...]
    intermediate_connectivity_point: str | None
    intermediate_chain: tuple[int, ...]
    intermediate_connected: bool | None
    sensor_corrections: int
    guarded_drops: int
    p_GR_des: FloatArray
    p_GR_true: FloatArray
    p_GR_est: FloatArray
    p_GS_true: FloatArray
    bound95: FloatArray = field(default_factory=lambda: np.zeros(0))
    integrity: Mapping[str, Any] = field(default_factory=dict)
    contacts_known: int = 0
    contacts_unknown: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "index": self.index,
            "connectivity_point": self.connectivity_point,
            "e_m_initial": self.e_m_initial,
            "e_m_final": self.e_m_final,
            "e_m_hat_final": self.e_m_hat_final,
            "e_l": self.e_l,
            "corrections": self.corrections,
            "connectivity_fraction": self.connectivity_fraction,
            "switch_connectivity_fraction": self.switch_connectivity_fraction,
            "tether_connected": self.tether_connected,
            "e_m_steps": list(self.e_m_steps),
            "mean_travel": self.mean_travel,
            "chain": list(self.chain),
            "intermediate_connectivity_point": self.intermediate_connectivity_point,
            "intermediate_chain": list(self.intermediate_chain),
            "intermediate_connected": self.intermediate_connected,
            "sensor_corrections": self.sensor_corrections,
            "guarded_drops": self.guarded_drops,
            "p_GR_des": self.p_GR_des.tolist(),
            "p_GR_true": self.p_GR_true.tolist(),
            "p_GR_est": self.p_GR_est.tolist(),
            "p_GS_true": self.p_GS_true.tolist(),
            "bound95": self.bound95.tolist(),
            "bound95_mean": float(self.bound95.mean()) if len(self.bound95) else None,
            "integrity": dict(self.integrity),
            "contacts": {"known": self.contacts_known, "unknown": self.contacts_unknown},
        }


@dataclass(frozen=True, eq=False)
class RunResult:
    """A scored run.

    Parameters
    ----------
    scenario : str
    strategy : str
        The registered strategy's name.
    seed : int or None
        Seed the simulator's stream came from (None: the caller gave a generator).
    estimator : str or None
        Localization method (None for open loop).
    backend : str
    p_m : float
        Swarm-motion performance, eq. (19).
    configurations : tuple of ConfigurationResult
    sensors_used : int
    events : tuple of Event
    faults : tuple of (int, str, str)
        Faults injected by the experiment layer: (configuration, member name, kind).
    timings : dict of str to float
        Wall-clock seconds: ``planning``, ``simulation``, ``sensing``, ``localization``,
        ``total``.
    plan : Plan or None
    log : RunLog
        The controller's own record.
    world : World
        The true world (for pictures).
    roster : Roster
    frames : list
        ``sim.log.frames`` when frames were recorded (not serialized).
    aborted : str or None
        Why the run stopped early (:class:`~tetherswarm.errors.RunAborted`); its
        configurations are those completed before.
    replans : tuple of Replan
        The re-plans the controller used (IV.C), in order.
    scoring : dict
        Integrity scores against the truth (:func:`integrity_scores`).
    contacts_known, contacts_unknown : int
        Times a member stopped at an obstacle the scenario's map shows / does not show, over
        the whole run (per configuration in :attr:`configurations`).
    estimates : list of (int, int, str, ndarray)
        With frames: the controller's belief of the robots after each localization, as
        ``(frame index, configuration, stage, X_GR_est (n_R, 3))``; the belief holds from
        that frame on (not serialized in :meth:`to_dict`; see ``docs/RESULT_FORMAT.md``).
    """

    scenario: str
    strategy: str
    seed: int | None
    estimator: str | None
    backend: str
    p_m: float
    configurations: tuple[ConfigurationResult, ...]
    sensors_used: int
    events: tuple[Event, ...]
    faults: tuple[tuple[int, str, str], ...]
    timings: Mapping[str, float]
    plan: Plan | None
    log: RunLog
    world: World
    roster: Roster
    frames: list[tuple[str, int, FloatArray]] = field(default_factory=list)
    aborted: str | None = None
    replans: tuple[Replan, ...] = ()
    estimates: list[tuple[int, int, str, FloatArray]] = field(default_factory=list)
    scoring: Mapping[str, Any] = field(default_factory=dict)
    contacts_known: int = 0
    contacts_unknown: int = 0

    @property
    def unresolved(self) -> list[Event]:
        """Integrity events the run ended with unresolved."""
        return self.log.unresolved

    def to_dict(self) -> dict[str, Any]:
        """Return the ``result.json`` content (all but ``timings`` is reproducible)."""
        from tetherswarm.planning.serialize import plan_to_dict

        return {
            "scenario": self.scenario,
            "strategy": self.strategy,
            "seed": self.seed,
            "estimator": self.estimator,
            "backend": self.backend,
            "p_m": self.p_m if np.isfinite(self.p_m) else None,
            "aborted": self.aborted,
            "integrity": {
                "clean": not any(e.kind in INTEGRITY_EVENTS for e in self.events),
                "unresolved": [e.to_dict() for e in self.unresolved],
                "abandoned": [self.roster.name(m) for m in self.log.abandoned],
                **dict(self.scoring),
            },
            "sensors_used": self.sensors_used,
            "contacts": {"known": self.contacts_known, "unknown": self.contacts_unknown},
            "n_robots": self.roster.n_robots,
            "n_sensors": self.roster.n_sensors,
            "configurations": [c.to_dict() for c in self.configurations],
            "events": [e.to_dict() for e in self.events],
            "faults": [
                {"configuration": i, "member": m, "kind": k} for i, m, k in self.faults
            ],
            "timings": dict(self.timings),
            "plan": plan_to_dict(self.plan) if self.plan is not None else None,
            "replans": [
                {
                    "remedy": r.remedy,
                    "safety_factor": r.safety_factor,
                    "summary": r.describe(),
                    "plan": plan_to_dict(r.plan),
                }
                for r in self.replans
            ],
        }


class _FaultInjector:
    """Makes members fail when their configuration is announced (experiment layer).

    A :class:`~tetherswarm.interface.observer.RunObserver`: scheduled events fail their
    member when the controller announces the first command of their configuration; with a
    failure rate, each live sensor fails then with that probability. The commands themselves
    are not looked at.
    """

    def __init__(
        self,
        sim: Backend,
        scheduled: Mapping[int, list[int]],
        rate: float,
        rng: np.random.Generator,
    ) -> None:
        self._sim = sim
        self._scheduled = scheduled
        self._rate = rate
        self._rng = rng
        self._seen: set[int] = set()
        self.injected: list[tuple[int, str]] = []

    def announce(self, tags: Tags) -> None:
        i = tags.configuration
        if i >= 1 and i not in self._seen:
            self._seen.add(i)
            roster = self._sim.roster
            fail = list(self._scheduled.get(i, []))
            if self._rate > 0.0:
                alive = self._sim.truth_alive()
                draw = self._rng.random(roster.n_sensors) < self._rate
                fail += [
                    int(m) for m, d in zip(roster.sensors, draw, strict=True) if d and alive[m]
                ]
            for m in sorted(set(fail)):
                self._sim.fail_member(m)
                self.injected.append((i, roster.name(m)))


class _Progress:
    """Reports the stage and configuration of every announced command (a RunObserver)."""

    def __init__(self, report: Callable[[str, int], None]) -> None:
        self._report = report

    def announce(self, tags: Tags) -> None:
        self._report(tags.stage, tags.configuration)


@dataclass
class _Score:
    """Truth read at the checkpoints of one configuration."""

    e_m_steps: list[float] = field(default_factory=list)
    e_m_hat: float | None = None
    e_l: float = float("nan")
    p_GR_est: FloatArray | None = None
    X_final: FloatArray | None = None
    tether_connected: bool | None = None
    intermediate_connected: bool | None = None


def _contact_counts(sim: Any, world: World) -> dict[tuple[int, bool], int]:
    """Contacts per (configuration, obstacle known on the scenario's map) from the simulator.

    A contact touching known and unknown obstacles at once counts as known. Simulators
    without a contact log (other backends) count none.
    """
    out: dict[tuple[int, bool], int] = {}
    for c in getattr(getattr(sim, "log", None), "contacts", ()):
        known = any(world.obstacles[j].known for j in c.obstacles) or not c.obstacles
        out[(c.configuration, known)] = out.get((c.configuration, known), 0) + 1
    return out


def run_scenario(
    setup: Setup,
    *,
    strategy: str = "tether",
    estimator: str | None = None,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
    backend: str = "sim",
    record_frames: bool = False,
    plan: Plan | None = None,
    replanning: bool = True,
    replan_params: ReplanParams | None = None,
    inchworm: InchwormParams | None = None,
    progress: Callable[[str, int], None] | None = None,
) -> RunResult:
    """Run one strategy on ``setup`` and score it against the truth.

    Parameters
    ----------
    setup : Setup
    strategy : str
        A registered strategy (:mod:`tetherswarm.registry`, kind ``"strategy"``): ``"tether"``,
        ``"open-loop"``, ``"static"``, ``"inchworm"`` or one registered by other code.
    estimator : str, optional
        A registered estimator (:mod:`tetherswarm.registry`): overrides the set-up's
        localization method.
    seed : int, optional
        Seed of the simulator's noise when ``rng`` is not given (default: the scenario seed).
    rng : numpy.random.Generator, optional
        The trial's stream (Monte Carlo runners pass spawned children).
    backend : str
        A registered backend: ``"sim"`` (ours) or ``"irsim"`` (``tetherswarm.adapters.irsim``,
        imported lazily by the registry).
    record_frames : bool
        Keep the true poses at every motion sample (animations).
    plan : Plan, optional
        A plan to execute instead of planning (tether strategy).
    replanning : bool
        Re-plan online (paper IV.C, :class:`~tetherswarm.control.replanning.TetherReplanner`)
        on revealed obstacles, lost sensors and failed connectivity switches (tether
        strategy). False: the events are only recorded (the baseline of the ``faults`` study).
    replan_params : ReplanParams, optional
    inchworm : InchwormParams, optional
        Settings of the ``"inchworm"`` strategy (default: the set-up's ``controller.inchworm``);
        it runs with the robots only (no mobile sensors) and never uses the home base or
        landmarks.
    progress : callable, optional
        Called as ``progress(stage, configuration)``: ``("planning", 0)`` before planning,
        then with the stage and configuration the controller announces for every command.

    Scenario events are injected here, in the experiment layer: ``sensor_failure`` (and the
    random ``faults.sensor_failure_rate``) through the simulator's ``fail_member`` when the
    controller announces the first command of the event's configuration; ``switch_failure``
    through :class:`~tetherswarm.experiments.injectors.SwitchFailure`. The controller's
    announcements (:mod:`tetherswarm.interface.observer`) reach the backend only as labels of
    its log, through a :class:`~tetherswarm.experiments.recording.RunRecorder`, which also
    scores the connectivity fractions from the true poses and the announced chains.

    Raises
    ------
    InfeasibleError
        The tether planner found no feasible plan.
    RunAborted
        The run could not continue; ``exc.partial`` is the :class:`RunResult` of what was
        done (the configurations completed before, all events).
    ValueError
        Unknown strategy, estimator or backend.
    """
    if strategy not in registry.names("strategy"):
        raise ValueError(registry.must_be("strategy", "strategy", strategy))
    if backend not in registry.names("backend"):
        raise ValueError(registry.must_be("backend", "backend", backend))
    if estimator is not None and estimator not in registry.names("estimator"):
        raise ValueError(registry.must_be("estimator", "estimator", estimator))
    t_start = time.perf_counter()
    controller = setup.controller
    if estimator is not None:
        controller = replace(controller, localizer=replace(controller.localizer, method=estimator))
    spec: Strategy = registry.make("strategy", strategy)
    if rng is None:
        seed = setup.seed if seed is None else seed
        rng = np.random.default_rng(seed)
    sim_rng, fault_rng = rng.spawn(2)
    configurations = setup.configurations

    t0 = time.perf_counter()
    if progress is not None:
        progress("planning", 0)
    known = setup.world.known()
    if spec.plans and plan is None:
        plan = plan_tethers(known, configurations, setup.planner)
    t_plan = time.perf_counter() - t0

    task = Task(configurations=configurations, world=known, roster=setup.roster,
                motion=setup.motion, sensing=setup.sensing, planner=setup.planner,
                controller=controller,
                inchworm=inchworm if inchworm is not None else setup.inchworm,
                plan=plan if spec.plans else None)  # fmt: skip
    roster = spec.team(task)
    X0 = initial_poses(configurations[0], roster)
    swarm_class = registry.make("backend", backend)  # adapters are imported only here, lazily
    sim: Backend = swarm_class(setup.world, roster, X0, motion=setup.motion,
                               sensing=setup.sensing, rng=sim_rng,
                               record_frames=record_frames)  # fmt: skip
    io: SwarmIO = sim
    listeners: list[RunObserver] = []  # told the controller's announcements (RunRecorder)
    injector: _FaultInjector | None = None
    scheduled: dict[int, list[int]] = {}
    for ev in setup.events:
        k = int(ev.member[1:]) - 1
        if ev.kind == "sensor_failure" and 0 <= k < roster.n_sensors:
            scheduled.setdefault(ev.configuration, []).append(roster.sensor_member(k))
    if scheduled or setup.faults.sensor_failure_rate > 0.0:
        injector = _FaultInjector(sim, scheduled, setup.faults.sensor_failure_rate, fault_rng)
        listeners.append(injector)
    slips: list[Any] = []
    if spec.plans and plan is not None:
        for ev in setup.events:
            k = int(ev.member[1:]) - 1
            if ev.kind == "switch_failure" and 0 <= k < roster.n_sensors:
                slip = SwitchFailure(io, sim, plan, configuration=ev.configuration,
                                     member=roster.sensor_member(k))  # fmt: skip
                slips.append(slip)
                listeners.append(slip)
                io = slip

    if progress is not None:
        listeners.append(_Progress(progress))
    recorder = RunRecorder(sim, listeners)

    robots = roster.robots
    scores: dict[int, _Score] = {}
    estimates: list[tuple[int, int, str, FloatArray]] = []

    def on_checkpoint(cp: Checkpoint) -> None:
        if record_frames and cp.stage != "tether":
            estimates.append((len(sim.log.frames) - 1, cp.configuration, cp.stage,
                              np.array(cp.X_GR_est, dtype=float)))  # fmt: skip
        X = sim.truth_X_GM()
        s = scores.setdefault(cp.configuration, _Score())
        if cp.stage == "tether":
            held = (
                bool(sim.chain_holds(cp.chain, cp.connectivity_point))
                if cp.chain and cp.connectivity_point is not None
                else None
            )
            if cp.tether_kind == "intermediate":
                s.intermediate_connected = held
            else:
                s.tether_connected = held
            return
        if cp.step == 0:
            s.e_m_steps = []
        s.e_m_steps.append(motion_error(X[robots, :2], configurations[cp.configuration].p_GR))
        s.e_m_hat = cp.e_m_hat
        s.e_l = localization_error(X[robots, :2], cp.X_GR_est[:, :2])
        s.p_GR_est = np.asarray(cp.X_GR_est[:, :2], dtype=float).copy()
        s.X_final = X

    t0 = time.perf_counter()
    replanner: TetherReplanner | None = None
    aborted: RunAborted | None = None
    if spec.plans and plan is not None and replanning:
        replanner = TetherReplanner(plan, replan_params or ReplanParams())
    try:
        log = spec.drive(io, replace(task, replan=replanner), on_checkpoint=on_checkpoint,
                         observer=recorder)
    except RunAborted as exc:
        aborted = exc
        log = exc.partial if isinstance(exc.partial, RunLog) else RunLog(strategy)
    t_run = time.perf_counter() - t0

    contacts = _contact_counts(sim, setup.world)
    results = []
    X_prev = X0
    e_final, travel = [], []
    for i in range(1, len(configurations)):
        if aborted is not None and (i not in scores or scores[i].X_final is None):
            break  # C_i was not completed
        s = scores[i]
        assert s.X_final is not None and s.p_GR_est is not None
        rec = log.configuration(i)
        m_i = mean_travel(X_prev[robots, :2], s.X_final[robots, :2])
        e_final.append(s.e_m_steps[-1])
        travel.append(m_i)
        inter = [p for p in rec.placements if p.tether_kind == "intermediate"]
        frac = recorder.connectivity_fraction(i, ("initial", "correction"))
        switch_frac = recorder.connectivity_fraction(i, ("tether",))
        results.append(
            ConfigurationResult(
                index=i,
                connectivity_point=rec.connectivity_point,
                e_m_initial=s.e_m_steps[0],
                e_m_final=s.e_m_steps[-1],
                e_m_hat_final=s.e_m_hat,
                e_l=s.e_l,
                corrections=rec.corrections,
                connectivity_fraction=frac,
                switch_connectivity_fraction=switch_frac,
                tether_connected=s.tether_connected,
                e_m_steps=tuple(s.e_m_steps),
                mean_travel=m_i,
                chain=rec.chain,
                intermediate_connectivity_point=inter[-1].connectivity_point if inter else None,
                intermediate_chain=inter[-1].chain if inter else (),
                intermediate_connected=s.intermediate_connected,
                sensor_corrections=sum(p.corrected for p in rec.placements),
                guarded_drops=sum(p.guarded for p in rec.placements),
                p_GR_des=configurations[i].p_GR,
                p_GR_true=s.X_final[robots, :2].copy(),
                p_GR_est=s.p_GR_est,
                p_GS_true=s.X_final[roster.sensors, :2].copy(),
                bound95=np.asarray(rec.bound95, dtype=float),
                integrity=dict(rec.integrity),
                contacts_known=contacts.get((i, True), 0),
                contacts_unknown=contacts.get((i, False), 0),
            )
        )
        X_prev = s.X_final
    timings = {"planning": t_plan, **log.timings, "run": t_run,
               "total": time.perf_counter() - t_start}  # fmt: skip
    faults = [(i, name, "sensor_failure") for i, name in (injector.injected if injector else [])]
    faults += [(i, name, "switch_failure") for w in slips for i, name, _ in w.fired]
    result = RunResult(
        scenario=setup.name,
        strategy=strategy,
        seed=seed,
        estimator=controller.localizer.method if spec.localizes else None,
        backend=backend,
        p_m=motion_performance(e_final, travel) if e_final else float("nan"),
        configurations=tuple(results),
        sensors_used=log.sensors_used,
        events=tuple(log.events),
        faults=tuple(sorted(faults)),
        timings=timings,
        plan=plan,
        log=log,
        world=setup.world,
        roster=roster,
        frames=list(sim.log.frames) if record_frames else [],
        aborted=str(aborted) if aborted is not None else None,
        replans=tuple(replanner.replans) if replanner is not None else (),
        scoring=integrity_scores(results, log.events),
        contacts_known=sum(n for (_, known), n in contacts.items() if known),
        contacts_unknown=sum(n for (_, known), n in contacts.items() if not known),
        estimates=estimates,
    )
    if aborted is not None:
        aborted.partial = result
        raise aborted
    return result


#: A robot this far from its goal [mm] at the end of a configuration, with no event naming
#: it, is a silent failure; an event whose members are all nearer than FALSE_ALARM_ERROR
#: is a false alarm.
SILENT_ERROR = 30.0
FALSE_ALARM_ERROR = 10.0


def integrity_scores(
    configurations: Sequence[ConfigurationResult], events: Sequence[Event]
) -> dict[str, Any]:
    """Score the run's integrity against the truth (experiment layer only).

    Per robot and configuration the *true error* is its distance from its desired position
    at the end of the configuration (the motion error of that robot) and the *estimate
    error* its distance from its believed position.

    - ``silent_failures``: robot-configurations whose true error exceeds
      :data:`SILENT_ERROR` with no event naming the robot at that configuration and none
      from an earlier one still unresolved;
    - ``false_alarms``: integrity events (:data:`~tetherswarm.control.log.INTEGRITY_EVENTS`)
      at a configuration where every robot named has a true error below
      :data:`FALSE_ALARM_ERROR` (events naming only sensors count when every robot is);
    - ``coverage``: share of robot-configurations whose estimate error lies within the 95 %
      bound; ``sharpness``: mean bound over the RMS estimate error.
    """
    silent: list[dict[str, Any]] = []
    alarms = 0
    inside: list[bool] = []
    bounds: list[float] = []
    errs: list[float] = []
    configs = {c.index: c for c in configurations}
    for c in configurations:
        true = np.hypot(*(c.p_GR_true - c.p_GR_des).T)
        est = np.hypot(*(c.p_GR_true - c.p_GR_est).T)
        named: set[int] = set()
        for e in events:
            here = e.configuration == c.index
            earlier_open = (
                e.configuration < c.index and e.kind in INTEGRITY_EVENTS and e.recovered is False
            )
            if here or earlier_open:
                named.update(e.members)
        for k, err in enumerate(true.tolist()):
            if err > SILENT_ERROR and (k + 1) not in named:
                silent.append({"configuration": c.index, "robot": k + 1, "error": err})
        if len(c.bound95) == len(est):
            inside.extend((est <= c.bound95).tolist())
            bounds.extend(c.bound95.tolist())
            errs.extend(est.tolist())
    for e in events:
        if e.kind not in INTEGRITY_EVENTS or e.configuration not in configs:
            continue
        c = configs[e.configuration]
        true = np.hypot(*(c.p_GR_true - c.p_GR_des).T)
        robots = [m for m in e.members if 1 <= m <= len(true)]
        errors = true[np.array(robots, dtype=int) - 1] if robots else true
        if np.all(errors < FALSE_ALARM_ERROR):
            alarms += 1
    rms = float(np.sqrt(np.mean(np.square(errs)))) if errs else float("nan")
    return {
        "silent_failures": len(silent),
        "silent": silent,
        "false_alarms": alarms,
        "coverage": float(np.mean(inside)) if inside else None,
        "sharpness": float(np.mean(bounds) / rms) if errs and rms > 0 else None,
        "robot_configurations": len(inside),
    }
