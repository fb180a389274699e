"""The scenario schema: field types, one model per section, and the :class:`Scenario`."""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Sequence
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import (
    AllowInfNan,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
    PrivateAttr,
    Strict,
    field_validator,
    model_validator,
)
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import CoreSchema, PydanticCustomError, core_schema

from tetherswarm import registry
from tetherswarm.control.inchworm import InchwormParams
from tetherswarm.control.params import ControllerParams
from tetherswarm.estimation.integrity import IntegrityParams
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.experiments.scenario.build import (
    FaultEvent,
    FaultRates,
    Setup,
    draw_configurations,
)
from tetherswarm.experiments.scenario.messages import _num, _pt, _show
from tetherswarm.interface.swarm_io import Roster
from tetherswarm.models.motion import MotionModel, MotionNoise
from tetherswarm.models.sensing import SensingModel
from tetherswarm.planning.types import PlannerParams
from tetherswarm.world import Landmark, Obstacle, World

_MOTION = MotionNoise()
_SENSING = SensingModel()
_CONTROLLER = ControllerParams()
_LOCALIZER = LocalizerParams()
_PLANNER = PlannerParams()
_INCHWORM = InchwormParams()
_INTEGRITY = IntegrityParams()


# --------------------------------------------------------------------------------------------
# Field types


def _n_numbers(n: int, shape: str) -> Any:
    """Before-validator: a list of exactly ``n`` items, with a readable message otherwise."""

    def check(value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) != n:
            raise PydanticCustomError(
                "scenario", "expected {shape}, got {k} numbers", {"shape": shape, "k": len(value)}
            )
        return value

    return BeforeValidator(check)


#: Largest magnitude of any number in a scenario (1000 km in mm): keeps geometry overflow-free.
MAX_MAGNITUDE = 1e9

#: Longest name (scenario, obstacle), landmark id and text field [characters].
MAX_NAME = 200
MAX_DESCRIPTION = 10_000
#: Largest seed (as the command line's ``--seed``).
MAX_SEED = 2**63 - 1
#: Most robots, sensors and desired configurations of one scenario.
MAX_ROBOTS = 10_000
MAX_SENSORS = 10_000
MAX_CONFIGURATIONS = 10_000
#: Most landmarks: the connectivity search weighs every landmark for every configuration
#: (1,000 landmarks: 14 s of planning for three configurations here).
MAX_LANDMARKS = 1_000
#: Most obstacle vertices, over all obstacles: the visibility graph grows with their square
#: (one 1,024-vertex obstacle: 27 s of planning for three configurations here).
MAX_OBSTACLE_VERTICES = 1_000

Finite = Annotated[float, Strict(), AllowInfNan(False), Field(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Str = Annotated[str, Strict()]
Name = Annotated[str, Strict(), Field(max_length=MAX_NAME)]
Seed = Annotated[int, Strict(), Field(ge=0, le=MAX_SEED)]
Point = Annotated[tuple[Finite, Finite], _n_numbers(2, "[x, y]")]
Bounds = Annotated[tuple[Finite, Finite, Finite, Finite], _n_numbers(4, "[xmin, ymin, xmax, ymax]")]


class Registered:
    """Field metadata: the value is a name registered as ``kind`` (:mod:`tetherswarm.registry`).

    ``Annotated[str, Registered("estimator")]`` acts as the literal of the registered names,
    asked of the registry when a file is read and when the JSON Schema is made, so a name
    registered after this module was imported is accepted and listed. A refusal reads as a
    literal's: ``must be 'joint' or 'paper', got 'kalman'``.
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind

    def check(self, value: Any) -> Any:
        """Return ``value`` if it is a registered name; raise a literal error otherwise."""
        names = registry.names(self.kind)
        if isinstance(value, str) and value in names:
            return value
        quoted = [repr(n) for n in names]
        expected = " or ".join([", ".join(quoted[:-1]), quoted[-1]] if len(quoted) > 1 else quoted)
        raise PydanticCustomError(
            "literal_error", "Input should be {expected}", {"expected": expected}
        )

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> CoreSchema:
        return core_schema.no_info_before_validator_function(self.check, handler(source))

    def __get_pydantic_json_schema__(
        self, schema: CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        return {"enum": list(registry.names(self.kind)), "type": "string"}


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


# --------------------------------------------------------------------------------------------
# Sections


class LandmarkSpec(_Spec):
    """A landmark ``{id, position, variance_scale}`` (:class:`tetherswarm.world.Landmark`)."""

    id: Annotated[Name, Field(min_length=1)]
    position: Point
    #: Scale of the landmark's measurement variances: within three decades of the sensors'.
    variance_scale: Annotated[Finite, Field(ge=1e-3, le=1e3)] = 1.0


class ObstacleSpec(_Spec):
    """A polygonal obstacle (:class:`tetherswarm.world.Obstacle`)."""

    vertices: Annotated[tuple[Point, ...], Field(min_length=3, max_length=MAX_OBSTACLE_VERTICES)]
    known: Bool = True
    name: Name = ""


class WorldSpec(_Spec):
    """``world``: bounds [mm], landmarks and obstacles (:class:`tetherswarm.world.World`)."""

    bounds: Bounds
    landmarks: Annotated[tuple[LandmarkSpec, ...], Field(max_length=MAX_LANDMARKS)] = ()
    obstacles: Annotated[tuple[ObstacleSpec, ...], Field(max_length=MAX_OBSTACLE_VERTICES)] = ()

    @model_validator(mode="after")
    def _vertex_budget(self) -> WorldSpec:
        total = sum(len(o.vertices) for o in self.obstacles)
        if total > MAX_OBSTACLE_VERTICES:
            raise PydanticCustomError(
                "scenario",
                "obstacles: {total} vertices in all, more than the limit of {limit} "
                "(MAX_OBSTACLE_VERTICES: planning time grows with their square)",
                {"total": total, "limit": MAX_OBSTACLE_VERTICES},
            )
        return self

    def build(self) -> World:
        """Build the validated :class:`World` (raises :class:`WorldError` if invalid)."""
        return World.create(
            self.bounds,
            landmarks=tuple(
                Landmark(lm.id, np.array(lm.position, dtype=float), lm.variance_scale)
                for lm in self.landmarks
            ),
            obstacles=tuple(
                Obstacle(np.array(o.vertices, dtype=float), o.known, o.name) for o in self.obstacles
            ),
        )


class SwarmSpec(_Spec):
    """``swarm``: number of robots, the random-topology parameters and the body radius [mm].

    ``body_radius``: every member's body is a disc of this radius; routed moves keep it from
    the known obstacles, and robots of a configuration must stand at least this far from every
    obstacle. 0 (the default): members are points.
    """

    n_robots: Annotated[Int, Field(ge=1, le=MAX_ROBOTS)] = 10
    topology_radius: Annotated[Finite, Field(ge=1.0)] = 75.0
    min_spacing: Annotated[Finite, Field(ge=0.0)] = 25.0
    body_radius: Annotated[Finite, Field(ge=0.0, le=1000.0)] = _CONTROLLER.body_radius

    @model_validator(mode="after")
    def _spacing_fits(self) -> SwarmSpec:
        if self.min_spacing > 2.0 * self.topology_radius:
            raise PydanticCustomError(
                "scenario",
                "min_spacing: must be <= 2 * topology_radius ({limit}), got {got}",
                {"limit": _num(2.0 * self.topology_radius), "got": _num(self.min_spacing)},
            )
        return self


class ConfigurationSpec(_Spec):
    """One desired configuration: centroid [mm], heading [deg], optional topology ``p_CR``."""

    centroid: Point
    theta_deg: Finite = 0.0
    robots: tuple[Point, ...] | None = None


class GeneratorSpec(_Spec):
    """``path.generator``: a random PTP path (:func:`~tetherswarm.models.swarm.random_ptp_path`)."""

    kind: Literal["random"] = "random"
    n_configurations: Annotated[Int, Field(ge=1, le=MAX_CONFIGURATIONS)] = 5
    step_min: Annotated[Finite, Field(ge=1.0)] = 200.0
    step_max: Annotated[Finite, Field(ge=1.0)] = 300.0
    bound_radius: Annotated[Finite, Field(ge=1.0)] = 600.0
    start: Point = (0.0, 0.0)

    @model_validator(mode="after")
    def _feasible(self) -> GeneratorSpec:
        if self.step_max < self.step_min:
            raise PydanticCustomError(
                "scenario",
                "step_max: must be >= step_min ({limit}), got {got}",
                {"limit": _num(self.step_min), "got": _num(self.step_max)},
            )
        if self.bound_radius < self.step_max:
            # From any point of the disc a step of step_max can land back inside it.
            raise PydanticCustomError(
                "scenario",
                "bound_radius: must be >= step_max ({limit}), got {got}",
                {"limit": _num(self.step_max), "got": _num(self.bound_radius)},
            )
        if math.hypot(*self.start) > self.bound_radius:
            raise PydanticCustomError(
                "scenario",
                "start: must lie within bound_radius ({limit}) of the origin, got {got}",
                {"limit": _num(self.bound_radius), "got": _pt(self.start)},
            )
        return self


class PathSpec(_Spec):
    """``path``: explicit ``configurations`` (C_0 first) or a ``generator``, exactly one."""

    configurations: (
        Annotated[tuple[ConfigurationSpec, ...], Field(max_length=MAX_CONFIGURATIONS + 1)] | None
    ) = None
    generator: GeneratorSpec | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> PathSpec:
        if self.configurations is not None and self.generator is not None:
            raise PydanticCustomError(
                "scenario", "give either 'configurations' or 'generator', not both"
            )
        if self.configurations is None and self.generator is None:
            raise PydanticCustomError("scenario", "needs 'configurations' or 'generator'")
        if self.configurations is not None and len(self.configurations) < 2:
            raise PydanticCustomError(
                "scenario",
                "configurations: needs at least 2 items (C_0, the start, and C_1), got {k}",
                {"k": len(self.configurations)},
            )
        return self

    @property
    def n_configurations(self) -> int:
        """``n_c``: desired configurations after the start ``C_0``."""
        if self.generator is not None:
            return self.generator.n_configurations
        assert self.configurations is not None
        return len(self.configurations) - 1


class SensorsSpec(_Spec):
    """``sensors``: mobile sensors available to form tethers."""

    n_sensors: Annotated[Int, Field(ge=0, le=MAX_SENSORS)] = _PLANNER.n_sensors


class MotionNoiseSpec(_Spec):
    """``noise.motion`` (:class:`~tetherswarm.models.motion.MotionNoise`), degrees at the edge."""

    # Physical sense: a turn error at most the turn itself, a distance error at most the
    # distance, at most 45 degrees of error on any command and half a turn of drift per metre.
    k_turn: Annotated[Finite, Field(ge=0.0, le=1.0)] = _MOTION.k_turn
    sigma_turn0_deg: Annotated[Finite, Field(ge=0.0, le=45.0)] = float(
        np.rad2deg(_MOTION.sigma_turn0)
    )
    k_dist: Annotated[Finite, Field(ge=0.0, le=1.0)] = _MOTION.k_dist
    k_drift_deg_per_m: Annotated[Finite, Field(ge=0.0, le=180.0)] = round(
        float(np.rad2deg(_MOTION.k_drift)) * 1000.0, 9
    )

    def build(self) -> MotionNoise:
        """Build the :class:`MotionNoise`; fields not set in the file keep its exact defaults."""
        kw: dict[str, float] = {}
        if "k_turn" in self.model_fields_set:
            kw["k_turn"] = self.k_turn
        if "sigma_turn0_deg" in self.model_fields_set:
            kw["sigma_turn0"] = float(np.deg2rad(self.sigma_turn0_deg))
        if "k_dist" in self.model_fields_set:
            kw["k_dist"] = self.k_dist
        if "k_drift_deg_per_m" in self.model_fields_set:
            kw["k_drift"] = float(np.deg2rad(self.k_drift_deg_per_m)) / 1000.0
        return MotionNoise(**kw)


class SensingSpec(_Spec):
    """``noise.sensing`` (:class:`~tetherswarm.models.sensing.SensingModel`)."""

    # Variances bounded away from 0 (the estimators weigh readings by their inverse) and
    # below a reading as uncertain as the range itself.
    sensing_range: Annotated[Finite, Field(ge=1.0)] = _SENSING.sensing_range
    var_distance: Annotated[Finite, Field(ge=1e-4, le=1e6)] = _SENSING.var_distance
    var_bearing_deg2: Annotated[Finite, Field(ge=1e-4, le=400.0)] = _SENSING.var_bearing_deg2
    dropout: Annotated[Finite, Field(ge=0.0, le=0.99)] = _SENSING.dropout
    outlier_fraction: Annotated[Finite, Field(ge=0.0, le=0.5)] = _SENSING.outlier_fraction
    outlier_scale: Annotated[Finite, Field(ge=1.0, le=1000.0)] = _SENSING.outlier_scale

    @model_validator(mode="after")
    def _reading_below_range(self) -> SensingSpec:
        if self.var_distance > self.sensing_range**2:
            raise PydanticCustomError(
                "scenario",
                "var_distance: must be <= sensing_range^2 ({limit}), got {got}",
                {"limit": _num(self.sensing_range**2), "got": _num(self.var_distance)},
            )
        return self

    def build(self) -> SensingModel:
        """Build the :class:`SensingModel`."""
        return SensingModel(**self.model_dump())


class NoiseSpec(_Spec):
    """``noise``: motion and sensing noise."""

    motion: MotionNoiseSpec = Field(default_factory=MotionNoiseSpec)
    sensing: SensingSpec = Field(default_factory=SensingSpec)


class InchwormSpec(_Spec):
    """``controller.inchworm`` (:class:`~tetherswarm.control.inchworm.InchwormParams`)."""

    selection: Literal["optimal", "alternate"] = _INCHWORM.selection
    anchor_fraction: Annotated[Finite, Field(gt=0.0, lt=1.0)] = _INCHWORM.anchor_fraction
    anchor_count: Annotated[Int, Field(ge=1, le=1_000_000)] | None = _INCHWORM.anchor_count
    max_step: Annotated[Finite, Field(gt=0.0)] = _INCHWORM.max_step
    reach: Annotated[Finite, Field(gt=0.0, le=1.0)] = _INCHWORM.reach
    max_phases: Annotated[Int, Field(ge=1, le=100_000)] = _INCHWORM.max_phases
    max_corrections: Annotated[Int, Field(ge=0, le=1000)] = _INCHWORM.max_corrections
    cycle: Bool = _INCHWORM.cycle
    face_first: Bool = _INCHWORM.face_first
    criterion: Literal["drift", "variance"] = _INCHWORM.criterion

    def build(self) -> InchwormParams:
        """Build the :class:`InchwormParams`."""
        return InchwormParams(
            selection=self.selection, anchor_fraction=self.anchor_fraction,
            anchor_count=self.anchor_count, max_step=self.max_step, reach=self.reach,
            max_phases=self.max_phases, max_corrections=self.max_corrections,
            cycle=self.cycle, face_first=self.face_first, criterion=self.criterion,
        )  # fmt: skip


class IntegritySpec(_Spec):
    """``controller.integrity`` (:class:`~tetherswarm.estimation.integrity.IntegrityParams`).

    The consistency test of every localization, its re-solve, and the tether strategy's
    lost-member checks (docs/INTEGRITY.md); ``enabled: false`` turns all of it off.
    """

    enabled: Bool = True
    alpha: Annotated[Finite, Field(gt=0.0, lt=1.0)] = _INTEGRITY.alpha
    tests_per_run: Annotated[Int, Field(ge=1, le=10**12)] = _INTEGRITY.tests_per_run
    gate: Annotated[Finite, Field(gt=0.0, le=1000.0)] = _INTEGRITY.gate
    resolve: Bool = _INTEGRITY.resolve
    lost_bound: Annotated[Finite, Field(gt=0.0)] = _INTEGRITY.lost_bound
    recovery_steps: Annotated[Int, Field(ge=0, le=1000)] = _INTEGRITY.recovery_steps
    goal_tolerance: Annotated[Finite, Field(gt=0.0)] = _INTEGRITY.goal_tolerance

    def build(self) -> IntegrityParams | None:
        """Build the :class:`IntegrityParams`, or None when not ``enabled``."""
        if not self.enabled:
            return None
        return IntegrityParams(
            alpha=self.alpha, tests_per_run=self.tests_per_run, gate=self.gate,
            resolve=self.resolve, lost_bound=self.lost_bound,
            recovery_steps=self.recovery_steps, goal_tolerance=self.goal_tolerance,
        )  # fmt: skip


class ControllerSpec(_Spec):
    """``controller`` (:class:`~tetherswarm.control.params.ControllerParams`)."""

    max_error: Annotated[Finite, Field(ge=0.0)] = _CONTROLLER.max_error
    max_corrections: Annotated[Int, Field(ge=0, le=1000)] = _CONTROLLER.max_corrections
    estimator: Annotated[str, Registered("estimator")] = _LOCALIZER.method
    robust: Bool = _LOCALIZER.robust
    sensor_feedback: Bool = _CONTROLLER.sensor_feedback
    max_sensor_corrections: Annotated[Int, Field(ge=0, le=1000)] = (
        _CONTROLLER.max_sensor_corrections
    )
    huber_threshold: Annotated[Finite, Field(ge=0.5, le=100.0)] = _LOCALIZER.huber_threshold
    prior_floor: Annotated[Finite, Field(ge=1e-3, le=1e4)] = _LOCALIZER.prior_floor
    max_iterations: Annotated[Int, Field(ge=1, le=10_000)] = _LOCALIZER.max_iterations
    inchworm: InchwormSpec = Field(default_factory=InchwormSpec)
    integrity: IntegritySpec = Field(default_factory=IntegritySpec)

    def build(self) -> ControllerParams:
        """Build the :class:`ControllerParams` with its :class:`LocalizerParams`."""
        localizer = LocalizerParams(
            method=self.estimator,
            robust=self.robust,
            huber_threshold=self.huber_threshold,
            prior_floor=self.prior_floor,
            max_iterations=self.max_iterations,
        )
        return ControllerParams(
            max_error=self.max_error,
            max_corrections=self.max_corrections,
            localizer=localizer,
            sensor_feedback=self.sensor_feedback,
            max_sensor_corrections=self.max_sensor_corrections,
            integrity=self.integrity.build(),
        )


class PlannerSpec(_Spec):
    """``planner`` (:class:`~tetherswarm.planning.types.PlannerParams` less range and sensors)."""

    # Nodes at most a tenth of the sensing range apart is already a tight chain.
    safety_factor: Annotated[Finite, Field(ge=1.0, le=10.0)] = _PLANNER.safety_factor
    clearance: Annotated[Finite, Field(ge=0.0, le=1e5)] = _PLANNER.clearance
    path_method: Literal["visibility", "rrtstar"] = _PLANNER.path_method
    connectivity_search: Literal["auto", "exhaustive", "tabu"] = _PLANNER.connectivity_search
    allocation: Literal["exact", "stagewise", "optimal", "optimal-full", "ga"] = _PLANNER.allocation
    delta_overrides: dict[Name, Annotated[Finite, Field(ge=1e-6, le=10.0)]] = Field(
        default_factory=dict
    )
    seed: Seed | None = None


class EventSpec(_Spec):
    """A scheduled fault: ``{kind: sensor_failure, configuration: i, member: "S3"}``.

    ``switch_failure``: the named sensor slips off its node of the intermediate tether of
    ``C_i`` (see :class:`tetherswarm.experiments.faults.SwitchFailure`).
    """

    kind: Literal["sensor_failure", "switch_failure"]
    configuration: Annotated[Int, Field(ge=1)]
    member: Str

    @field_validator("member")
    @classmethod
    def _sensor_name(cls, value: str) -> str:
        if not re.fullmatch(r"S[1-9][0-9]{0,4}", value):
            raise PydanticCustomError(
                "scenario", "must name a sensor like 'S3', got {got}", {"got": _show(value)}
            )
        return value


class FaultsSpec(_Spec):
    """``faults``: random fault rates."""

    sensor_failure_rate: Annotated[Finite, Field(ge=0.0, le=1.0)] = 0.0


class Scenario(_Spec):
    """A validated scenario file (frozen). Build its run set-up with :meth:`setup`."""

    name: Annotated[Name, Field(min_length=1)] = "scenario"
    description: Annotated[Str, Field(max_length=MAX_DESCRIPTION)] = ""
    seed: Seed = 0
    runs: Annotated[Int, Field(ge=1, le=10_000_000)] = 100
    world: WorldSpec
    swarm: SwarmSpec = Field(default_factory=SwarmSpec)
    path: PathSpec
    sensors: SensorsSpec = Field(default_factory=SensorsSpec)
    noise: NoiseSpec = Field(default_factory=NoiseSpec)
    controller: ControllerSpec = Field(default_factory=ControllerSpec)
    planner: PlannerSpec = Field(default_factory=PlannerSpec)
    events: tuple[EventSpec, ...] = ()
    faults: FaultsSpec = Field(default_factory=FaultsSpec)

    _source: str = PrivateAttr(default="<scenario>")

    @property
    def source(self) -> str:
        """Where the scenario was read from, as the user named it."""
        return self._source

    @property
    def n_configurations(self) -> int:
        """``n_c``: desired configurations after ``C_0``."""
        return self.path.n_configurations

    def planner_params(self) -> PlannerParams:
        """Build the :class:`PlannerParams` (range: ``noise.sensing``; count: ``sensors``)."""
        p = self.planner
        return PlannerParams(
            sensing_range=self.noise.sensing.sensing_range,
            safety_factor=p.safety_factor,
            n_sensors=self.sensors.n_sensors,
            clearance=p.clearance,
            path_method=p.path_method,
            connectivity_search=p.connectivity_search,
            allocation=p.allocation,
            delta_overrides=tuple(sorted(p.delta_overrides.items())),
            seed=self.seed if p.seed is None else p.seed,
        )

    def setup(self, *, rng: np.random.Generator | None = None) -> Setup:
        """Build the run set-up; random topologies and paths are drawn from ``rng``.

        Parameters
        ----------
        rng : numpy.random.Generator, optional
            Source of the random path and topologies; default ``default_rng(self.seed)``, so
            the same scenario always gives the same configurations.

        Raises
        ------
        ScenarioError
            No random topology or path clear of the obstacles could be drawn.
        """
        if rng is None:
            rng = np.random.default_rng(self.seed)
        world = self.world.build()
        configurations = draw_configurations(self, world, rng=rng)
        return Setup(
            name=self.name,
            seed=self.seed,
            world=world,
            configurations=configurations,
            roster=Roster(n_robots=self.swarm.n_robots, n_sensors=self.sensors.n_sensors),
            motion=MotionModel(self.noise.motion.build()),
            sensing=self.noise.sensing.build(),
            planner=self.planner_params(),
            controller=dataclasses.replace(
                self.controller.build(), body_radius=self.swarm.body_radius
            ),
            events=tuple(FaultEvent(e.kind, e.configuration, e.member) for e in self.events),
            faults=FaultRates(self.faults.sensor_failure_rate),
            inchworm=self.controller.inchworm.build(),
        )


# --------------------------------------------------------------------------------------------
# Navigating the schema


def _unwrap(t: Any) -> Any:
    """Strip ``Annotated`` and ``| None`` from a field annotation."""
    while True:
        origin = typing.get_origin(t)
        if origin is Annotated:
            t = typing.get_args(t)[0]
        elif origin in (Union, types.UnionType):
            args = [a for a in typing.get_args(t) if a is not type(None)]
            if len(args) != 1:
                return t
            t = args[0]
        else:
            return t


def _is_model(t: Any) -> bool:
    return isinstance(t, type) and issubclass(t, BaseModel)


def _model_at(loc: Sequence[Any]) -> type[BaseModel] | None:
    """Find the schema model at a location (``("path", "configurations", 2)`` ...)."""
    t: Any = Scenario
    for part in loc:
        t = _unwrap(t)
        if isinstance(part, str) and _is_model(t):
            if part not in t.model_fields:
                return None
            t = t.model_fields[part].annotation
        elif isinstance(part, int) and typing.get_origin(t) in (tuple, list):
            t = typing.get_args(t)[0]
        else:
            return None
    t = _unwrap(t)
    return t if _is_model(t) else None


def _annotation_at(loc: Sequence[Any]) -> Any:
    """Find the annotation of the schema field at ``loc`` (for overrides)."""
    t: Any = Scenario
    for part in loc:
        t = _unwrap(t)
        if isinstance(part, str) and _is_model(t) and part in t.model_fields:
            t = t.model_fields[part].annotation
        elif isinstance(part, int) and typing.get_origin(t) in (tuple, list):
            t = typing.get_args(t)[0]
        else:
            return None
    return t
