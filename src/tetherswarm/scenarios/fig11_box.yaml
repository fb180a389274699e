# A Fig. 11-like path (issue 15) with a known box of 150 mm standing on the straight line
# between two consecutive configurations, C3 and C4. The swarm's straight legs from C3 to C4
# run into the box; routed moves go around it. The configurations are those of fig11 with C4
# and beyond moved 120 mm on (seven configurations), so that the box (x 755-905 mm) stays
# 20 mm clear of the discs of C3 (x <= 735) and C4 (x >= 925) that the random topologies fill.
# L1 is fig11's; L2 is placed so that C4..C7 reach it with 5 sensors.
name: fig11_box
description: Fig. 11-like path, 7 configurations, 2 landmarks, 5 sensors, a 150 mm box between C3 and C4.
seed: 11
runs: 20

world:
  bounds: [-300, -600, 2100, 600]
  landmarks:
    - {id: L1, position: [770, 335], variance_scale: 1}
    - {id: L2, position: [1350, -300], variance_scale: 1}
  obstacles:
    - {name: box, vertices: [[755, -75], [905, -75], [905, 75], [755, 75]]}

swarm:
  n_robots: 10

path:
  configurations:
    - centroid: [0, 0]        # C_0, the start
    - centroid: [220, 0]      # C_1
    - centroid: [440, 0]      # C_2
    - centroid: [660, 0]      # C_3
    - centroid: [1000, 0]     # C_4: the box stands between C_3 and C_4
    - centroid: [1220, 0]     # C_5
    - centroid: [1440, 0]     # C_6
    - centroid: [1660, 0]     # C_7

sensors:
  n_sensors: 5

controller:
  max_error: 1.0
  max_corrections: 5

planner:
  safety_factor: 2
