# Paper Table I (Section VI.B): tether-based closed loop versus open loop over 500 random
# PTP paths of 5 configurations (random topologies, steps of 200-300 mm, within a bounded
# radius of the origin, no landmarks, 10 robots); each run draws its own path. Every centroid
# lies within bound_radius = 600 mm of the home base, so the longest tether needs
# ceil(600 / 100) = 6 nodes at sf = 2: 6 mobile sensors.
name: table1
description: 500 random 5-configuration paths, no landmarks; closed loop vs open loop.
seed: 1
runs: 500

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
