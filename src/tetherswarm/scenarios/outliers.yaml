# Measurement faults (paper IV.C; docs/ARCHITECTURE.md, "Noise values") on the Fig. 11 set-up: 5 % of the
# readings are outliers (30 times the nominal standard deviation: tens of mm, tens of degrees)
# and 10 % of the readings that exist are not delivered (dropout). The estimator's robust
# option (a Huber loss, linear beyond 3 standard deviations) keeps the outliers from
# corrupting the estimate; `--set controller.robust=false` shows the plain least squares.
name: outliers
description: Fig. 11 set-up with 5 % outliers and 10 % dropout; robust estimator.
seed: 11
runs: 50

world:
  bounds: [-300, -600, 2100, 600]
  landmarks:
    - {id: L1, position: [770, 335], variance_scale: 1}
    - {id: L2, position: [1440, -345], variance_scale: 1}

swarm:
  n_robots: 10

path:
  configurations:
    - centroid: [0, 0]        # C_0, the start
    - centroid: [220, 0]      # C_1
    - centroid: [440, 0]      # C_2
    - centroid: [660, 0]      # C_3
    - centroid: [880, 0]      # C_4
    - centroid: [1100, 0]     # C_5
    - centroid: [1320, 0]     # C_6
    - centroid: [1540, 0]     # C_7
    - centroid: [1760, 0]     # C_8

noise:
  sensing:
    outlier_fraction: 0.05
    outlier_scale: 30
    dropout: 0.1

sensors:
  n_sensors: 5

controller:
  max_error: 1.0
  max_corrections: 5
  robust: true

planner:
  safety_factor: 2
