"""Scenario files: packaged scenarios, exact error texts, overrides, determinism, fuzzing, CLI."""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pydantic
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tetherswarm.cli import main
from tetherswarm.control.params import ControllerParams
from tetherswarm.errors import ScenarioError
from tetherswarm.estimation.integrity import IntegrityParams
from tetherswarm.estimation.types import LocalizerParams
from tetherswarm.experiments.scenario import (
    FaultEvent,
    FaultRates,
    Scenario,
    ScenarioFileError,
    Setup,
    builtin_scenario_names,
    builtin_scenario_path,
    load_scenario,
    scenario_from_data,
    scenario_from_text,
)
from tetherswarm.geometry.se2 import transform_points
from tetherswarm.models.motion import MotionNoise
from tetherswarm.models.sensing import SensingModel
from tetherswarm.planning.types import PlannerParams

PAPER_SCENARIOS = ("default", "fig8", "fig11", "fig16", "table1")

#: A small valid scenario the malformed cases are derived from (line numbers matter).
BASE = """\
name: base
world:
  bounds: [-500, -500, 500, 500]
  landmarks:
    - {id: L1, position: [300, 0]}
  obstacles:
    - vertices: [[100, 100], [200, 100], [200, 200], [100, 200]]
path:
  configurations:
    - centroid: [0, 0]
    - centroid: [250, 0]
"""

SQUARE = "[[100, 100], [200, 100], [200, 200], [100, 200]]"


def write(tmp_path: Path, text: str, name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def errors_of(path: Path, overrides: tuple[str, ...] = ()) -> tuple[str, ...]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides)
    exc = info.value
    assert isinstance(exc, ScenarioFileError)
    assert str(exc).startswith(f"{path}: ")
    return exc.errors


# --------------------------------------------------------------------------------------------
# Packaged scenarios


def test_every_packaged_scenario_is_listed() -> None:
    assert set(PAPER_SCENARIOS) <= set(builtin_scenario_names())
    top_level = Path(__file__).resolve().parents[2] / "scenarios"  # the repo's symlink
    for name in builtin_scenario_names():
        assert builtin_scenario_path(name).is_file()
        assert (top_level / f"{name}.yaml").resolve() == builtin_scenario_path(name).resolve()


def test_unknown_builtin_name_is_a_scenario_error() -> None:
    with pytest.raises(ScenarioError, match=r"^fig99: no built-in scenario of that name"):
        builtin_scenario_path("fig99")


@pytest.mark.parametrize(
    ("name", "n_configurations", "n_sensors", "landmarks"),
    [
        ("default", 8, 5, ["L1", "L2"]),
        ("fig8", 1, 3, []),
        ("fig11", 8, 5, ["L1", "L2"]),
        ("fig16", 5, 6, []),
        ("table1", 5, 6, []),
    ],
)
def test_packaged_scenario_sets_up(
    name: str, n_configurations: int, n_sensors: int, landmarks: list[str]
) -> None:
    scenario = load_scenario(builtin_scenario_path(name))
    assert scenario.name == name
    assert scenario.n_configurations == n_configurations
    setup = scenario.setup()
    assert isinstance(setup, Setup)
    assert len(setup.configurations) == n_configurations + 1
    assert all(c.n_robots == 10 for c in setup.configurations)
    assert setup.roster.n_robots == 10 and setup.roster.n_sensors == n_sensors
    assert [lm.id for lm in setup.world.landmarks] == landmarks
    assert setup.planner.n_sensors == n_sensors
    assert setup.planner.sensing_range == setup.sensing.sensing_range == 200.0
    assert setup.planner.safety_factor == 2.0
    assert setup.controller.max_error == 1.0 and setup.controller.max_corrections == 5
    np.testing.assert_allclose(setup.configurations[0].centroid, [0.0, 0.0])
    for c in setup.configurations:
        # Each topology is centred on its frame and every desired position is in the world.
        np.testing.assert_allclose(c.p_CR.mean(axis=0), 0.0, atol=1e-9)
        xmin, ymin, xmax, ymax = setup.world.bounds
        assert np.all((c.p_GR >= [xmin, ymin]) & (c.p_GR <= [xmax, ymax]))


def test_fig8_is_one_configuration_250_mm_away_needing_three_nodes() -> None:
    setup = load_scenario(builtin_scenario_path("fig8")).setup()
    c0, c1 = setup.configurations
    distance = float(np.hypot(*(c1.centroid - c0.centroid)))
    assert 240.0 <= distance <= 260.0
    assert math.ceil(float(np.hypot(*c1.centroid)) / setup.planner.spacing) == 3
    # The two explicit topologies differ (paper: "a different-topology configuration").
    assert not np.allclose(c0.p_CR, c1.p_CR)


@pytest.mark.parametrize("name", ["fig16", "table1"])
def test_random_paths_follow_the_paper_rules(name: str) -> None:
    scenario = load_scenario(builtin_scenario_path(name))
    gen = scenario.path.generator
    assert gen is not None
    for seed in range(5):
        setup = scenario.setup(rng=np.random.default_rng(seed))
        c = np.array([cfg.centroid for cfg in setup.configurations])
        steps = np.hypot(*np.diff(c, axis=0).T)
        assert np.all((steps >= 200.0) & (steps <= 300.0))
        assert np.all(np.hypot(*c.T) <= gen.bound_radius + 1e-9)
        # Enough sensors for the longest straight tether from the home base.
        longest = np.hypot(*c.T).max()
        assert math.ceil(longest / setup.planner.spacing) <= setup.planner.n_sensors


def _feasible_sequences(setup: Setup) -> list[tuple[str, ...]]:
    """Connectivity sequences for C_1..C_nc whose every tether fits the sensors (no obstacles).

    A final tether from L to C_i needs ceil(|L - C_i| / spacing) nodes (eq. 13); a change of
    connectivity point at C_i needs an intermediate tether from C_{i-1} to the new point.
    """
    points = setup.world.connectivity_points
    spacing, n_s = setup.planner.spacing, setup.planner.n_sensors
    cs = [c.centroid for c in setup.configurations]

    def fits(point: str, i: int) -> bool:
        return math.ceil(float(np.hypot(*(points[point] - cs[i]))) / spacing) <= n_s

    feasible = []
    for seq in itertools.product(sorted(points), repeat=len(cs) - 1):
        previous = "L0"
        ok = True
        for i, point in enumerate(seq, start=1):
            if not fits(point, i) or (point != previous and not fits(point, i - 1)):
                ok = False
                break
            previous = point
        if ok:
            feasible.append(seq)
    return feasible


@pytest.mark.parametrize("name", ["fig11", "default"])
def test_fig11_landmarks_force_the_papers_connectivity_sequence(name: str) -> None:
    setup = load_scenario(builtin_scenario_path(name)).setup()
    paper = ("L0", "L0", "L1", "L1", "L1", "L2", "L2", "L2")
    # The only feasible sequence, hence the optimum whatever delta(L) is.
    assert _feasible_sequences(setup) == [paper]
    p = setup.world.connectivity_points
    c = [cfg.centroid for cfg in setup.configurations]

    def d(point: str, i: int) -> float:
        return float(np.hypot(*(p[point] - c[i])))

    # Moving directly away from the home base.
    assert all(d("L0", i + 1) > d("L0", i) for i in range(len(c) - 1))
    # Even a greedy choice agrees: the new landmark is farther than the old point at the switch.
    assert d("L1", 2) > d("L0", 2) and d("L2", 5) > d("L1", 5)


def test_default_is_the_fig11_setup() -> None:
    a = load_scenario(builtin_scenario_path("default")).model_dump()
    b = load_scenario(builtin_scenario_path("fig11")).model_dump()
    for key in ("name", "description"):
        a.pop(key), b.pop(key)
    assert a == b


def test_packaged_files_name_the_paper_figure() -> None:
    for name, figure in [
        ("fig8", "Fig. 8"),
        ("fig11", "Fig"),
        ("fig16", "Fig. 16"),
        ("table1", "Table I"),
    ]:
        header = builtin_scenario_path(name).read_text().splitlines()[0]
        assert header.startswith("# Paper ") and figure in header


# --------------------------------------------------------------------------------------------
# Mapping onto the dataclasses


def test_defaults_are_the_dataclass_defaults() -> None:
    scenario = scenario_from_text(BASE + "seed: 7\n")
    setup = scenario.setup()
    assert setup.motion.noise == MotionNoise()
    assert setup.sensing == SensingModel()
    assert setup.controller == ControllerParams()
    assert setup.planner == PlannerParams(seed=7)
    assert setup.events == () and setup.faults == FaultRates()
    assert scenario.runs == 100 and setup.seed == 7 and setup.name == "base"


def test_every_field_maps_with_units_converted() -> None:
    text = BASE + (
        "sensors: {n_sensors: 4}\n"
        "noise:\n"
        "  motion: {k_turn: 0.1, sigma_turn0_deg: 2, k_dist: 0.03, k_drift_deg_per_m: 20}\n"
        "  sensing: {sensing_range: 150, var_distance: 3, var_bearing_deg2: 4, dropout: 0.1,\n"
        "            outlier_fraction: 0.05, outlier_scale: 10}\n"
        "controller: {max_error: 2, max_corrections: 3, estimator: joint, robust: true,\n"
        "             sensor_feedback: false, max_sensor_corrections: 1, huber_threshold: 2,\n"
        "             prior_floor: 0.25, max_iterations: 9}\n"
        "planner: {safety_factor: 3, clearance: 5, path_method: rrtstar,\n"
        "          connectivity_search: tabu, allocation: ga, delta_overrides: {L1: 0.5},\n"
        "          seed: 3}\n"
        "events: [{kind: sensor_failure, configuration: 1, member: S2}]\n"
        "faults: {sensor_failure_rate: 0.25}\n"
    )
    setup = scenario_from_text(text).setup()
    assert setup.motion.noise == MotionNoise(
        k_turn=0.1, sigma_turn0=np.deg2rad(2.0), k_dist=0.03, k_drift=np.deg2rad(20.0) / 1000.0
    )
    assert setup.sensing == SensingModel(150.0, 3.0, 4.0, 0.1, 0.05, 10.0)
    assert setup.controller == ControllerParams(
        max_error=2.0,
        max_corrections=3,
        localizer=LocalizerParams(
            method="joint", robust=True, huber_threshold=2.0, prior_floor=0.25, max_iterations=9
        ),
        sensor_feedback=False,
        max_sensor_corrections=1,
    )
    assert setup.planner == PlannerParams(
        sensing_range=150.0,
        safety_factor=3.0,
        n_sensors=4,
        clearance=5.0,
        path_method="rrtstar",
        connectivity_search="tabu",
        allocation="ga",
        delta_overrides=(("L1", 0.5),),
        seed=3,
    )
    assert setup.roster.n_sensors == 4
    assert setup.events == (FaultEvent("sensor_failure", 1, "S2"),)
    assert setup.faults == FaultRates(0.25)


def test_default_drift_in_degrees_per_metre_is_the_dataclass_value() -> None:
    scenario = scenario_from_text(BASE)
    assert scenario.noise.motion.k_drift_deg_per_m == pytest.approx(
        np.rad2deg(MotionNoise().k_drift) * 1000.0
    )
    assert scenario.noise.motion.sigma_turn0_deg == pytest.approx(
        np.rad2deg(MotionNoise().sigma_turn0)
    )


def test_explicit_topology_is_eq16_in_the_configuration_frame() -> None:
    robots = [[-10.5, 0.0], [10.0, 0.0], [0.0, 20.0]]  # mean (-0.17, 6.67): off by > 1 mm
    centred = [[-10.0, -6.5], [10.5, -6.5], [0.5, 13.5]]  # mean (0.33, 0.17): re-centred
    text = BASE + "swarm: {n_robots: 3}\n"
    text = text.replace(
        "    - centroid: [250, 0]\n",
        f"    - centroid: [250, 0]\n      theta_deg: 90\n      robots: {centred}\n",
    )
    setup = scenario_from_text(text).setup()
    c1 = setup.configurations[1]
    p_CR = np.array(centred) - np.mean(centred, axis=0)
    np.testing.assert_allclose(c1.X_GC, [250.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(c1.p_CR, p_CR)
    np.testing.assert_allclose(c1.p_GR, [[250.0 - y, x] for x, y in p_CR], atol=1e-9)
    bad = text.replace(str(centred), str(robots))
    with pytest.raises(ScenarioError) as info:
        scenario_from_text(bad)
    assert info.value.errors == (  # type: ignore[attr-defined]
        "path.configurations[1].robots: the topology must be centred on the configuration "
        "frame (its mean is [-0.2, 6.7])",
    )


def test_models_are_frozen() -> None:
    scenario = scenario_from_text(BASE)
    with pytest.raises(pydantic.ValidationError):
        scenario.runs = 5  # type: ignore[misc]
    setup = scenario.setup()
    with pytest.raises(dataclasses.FrozenInstanceError):
        setup.seed = 3  # type: ignore[misc]


# --------------------------------------------------------------------------------------------
# Malformed files: the exact error text of each

MALFORMED: list[tuple[str, str, tuple[str, ...]]] = [
    (
        "negative counts",
        BASE + "swarm: {n_robots: -3}\nsensors: {n_sensors: -1}\nruns: 0\n",
        (
            "runs: must be >= 1, got 0",
            "swarm.n_robots: must be >= 1, got -3",
            "sensors.n_sensors: must be >= 0, got -1",
        ),
    ),
    (
        "unknown keys",
        BASE + "swarm: {n_robot: 3}\ncontroler: {}\nplanner: {zzz: 1}\n",
        (
            "swarm.n_robot: unknown key (did you mean 'n_robots'?)",
            "planner.zzz: unknown key (allowed: safety_factor, clearance, path_method, "
            "connectivity_search, allocation, delta_overrides, seed)",
            "controler: unknown key (did you mean 'controller'?)",
        ),
    ),
    (
        "self-intersecting polygon",
        BASE.replace(SQUARE, "[[100, 100], [200, 200], [200, 100], [100, 200]]"),
        ("world.obstacles[0].vertices: polygon is not simple (Self-intersection[150 150])",),
    ),
    (
        "landmark inside an obstacle",
        BASE.replace("[300, 0]", "[150, 150]"),
        ("world.landmarks[0]: position [150.0, 150.0] lies inside an obstacle",),
    ),
    (
        "home base inside an obstacle, landmark outside the bounds",
        BASE.replace(SQUARE, "[[-100, -100], [100, -100], [100, 100], [-100, 100]]").replace(
            "[300, 0]", "[900, 0]"
        ),
        (
            "world.obstacles[0]: home base L0 at (0, 0) lies inside an obstacle",
            "world.landmarks[0]: position [900.0, 0.0] is outside the bounds",
        ),
    ),
    (
        "NaN and inf",
        BASE + "noise: {sensing: {var_distance: .nan}, motion: {k_turn: .inf}}\n",
        (
            "noise.motion.k_turn: must be a finite number, got inf",
            "noise.sensing.var_distance: must be a finite number, got nan",
        ),
    ),
    (
        "wrong types",
        BASE + "swarm: {n_robots: ten}\ncontroller: {robust: 'yes', estimator: kalman}\n"
        "seed: 1.5\nworld2: 1\n",
        (
            "seed: expected an integer, got 1.5",
            "swarm.n_robots: expected an integer, got 'ten'",
            "controller.estimator: must be 'joint' or 'paper', got 'kalman'",
            "controller.robust: expected true or false, got 'yes' (YAML 1.1's yes/no/on/off "
            "are not booleans here: write true or false)",
            "world2: unknown key (did you mean 'world'?)",
        ),
    ),
    (
        "YAML syntax error",
        BASE + "swarm:\n  n_robots: 10\n   topology_radius: 5\n",
        ("line 14: mapping values are not allowed here",),
    ),
    (
        "wrong robot count",
        BASE.replace(
            "    - centroid: [250, 0]\n",
            "    - centroid: [250, 0]\n      robots: [[0, 0], [10, 0]]\n",
        ),
        ("path.configurations[1].robots: expected 10 rows (swarm.n_robots), got 2",),
    ),
    (
        "both configurations and generator",
        BASE + "  generator: {n_configurations: 3}\n",
        ("path: give either 'configurations' or 'generator', not both",),
    ),
    (
        "neither configurations nor generator, and no world",
        "path: {}\n",
        ("world: required key is missing", "path: needs 'configurations' or 'generator'"),
    ),
    (
        "configuration inside an obstacle and a robot outside the bounds",
        BASE.replace("    - centroid: [250, 0]\n", "    - centroid: [150, 150]\n")
        + "    - centroid: [480, 0]\n      robots: [[-30, 0], [30, 0]]\nswarm: {n_robots: 2}\n",
        (
            "path.configurations[1].centroid: [150.0, 150.0] lies inside world.obstacles[0]",
            "path.configurations[2].robots[1]: position [510.0, 0.0] in G is outside world.bounds",
        ),
    ),
    (
        "duplicate and reserved landmark ids",
        BASE.replace(
            "    - {id: L1, position: [300, 0]}\n",
            "    - {id: L1, position: [300, 0]}\n    - {id: L1, position: [-300, 0]}\n"
            "    - {id: L0, position: [0, 300]}\n",
        ),
        (
            "world.landmarks[1].id: duplicate landmark id 'L1' (also world.landmarks[0])",
            "world.landmarks[2].id: 'L0' is the home base",
        ),
    ),
    (
        "duplicate key",
        BASE + "seed: 1\nseed: 2\n",
        ("seed: duplicate key (lines 12 and 13)",),
    ),
    (
        "bad vertices and bad bounds shape",
        BASE.replace(SQUARE, "[[1, 1], [2, 2]]").replace(
            "[-500, -500, 500, 500]", "[-500, -500, 500]"
        ),
        (
            "world.bounds: expected [xmin, ymin, xmax, ymax], got 3 numbers",
            "world.obstacles[0].vertices: expected at least 3 items, got 2",
        ),
    ),
    (
        "events out of range, and a bad event beside them",
        BASE + "events:\n  - {kind: sensor_failure, configuration: 5, member: S9}\n"
        "  - {kind: crash, configuration: 0, member: R1}\n",
        (
            "events[1].kind: must be 'sensor_failure' or 'switch_failure', got 'crash'",
            "events[1].configuration: must be >= 1, got 0",
            "events[1].member: must name a sensor like 'S3', got 'R1'",
            "events[0].configuration: must be <= 1 (the last configuration), got 5",
            "events[0].member: no sensor 'S9' (sensors.n_sensors = 5)",
        ),
    ),
    (
        "generator that cannot work",
        BASE.replace(
            "  configurations:\n    - centroid: [0, 0]\n    - centroid: [250, 0]\n",
            "  generator: {n_configurations: 0, step_min: 300, step_max: 200}\n",
        ),
        ("path.generator.n_configurations: must be >= 1, got 0",),
    ),
    (
        "generator disc outside the bounds; spacing too large",
        BASE.replace(
            "  configurations:\n    - centroid: [0, 0]\n    - centroid: [250, 0]\n",
            "  generator: {bound_radius: 450}\n",
        )
        + "swarm: {min_spacing: 1000}\n",
        ("swarm.min_spacing: must be <= 2 * topology_radius (150), got 1000",),
    ),
    (
        "generator disc outside the bounds",
        BASE.replace(
            "  configurations:\n    - centroid: [0, 0]\n    - centroid: [250, 0]\n",
            "  generator: {bound_radius: 450}\n",
        ),
        (
            "path.generator.bound_radius: the disc of radius bound_radius + "
            "swarm.topology_radius (525 mm) around the origin must lie inside world.bounds",
        ),
    ),
    (
        "top level not a mapping",
        "- a\n- b\n",
        ("expected a mapping of sections at the top level, got a list",),
    ),
    ("only comments", "# nothing here\n\n", ("the file is empty",)),
    ("empty file", "", ("the file is empty",)),
    (
        "numbers YAML reads as text, and out of range",
        BASE + "swarm: {topology_radius: 1_000, min_spacing: 2.0e+12}\n",
        (
            "swarm.topology_radius: expected a number, got '1_000' (a string: write plain "
            "decimal digits, e.g. 1000, 0.5 or 1.0e+3, unquoted)",
            "swarm.min_spacing: must be <= 1000000000, got 2000000000000.0",
        ),
    ),
    (
        "nested too deeply",
        "a: " + "[" * 5000 + "]" * 5000 + "\n",
        ("the YAML is nested too deeply",),
    ),
    (
        "delta override for an unknown point",
        BASE + "planner: {delta_overrides: {L7: 0.1}}\n",
        ("planner.delta_overrides.L7: no connectivity point 'L7' (known: L0, L1)",),
    ),
]


@pytest.mark.parametrize(
    ("text", "expected"), [c[1:] for c in MALFORMED], ids=[c[0] for c in MALFORMED]
)
def test_malformed_scenario_reports_every_error_exactly(
    tmp_path: Path, text: str, expected: tuple[str, ...]
) -> None:
    assert errors_of(write(tmp_path, text)) == expected


def test_message_lists_all_errors_after_the_file_name(tmp_path: Path) -> None:
    path = write(tmp_path, BASE + "swarm: {n_robots: 0}\nsensors: {n_sensors: -1}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == (
        f"{path}: 2 errors\n"
        "  swarm.n_robots: must be >= 1, got 0\n"
        "  sensors.n_sensors: must be >= 0, got -1"
    )
    one = write(tmp_path, BASE + "swarm: {n_robots: 0}\n", "one.yaml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(one)
    assert str(info.value) == f"{one}: swarm.n_robots: must be >= 1, got 0"


def test_missing_file_and_directory(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(missing)
    assert str(info.value) == f"{missing}: no such file"
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path)
    assert str(info.value) == f"{tmp_path}: is a directory, not a scenario file"


def test_non_utf8_and_control_characters(tmp_path: Path) -> None:
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"name: \xff\xfe\n")
    assert errors_of(binary) == ("not UTF-8 text (invalid start byte at byte 6)",)
    nul = write(tmp_path, BASE + "x: \x00\n")
    assert errors_of(nul) == (
        "line 12: unacceptable character #x0000 (special characters are not allowed)",
    )


def test_random_topologies_avoid_obstacles() -> None:
    # The obstacle covers about a tenth of the 75 mm disc around C_1's centroid (250, 0).
    text = BASE.replace(SQUARE, "[[300, -200], [400, -200], [400, 200], [300, 200]]").replace(
        "[300, 0]", "[-300, 0]"
    )
    scenario = scenario_from_text(text)
    region = scenario.setup().world.region(known_only=False)
    for seed in range(10):
        setup = scenario.setup(rng=np.random.default_rng(seed))
        for c in setup.configurations:
            assert not region.contains_interior(c.p_GR).any()


def test_controller_integrity_maps_onto_integrity_params(tmp_path: Path) -> None:
    text = BASE + (
        "controller:\n"
        "  integrity: {alpha: 0.05, tests_per_run: 500, gate: 4, resolve: false,\n"
        "              lost_bound: 80, recovery_steps: 2, goal_tolerance: 25}\n"
    )
    params = scenario_from_text(text).setup().controller.integrity
    assert params == IntegrityParams(alpha=0.05, tests_per_run=500, gate=4.0, resolve=False,
                                     lost_bound=80.0, recovery_steps=2, goal_tolerance=25.0)
    assert scenario_from_text(BASE).setup().controller.integrity == IntegrityParams()
    off = scenario_from_text(BASE + "controller: {integrity: {enabled: false}}\n")
    assert off.setup().controller.integrity is None
    path = write(tmp_path, BASE, "ok.yaml")
    assert errors_of(path, ("controller.integrity.alpha=1",)) == (
        "controller.integrity.alpha: must be < 1, got 1",
    )
    assert errors_of(path, ("controller.integrity.recovery_steps=-1",)) == (
        "controller.integrity.recovery_steps: must be >= 0, got -1",
    )


# --------------------------------------------------------------------------------------------
# Overrides


def test_overrides_are_applied_before_validation() -> None:
    path = builtin_scenario_path("fig11")
    scenario = load_scenario(
        path,
        [
            "runs=7",
            "sensors.n_sensors=6",
            "controller.estimator=joint",
            "path.configurations[1].theta_deg=30",
            "noise.sensing={sensing_range: 150}",
        ],
    )
    assert scenario.runs == 7
    assert scenario.sensors.n_sensors == 6
    assert scenario.controller.estimator == "joint"
    assert scenario.path.configurations is not None
    assert scenario.path.configurations[1].theta_deg == 30.0
    assert scenario.setup().planner.sensing_range == 150.0
    # The file itself is untouched: loading it again gives the original values.
    assert load_scenario(path).runs == 100


def test_an_override_can_make_a_file_invalid(tmp_path: Path) -> None:
    path = write(tmp_path, BASE, "ok.yaml")
    assert errors_of(path, ("swarm.n_robots=0",)) == ("swarm.n_robots: must be >= 1, got 0",)


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        (
            "swarm.n_robot=3",
            "override 'swarm.n_robot=3': unknown key 'swarm.n_robot' (did you mean 'n_robots'?)",
        ),
        ("bogus.key=1", "override 'bogus.key=1': unknown key 'bogus'"),
        ("runs", "override 'runs': expected KEY=VALUE"),
        ("a..b=1", "override 'a..b=1': 'a..b' is not a key path like 'a.b' or 'a.b[2].c'"),
        ("runs.x=1", "override 'runs.x=1': unknown key 'runs.x'"),
        (
            "path.configurations[5].theta_deg=1",
            "override 'path.configurations[5].theta_deg=1': 'path.configurations[5]' is not in "
            "the file (2 items)",
        ),
        (
            "runs=[1",
            "override 'runs=[1': the value is not valid YAML (expected ',' or ']', but got "
            "'<stream end>')",
        ),
    ],
)
def test_bad_override_is_an_error_naming_it(tmp_path: Path, override: str, expected: str) -> None:
    assert errors_of(write(tmp_path, BASE, "ok.yaml"), (override,)) == (expected,)


# --------------------------------------------------------------------------------------------
# Determinism


@pytest.mark.parametrize("name", ["fig11", "table1"])
def test_same_seed_same_configurations_different_seed_different(name: str) -> None:
    path = builtin_scenario_path(name)

    def poses(scenario: Scenario, **kw: Any) -> np.ndarray:
        return np.array([c.p_GR for c in scenario.setup(**kw).configurations])

    a = load_scenario(path)
    np.testing.assert_array_equal(poses(a), poses(load_scenario(path)))
    seeded = load_scenario(path, ["seed=5"])
    assert not np.allclose(poses(a), poses(seeded))
    # The default generator is seeded from the scenario seed.
    np.testing.assert_array_equal(poses(seeded), poses(a, rng=np.random.default_rng(5)))
    np.testing.assert_array_equal(
        poses(a, rng=np.random.default_rng(9)), poses(a, rng=np.random.default_rng(9))
    )


def test_explicit_topologies_do_not_depend_on_the_rng() -> None:
    scenario = load_scenario(builtin_scenario_path("fig8"))
    a = scenario.setup(rng=np.random.default_rng(1)).configurations
    b = scenario.setup(rng=np.random.default_rng(2)).configurations
    for ca, cb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ca.p_GR, cb.p_GR)
        np.testing.assert_allclose(ca.p_GR, transform_points(ca.X_GC, ca.p_CR))


# --------------------------------------------------------------------------------------------
# Fuzzing: only ScenarioError, never another exception

YAML_CHARS = st.sampled_from([*"abnrs019.-: \n\t[]{},#&*!|>'\"%@`~?=_L", "\n  ", ": ", "- "])
FRAGMENTS = st.sampled_from(
    [
        "world:",
        "  bounds: [-500, -500, 500, 500]",
        "path:",
        "  configurations:",
        "    - centroid: [0, 0]",
        "    - centroid: [250, 0]",
        "  generator: {n_configurations: 3}",
        "swarm: {n_robots: 2}",
        "events: [{kind: sensor_failure, configuration: 1, member: S1}]",
        "  landmarks: [{id: L1, position: [1, 1]}]",
        "  obstacles: [{vertices: [[1, 1], [2, 1], [2, 2]]}]",
        "a: &x [*x]",
        "b: !!python/object:os.system 1",
        "seed: 2020-13-45",
        "c: 1" + "0" * 5000,
        "- ",
        "  ",
        "{",
        "\t",
    ]
)


def _load_text(text: str) -> None:
    try:
        scenario = scenario_from_text(text, source="fuzz.yaml")
    except ScenarioError:
        return
    _set_up_if_small(scenario)


def _set_up_if_small(scenario: Scenario) -> None:
    if scenario.swarm.n_robots <= 12 and scenario.n_configurations <= 12:
        try:
            scenario.setup(rng=np.random.default_rng(0))
        except ScenarioError:
            pass


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.one_of(YAML_CHARS, FRAGMENTS), max_size=40).map("".join))
def test_fuzz_random_yaml_text(text: str) -> None:
    _load_text(text)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(FRAGMENTS, max_size=12).map("\n".join))
def test_fuzz_yaml_fragments(text: str) -> None:
    _load_text(text)


SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["L1", "S1", "paper", "random", "sensor_failure", "1e3", ".nan"]),
)
STRUCTURES = st.recursive(
    SCALARS,
    lambda children: st.one_of(
        st.lists(children, max_size=5),
        st.dictionaries(
            st.one_of(
                st.sampled_from(["world", "bounds", "path", "n_robots", "id"]), st.text(max_size=6)
            ),
            children,
            max_size=5,
        ),
    ),
    max_leaves=30,
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(STRUCTURES)
def test_fuzz_random_structures(data: Any) -> None:
    _load_text(yaml.safe_dump(data))
    if isinstance(data, dict):
        try:
            scenario = scenario_from_data(data)
        except ScenarioError:
            return
        _set_up_if_small(scenario)


FIG11 = yaml.safe_load(builtin_scenario_path("fig11").read_text())


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(node, list):
        for k, v in enumerate(node):
            out.extend(_paths(v, (*prefix, k)))
    return out


FIG11_PATHS = [p for p in _paths(FIG11) if p]


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(FIG11_PATHS), STRUCTURES), min_size=1, max_size=3))
def test_fuzz_mutated_valid_scenario(mutations: list[tuple[tuple[Any, ...], Any]]) -> None:
    data = yaml.safe_load(yaml.safe_dump(FIG11))
    for path, value in mutations:
        node = data
        try:
            for part in path[:-1]:
                node = node[part]
            node[path[-1]] = value
        except (KeyError, IndexError, TypeError):
            continue
    try:
        scenario = scenario_from_data(data, source="mutant")
    except ScenarioError as exc:
        assert str(exc).startswith("mutant: ")
        return
    _set_up_if_small(scenario)


# --------------------------------------------------------------------------------------------
# CLI


def test_cli_validate_valid_files(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["validate", str(builtin_scenario_path("fig11")), "fig8"])
    out = capsys.readouterr()
    assert code == 0
    assert "fig11" in out.out and "fig8" in out.out
    assert "L1 (770, 335)" in out.out
    assert "9 configurations C_0..C_8" in out.out
    assert out.err == ""


def test_cli_validate_invalid_file_exits_2_with_every_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = write(tmp_path, BASE + "swarm: {n_robots: 0}\nsensors: {n_sensors: -1}\n")
    code = main(["validate", str(builtin_scenario_path("fig8")), str(bad)])
    out = capsys.readouterr()
    assert code == 2
    assert "fig8" in out.out
    assert f"error: {bad}: 2 errors\n" in out.err
    assert "  swarm.n_robots: must be >= 1, got 0\n" in out.err
    assert "  sensors.n_sensors: must be >= 0, got -1\n" in out.err
    assert "Traceback" not in out.err


def test_cli_validate_missing_file_and_syntax_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = write(tmp_path, "world: [1, 2\n")
    code = main(["validate", str(tmp_path / "missing.yaml"), str(broken)])
    err = capsys.readouterr().err
    assert code == 2
    assert f"error: {tmp_path / 'missing.yaml'}: no such file\n" in err
    assert f"error: {broken}: line 2: expected ',' or ']', but got '<stream end>'\n" in err


def test_cli_validate_set_overlays(capsys: pytest.CaptureFixture[str]) -> None:
    path = str(builtin_scenario_path("fig11"))
    assert main(["validate", path, "--set", "runs=3", "--set", "sensors.n_sensors=7"]) == 0
    out = capsys.readouterr().out
    assert "11 / 3" in out and "7 mobile" in out
    assert main(["validate", path, "--set", "sensors.count=7"]) == 2
    err = capsys.readouterr().err
    assert "override 'sensors.count=7': unknown key 'sensors.count'" in err


def test_cli_validate_without_files_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate"]) == 2
    assert "Missing argument" in capsys.readouterr().err
