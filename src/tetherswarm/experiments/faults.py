"""Faults and re-planning (paper III.C, IV.C): the ``faults`` study and the forced switch failure.

``tetherswarm experiment faults`` runs, for each fault kind, the tether strategy *with* its
remedy and *without* it on the same seeded noise (common random numbers), and reports the
success rate and the corrected motion error (eq. 17):

=================  ========================  =============================================
kind               scenario                  with / without
=================  ========================  =============================================
``obstacle``       ``corridor_wall``         re-planning on / off (unknown wall cuts the
                                             straight tether)
``sensor_loss``    ``sensor_loss``           re-planning on / off (a scheduled sensor failure
                                             plus a random failure rate)
``switch_failure`` ``switch_failure``        re-planning (landmark search) on / off (a
                                             sensor slips off the new connectivity point)
``outliers``       ``outliers``              robust (Huber) estimator / plain least squares
                                             (5 % outliers, 10 % dropout)
=================  ========================  =============================================

A run *succeeds* when it reaches its last configuration (no :class:`RunAborted`) and the
corrected error of every configuration is at most :data:`SUCCESS_ERROR` (a quarter of the
sensing range). Faults are injected by the experiment layer only: scheduled and random sensor
failures through the simulator's ``fail_member`` (in
:func:`~tetherswarm.experiments.single_run.run_scenario`), switch failures through
:class:`SwitchFailure`, which moves a sensor's *true* pose; the controller learns of them only
from its robots' reports and readings.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tetherswarm.errors import TetherswarmError
from tetherswarm.experiments.monte_carlo import Prepared, Study, StudyOptions, fresh_generator
from tetherswarm.experiments.store import Row, StoredRow
from tetherswarm.experiments.studies import STUDIES, content_hash, register
from tetherswarm.interface.swarm_io import Commands, Executed, Measurements, Roster, SwarmIO
from tetherswarm.planning.types import Plan, Tether

FloatArray = NDArray[np.float64]

#: A run succeeds if every corrected error is at most this fraction of ``z_max`` [mm / mm].
SUCCESS_FRACTION = 0.25
#: ``SUCCESS_FRACTION * z_max`` for the default 200 mm range [mm].
SUCCESS_ERROR = SUCCESS_FRACTION * 200.0

#: Fault kind -> (built-in scenario, description).
FAULT_KINDS: dict[str, tuple[str, str]] = {
    "obstacle": ("corridor_wall", "unknown wall across the straight tether"),
    "sensor_loss": ("sensor_loss", "sensors fail (scheduled and at random)"),
    "switch_failure": ("switch_failure", "a sensor slips off the new connectivity point"),
    "outliers": ("outliers", "5 % outliers and 10 % dropout in the readings"),
}
#: Variant -> label: the remedy on, or off.
VARIANTS = ("with", "without")


# --- the forced switch failure -------------------------------------------------------------
class SwitchFailure:
    """A :class:`SwarmIO` in front of the simulator that makes a connectivity switch fail.

    When ``member`` (default: the sensor on the first node of the intermediate tether of
    ``configuration``) arrives at its node of that tether during the tether-motion stage
    (its *true* position within ``arrive_tolerance`` of the node), it slips: its true position
    jumps to ``offset`` from the node, in the direction from the connectivity point to the
    node rotated by ``angle``; its odometry reports nothing of it. Once per run. Experiment
    layer only: it reads and moves the truth through the simulator's ``displace_member``.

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
        sim: Any,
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

    @property
    def roster(self) -> Roster:
        """Member numbering."""
        return self._io.roster

    def execute(self, commands: Commands) -> Executed:
        """Execute, then make the sensor slip if it just reached its node."""
        executed = self._io.execute(commands)
        t = self.tether
        m = self.member
        if (
            t is None
            or m is None
            or self.fired
            or commands.stage != "tether"
            or commands.configuration != t.configuration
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


# --- the study ---------------------------------------------------------------------------------
def _variant_kwargs(kind: str, variant: str) -> dict[str, Any]:
    """``run_scenario`` keyword arguments of a kind's variant."""
    if kind == "outliers":
        return {"replanning": True, "robust": variant == "with"}
    return {"replanning": variant == "with"}


def run_variant(setup: Any, kind: str, variant: str, rng: np.random.Generator) -> Any:
    """Run the tether strategy on ``setup`` with or without the remedy of ``kind``.

    Returns the :class:`~tetherswarm.experiments.single_run.RunResult`, or the
    :class:`~tetherswarm.errors.RunAborted` / :class:`~tetherswarm.errors.InfeasibleError`
    that stopped it.
    """
    from tetherswarm.errors import InfeasibleError, RunAborted
    from tetherswarm.experiments.single_run import run_scenario

    kw = _variant_kwargs(kind, variant)
    robust = kw.pop("robust", None)
    if robust is not None:
        controller = setup.controller
        localizer = dataclasses.replace(controller.localizer, robust=robust)
        setup = dataclasses.replace(
            setup, controller=dataclasses.replace(controller, localizer=localizer)
        )
    try:
        return run_scenario(setup, strategy="tether", rng=rng, **kw)
    except (InfeasibleError, RunAborted) as exc:
        return exc


def _count(events: Sequence[Any], kind: str, recovered: bool | None = None) -> float:
    return float(
        sum(1 for e in events if e.kind == kind and (recovered is None or e.recovered == recovered))
    )


def score_rows(label: str, result: Any, *, success_error: float) -> list[Row]:
    """Per-configuration and per-run rows of one run (or of the error that stopped it).

    Per configuration: the corrected error ``e_m`` (eq. 17). Per run: ``success`` (reached
    the last configuration with every corrected error at most ``success_error``),
    ``aborted`` (:class:`~tetherswarm.errors.RunAborted`, or no plan at all), ``e_m_mean``
    and ``e_m_last`` of the completed configurations, the faults injected and the event
    counts (re-plans, failed switches and how they were recovered).
    """
    if isinstance(result, Exception):
        partial = getattr(result, "partial", None)
        run: dict[str, float | None] = {"success": 0.0, "aborted": 1.0}
        rows = []
        if partial is not None and hasattr(partial, "configurations"):
            rows = [Row(label, c.index, {"e_m": c.e_m_final}) for c in partial.configurations]
            run["faults_injected"] = float(len(partial.faults))
            run.update(_event_metrics(partial.events))
        return [*rows, Row(label, None, run)]
    rows = [Row(label, c.index, {"e_m": c.e_m_final}) for c in result.configurations]
    errors = [c.e_m_final for c in result.configurations]
    ok = bool(errors) and max(errors) <= success_error
    run = {
        "success": float(ok),
        "aborted": 0.0,
        "e_m_mean": float(np.mean(errors)) if errors else None,
        "e_m_last": errors[-1] if errors else None,
        "faults_injected": float(len(result.faults)),
        **_event_metrics(result.events),
    }
    return [*rows, Row(label, None, run)]


def _event_metrics(events: Sequence[Any]) -> dict[str, float | None]:
    return {
        "replans": _count(events, "replan"),
        "failed_switches": _count(events, "failed_switch"),
        "switch_recovered_by_correction": _count(events, "failed_switch", True),
        "switch_recovered_by_search": _count(events, "landmark_search", True),
        "switch_failed": _count(events, "switch_failed"),
    }


def trial_faults(index: int, ss: np.random.SeedSequence, settings: Mapping[str, Any]) -> list[Row]:
    """One trial: every fault kind, with and without its remedy, on common random numbers."""
    rows: list[Row] = []
    streams = ss.spawn(len(FAULT_KINDS))
    for (kind, _), kind_ss in zip(FAULT_KINDS.items(), streams, strict=True):
        if kind not in settings["kinds"]:
            continue
        scenario = settings["scenarios"][kind]
        path_ss, noise_ss = kind_ss.spawn(2)
        setup = scenario.setup(rng=np.random.default_rng(path_ss))
        success_error = SUCCESS_FRACTION * setup.sensing.sensing_range
        for variant in VARIANTS:
            result = run_variant(setup, kind, variant, fresh_generator(noise_ss))
            rows += score_rows(f"{kind}:{variant}", result, success_error=success_error)
    return rows


def _prepare(options: StudyOptions) -> Prepared:
    from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario

    if options.scenario is not None:
        raise TetherswarmError(
            "faults runs its own scenarios (corridor_wall, sensor_loss, switch_failure, "
            "outliers); --scenario is not supported, use --set to change all of them"
        )
    if options.estimator is not None and options.estimator not in ("paper", "joint"):
        raise TetherswarmError(f"--estimator: must be paper or joint, got {options.estimator!r}")
    overrides = tuple(options.overrides)
    if options.estimator is not None:
        overrides = (f"controller.estimator={options.estimator}", *overrides)
    scenarios = {
        kind: load_scenario(builtin_scenario_path(name), overrides)
        for kind, (name, _) in FAULT_KINDS.items()
    }
    runs = 20 if options.runs is None else int(options.runs)
    seed = 7 if options.seed is None else int(options.seed)
    content = {}
    for kind, sc in scenarios.items():
        d = sc.model_dump(mode="json")
        d.pop("runs", None)
        content[kind] = d
    kinds = list(FAULT_KINDS)
    settings = {"kinds": kinds, "success_fraction": SUCCESS_FRACTION}
    identity = {"scenario": "faults", "scenario_hash": content_hash(content), "settings": settings}
    return Prepared(runs, seed, identity, {**settings, "scenarios": scenarios})


def _extras(
    summary_rows: list[dict[str, Any]], stored: list[StoredRow], prepared: Prepared
) -> dict[str, Any]:
    """Compact comparison: per kind and variant, success rate and corrected error."""
    table: dict[str, dict[str, dict[str, Any]]] = {}
    for r in summary_rows:
        if r["configuration"] is not None or ":" not in r["strategy"]:
            continue
        kind, variant = r["strategy"].split(":", 1)
        if r["metric"] in (
            "success",
            "e_m_mean",
            "e_m_last",
            "aborted",
            "replans",
            "switch_recovered_by_correction",
            "switch_recovered_by_search",
        ):
            cell = table.setdefault(kind, {}).setdefault(variant, {})
            cell[r["metric"]] = {"mean": r["mean"], "ci99": r["ci99"], "n": r["n"]}
    return {"faults": table}


if "faults" not in STUDIES:
    register(
        Study(
            name="faults",
            title="Faults: success rate and corrected error with and without re-planning",
            trial=trial_faults,
            prepare=_prepare,
            extras=_extras,
            module=__name__,
        )
    )
