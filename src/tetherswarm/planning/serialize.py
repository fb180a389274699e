"""``plan.json``: a plan as plain JSON data (format: ``docs/PLAN_FORMAT.md``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tetherswarm.models.swarm import SwarmConfiguration
from tetherswarm.planning.types import Plan, PlannerParams, Tether
from tetherswarm.world import HOME_BASE_ID, Landmark, Obstacle, World

#: Identifies the format and its version.
FORMAT = "tetherswarm.plan/1"


def sensor_id(index: int) -> str:
    """``"S1"`` for sensor index 0.

    >>> sensor_id(0)
    'S1'
    """
    return f"S{index + 1}"


def sensor_index(sid: str) -> int:
    """Inverse of :func:`sensor_id`.

    >>> sensor_index("S3")
    2
    """
    if not (sid.startswith("S") and sid[1:].isdigit() and int(sid[1:]) >= 1):
        raise ValueError(f"not a sensor id: {sid!r}")
    return int(sid[1:]) - 1


def _xy(a: Any) -> list[Any]:
    return np.asarray(a, dtype=float).tolist()


def _num(x: float) -> float | None:
    """JSON has no inf/nan: they become null."""
    return None if not math.isfinite(x) else float(x)


def world_to_dict(world: World) -> dict[str, Any]:
    """Return the world part of ``plan.json``."""
    return {
        "bounds": list(world.bounds),
        "home_base": _xy(world.home_base),
        "landmarks": [
            {"id": lm.id, "position": _xy(lm.p_GL), "variance_scale": float(lm.variance_scale)}
            for lm in world.landmarks
        ],
        "obstacles": [
            {"vertices": _xy(o.vertices), "known": bool(o.known), "name": o.name}
            for o in world.obstacles
        ],
    }


def world_from_dict(w: dict[str, Any]) -> World:
    """Inverse of :func:`world_to_dict`."""
    return World(
        bounds=tuple(float(b) for b in w["bounds"]),  # type: ignore[arg-type]
        landmarks=tuple(
            Landmark(
                lm["id"],
                np.asarray(lm["position"], dtype=float),
                float(lm.get("variance_scale", 1.0)),
            )
            for lm in w["landmarks"]
        ),
        obstacles=tuple(
            Obstacle(np.asarray(o["vertices"], dtype=float), bool(o["known"]), o.get("name", ""))
            for o in w["obstacles"]
        ),
    )


def plan_to_dict(plan: Plan) -> dict[str, Any]:
    """Return the ``plan.json`` content of a plan (JSON-ready; ``inf``/``nan`` as null).

    Keys: ``format``, ``world``, ``params``, ``configurations``, ``tethers`` (execution
    order), ``sensor_paths`` (eq. 5 waypoints per sensor), ``sensor_legs`` (obstacle-free
    polylines between waypoints), ``allocation_objective`` (eq. 4), ``allocation_method``,
    ``allocation_lower_bound``, ``allocation_gap`` and ``formation_cost``.
    """
    p = plan.params
    n_S = plan.sensor_paths.shape[0]
    return {
        "format": FORMAT,
        "world": world_to_dict(plan.world),
        "params": {
            "sensing_range": p.sensing_range,
            "safety_factor": p.safety_factor,
            "n_sensors": p.n_sensors,
            "spacing": p.spacing,
            "clearance": p.clearance,
            "path_method": p.path_method,
            "connectivity_search": p.connectivity_search,
            "allocation": p.allocation,
            "delta_overrides": {k: v for k, v in p.delta_overrides},
            "seed": p.seed,
        },
        "configurations": [
            {
                "index": i,
                "centroid": _xy(c.centroid),
                "theta": float(c.X_GC[2]),
                "robots": _xy(c.p_GR),
            }
            for i, c in enumerate(plan.configurations)
        ],
        "tethers": [
            {
                "configuration": h.configuration,
                "kind": h.kind,
                "connectivity_point": h.connectivity_point,
                "connectivity_position": _xy(h.p_GL),
                "nodes": _xy(h.p_GN),
                "sensors": [sensor_id(s) for s in h.sensors],
                "length": _num(h.length),
                "cost": _num(h.cost),
                "path": _xy(h.path),
            }
            for h in plan.tethers
        ],
        "sensor_paths": {sensor_id(s): _xy(plan.sensor_paths[s]) for s in range(n_S)},
        "sensor_legs": {
            sensor_id(s): [_xy(leg) for leg in plan.sensor_legs[s]] for s in range(n_S)
        },
        "allocation_objective": _num(plan.allocation_objective),
        "allocation_method": plan.allocation_method,
        "allocation_lower_bound": _num(plan.allocation_lower_bound),
        "allocation_gap": _num(plan.allocation_gap),
        "formation_cost": _num(plan.formation_cost),
    }


def _float(x: float | None) -> float:
    return float("nan") if x is None else float(x)


def plan_from_dict(data: dict[str, Any]) -> Plan:
    """Rebuild a :class:`Plan` from :func:`plan_to_dict` output (e.g. a loaded plan.json).

    Raises
    ------
    ValueError
        Not a plan of this format.
    """
    if data.get("format") != FORMAT:
        raise ValueError(f"not a {FORMAT} document (format: {data.get('format')!r})")
    world = world_from_dict(data["world"])
    pp = data["params"]
    params = PlannerParams(
        sensing_range=float(pp["sensing_range"]),
        safety_factor=float(pp["safety_factor"]),
        n_sensors=int(pp["n_sensors"]),
        clearance=float(pp["clearance"]),
        path_method=pp["path_method"],
        connectivity_search=pp["connectivity_search"],
        allocation=pp["allocation"],
        delta_overrides=tuple((k, float(v)) for k, v in pp["delta_overrides"].items()),
        seed=int(pp["seed"]),
    )
    configs = []
    for c in data["configurations"]:
        theta = float(c["theta"])
        centroid = np.asarray(c["centroid"], dtype=float)
        p_GR = np.asarray(c["robots"], dtype=float).reshape(-1, 2)
        R = np.array([[np.cos(theta), np.sin(theta)], [-np.sin(theta), np.cos(theta)]])
        configs.append(
            SwarmConfiguration(np.array([centroid[0], centroid[1], theta]), (p_GR - centroid) @ R.T)
        )
    points = {HOME_BASE_ID: world.home_base} | {lm.id: lm.p_GL for lm in world.landmarks}
    tethers = tuple(
        Tether(
            configuration=int(h["configuration"]),
            kind=h["kind"],
            connectivity_point=h["connectivity_point"],
            p_GL=np.asarray(
                h.get("connectivity_position", points[h["connectivity_point"]]), dtype=float
            ),
            path=np.asarray(h.get("path", []), dtype=float).reshape(-1, 2),
            p_GN=np.asarray(h["nodes"], dtype=float).reshape(-1, 2),
            sensors=tuple(sensor_index(s) for s in h["sensors"]),
            length=_float(h["length"]),
            cost=_float(h.get("cost")),
        )
        for h in data["tethers"]
    )
    n_S = params.n_sensors
    paths = np.array([data["sensor_paths"][sensor_id(s)] for s in range(n_S)], dtype=float).reshape(
        n_S, len(tethers) + 1, 2
    )
    legs_data = data.get("sensor_legs", {})
    legs = tuple(
        tuple(
            np.asarray(leg, dtype=float).reshape(-1, 2) for leg in legs_data.get(sensor_id(s), [])
        )
        for s in range(n_S)
    )
    return Plan(
        world=world,
        params=params,
        configurations=tuple(configs),
        tethers=tethers,
        sensor_paths=paths,
        sensor_legs=legs,
        allocation_objective=_float(data.get("allocation_objective")),
        formation_cost=_float(data.get("formation_cost")),
        allocation_method=str(data.get("allocation_method", "")),
        allocation_lower_bound=_float(data.get("allocation_lower_bound")),
    )
