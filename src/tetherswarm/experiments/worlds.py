"""Seeded random worlds: obstacle fields, landmarks, swarms and PTP paths to test on.

World ``k`` of seed ``s`` is drawn from ``numpy.random.SeedSequence(s, spawn_key=(k, 0))``
alone (:func:`world_seed_sequence`), so it is the same whatever else is drawn, and any world
can be regenerated, exported (:func:`world_yaml`) and replayed alone with ``tetherswarm run``.
The parameter ranges are those of :class:`WorldRanges` and are documented, with the held-out
seeds, in ``docs/WORLDS.md``; the generator is changed only with a note there (a change
changes every world).

A world (:func:`generate_world`) is:

- a PTP path ``C_0 .. C_{n_c}`` of 4-12 configurations from the home base, bending gently,
  scaled so that its farthest configuration is 1-4 m from home;
- 10-50 robots, a new random topology per configuration (drawn by the scenario's own seed);
- 1-4 landmarks beside the path, spread along it;
- 5-25 obstacles of six kinds — boxes and convex polygons, U-shapes and L-shapes (not
  convex), walls, and corridors (a pair of parallel walls the path runs between) — placed
  near the path, clear of every configuration's disc and of the landmarks, and at least
  :attr:`WorldRanges.gap` from each other and from the bounds, so every configuration stays
  reachable from home;
- in a fifth of the worlds 1-3 of the obstacles are unknown to the planner;
- a sensor budget between the minimum the planner needs for the path and twice that: a
  fraction ``u`` in [0, 1] is drawn with the geometry, the planner's minimum ``n_min`` is then
  found (the fewest sensors for which :func:`~tetherswarm.planning.tether_plan.plan_tethers`
  succeeds) and the budget is ``n_min + round(u * n_min)``. A world for which no budget up to
  :attr:`WorldRanges.max_sensors` works is *refused*, with the planner's reason.

Because the budget is the planner's minimum, it follows the planner: a planner that needs
more nodes for a world gives that world more sensors (the geometry does not change).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
import yaml
from numpy.typing import NDArray
from shapely import affinity
from shapely.geometry import Polygon

from tetherswarm.errors import InfeasibleError

FloatArray = NDArray[np.float64]

#: Default seed of the generated worlds (the development range; see docs/WORLDS.md).
DEFAULT_SEED = 1
#: Seeds never looked at while developing the generator and the planner (docs/WORLDS.md).
HELD_OUT_SEEDS = range(1_000_000, 2_000_000)

#: Obstacle kinds, in the order their probabilities are given in :class:`WorldRanges`.
OBSTACLE_KINDS = ("box", "convex", "u_shape", "l_shape", "wall", "corridor")


@dataclass(frozen=True)
class WorldRanges:
    """Parameter ranges of the generator (inclusive; lengths in mm).

    Parameters
    ----------
    n_obstacles : (int, int)
        Obstacles per world (a corridor counts as its two walls).
    n_landmarks, n_robots, n_configurations : (int, int)
    reach : (float, float)
        Distance of the path's farthest configuration from home [mm].
    unknown_fraction : float
        Fraction of worlds with unknown obstacles.
    n_unknown : (int, int)
        Unknown obstacles in such a world.
    kind_weights : tuple of float
        Relative frequency of each of :data:`OBSTACLE_KINDS`.
    max_sensors : int
        Largest sensor budget tried when looking for the planner's minimum.
    sensing_range : float
        ``z_max`` of every world [mm] (the default sensing model's).
    clear_margin : float
        Free margin around each configuration's disc [mm].
    gap : float
        Least distance between two obstacles and between an obstacle and a landmark [mm].
    """

    n_obstacles: tuple[int, int] = (5, 25)
    n_landmarks: tuple[int, int] = (1, 4)
    n_robots: tuple[int, int] = (10, 50)
    n_configurations: tuple[int, int] = (4, 12)
    reach: tuple[float, float] = (1000.0, 4000.0)
    unknown_fraction: float = 0.2
    n_unknown: tuple[int, int] = (1, 3)
    kind_weights: tuple[float, ...] = (0.2, 0.15, 0.2, 0.15, 0.2, 0.1)
    max_sensors: int = 80
    sensing_range: float = 200.0
    clear_margin: float = 40.0
    gap: float = 50.0


@dataclass(frozen=True, eq=False)
class GeneratedWorld:
    """One generated world.

    Parameters
    ----------
    index, seed : int
        World ``index`` of ``seed``.
    data : dict
        The scenario, as the plain data of a scenario file (:func:`world_yaml` writes it).
    n_min : int or None
        Fewest sensors the planner needs (None when refused).
    budget_fraction : float
        ``u``: the budget is ``n_min + round(u * n_min)``.
    refused : str or None
        Why the planner refuses the world (None when it plans).
    kinds : tuple of str
        Kind of each obstacle, in the order of ``data["world"]["obstacles"]``.
    """

    index: int
    seed: int
    data: dict[str, Any]
    n_min: int | None
    budget_fraction: float
    refused: str | None
    kinds: tuple[str, ...] = field(default=())

    @property
    def n_unknown(self) -> int:
        """Obstacles unknown to the planner."""
        return sum(1 for o in self.data["world"]["obstacles"] if not o.get("known", True))

    def scenario(self) -> Any:
        """Return the validated :class:`~tetherswarm.experiments.scenario.Scenario` of the world."""
        from tetherswarm.experiments.scenario import scenario_from_data

        return scenario_from_data(self.data, source=f"generated world {self.index}")


def world_seed_sequence(seed: int, index: int) -> np.random.SeedSequence:
    """Return the stream world ``index`` of ``seed`` is drawn from (trial ``index``, child 0)."""
    return np.random.SeedSequence(int(seed), spawn_key=(int(index), 0))


# --- geometry ----------------------------------------------------------------------------------
def _shape(kind: str, rng: np.random.Generator, gap_min: float) -> list[Polygon]:
    """Draw the polygons of one obstacle of ``kind`` in its own frame, centred near the origin."""
    if kind == "box":
        w, h = rng.uniform(60.0, 250.0, size=2)
        return [shapely.box(-w / 2, -h / 2, w / 2, h / 2)]
    if kind == "convex":
        n = int(rng.integers(5, 9))
        a = np.sort(rng.uniform(0.0, 2.0 * np.pi, size=n))
        r = rng.uniform(60.0, 150.0, size=n)
        hull = shapely.MultiPoint(np.c_[r * np.cos(a), r * np.sin(a)]).convex_hull
        return [hull] if isinstance(hull, Polygon) and hull.area > 100.0 else []
    if kind == "u_shape":
        w, d = rng.uniform(150.0, 320.0, size=2)
        t = rng.uniform(20.0, 50.0)
        v = [(0, 0), (w, 0), (w, d), (w - t, d), (w - t, t), (t, t), (t, d), (0, d)]
        return [affinity.translate(Polygon(v), -w / 2, -d / 2)]
    if kind == "l_shape":
        w, d = rng.uniform(150.0, 320.0, size=2)
        t = rng.uniform(25.0, 60.0)
        v = [(0, 0), (w, 0), (w, t), (t, t), (t, d), (0, d)]
        return [affinity.translate(Polygon(v), -w / 2, -d / 2)]
    if kind == "wall":
        length = rng.uniform(300.0, 900.0)
        t = rng.uniform(20.0, 40.0)
        return [shapely.box(-length / 2, -t / 2, length / 2, t / 2)]
    if kind == "corridor":
        length = rng.uniform(400.0, 900.0)
        t = rng.uniform(20.0, 40.0)
        half = gap_min / 2 + rng.uniform(0.0, 150.0)
        return [
            shapely.box(-length / 2, half, length / 2, half + t),
            shapely.box(-length / 2, -half - t, length / 2, -half),
        ]
    raise ValueError(f"unknown obstacle kind {kind!r}")  # pragma: no cover


def _path_points(centroids: FloatArray, s: float) -> tuple[FloatArray, FloatArray]:
    """Point at arc fraction ``s`` of the polyline home -> centroids, and the unit tangent."""
    seg = np.diff(centroids, axis=0)
    lengths = np.hypot(*seg.T)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    t = float(np.clip(s, 0.0, 1.0)) * cum[-1]
    k = int(np.clip(np.searchsorted(cum, t, side="right") - 1, 0, len(seg) - 1))
    u = seg[k] / max(lengths[k], 1e-9)
    return centroids[k] + (t - cum[k]) * u, u


def _vertices(poly: Polygon) -> list[list[float]]:
    """Counter-clockwise ring without the closing vertex, to 0.1 mm."""
    ring = shapely.geometry.polygon.orient(poly, 1.0).exterior
    return [[round(float(x), 1), round(float(y), 1)] for x, y in np.asarray(ring.coords)[:-1]]


# --- the generator -----------------------------------------------------------------------------
def _draw_path(
    rng: np.random.Generator, n_c: int, reach: float
) -> FloatArray:
    """Centroids ``C_0 = home .. C_{n_c}``, gently bending, farthest exactly ``reach`` away."""
    heading = rng.uniform(-np.pi, np.pi)
    p = [np.zeros(2)]
    for _ in range(n_c):
        heading += rng.normal(0.0, 0.45)
        step = rng.uniform(0.7, 1.3)
        p.append(p[-1] + step * np.array([np.cos(heading), np.sin(heading)]))
    c = np.asarray(p)
    far = float(np.max(np.hypot(*c.T)))
    return c * (reach / far)


def draw_geometry(
    index: int, *, seed: int = DEFAULT_SEED, ranges: WorldRanges | None = None
) -> tuple[dict[str, Any], float, tuple[str, ...]]:
    """Draw world ``index`` of ``seed`` without its sensor budget (no planning).

    Returns
    -------
    data : dict
        Scenario data with ``sensors.n_sensors`` 1 (:func:`generate_world` sets the budget).
    budget_fraction : float
        ``u`` of the budget ``n_min + round(u * n_min)``.
    kinds : tuple of str
        Kind of each obstacle.
    """
    if index < 0 or seed < 0:
        raise ValueError(f"index and seed must be >= 0, got {index} and {seed}")
    ranges = ranges or WorldRanges()
    rng = np.random.default_rng(world_seed_sequence(seed, index))

    def integer(lo_hi: tuple[int, int]) -> int:
        return int(rng.integers(lo_hi[0], lo_hi[1] + 1))

    n_c = integer(ranges.n_configurations)
    n_robots = integer(ranges.n_robots)
    n_landmarks = integer(ranges.n_landmarks)
    n_obstacles = integer(ranges.n_obstacles)
    reach = float(rng.uniform(*ranges.reach))
    unknown = bool(rng.random() < ranges.unknown_fraction)
    budget_fraction = float(rng.random())
    scenario_seed = int(rng.integers(0, 2**31 - 1))
    # Robots within radius r of the centroid are connected at z_max when 2 r < z_max.
    radius = 75.0 if n_robots <= 20 else 90.0
    spacing = 25.0 if n_robots <= 20 else 18.0
    keep = radius + ranges.clear_margin

    centroids = _draw_path(rng, n_c, reach)
    lo = np.minimum(centroids.min(axis=0), 0.0) - 600.0
    hi = np.maximum(centroids.max(axis=0), 0.0) + 600.0
    bounds = (
        float(math.floor(lo[0])),
        float(math.floor(lo[1])),
        float(math.ceil(hi[0])),
        float(math.ceil(hi[1])),
    )
    box = shapely.box(*bounds)
    discs = shapely.union_all([shapely.Point(c).buffer(keep) for c in centroids])
    path_line = shapely.LineString(centroids)

    # Landmarks: spread along the path, beside it, clear of the configurations.
    landmarks: list[FloatArray] = []
    for j in range(n_landmarks):
        for _ in range(200):
            s = (j + rng.uniform(0.2, 0.8)) / n_landmarks
            q, u = _path_points(centroids, s)
            side = rng.choice([-1.0, 1.0])
            p_GL = q + side * rng.uniform(120.0, 400.0) * np.array([-u[1], u[0]])
            pt = shapely.Point(p_GL)
            if box.buffer(-20.0).contains(pt) and not discs.contains(pt) and all(
                np.hypot(*(p_GL - other)) > 150.0 for other in landmarks
            ):
                landmarks.append(np.round(p_GL, 1))
                break
    landmark_points = shapely.MultiPoint(landmarks) if landmarks else shapely.Point()

    # Obstacles: near the path, clear of discs, landmarks, the bounds' edge and each other.
    weights = np.asarray(ranges.kind_weights, dtype=float)
    weights = weights / weights.sum()
    placed: list[Polygon] = []
    kinds: list[str] = []
    # Obstacles farther than twice the clearance from each other and from the bounds leave
    # the free space (inflated by the planner's clearance) connected: every configuration
    # stays reachable from home.
    inner = box.buffer(-ranges.gap)
    for _ in range(4 * n_obstacles):
        if len(placed) >= n_obstacles:
            break
        kind = str(OBSTACLE_KINDS[int(rng.choice(len(OBSTACLE_KINDS), p=weights))])
        if kind == "corridor" and len(placed) > n_obstacles - 2:
            kind = "wall"
        for _ in range(60):
            s = float(rng.random())
            q, u = _path_points(centroids, s)
            if kind == "corridor":
                # Along a path segment, the path running between the two walls.
                angle = math.atan2(u[1], u[0])
                centre = q
            else:
                angle = float(rng.uniform(-np.pi, np.pi))
                centre = q + rng.normal(0.0, 250.0) * np.array([-u[1], u[0]])
            parts = _shape(kind, rng, 2.0 * keep)
            if not parts:
                continue
            R = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
            parts = [Polygon(np.asarray(p.exterior.coords) @ R.T + centre) for p in parts]
            ok = all(
                inner.contains(p)
                and not p.intersects(discs)
                and p.distance(landmark_points) >= ranges.gap
                and all(p.distance(o) >= ranges.gap for o in placed)
                for p in parts
            )
            if kind == "corridor" and ok:
                # The walls must flank the path, not cross it.
                ok = not any(p.intersects(path_line) for p in parts)
            if ok:
                placed.extend(parts)
                kinds.extend([kind] * len(parts))
                break

    hidden: set[int] = set()
    if unknown and placed:
        k = min(len(placed), integer(ranges.n_unknown))
        hidden = {int(i) for i in rng.choice(len(placed), size=k, replace=False)}

    data: dict[str, Any] = {
        "name": f"world-{seed}-{index}",
        "description": (
            f"Generated world {index} of seed {seed}: {len(placed)} obstacles "
            f"({len(hidden)} unknown), {len(landmarks)} landmarks, {n_robots} robots, "
            f"{n_c} configurations reaching {reach / 1000.0:.2f} m."
        ),
        "seed": scenario_seed,
        "runs": 20,
        "world": {
            "bounds": list(bounds),
            "landmarks": [
                {"id": f"L{j + 1}", "position": [float(p[0]), float(p[1])]}
                for j, p in enumerate(landmarks)
            ],
            "obstacles": [
                {
                    "name": f"{kinds[k]}{k + 1}",
                    "vertices": _vertices(p),
                    **({"known": False} if k in hidden else {}),
                }
                for k, p in enumerate(placed)
            ],
        },
        "swarm": {"n_robots": n_robots, "topology_radius": radius, "min_spacing": spacing},
        "path": {
            "configurations": [
                {
                    "centroid": [round(float(c[0]), 1), round(float(c[1]), 1)],
                    "theta_deg": round(float(rng.uniform(-180.0, 180.0)), 1),
                }
                for c in centroids
            ]
        },
        "sensors": {"n_sensors": 1},
        "noise": {"sensing": {"sensing_range": ranges.sensing_range}},
    }
    data["path"]["configurations"][0] = {"centroid": [0.0, 0.0]}
    return data, budget_fraction, tuple(kinds)


def generate_world(
    index: int, *, seed: int = DEFAULT_SEED, ranges: WorldRanges | None = None
) -> GeneratedWorld:
    """Generate world ``index`` of ``seed`` (see the module notes).

    Parameters
    ----------
    index : int
        ``>= 0``.
    seed : int
        Seed of the world family (``>= 0``).
    ranges : WorldRanges, optional

    Returns
    -------
    GeneratedWorld
        Its scenario data, the planner's minimum sensor count, or why the planner refuses it.
    """
    ranges = ranges or WorldRanges()
    data, budget_fraction, kinds = draw_geometry(index, seed=seed, ranges=ranges)
    n_min, refused = minimum_sensors(data, ranges.max_sensors)
    if n_min is not None:
        data["sensors"]["n_sensors"] = n_min + round(budget_fraction * n_min)
    else:
        data["sensors"]["n_sensors"] = ranges.max_sensors
    return GeneratedWorld(
        index=int(index),
        seed=int(seed),
        data=data,
        n_min=n_min,
        budget_fraction=budget_fraction,
        refused=refused,
        kinds=kinds,
    )


def minimum_sensors(data: dict[str, Any], max_sensors: int) -> tuple[int | None, str | None]:
    """Fewest sensors for which the planner plans the scenario ``data`` (or why none do).

    The candidate tethers do not depend on the budget, so the smallest budget with a
    feasible connectivity sequence is found on one candidate table; the full planner
    (allocation, sensor paths) then confirms it, with a few more sensors if it must.

    Returns
    -------
    n_min, reason
        ``(n, None)``, or ``(None, the planner's message at max_sensors)``.
    """
    import dataclasses

    from tetherswarm.experiments.scenario import scenario_from_data
    from tetherswarm.geometry.shortest_path import VisibilityGraph
    from tetherswarm.planning.connectivity import Unreachable, solve_exact
    from tetherswarm.planning.tether_plan import candidate_table, plan_tethers

    setup = scenario_from_data(data, source="generated world").setup()
    world = setup.world.known()
    params = setup.planner
    graph = VisibilityGraph(
        world.region(known_only=True), clearance=params.clearance, bounds=world.bounds
    )
    if params.path_method == "rrtstar":  # pragma: no cover - generated worlds use visibility
        raise ValueError("minimum_sensors: generated worlds plan on the visibility graph")
    centroids = np.array([c.centroid for c in setup.configurations])
    table = candidate_table(world, centroids, params, path_function=graph.path)
    k0 = list(world.connectivity_points).index("L0")

    def feasible(n: int) -> bool:
        cost = np.array([[c.cost if c.fits(n) else np.inf for c in row] for row in table])
        return not isinstance(solve_exact(cost, k0), Unreachable)

    def plans(n: int) -> str | None:
        try:
            plan_tethers(world, setup.configurations, dataclasses.replace(params, n_sensors=n))
        except InfeasibleError as exc:
            return str(exc)
        return None

    if not feasible(max_sensors):
        return None, plans(max_sensors) or "no feasible connectivity sequence"
    lo, hi = 1, max_sensors
    while lo < hi:
        mid = (lo + hi) // 2
        if feasible(mid):
            hi = mid
        else:
            lo = mid + 1
    reason: str | None = None
    for n in range(lo, min(max_sensors, lo + 3) + 1):
        reason = plans(n)
        if reason is None:
            return n, None
    return None, reason


def world_yaml(world: GeneratedWorld) -> str:
    """Return the world as a scenario file (YAML text), with a header saying where it came from."""
    header = (
        f"# Generated world {world.index} of seed {world.seed} "
        f"(tetherswarm.experiments.worlds; docs/WORLDS.md).\n"
        f"# Planner's minimum sensors: {world.n_min}; budget fraction "
        f"{world.budget_fraction:.3f}.\n"
    )
    if world.refused is not None:
        header += f"# REFUSED by the planner: {world.refused}\n"
    body = yaml.safe_dump(world.data, sort_keys=False, default_flow_style=None, width=100)
    return header + body
