"""Checks across fields and sections, each error located in the file's own terms."""

from __future__ import annotations

import importlib.util
import math
import os
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from pydantic import TypeAdapter, ValidationError

from tetherswarm.experiments.scenario.build import _connected
from tetherswarm.experiments.scenario.messages import _num, _pt
from tetherswarm.experiments.scenario.schema import (
    MAX_LANDMARKS,
    MAX_OBSTACLE_VERTICES,
    Bounds,
    EventSpec,
    LandmarkSpec,
    NoiseSpec,
    ObstacleSpec,
    PathSpec,
    PlannerSpec,
    Scenario,
    SensorsSpec,
    SwarmSpec,
    WorldSpec,
    _Spec,
)
from tetherswarm.geometry.se2 import transform_points
from tetherswarm.world import HOME_BASE_ID, Landmark, Obstacle, World, WorldError

FloatArray = NDArray[np.float64]

#: Tolerance [mm] on the centring of an explicit topology before it is re-centred exactly.
CENTRING_TOLERANCE = 1.0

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
    if not isinstance(raw, list) or len(raw) > max(MAX_LANDMARKS, MAX_OBSTACLE_VERTICES):
        return []  # over a limit (reported by the schema): not worth checking one by one
    out = []
    for k, item in enumerate(raw):
        spec = _validate_alone(TypeAdapter(model), item)
        if spec is not None:
            out.append((k, spec))
    return out


#: Area fraction of a random topology's disc its robots' spacing discs may cover before it
#: is crowded: well below random packing's jamming limit (0.547). Rejection sampling then
#: takes < 1 s a draw for 1,000 robots; a crowded disc makes it shrink the spacing pass after
#: pass (measured here: 50 robots in 75 mm at 25 mm, 3.9 s a draw; 100: 8.1 s; 1,000: 33 s).
MAX_PACKING = 0.25
#: Most robots of a random topology; larger swarms list theirs (``robots``).
MAX_RANDOM_TOPOLOGY = 1_000
#: Most robots of a crowded random topology (beyond :data:`MAX_PACKING`).
MAX_CROWDED_RANDOM_TOPOLOGY = 100
#: Most nodes of a tether spanning world.bounds' diagonal at the planner's node spacing.
MAX_TETHER_NODES = 100_000
#: Memory one robot takes in one configuration of a run, measured on ``large_swarm``
#: (1,000 robots, 6 configurations) [bytes], with a margin.
BYTES_PER_ROBOT_CONFIGURATION = 64 * 1024


def memory_budget() -> int:
    """Bytes a run may plan to use: half the machine's memory (or of the address-space limit)."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        total = 8 * 1024**3
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            total = min(total, soft)
    except (ImportError, ValueError, OSError):  # pragma: no cover - not POSIX
        pass
    return int(total // 2)


def max_robot_configurations() -> int:
    """Most robots x configurations (C_0 included) a run may hold on this machine."""
    return memory_budget() // BYTES_PER_ROBOT_CONFIGURATION


def _resource_errors(sections: dict[str, Any]) -> list[str]:
    """Limits on what a run would build, each message naming the limit."""
    errors: list[str] = []
    w: WorldSpec | None = sections.get("world")
    swarm: SwarmSpec | None = sections.get("swarm")
    path: PathSpec | None = sections.get("path")
    noise: NoiseSpec | None = sections.get("noise")
    planner: PlannerSpec | None = sections.get("planner")
    if swarm is not None and path is not None:
        random_needed = path.generator is not None or any(
            c.robots is None for c in path.configurations or ()
        )
        n, r, s = swarm.n_robots, swarm.topology_radius, swarm.min_spacing
        if random_needed and n > MAX_RANDOM_TOPOLOGY:
            errors.append(
                f"swarm.n_robots: {n} robots in a random topology, more than the limit of "
                f"{MAX_RANDOM_TOPOLOGY} (MAX_RANDOM_TOPOLOGY); list the robots of every "
                "configuration (path.configurations[i].robots) for a larger swarm"
            )
        elif random_needed and n > MAX_CROWDED_RANDOM_TOPOLOGY and s > 0:
            cover = n * (s / 2) ** 2 / (r + s / 2) ** 2
            if cover > MAX_PACKING:
                need = (s / 2) * math.sqrt(n / MAX_PACKING) - s / 2
                errors.append(
                    f"swarm.n_robots: {n} robots crowd a random topology of "
                    f"swarm.topology_radius {_num(r)} mm at swarm.min_spacing {_num(s)} mm "
                    f"(their spacing discs would cover {cover:.2g} of it; beyond {MAX_PACKING} "
                    f"at most {MAX_CROWDED_RANDOM_TOPOLOGY} robots: "
                    f"MAX_CROWDED_RANDOM_TOPOLOGY); raise topology_radius to at least "
                    f"{math.ceil(need)} mm or lower min_spacing"
                )
        cells = n * (path.n_configurations + 1)
        limit = max_robot_configurations()
        if cells > limit:
            errors.append(
                f"swarm.n_robots: {n} robots x {path.n_configurations + 1} configurations = "
                f"{cells}, more than the limit of {limit} on this machine (half its memory, "
                f"{memory_budget() / 1024**3:.1f} GiB, at "
                f"{BYTES_PER_ROBOT_CONFIGURATION // 1024} KiB each)"
            )
    if w is not None and noise is not None and planner is not None:
        xmin, ymin, xmax, ymax = w.bounds
        spacing = noise.sensing.sensing_range / planner.safety_factor
        nodes = math.hypot(xmax - xmin, ymax - ymin) / spacing
        if nodes > MAX_TETHER_NODES:
            errors.append(
                f"noise.sensing.sensing_range: a tether across world.bounds would have "
                f"{nodes:.3g} nodes {_num(spacing)} mm apart (sensing_range / "
                f"planner.safety_factor), more than the limit of {MAX_TETHER_NODES} "
                "(MAX_TETHER_NODES)"
            )
    return errors


#: Optional dependencies of planner choices: (field, value, module, extra).
_EXTRAS = (
    ("path_method", "rrtstar", "ompl", "ompl"),
    ("allocation", "ga", "deap", "ga"),
)


def _extras_errors(planner: PlannerSpec | None) -> list[str]:
    """Planner choices whose optional dependency is not installed."""
    errors: list[str] = []
    for field, value, module, extra in _EXTRAS:
        if planner is not None and getattr(planner, field) == value:
            try:
                found = importlib.util.find_spec(module) is not None
            except (ImportError, ValueError):
                found = False
            if not found:
                errors.append(
                    f"planner.{field}: {value!r} needs the '{extra}' extra "
                    f"(pip install 'tetherswarm[{extra}]'), which is not installed"
                )
    return errors


def _semantic_errors(sections: dict[str, Any]) -> list[str]:
    errors: list[str] = _resource_errors(sections)
    errors.extend(_extras_errors(sections.get("planner")))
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
        if math.hypot(*lm.position) < CENTRING_TOLERANCE:
            errors.append(
                f"world.landmarks[{j}].position: {_pt(lm.position)} is the home base "
                f"{HOME_BASE_ID} at (0, 0); a second connectivity point there adds nothing"
            )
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


def _where(world: World, p: FloatArray, body_radius: float = 0.0) -> list[str | None]:
    """Why each point cannot be a desired position: outside the bounds, inside an obstacle.

    With a ``body_radius`` [mm] > 0, also a robot whose body overlaps an obstacle.
    """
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
        if out[-1] is None and body_radius > 0.0:
            for k, o in enumerate(world.obstacles):
                d = float(shapely.Polygon(o.vertices).distance(shapely.Point(q)))
                if d < body_radius:
                    out[-1] = (
                        f"is {_num(d)} mm from world.obstacles[{k}]: the robot's body "
                        f"(swarm.body_radius {_num(body_radius)} mm) lies in it"
                    )
                    break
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
            radius = swarm.body_radius if swarm is not None else 0.0
            for k, why in enumerate(_where(world, p_GR, radius)):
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
