"""Plans and runs for robots: waypoint CSVs and ROS 2 bags, read back with the same library."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from tetherswarm.cli import main
from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.export.ros import poses_xy_yaw, read_bag, write_run_bag
from tetherswarm.geometry.se2 import wrap_angle


@pytest.fixture(scope="module")
def plan_json(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("plan") / "plan.json"
    assert main(["plan", "fig11", "--out", str(path)]) == 0
    return path


def _sensor_polyline(doc: dict, sid: str) -> list[list[float]]:
    """Waypoints of plan.json joined by the interior vertices of their legs."""
    waypoints, legs = doc["sensor_paths"][sid], doc["sensor_legs"][sid]
    points = [waypoints[0]]
    for t in range(1, len(waypoints)):
        points += legs[t - 1][1:-1] if len(legs[t - 1]) > 2 else []
        points.append(waypoints[t])
    return points


def test_the_bag_holds_every_members_path_and_every_tether_of_plan_json(plan_json, tmp_path):
    doc = json.loads(plan_json.read_text())
    bag = tmp_path / "bag"
    assert main(["export-plan", str(plan_json), "--bag", str(bag)]) == 0
    messages = read_bag(bag)
    paths = {t: msg for t, _, msg in messages if t.endswith("/path")}
    n_R = len(doc["configurations"][0]["robots"])
    expected = {
        **{f"/tetherswarm/R{r + 1}/path": [c["robots"][r] for c in doc["configurations"]]
           for r in range(n_R)},
        **{f"/tetherswarm/{s}/path": _sensor_polyline(doc, s) for s in doc["sensor_paths"]},
    }  # fmt: skip
    assert set(paths) == set(expected) and len(paths) == n_R + len(doc["sensor_paths"])
    for topic, points in expected.items():
        got = poses_xy_yaw(paths[topic].poses)[:, :2]
        assert np.array_equal(got, np.array(points) * 1e-3), topic
        assert paths[topic].header.frame_id == "map"
    tethers = [msg for t, _, msg in messages if t == "/tetherswarm/tether_nodes"]
    assert len(tethers) == len(doc["tethers"])
    for msg, h in zip(tethers, doc["tethers"], strict=True):
        assert np.array_equal(poses_xy_yaw(msg.poses)[:, :2], np.array(h["nodes"]) * 1e-3)


@pytest.mark.parametrize("unit", ["m", "mm"])
def test_waypoint_csvs_are_the_plans_paths_in_the_unit_asked(plan_json, tmp_path, unit):
    doc = json.loads(plan_json.read_text())
    out = tmp_path / "csv"
    assert main(["export-plan", str(plan_json), "--csv", str(out), "--unit", unit]) == 0
    scale = 1e-3 if unit == "m" else 1.0
    with (out / "S2.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["seq", "step", "waypoint", f"x_{unit}", f"y_{unit}"]
    xy = [[float(r[f"x_{unit}"]), float(r[f"y_{unit}"])] for r in rows]
    assert xy == [[x * scale, y * scale] for x, y in _sensor_polyline(doc, "S2")]
    marked = [p for p, r in zip(xy, rows, strict=True) if r["waypoint"] == "1"]
    assert marked == [[x * scale, y * scale] for x, y in doc["sensor_paths"]["S2"]]
    with (out / "R3.csv").open() as f:
        robot = [[float(r[f"x_{unit}"]), float(r[f"y_{unit}"])] for r in csv.DictReader(f)]
    assert robot == [[c["robots"][2][0] * scale, c["robots"][2][1] * scale]
                     for c in doc["configurations"]]  # fmt: skip


def test_a_run_bag_holds_the_true_poses_of_every_frame_and_the_estimates(tmp_path):
    from tetherswarm.experiments.result_files import write_result
    from tetherswarm.experiments.single_run import run_scenario

    result = run_scenario(load_scenario(builtin_scenario_path("fig8")).setup(), seed=2,
                          record_frames=True)  # fmt: skip
    write_result(result, tmp_path / "result.json")
    assert main(["export-run", str(tmp_path / "result.json"), "--bag", str(tmp_path / "b")]) == 0
    messages = read_bag(tmp_path / "b")
    assert [(t, m) for t, _, m in read_bag(write_run_bag(result, tmp_path / "direct"))] == [
        (t, m) for t, _, m in messages
    ]
    true = [msg for t, _, msg in messages if t == "/tetherswarm/true/poses"]
    assert len(true) == len(result.frames) > 5
    for msg, (_, _, X) in zip(true, result.frames, strict=True):
        got = poses_xy_yaw(msg.poses)
        assert np.array_equal(got[:, :2], X[:, :2] * 1e-3)
        assert np.allclose(wrap_angle(got[:, 2] - X[:, 2]), 0.0, atol=1e-12)
    est = [msg for t, _, msg in messages if t == "/tetherswarm/estimate/robots"]
    assert len(est) == len(result.estimates) > 0
    for msg, (_, _, _, X) in zip(est, result.estimates, strict=True):
        assert np.array_equal(poses_xy_yaw(msg.poses)[:, :2], X[:, :2] * 1e-3)


def test_export_plan_needs_an_output_and_never_overwrites_a_bag(plan_json, tmp_path, capsys):
    assert main(["export-plan", str(plan_json)]) == 2
    assert "pass --csv DIR and/or --bag DIR" in capsys.readouterr().err
    (tmp_path / "bag").mkdir()
    assert main(["export-plan", str(plan_json), "--bag", str(tmp_path / "bag")]) == 2
    assert "never overwritten" in capsys.readouterr().err
