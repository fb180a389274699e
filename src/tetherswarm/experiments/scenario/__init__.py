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
                 prior_floor: 0.5, max_iterations: 50,
                 inchworm: {selection: optimal|alternate, anchor_fraction: 0.5,
                            anchor_count: null, max_step: 100.0, reach: 0.8, max_phases: 40,
                            max_corrections: 5, cycle: true, face_first: true}}
    planner: {safety_factor: 2.0, clearance: 10.0, path_method: visibility|rrtstar,
              connectivity_search: auto|exhaustive|tabu,
              allocation: optimal|optimal-full|stagewise|exact|ga,
              delta_overrides: {L1: 0.01, ...}, seed: int [scenario seed]}
    events: [{kind: sensor_failure | switch_failure, configuration: i (1..n_c),
              member: "S3"}]                                                   [[]]
    faults: {sensor_failure_rate: 0.0}

``robots`` is the topology ``p_CR`` in the configuration frame C (eq. 16): it must have
``swarm.n_robots`` rows and be centred on C (within 1 mm; it is re-centred exactly). Without
it, a random topology is drawn at :meth:`Scenario.setup` time. The planner's ``sensing_range``
and ``n_sensors`` come from ``noise.sensing`` and ``sensors``.
"""

from tetherswarm.experiments.scenario.build import (
    MAX_DRAWS,
    FaultEvent,
    FaultRates,
    Setup,
)
from tetherswarm.experiments.scenario.checks import CENTRING_TOLERANCE
from tetherswarm.experiments.scenario.loading import (
    MAX_FILE_BYTES,
    builtin_scenario_names,
    builtin_scenario_path,
    load_scenario,
    resolve_scenario_path,
    scenario_from_data,
    scenario_from_text,
)
from tetherswarm.experiments.scenario.messages import ScenarioFileError
from tetherswarm.experiments.scenario.schema import (
    MAX_MAGNITUDE,
    ConfigurationSpec,
    ControllerSpec,
    EventSpec,
    FaultsSpec,
    GeneratorSpec,
    LandmarkSpec,
    MotionNoiseSpec,
    NoiseSpec,
    ObstacleSpec,
    PathSpec,
    PlannerSpec,
    Scenario,
    SensingSpec,
    SensorsSpec,
    SwarmSpec,
    WorldSpec,
)

__all__ = [
    "CENTRING_TOLERANCE",
    "MAX_DRAWS",
    "MAX_FILE_BYTES",
    "MAX_MAGNITUDE",
    "ConfigurationSpec",
    "ControllerSpec",
    "EventSpec",
    "FaultEvent",
    "FaultRates",
    "FaultsSpec",
    "GeneratorSpec",
    "LandmarkSpec",
    "MotionNoiseSpec",
    "NoiseSpec",
    "ObstacleSpec",
    "PathSpec",
    "PlannerSpec",
    "Scenario",
    "ScenarioFileError",
    "SensingSpec",
    "SensorsSpec",
    "Setup",
    "SwarmSpec",
    "WorldSpec",
    "builtin_scenario_names",
    "builtin_scenario_path",
    "load_scenario",
    "resolve_scenario_path",
    "scenario_from_data",
    "scenario_from_text",
]
