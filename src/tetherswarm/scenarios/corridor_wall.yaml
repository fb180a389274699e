# Re-planning around an unknown obstacle (paper III.C, IV.C): a corridor along +x from the home
# base, 800 mm wide (walls at y = +/-400 .. 500), with a wall the map does not show -- a fin
# hanging from the upper corridor wall down to y = 0 at x = 300..330.
#
# The swarm goes down the corridor below the fin (C1, C2 at y = -220), turns up behind it (C3,
# C4), and comes back below it (C5). Its robots stand within 75 mm of the centroid, so their
# straight moves pass the fin with over 100 mm to spare (the calibrated motion noise still makes
# a large turn err by tens of degrees now and then). The straight tethers from the home base L0
# to C3 and C4 pass through the fin. Planned on the map alone, the sensors move to the C3 tether;
# the fin cuts a link (or a sensor touches it), the robots report it, the controller halts, adds
# the fin to its map and re-plans C3..C5 from where the team is: the new tethers go round the
# fin's lower end (remedy (i), new tethers: C3 needs 7 nodes instead of 6, C4 still 8, and the
# eight sensors suffice). Without re-planning the swarm works on cut tethers at C3 and C4.
name: corridor_wall
description: Corridor with an unknown wall cutting the straight tethers to C3, C4 (re-planning).
seed: 7
runs: 50

world:
  bounds: [-300, -600, 1000, 600]
  obstacles:
    - {name: upper, vertices: [[100, 400], [950, 400], [950, 500], [100, 500]]}
    - {name: lower, vertices: [[100, -500], [950, -500], [950, -400], [100, -400]]}
    - {name: fin, known: false, vertices: [[300, 0], [330, 0], [330, 400], [300, 400]]}

swarm:
  n_robots: 6

path:
  configurations:
    - centroid: [0, 0]          # C_0, the start
    - centroid: [250, -220]     # C_1
    - centroid: [520, -220]     # C_2
    - centroid: [560, 180]      # C_3: behind the fin
    - centroid: [720, 200]      # C_4: behind the fin
    - centroid: [760, -120]     # C_5: below it again

sensors:
  n_sensors: 8

controller:
  max_error: 1.0
  max_corrections: 5

planner:
  safety_factor: 2
