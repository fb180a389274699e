"""plan_tethers end to end: H*, intermediate tethers, allocation, sensor paths, errors, JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tetherswarm.errors import InfeasibleError
from tetherswarm.planning.serialize import plan_from_dict, plan_to_dict
from tetherswarm.planning.tether_plan import plan_tethers
from tetherswarm.planning.types import PlannerParams
from tetherswarm.world import World


def _check_plan_structure(plan, initial: str = "L0", first: int = 1, available=None) -> None:
    """Invariants every plan satisfies."""
    configs = plan.configurations
    available = set(range(plan.params.n_sensors) if available is None else available)
    prev = initial
    t = 0
    for i in range(first, len(configs)):
        idx = plan.tether_indices(i)
        hs = [plan.tethers[k] for k in idx]
        final = plan.final_tether(i)
        assert hs[-1] is final
        if final.connectivity_point != prev:
            assert [h.kind for h in hs] == ["intermediate", "final"]
            assert hs[0].connectivity_point == final.connectivity_point
            assert np.allclose(hs[0].p_GN[-1], configs[i - 1].centroid)
        else:
            assert [h.kind for h in hs] == ["final"]
        assert np.allclose(final.p_GN[-1], configs[i].centroid)
        for h in hs:
            assert len(set(h.sensors)) == h.n_nodes  # one sensor per node (eq. 3)
            # Waypoint t + 1 of each allocated sensor is its node.
            assert np.allclose(plan.sensor_paths[list(h.sensors), t + 1], h.p_GN)
            riders = sorted(available - set(h.sensors))
            centroid = configs[i - 1 if h.kind == "intermediate" else i].centroid
            assert np.allclose(plan.sensor_paths[riders, t + 1], centroid)
            t += 1
        prev = final.connectivity_point
    assert t == len(plan.tethers)
    travel = [
        sum(float(np.sum(np.hypot(*np.diff(leg, axis=0).T))) for leg in legs)
        for legs in plan.sensor_legs
    ]
    assert plan.allocation_objective == pytest.approx(max(travel), rel=1e-9)
    for s, legs in enumerate(plan.sensor_legs):
        for t, leg in enumerate(legs):
            assert np.allclose(leg[0], plan.sensor_paths[s, t]) and np.allclose(
                leg[-1], plan.sensor_paths[s, t + 1]
            )
            assert plan.world.region(known_only=True).line_of_sight(leg[:-1], leg[1:]).all()


def test_switches_when_home_base_runs_out_of_sensors(
    two_landmark_world: World, straight_path
) -> None:
    configs = straight_path(8, 250.0)
    plan = plan_tethers(two_landmark_world, configs, PlannerParams(n_sensors=6))
    seq = [plan.final_tether(i).connectivity_point for i in range(1, 9)]
    assert seq[0] == "L0" and seq[-1] == "L2" and "L1" in seq
    _check_plan_structure(plan)
    # No tether needs more than the available sensors, and none is longer than necessary.
    assert max(h.n_nodes for h in plan.tethers) <= 6


def test_replanning_from_current_positions_with_a_subset(
    two_landmark_world: World, straight_path
) -> None:
    configs = straight_path(8, 250.0)
    start = np.random.default_rng(1).uniform([500, -300], [700, -100], size=(7, 2))
    plan = plan_tethers(
        two_landmark_world,
        configs,
        PlannerParams(n_sensors=7),
        sensor_start=start,
        available=[0, 2, 3, 4, 5, 6],
        first_configuration=3,
        initial_connectivity="L1",
    )
    assert plan.tethers[0].configuration == 3
    assert all(1 not in h.sensors for h in plan.tethers)
    assert np.array_equal(plan.sensor_paths[:, 0], start)
    assert np.allclose(plan.sensor_paths[1], start[1])
    _check_plan_structure(plan, initial="L1", first=3, available=[0, 2, 3, 4, 5, 6])


def test_infeasible_message_names_configuration_point_and_shortfall(straight_path) -> None:
    world = World.create((-100, -100, 1500, 100))
    configs = straight_path(4, 250.0)  # C3 at 750 mm needs 8 nodes
    with pytest.raises(InfeasibleError) as exc:
        plan_tethers(world, configs, PlannerParams(n_sensors=7))
    assert (
        str(exc.value)
        == "configuration C3: best connectivity point L0 needs 8 sensors, 7 available"
    )


def test_plan_json_round_trip_and_issue_format(two_landmark_world: World, straight_path) -> None:
    plan = plan_tethers(two_landmark_world, straight_path(8, 250.0), PlannerParams(n_sensors=6))
    d = json.loads(json.dumps(plan_to_dict(plan), allow_nan=False))
    assert set(d["world"]) >= {"home_base", "landmarks", "obstacles"}
    assert d["world"]["landmarks"][0].keys() >= {"id", "position"}
    assert d["world"]["obstacles"][0].keys() >= {"vertices", "known"}
    assert d["params"].keys() >= {"sensing_range", "safety_factor", "n_sensors"}
    assert d["configurations"][0].keys() >= {"index", "centroid", "theta", "robots"}
    h = d["tethers"][0]
    assert h.keys() >= {
        "configuration",
        "kind",
        "connectivity_point",
        "connectivity_position",
        "nodes",
        "sensors",
        "length",
    }
    assert all(s.startswith("S") for t in d["tethers"] for s in t["sensors"])
    assert sorted(d["sensor_paths"]) == sorted(f"S{k}" for k in range(1, 7))
    back = plan_from_dict(d)
    assert plan_to_dict(back) == plan_to_dict(plan)
    assert [t.sensors for t in back.tethers] == [t.sensors for t in plan.tethers]


def test_a_sensor_stuck_inside_an_obstacle_names_the_tether(
    two_landmark_world: World, straight_path
) -> None:
    start = np.zeros((7, 2))
    start[2] = [350.0, 200.0]  # inside the box
    with pytest.raises(InfeasibleError, match=r"^configuration C1: final tether to L0: "):
        plan_tethers(
            two_landmark_world,
            straight_path(8, 250.0),
            PlannerParams(n_sensors=7),
            sensor_start=start,
        )
    # Leaving that sensor out of the plan makes it feasible again.
    plan = plan_tethers(
        two_landmark_world,
        straight_path(8, 250.0),
        PlannerParams(n_sensors=7),
        sensor_start=start,
        available=[0, 1, 3, 4, 5, 6],
    )
    assert all(2 not in h.sensors for h in plan.tethers)
