# A 1,000-robot swarm (issue 8: the paper claims its planning does not depend on swarm size
# and that swarms may have hundreds of robots).
#
# 1,000 robots, each configuration a random topology in a disc of radius 700 mm with robots
# at least 20 mm apart (about 70 neighbours within z_max = 200 mm each, so every topology is
# connected within z_max), travel 4 configurations along the x axis, 500 mm apart, past two
# landmarks and three known obstacles. The obstacles lie outside every configuration's disc
# (|y| >= 800 mm at the swarm's x), two of them between the swarm's path and a landmark, so
# the tethers to the landmarks bend around them. The tethers are exactly those of a 10-robot
# swarm on the same path: the planner sees only the configurations' poses.
# Straight-line distances [mm] from the centroids C_i = (500 i, 0):
#        C1     C2     C3     C4
#   L0   500    1000   1500   2000
#   L1   1210   982    982    1210      L1 = (1250, 950), behind block-north
#   L2   1991   1570   1210   982       L2 = (2250, -950), behind wedge-south
# With 14 sensors (sf = 2: nodes 100 mm apart) the plan is L0 for C1-C2, L1 for C3 and L2
# for C4, with intermediate tethers to L1 (formed at C2) and to L2 (formed at C3, 13 nodes).
name: large_swarm
description: 1,000 robots, 4 configurations, 2 landmarks, 3 obstacles, 14 sensors.
seed: 8
runs: 10

world:
  bounds: [-1000, -1600, 3400, 1600]
  landmarks:
    - {id: L1, position: [1250, 950], variance_scale: 1}
    - {id: L2, position: [2250, -950], variance_scale: 1}
  obstacles:
    - {name: block-north, vertices: [[1150, 800], [1350, 800], [1350, 860], [1150, 860]]}
    - {name: wedge-south, vertices: [[2150, -800], [2350, -800], [2250, -880]]}
    - {name: wall-east, vertices: [[2950, -300], [3100, -300], [3100, 300], [2950, 300]]}

swarm:
  n_robots: 1000
  topology_radius: 700
  min_spacing: 20

path:
  configurations:
    - centroid: [0, 0]        # C_0, the start
    - centroid: [500, 0]      # C_1
    - centroid: [1000, 0]     # C_2
    - centroid: [1500, 0]     # C_3
    - centroid: [2000, 0]     # C_4

sensors:
  n_sensors: 14

controller:
  max_error: 1.0
  max_corrections: 3

planner:
  safety_factor: 2
