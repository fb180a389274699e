# Paper Fig. 16 (Section VI.A): static versus mobile sensors along one random PTP path.
# 5 configurations with random topologies, 200-300 mm apart, generated within a bounded
# radius of the origin, no landmarks. All 100 runs follow the same path (drawn from the
# scenario seed) with different motion and sensing noise. Every centroid lies within
# bound_radius = 600 mm of the home base, so the longest tether needs ceil(600 / 100) = 6
# nodes at sf = 2: 6 mobile sensors.
name: fig16
description: One random 5-configuration path, no landmarks; static vs mobile sensors.
seed: 16
runs: 100

world:
  bounds: [-800, -800, 800, 800]

swarm:
  n_robots: 10

path:
  generator:
    kind: random
    n_configurations: 5
    step_min: 200
    step_max: 300
    bound_radius: 600

sensors:
  n_sensors: 6

controller:
  max_error: 1.0
  max_corrections: 5

planner:
  safety_factor: 2
