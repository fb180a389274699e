# A failed connectivity switch (paper IV.C) on the Fig. 11 set-up, with sf = 1.8: nodes
# 111 mm apart, so on the intermediate tether to L1 (formed at C2 for C3) only the first node
# is within range (200 mm) of L1 -- the second is 222 mm from it.
#
# When S2, on that first node, arrives there at the end of the tether-motion stage, it slips
# 250 mm (1.25 z_max) sideways, out of range of L1 and of every other member, and its odometry
# does not notice (event kind switch_failure, injected by the experiment layer). No member
# then measures L1: sensor correction against the stationary swarm cannot help a sensor that
# nobody sees, so the re-planner searches for L1 with S2 along an expanding spiral around L1's
# map position, brings S2 back to its node, and the swarm carries on; if the search fails, S2
# is stranded and the plan is redone without it. (The planner puts S2 on that node at sf 1.8;
# `tetherswarm plan` shows it.)
name: switch_failure
description: Fig. 11 set-up (sf 1.8); S2 slips out of range of L1 after the switch at C3.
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

sensors:
  n_sensors: 5

controller:
  max_error: 1.0
  max_corrections: 5

planner:
  safety_factor: 1.8

events:
  - {kind: switch_failure, configuration: 3, member: S2}
