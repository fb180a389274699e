# Paper Fig. 8 (Section V.A): motion with one desired swarm configuration.
# A 10-robot swarm moves from C_0 (at the home base, the origin) to C_1, about 250 mm away,
# with a different topology; the optimal tether for C_1 is three mobile sensors from the home
# base L0 (sf = 2: nodes 100 mm apart, ceil(250 / 100) = 3 nodes). Corrective closed-loop
# motion runs until n_cormax = 5; the paper averages 100 runs with different noise.
name: fig8
description: One desired configuration ~250 mm from the start; a tether of 3 sensors from L0.
seed: 8
runs: 100

world:
  bounds: [-500, -500, 500, 500]

swarm:
  n_robots: 10

path:
  configurations:
    # C_0, the start: two rows of five, 30 mm apart.
    - centroid: [0, 0]
      theta_deg: 0
      robots: [[-60, -20], [-30, -20], [0, -20], [30, -20], [60, -20],
               [-60, 20], [-30, 20], [0, 20], [30, 20], [60, 20]]
    # C_1: a ring of radius 60 mm, 250 mm from C_0.
    - centroid: [200, 150]
      theta_deg: 30
      robots: [[60.0, 0.0], [48.54, 35.27], [18.54, 57.06], [-18.54, 57.06], [-48.54, 35.27],
               [-60.0, 0.0], [-48.54, -35.27], [-18.54, -57.06], [18.54, -57.06],
               [48.54, -35.27]]

sensors:
  n_sensors: 3

controller:
  max_error: 1.0
  max_corrections: 5

planner:
  safety_factor: 2
