"""Scenario files: the YAML schema, its loader, and the set-up a scenario describes.

A scenario file is data (``yaml.safe_load`` only). Its sections map one-to-one onto the
library's parameter dataclasses; angles are in degrees at this edge only (fields ending in
``_deg``) and converted to radians here. Every problem found is reported at once, each with its
location in the file's own terms::

    bad.yaml: 2 errors
      swarm.n_robots: must be >= 1, got 0
      world.landmarks[0]: position [100.0, 0.0] lies inside an obstacle

Schema (defaults in brackets; ``[x, y]`` in mm)::

    name: str [file stem]            description: str [""]
    seed: int >= 0 [0]               runs: int >= 1 [100]
    world:                                                  (required)
      bounds: [xmin, ymin, xmax, ymax]                      (required)
      landmarks: [{id: "L1", position: [x, y], variance_scale: 1.0}]   [[]]
      obstacles: [{vertices: [[x, y], ...], known: true, name: ""}]     [[]]
    swarm: {n_robots: 10, topology_radius: 75.0, min_spacing: 25.0}
    path:                            (required: exactly one of configurations / generator)
      configurations:                # item 0 is C_0, the start; at least C_0 and C_1
        - {centroid: [x, y], theta_deg: 0.0, robots: [[x, y], ...] or absent (random)}
      generator: {kind: random, n_configurations: 5, step_min: 200.0, step_max: 300.0,
                  bound_radius: 600.0, start: [0, 0]}
    sensors: {n_sensors: 5}
    noise:
      motion: {k_turn, sigma_turn0_deg, k_dist, k_drift_deg_per_m}    [MotionNoise()]
      sensing: {sensing_range, var_distance, var_bearing_deg2, dropout,
                outlier_fraction, outlier_scale}                      [SensingModel()]
    controller: {max_error: 1.0, max_corrections: 5, estimator: paper|joint, robust: false,
                 sensor_feedback: true, max_sensor_corrections: 3, huber_threshold: 3.0,
                 prior_floor: 0.5, max_iterations: 50}
    planner: {safety_factor: 2.0, clearance: 10.0, path_method: visibility|rrtstar,
              connectivity_search: auto|exhaustive|tabu, allocation: exact|ga,
              delta_overrides: {L1: 0.01, ...}, seed: int [scenario seed]}
    events: [{kind: sensor_failure | switch_failure, configuration: i (1..n_c),
              member: "S3"}]                                                   [[]]
    faults: {sensor_failure_rate: 0.0}

``robots`` is the topology ``p_CR`` in the configuration frame C (eq. 16): it must have
``swarm.n_robots`` rows and be centred on C (within 1 mm; it is re-centred exactly). Without
it, a random topology is drawn at :meth:`Scenario.setup` time. The planner's ``sensing_range``
and ``n_sensors`` come from ``noise.sensing`` and ``sensors``.
"""

from __future__ import annotations

import copy
import difflib
import math
import os
import re
import types
import typing
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
import shapely
import yaml
from numpy.typing import NDArray
from pydantic import (
    AllowInfNan,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    Strict,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from tetherswarm.control.params import ControllerParams
from tetherswarm.errors import ScenarioError
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.geometry.se2 import transform_points
from tetherswarm.interface.swarm_io import Roster
from tetherswarm.models.motion import MotionModel, MotionNoise
from tetherswarm.models.sensing import SensingModel
from tetherswarm.models.swarm import SwarmConfiguration, random_ptp_path, random_topology
from tetherswarm.planning.types import PlannerParams
from tetherswarm.world import HOME_BASE_ID, Landmark, Obstacle, World, WorldError

__all__ = [
    "FaultEvent",
    "FaultRates",
    "Scenario",
    "ScenarioFileError",
    "Setup",
    "builtin_scenario_names",
    "builtin_scenario_path",
    "load_scenario",
    "scenario_from_data",
    "scenario_from_text",
]

FloatArray = NDArray[np.float64]

#: Largest scenario file read [bytes]; anything bigger is not a hand-written scenario.
MAX_FILE_BYTES = 10_000_000
#: Tolerance [mm] on the centring of an explicit topology before it is re-centred exactly.
CENTRING_TOLERANCE = 1.0
#: Draws of a random topology / path before giving up on one clear of obstacles.
MAX_DRAWS = 200

_MOTION = MotionNoise()
_SENSING = SensingModel()
_CONTROLLER = ControllerParams()
_LOCALIZER = LocalizerParams()
_PLANNER = PlannerParams()


class ScenarioFileError(ScenarioError):
    """A scenario that cannot be loaded, with every located error.

    Parameters
    ----------
    source : str
        The file name as the user gave it (or ``"<string>"``).
    errors : sequence of str
        ``"location: reason"`` lines, in the order found.
    """

    def __init__(self, source: str, errors: Sequence[str]) -> None:
        self.source = source
        self.errors = tuple(errors)
        if len(self.errors) == 1:
            message = f"{source}: {self.errors[0]}"
        else:
            lines = "\n".join(f"  {e}" for e in self.errors)
            message = f"{source}: {len(self.errors)} errors\n{lines}"
        super().__init__(message)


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

Finite = Annotated[float, Strict(), AllowInfNan(False), Field(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Str = Annotated[str, Strict()]
Point = Annotated[tuple[Finite, Finite], _n_numbers(2, "[x, y]")]
Bounds = Annotated[tuple[Finite, Finite, Finite, Finite], _n_numbers(4, "[xmin, ymin, xmax, ymax]")]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


# --------------------------------------------------------------------------------------------
# Sections


class LandmarkSpec(_Spec):
    """A landmark ``{id, position, variance_scale}`` (:class:`tetherswarm.world.Landmark`)."""

    id: Annotated[Str, Field(min_length=1)]
    position: Point
    variance_scale: Annotated[Finite, Field(gt=0.0)] = 1.0


class ObstacleSpec(_Spec):
    """A polygonal obstacle (:class:`tetherswarm.world.Obstacle`)."""

    vertices: Annotated[tuple[Point, ...], Field(min_length=3)]
    known: Bool = True
    name: Str = ""


class WorldSpec(_Spec):
    """``world``: bounds [mm], landmarks and obstacles (:class:`tetherswarm.world.World`)."""

    bounds: Bounds
    landmarks: tuple[LandmarkSpec, ...] = ()
    obstacles: tuple[ObstacleSpec, ...] = ()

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
    """``swarm``: number of robots and the random-topology parameters [mm]."""

    n_robots: Annotated[Int, Field(ge=1, le=10_000)] = 10
    topology_radius: Annotated[Finite, Field(gt=0.0)] = 75.0
    min_spacing: Annotated[Finite, Field(ge=0.0)] = 25.0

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
    n_configurations: Annotated[Int, Field(ge=1, le=10_000)] = 5
    step_min: Annotated[Finite, Field(gt=0.0)] = 200.0
    step_max: Annotated[Finite, Field(gt=0.0)] = 300.0
    bound_radius: Annotated[Finite, Field(gt=0.0)] = 600.0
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

    configurations: tuple[ConfigurationSpec, ...] | None = None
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

    n_sensors: Annotated[Int, Field(ge=0, le=10_000)] = _PLANNER.n_sensors


class MotionNoiseSpec(_Spec):
    """``noise.motion`` (:class:`~tetherswarm.models.motion.MotionNoise`), degrees at the edge."""

    k_turn: Annotated[Finite, Field(ge=0.0)] = _MOTION.k_turn
    sigma_turn0_deg: Annotated[Finite, Field(ge=0.0)] = float(np.rad2deg(_MOTION.sigma_turn0))
    k_dist: Annotated[Finite, Field(ge=0.0)] = _MOTION.k_dist
    k_drift_deg_per_m: Annotated[Finite, Field(ge=0.0)] = round(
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

    sensing_range: Annotated[Finite, Field(gt=0.0)] = _SENSING.sensing_range
    var_distance: Annotated[Finite, Field(ge=0.0)] = _SENSING.var_distance
    var_bearing_deg2: Annotated[Finite, Field(ge=0.0)] = _SENSING.var_bearing_deg2
    dropout: Annotated[Finite, Field(ge=0.0, lt=1.0)] = _SENSING.dropout
    outlier_fraction: Annotated[Finite, Field(ge=0.0, lt=1.0)] = _SENSING.outlier_fraction
    outlier_scale: Annotated[Finite, Field(gt=0.0)] = _SENSING.outlier_scale

    def build(self) -> SensingModel:
        """Build the :class:`SensingModel`."""
        return SensingModel(**self.model_dump())


class NoiseSpec(_Spec):
    """``noise``: motion and sensing noise."""

    motion: MotionNoiseSpec = Field(default_factory=MotionNoiseSpec)
    sensing: SensingSpec = Field(default_factory=SensingSpec)


class ControllerSpec(_Spec):
    """``controller`` (:class:`~tetherswarm.control.params.ControllerParams`)."""

    max_error: Annotated[Finite, Field(ge=0.0)] = _CONTROLLER.max_error
    max_corrections: Annotated[Int, Field(ge=0, le=1000)] = _CONTROLLER.max_corrections
    estimator: Literal["paper", "joint"] = _LOCALIZER.method
    robust: Bool = _LOCALIZER.robust
    sensor_feedback: Bool = _CONTROLLER.sensor_feedback
    max_sensor_corrections: Annotated[Int, Field(ge=0, le=1000)] = (
        _CONTROLLER.max_sensor_corrections
    )
    huber_threshold: Annotated[Finite, Field(gt=0.0)] = _LOCALIZER.huber_threshold
    prior_floor: Annotated[Finite, Field(ge=0.0)] = _LOCALIZER.prior_floor
    max_iterations: Annotated[Int, Field(ge=1, le=100_000)] = _LOCALIZER.max_iterations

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
        )


class PlannerSpec(_Spec):
    """``planner`` (:class:`~tetherswarm.planning.types.PlannerParams` less range and sensors)."""

    safety_factor: Annotated[Finite, Field(ge=1.0)] = _PLANNER.safety_factor
    clearance: Annotated[Finite, Field(ge=0.0)] = _PLANNER.clearance
    path_method: Literal["visibility", "rrtstar"] = _PLANNER.path_method
    connectivity_search: Literal["auto", "exhaustive", "tabu"] = _PLANNER.connectivity_search
    allocation: Literal["exact", "ga"] = _PLANNER.allocation
    delta_overrides: dict[Str, Annotated[Finite, Field(gt=0.0)]] = Field(default_factory=dict)
    seed: Annotated[Int, Field(ge=0)] | None = None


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
        if not re.fullmatch(r"S[1-9][0-9]*", value):
            raise PydanticCustomError(
                "scenario", "must name a sensor like 'S3', got {got}", {"got": _show(value)}
            )
        return value


class FaultsSpec(_Spec):
    """``faults``: random fault rates."""

    sensor_failure_rate: Annotated[Finite, Field(ge=0.0, le=1.0)] = 0.0


# --------------------------------------------------------------------------------------------
# The set-up


@dataclass(frozen=True)
class FaultEvent:
    """A scheduled fault.

    Parameters
    ----------
    kind : str
        ``"sensor_failure"`` (the sensor stops responding) or ``"switch_failure"`` (the
        sensor slips off its node of the intermediate tether of ``C_i``, out of range of the
        new connectivity point: :class:`tetherswarm.experiments.faults.SwitchFailure`).
    configuration : int
        The fault happens while the swarm serves ``C_i`` (``1 <= i <= n_c``).
    member : str
        ``"S3"``: the sensor concerned.
    """

    kind: str
    configuration: int
    member: str


@dataclass(frozen=True)
class FaultRates:
    """Random fault rates.

    Parameters
    ----------
    sensor_failure_rate : float
        Probability that a given mobile sensor fails during a given configuration.
    """

    sensor_failure_rate: float = 0.0


@dataclass(frozen=True, eq=False)
class Setup:
    """Everything a run needs, built from a :class:`Scenario`.

    Parameters
    ----------
    name, seed
        From the scenario.
    world : World
        The TRUE world including unknown obstacles; planners must use ``world.known()``.
    configurations : tuple of SwarmConfiguration
        ``C_0 .. C_{n_c}``; the swarm starts at ``C_0``.
    roster : Roster
    motion : MotionModel
    sensing : SensingModel
    planner : PlannerParams
        ``sensing_range`` from ``noise.sensing``, ``n_sensors`` from ``sensors``.
    controller : ControllerParams
    events : tuple of FaultEvent
    faults : FaultRates
    """

    name: str
    seed: int
    world: World
    configurations: tuple[SwarmConfiguration, ...]
    roster: Roster
    motion: MotionModel
    sensing: SensingModel
    planner: PlannerParams
    controller: ControllerParams
    events: tuple[FaultEvent, ...]
    faults: FaultRates


class Scenario(_Spec):
    """A validated scenario file (frozen). Build its run set-up with :meth:`setup`."""

    name: Annotated[Str, Field(min_length=1)] = "scenario"
    description: Str = ""
    seed: Annotated[Int, Field(ge=0)] = 0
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
        configurations = self._configurations(world, rng=rng)
        return Setup(
            name=self.name,
            seed=self.seed,
            world=world,
            configurations=configurations,
            roster=Roster(n_robots=self.swarm.n_robots, n_sensors=self.sensors.n_sensors),
            motion=MotionModel(self.noise.motion.build()),
            sensing=self.noise.sensing.build(),
            planner=self.planner_params(),
            controller=self.controller.build(),
            events=tuple(FaultEvent(e.kind, e.configuration, e.member) for e in self.events),
            faults=FaultRates(self.faults.sensor_failure_rate),
        )

    def _configurations(
        self, world: World, *, rng: np.random.Generator
    ) -> tuple[SwarmConfiguration, ...]:
        swarm = self.swarm
        z_max = self.noise.sensing.sensing_range
        gen = self.path.generator
        if gen is not None:
            for _ in range(MAX_DRAWS):
                path = random_ptp_path(
                    gen.n_configurations,
                    swarm.n_robots,
                    rng=rng,
                    step_min=gen.step_min,
                    step_max=gen.step_max,
                    bound_radius=gen.bound_radius,
                    start=gen.start,
                    topology_radius=swarm.topology_radius,
                    min_spacing=swarm.min_spacing,
                )
                if all(_placeable(world, c.p_GR, z_max) for c in path):
                    return tuple(path)
            raise ScenarioFileError(
                self.source,
                [f"path.generator: no random path clear of the obstacles in {MAX_DRAWS} draws"],
            )
        assert self.path.configurations is not None
        out = []
        for i, spec in enumerate(self.path.configurations):
            X_GC = np.array([*spec.centroid, np.deg2rad(spec.theta_deg)])
            if spec.robots is not None:
                p_CR = np.array(spec.robots, dtype=float)
                out.append(SwarmConfiguration(X_GC, p_CR - p_CR.mean(axis=0)))
                continue
            for _ in range(MAX_DRAWS):
                p_CR = random_topology(
                    swarm.n_robots,
                    rng=rng,
                    radius=swarm.topology_radius,
                    min_spacing=swarm.min_spacing,
                )
                if _placeable(world, transform_points(X_GC, p_CR), z_max):
                    break
            else:
                raise ScenarioFileError(
                    self.source,
                    [
                        f"path.configurations[{i}]: no random topology clear of the obstacles "
                        f"and inside world.bounds in {MAX_DRAWS} draws"
                    ],
                )
            out.append(SwarmConfiguration(X_GC, p_CR))
        return tuple(out)


def _placeable(world: World, p_GR: FloatArray, sensing_range: float) -> bool:
    """Robots inside the bounds, outside every obstacle, and connected within range."""
    xmin, ymin, xmax, ymax = world.bounds
    inside = (
        (p_GR[:, 0] >= xmin) & (p_GR[:, 0] <= xmax) & (p_GR[:, 1] >= ymin) & (p_GR[:, 1] <= ymax)
    )
    if not inside.all():
        return False
    if world.region(known_only=False).contains_interior(p_GR).any():
        return False
    return _connected(p_GR, sensing_range)


def _connected(p: FloatArray, radius: float) -> bool:
    """Whether the disc graph of the points with the given radius is connected."""
    if len(p) <= 1:
        return True
    pairs = cKDTree(p).query_pairs(radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(p),) * 2)
    n, _ = connected_components(graph, directed=False)
    return bool(n == 1)


# --------------------------------------------------------------------------------------------
# Loading


def builtin_scenario_names() -> list[str]:
    """Names of the packaged scenarios (``default``, ``fig8``, ``fig11`` ...), sorted."""
    folder = resources.files("tetherswarm") / "scenarios"
    return sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))


def builtin_scenario_path(name: str) -> Path:
    """Path of the packaged scenario ``src/tetherswarm/scenarios/<name>.yaml``.

    Raises
    ------
    ScenarioError
        No packaged scenario of that name.

    >>> builtin_scenario_path("fig11").name
    'fig11.yaml'
    """
    names = builtin_scenario_names()
    if name not in names:
        raise ScenarioFileError(
            name, [f"no built-in scenario of that name (available: {', '.join(names)})"]
        )
    return Path(str(resources.files("tetherswarm") / "scenarios" / f"{name}.yaml"))


def resolve_scenario_path(file: str) -> str:
    """Return ``file`` as given, or the packaged scenario of that name if no such file exists.

    >>> Path(resolve_scenario_path("fig11")).name
    'fig11.yaml'
    """
    if not Path(file).exists() and file in builtin_scenario_names():
        return str(builtin_scenario_path(file))
    return file


def load_scenario(path: str | os.PathLike[str], overrides: Sequence[str] = ()) -> Scenario:
    """Read, overlay and validate a scenario file.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML file.
    overrides : sequence of str
        ``"a.b=value"`` overlays applied before validation, e.g. ``"runs=100"``,
        ``"sensors.n_sensors=6"``, ``"path.configurations[1].theta_deg=30"``; the value is
        parsed as YAML.

    Raises
    ------
    ScenarioError
        With every error found, each located (``swarm.n_robots: must be >= 1, got 0``); the
        message starts with the file name.
    """
    source = os.fspath(path)
    p = Path(source)
    try:
        if p.is_dir():
            raise ScenarioFileError(source, ["is a directory, not a scenario file"])
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioFileError(
                source, [f"file too large ({size} bytes; at most {MAX_FILE_BYTES})"]
            )
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ScenarioFileError(source, ["no such file"]) from None
    except OSError as exc:
        raise ScenarioFileError(source, [f"cannot be read ({exc.strerror or exc})"]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        reason = f"not UTF-8 text ({exc.reason} at byte {exc.start})"
        raise ScenarioFileError(source, [reason]) from None
    return scenario_from_text(text, source=source, overrides=overrides, default_name=p.stem)


def scenario_from_text(
    text: str,
    *,
    source: str = "<string>",
    overrides: Sequence[str] = (),
    default_name: str | None = None,
) -> Scenario:
    """Validate a scenario given as YAML text (see :func:`load_scenario`)."""
    if not text.strip() or _only_comments(text):
        raise ScenarioFileError(source, ["the file is empty"])
    errors: list[str] = []
    try:
        data = yaml.safe_load(text)
        errors.extend(_duplicate_keys(yaml.compose(text, Loader=yaml.SafeLoader)))
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        reason = exc.problem or exc.context or "invalid YAML"
        where = f"line {mark.line + 1}: " if mark is not None else ""
        raise ScenarioFileError(source, [f"{where}{reason}"]) from None
    except yaml.reader.ReaderError as exc:
        line = text[: exc.position].count("\n") + 1
        raise ScenarioFileError(
            source,
            [f"line {line}: unacceptable character #x{exc.character:04x} ({exc.reason})"],
        ) from None
    except yaml.YAMLError as exc:  # pragma: no cover - every PyYAML error is one of the above
        raise ScenarioFileError(source, [f"invalid YAML ({exc})"]) from None
    except RecursionError:
        raise ScenarioFileError(source, ["the YAML is nested too deeply"]) from None
    except (ValueError, OverflowError) as exc:  # a scalar PyYAML cannot construct
        raise ScenarioFileError(source, [f"invalid YAML value ({exc})"]) from None
    if data is None:
        raise ScenarioFileError(source, ["the file is empty"])
    if not isinstance(data, dict):
        raise ScenarioFileError(
            source, [f"expected a mapping of sections at the top level, got {_show(data)}"]
        )
    if default_name is not None and "name" not in data:
        data["name"] = default_name
    return scenario_from_data(data, source=source, overrides=overrides, _errors=errors)


def scenario_from_data(
    data: Mapping[str, Any],
    *,
    source: str = "<data>",
    overrides: Sequence[str] = (),
    _errors: Sequence[str] = (),
) -> Scenario:
    """Validate a scenario given as plain data (the result of ``yaml.safe_load``)."""
    errors = list(_errors)
    tree: dict[Any, Any] = copy.deepcopy(dict(data)) if overrides else dict(data)
    for text in overrides:
        problem = _apply_override(tree, text)
        if problem is not None:
            errors.append(problem)
    scenario: Scenario | None = None
    sections: dict[str, Any] = {}
    try:
        scenario = Scenario.model_validate(tree)
        sections = {k: getattr(scenario, k) for k in _SECTIONS}
    except ValidationError as exc:
        failed: set[Any] = set()
        for err in exc.errors(include_url=False):
            errors.append(_format_error(err))
            if err["loc"]:
                failed.add(err["loc"][0])
        sections = _valid_sections(tree, failed)
    except RecursionError:
        errors.append("the data is nested too deeply (or refers to itself)")
    errors.extend(_semantic_errors(sections))
    if errors:
        raise ScenarioFileError(source, errors)
    assert scenario is not None
    scenario._source = source
    return scenario


def _only_comments(text: str) -> bool:
    return all(not ln.strip() or ln.lstrip().startswith("#") for ln in text.splitlines())


# --------------------------------------------------------------------------------------------
# Error messages


def _num(x: float) -> str:
    """Format a limit for a message: ``1``, ``0.5``, ``1e+300``."""
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return str(x)


def _pt(p: Sequence[float] | FloatArray) -> str:
    """Format a point for a message, to 0.1 mm."""
    return f"[{float(p[0]):.1f}, {float(p[1]):.1f}]"


def _show(value: Any) -> str:
    """Show a value as the user wrote it, short."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, int):
        return str(value) if value.bit_length() <= 128 else "a very large integer"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return repr(value if len(value) <= 40 else value[:37] + "...")
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return f"a {type(value).__name__}"


def _number_hint(value: Any) -> str:
    """Explain a number PyYAML read as a string (YAML 1.1 needs a dot before an exponent)."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return ""
        return " (a string: YAML reads 1e3 as text, write 1.0e3)"
    return ""


def _format_loc(loc: Sequence[Any]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part == "[key]":
            out += " (key)"
        else:
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def _format_error(err: Any) -> str:
    loc = tuple(err["loc"])
    kind = err["type"]
    ctx = err.get("ctx") or {}
    got = _show(err.get("input"))
    if kind == "invalid_key":
        return f"{_format_loc((*loc[:-1], str(loc[-1])))}: keys must be strings, got {got}"
    messages = {
        "missing": "required key is missing",
        "greater_than_equal": f"must be >= {_num(ctx.get('ge', 0))}, got {got}",
        "greater_than": f"must be > {_num(ctx.get('gt', 0))}, got {got}",
        "less_than_equal": f"must be <= {_num(ctx.get('le', 0))}, got {got}",
        "less_than": f"must be < {_num(ctx.get('lt', 0))}, got {got}",
        "int_type": f"expected an integer, got {got}",
        "int_from_float": f"expected an integer, got {got}",
        "int_parsing": f"expected an integer, got {got}",
        "float_type": f"expected a number, got {got}{_number_hint(err.get('input'))}",
        "float_parsing": f"expected a number, got {got}",
        "finite_number": f"must be a finite number, got {got}",
        "bool_type": f"expected true or false, got {got}",
        "bool_parsing": f"expected true or false, got {got}",
        "string_type": f"expected a string, got {got}",
        "string_too_short": "must not be empty",
        "tuple_type": f"expected a list, got {got}",
        "list_type": f"expected a list, got {got}",
        "model_type": f"expected a mapping, got {got}",
        "model_attributes_type": f"expected a mapping, got {got}",
        "dict_type": f"expected a mapping, got {got}",
        "too_short": f"expected at least {ctx.get('min_length')} items, got "
        f"{ctx.get('actual_length')}",
        "too_long": f"expected at most {ctx.get('max_length')} items, got "
        f"{ctx.get('actual_length')}",
        "literal_error": f"must be {ctx.get('expected')}, got {got}",
        "extra_forbidden": _unknown_key(loc),
    }
    if kind in messages:
        return f"{_format_loc(loc)}: {messages[kind]}"
    message = str(err.get("msg", kind))
    if kind == "scenario" and re.match(r"[a-z_]+: ", message):
        # A model-level check about one of its fields: locate it on that field.
        field, _, rest = message.partition(": ")
        return f"{_format_loc((*loc, field))}: {rest}"
    message = message.removeprefix("Value error, ")
    return f"{_format_loc(loc)}: {message}"


def _unknown_key(loc: tuple[Any, ...]) -> str:
    model = _model_at(loc[:-1])
    if model is None:
        return "unknown key"
    allowed = list(model.model_fields)
    close = difflib.get_close_matches(str(loc[-1]), allowed, n=1, cutoff=0.6)
    if close:
        return f"unknown key (did you mean '{close[0]}'?)"
    return f"unknown key (allowed: {', '.join(allowed)})"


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


def _duplicate_keys(root: yaml.Node | None) -> Iterator[str]:
    """Keys that appear twice in one mapping (``yaml.safe_load`` silently keeps the last)."""
    seen_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, tuple[Any, ...]]] = [(root, ())] if root is not None else []
    while stack:
        node, loc = stack.pop()
        if id(node) in seen_nodes:
            continue
        seen_nodes.add(id(node))
        if isinstance(node, yaml.MappingNode):
            first: dict[str, int] = {}
            for key, value in node.value:
                name = key.value if isinstance(key, yaml.ScalarNode) else None
                if name is not None and name != "<<":
                    if name in first:
                        yield (
                            f"{_format_loc((*loc, name))}: duplicate key (lines "
                            f"{first[name]} and {key.start_mark.line + 1})"
                        )
                    else:
                        first[name] = key.start_mark.line + 1
                stack.append((value, (*loc, name if name is not None else "?")))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((item, (*loc, k)) for k, item in enumerate(node.value))


# --------------------------------------------------------------------------------------------
# Overrides

_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[[0-9]+\])*)")


def _apply_override(tree: dict[Any, Any], text: str) -> str | None:
    """Apply ``"a.b[2].c=value"`` to the raw data; return an error message or ``None``."""
    where = f"override {text!r}"
    key, eq, raw = text.partition("=")
    key = key.strip()
    if not eq or not key:
        return f"{where}: expected KEY=VALUE"
    parts: list[str | int] = []
    for segment in key.split("."):
        m = _SEGMENT.fullmatch(segment.strip())
        if m is None:
            return f"{where}: {key!r} is not a key path like 'a.b' or 'a.b[2].c'"
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[([0-9]+)\]", m.group(2)))
    # The key path must exist in the schema.
    for k, part in enumerate(parts):
        if isinstance(part, str):
            model = _model_at(parts[:k])
            if model is None or part not in model.model_fields:
                shown = _format_loc(parts[: k + 1])
                if model is None:
                    return f"{where}: unknown key {shown!r}"
                close = difflib.get_close_matches(part, list(model.model_fields), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                return f"{where}: unknown key {shown!r}{hint}"
        else:
            parent = _unwrap(_annotation_at(parts[:k]))
            if typing.get_origin(parent) not in (tuple, list):
                return f"{where}: {_format_loc(parts[:k])!r} is not a list"
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        reason = getattr(exc, "problem", None) or "invalid YAML"
        return f"{where}: the value is not valid YAML ({reason})"
    except (ValueError, OverflowError, RecursionError) as exc:
        return f"{where}: the value is not valid YAML ({exc})"
    cur: Any = tree
    for k, part in enumerate(parts[:-1]):
        nxt_key = parts[k + 1]
        here = _format_loc(parts[: k + 1])
        if isinstance(part, str):
            if not isinstance(cur, dict):
                return f"{where}: {_format_loc(parts[:k]) or 'the file'!r} is not a mapping"
            if cur.get(part) is None:
                if isinstance(nxt_key, int):
                    return f"{where}: {here!r} is not in the file"
                cur[part] = {}
            cur = cur[part]
        else:
            if not isinstance(cur, list) or part >= len(cur):
                n = len(cur) if isinstance(cur, list) else 0
                return f"{where}: {here!r} is not in the file ({n} items)"
            cur = cur[part]
    last = parts[-1]
    if isinstance(last, str):
        if not isinstance(cur, dict):
            return f"{where}: {_format_loc(parts[:-1])!r} is not a mapping"
        cur[last] = value
    else:
        if not isinstance(cur, list) or last >= len(cur):
            n = len(cur) if isinstance(cur, list) else 0
            return f"{where}: {_format_loc(parts)!r} is not in the file ({n} items)"
        cur[last] = value
    return None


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


# --------------------------------------------------------------------------------------------
# Checks across fields and sections

_SECTIONS = ("world", "swarm", "path", "sensors", "noise", "planner", "events")


def _valid_sections(tree: dict[Any, Any], failed: set[Any]) -> dict[str, Any]:
    """Sections that validate on their own, for the cross-checks that can still run.

    Of a failed ``world`` the bounds and the obstacles and landmarks that validate alone are
    kept (under ``"world_items"``), and of failed ``events`` the events that validate alone
    (under ``"event_items"``), so their own checks still report.
    """
    out: dict[str, Any] = {}
    for name in _SECTIONS:
        field = Scenario.model_fields[name]
        if name in failed:
            continue
        if name in tree:
            try:
                adapter: TypeAdapter[Any] = TypeAdapter(field.annotation)  # type: ignore[arg-type]
                out[name] = adapter.validate_python(tree[name])
            except (ValidationError, RecursionError):  # pragma: no cover - reported already
                continue
        elif not field.is_required():
            out[name] = field.get_default(call_default_factory=True)
    raw_world = tree.get("world")
    if "world" in failed and isinstance(raw_world, dict):
        bounds = _validate_alone(TypeAdapter(Bounds), raw_world.get("bounds"))
        if bounds is not None:
            out["world_items"] = (
                bounds,
                _items_alone(ObstacleSpec, raw_world.get("obstacles")),
                _items_alone(LandmarkSpec, raw_world.get("landmarks")),
            )
    if "events" in failed:
        out["event_items"] = _items_alone(EventSpec, tree.get("events"))
    return out


def _validate_alone(adapter: TypeAdapter[Any], value: Any) -> Any:
    try:
        return adapter.validate_python(value)
    except (ValidationError, RecursionError):
        return None


def _items_alone(model: type[_Spec], raw: Any) -> list[tuple[int, Any]]:
    """Collect the ``(index, spec)`` of the items of a list that validate on their own."""
    if not isinstance(raw, list):
        return []
    out = []
    for k, item in enumerate(raw):
        spec = _validate_alone(TypeAdapter(model), item)
        if spec is not None:
            out.append((k, spec))
    return out


def _semantic_errors(sections: dict[str, Any]) -> list[str]:
    errors: list[str] = []
    world: World | None = None
    w: WorldSpec | None = sections.get("world")
    if w is not None:
        world_errors, world = _check_world(
            w.bounds, list(enumerate(w.obstacles)), list(enumerate(w.landmarks))
        )
        errors.extend(world_errors)
        if world_errors:
            world = None
    elif "world_items" in sections:
        errors.extend(_check_world(*sections["world_items"])[0])
    swarm: SwarmSpec | None = sections.get("swarm")
    path: PathSpec | None = sections.get("path")
    noise: NoiseSpec | None = sections.get("noise")
    z_max = noise.sensing.sensing_range if noise is not None else None
    if path is not None:
        errors.extend(_check_path(path, swarm, world, w, z_max))
    sensors: SensorsSpec | None = sections.get("sensors")
    events: tuple[EventSpec, ...] | None = sections.get("events")
    event_items = list(enumerate(events)) if events else sections.get("event_items", [])
    errors.extend(_check_events(event_items, path, sensors))
    planner: PlannerSpec | None = sections.get("planner")
    if planner is not None and w is not None:
        ids = [HOME_BASE_ID, *(lm.id for lm in w.landmarks)]
        for key in planner.delta_overrides:
            if key not in ids:
                errors.append(
                    f"planner.delta_overrides.{key}: no connectivity point {key!r} "
                    f"(known: {', '.join(ids)})"
                )
    return errors


def _check_world(
    bounds: tuple[float, float, float, float],
    obstacles: list[tuple[int, ObstacleSpec]],
    landmarks: list[tuple[int, LandmarkSpec]],
) -> tuple[list[str], World | None]:
    """Validate the world through :meth:`World.create`, one item at a time, located.

    Returns the errors and, when there are none, the world of all the given items.
    """
    try:
        World.create(bounds)
    except WorldError as exc:
        return [f"world.bounds: {str(exc).removeprefix('bounds: ')}"], None
    errors: list[str] = []
    good: list[Obstacle] = []
    for k, o in obstacles:
        obstacle = Obstacle(np.array(o.vertices, dtype=float), o.known, "")
        try:
            World.create(bounds, obstacles=(obstacle,))
            good.append(obstacle)
        except WorldError as exc:
            message = str(exc)
            if message.startswith("obstacles[0]: "):
                errors.append(
                    f"world.obstacles[{k}].vertices: {message.removeprefix('obstacles[0]: ')}"
                )
            else:
                errors.append(f"world.obstacles[{k}]: {message}")
    first: dict[str, int] = {}
    for j, lm in landmarks:
        if lm.id == HOME_BASE_ID:
            errors.append(f"world.landmarks[{j}].id: {HOME_BASE_ID!r} is the home base")
            continue
        if lm.id in first:
            errors.append(
                f"world.landmarks[{j}].id: duplicate landmark id {lm.id!r} "
                f"(also world.landmarks[{first[lm.id]}])"
            )
            continue
        first[lm.id] = j
        landmark = Landmark(lm.id, np.array(lm.position, dtype=float), lm.variance_scale)
        try:
            World.create(bounds, landmarks=(landmark,), obstacles=tuple(good))
        except WorldError as exc:
            message = str(exc).removeprefix(f"landmark {lm.id}: ")
            errors.append(f"world.landmarks[{j}]: {message}")
    if errors:
        return errors, None
    try:
        world = World.create(
            bounds,
            landmarks=tuple(
                Landmark(lm.id, np.array(lm.position, dtype=float), lm.variance_scale)
                for _, lm in landmarks
            ),
            obstacles=tuple(
                Obstacle(np.array(o.vertices, dtype=float), o.known, o.name) for _, o in obstacles
            ),
        )
    except WorldError as exc:  # pragma: no cover - every item passed alone
        return [f"world: {exc}"], None
    return [], world


def _obstacle_hits(world: World, p: FloatArray) -> list[int | None]:
    """For each point, the index of an obstacle whose interior contains it (or None)."""
    hits: list[int | None] = [None] * len(p)
    for k, o in enumerate(world.obstacles):
        poly = shapely.Polygon(o.vertices)
        inside = shapely.contains_xy(poly, p[:, 0], p[:, 1])
        for i in np.flatnonzero(inside):
            if hits[i] is None:
                hits[i] = k
    return hits


def _where(world: World, p: FloatArray) -> list[str | None]:
    """Why each point cannot be a desired position: outside the bounds, inside an obstacle."""
    xmin, ymin, xmax, ymax = world.bounds
    hits = _obstacle_hits(world, p)
    out: list[str | None] = []
    for q, hit in zip(p, hits, strict=True):
        if not (xmin <= q[0] <= xmax and ymin <= q[1] <= ymax):
            out.append("is outside world.bounds")
        elif hit is not None:
            out.append(f"lies inside world.obstacles[{hit}]")
        else:
            out.append(None)
    return out


def _check_path(
    path: PathSpec,
    swarm: SwarmSpec | None,
    world: World | None,
    w: WorldSpec | None,
    z_max: float | None,
) -> list[str]:
    errors: list[str] = []
    if path.generator is not None:
        g = path.generator
        if w is not None and swarm is not None:
            r = g.bound_radius + swarm.topology_radius
            xmin, ymin, xmax, ymax = w.bounds
            if not (xmin <= -r and ymin <= -r and xmax >= r and ymax >= r):
                errors.append(
                    f"path.generator.bound_radius: the disc of radius bound_radius + "
                    f"swarm.topology_radius ({_num(r)} mm) around the origin must lie inside "
                    f"world.bounds"
                )
        return errors
    assert path.configurations is not None
    for i, c in enumerate(path.configurations):
        here = f"path.configurations[{i}]"
        if c.robots is None:
            if world is not None:
                why = _where(world, np.array([c.centroid]))[0]
                if why is not None:
                    errors.append(f"{here}.centroid: {_pt(c.centroid)} {why}")
            continue
        p_CR = np.array(c.robots, dtype=float)
        if swarm is not None and len(p_CR) != swarm.n_robots:
            errors.append(
                f"{here}.robots: expected {swarm.n_robots} rows (swarm.n_robots), got {len(p_CR)}"
            )
            continue
        mean = p_CR.mean(axis=0)
        if np.hypot(*mean) > CENTRING_TOLERANCE:
            errors.append(
                f"{here}.robots: the topology must be centred on the configuration frame "
                f"(its mean is {_pt(mean)})"
            )
            continue
        p_CR = p_CR - mean
        if len(np.unique(p_CR.round(9), axis=0)) < len(p_CR):
            errors.append(f"{here}.robots: two robots at the same position")
        if z_max is not None and not _connected(p_CR, z_max):
            errors.append(
                f"{here}.robots: the topology is not connected within "
                f"noise.sensing.sensing_range ({_num(z_max)} mm)"
            )
        if world is not None:
            X_GC = np.array([*c.centroid, np.deg2rad(c.theta_deg)])
            p_GR = transform_points(X_GC, p_CR)
            for k, why in enumerate(_where(world, p_GR)):
                if why is not None:
                    errors.append(f"{here}.robots[{k}]: position {_pt(p_GR[k])} in G {why}")
    return errors


def _check_events(
    events: list[tuple[int, EventSpec]], path: PathSpec | None, sensors: SensorsSpec | None
) -> list[str]:
    errors: list[str] = []
    first: dict[str, int] = {}
    for k, e in events:
        if path is not None and e.configuration > path.n_configurations:
            errors.append(
                f"events[{k}].configuration: must be <= {path.n_configurations} (the last "
                f"configuration), got {e.configuration}"
            )
        if sensors is not None and int(e.member[1:]) > sensors.n_sensors:
            errors.append(
                f"events[{k}].member: no sensor {e.member!r} "
                f"(sensors.n_sensors = {sensors.n_sensors})"
            )
        if e.kind != "sensor_failure":
            continue
        if e.member in first:
            errors.append(
                f"events[{k}].member: {e.member!r} already fails in events[{first[e.member]}]"
            )
        else:
            first[e.member] = k
    return errors
