# The built-in default scenario of `tetherswarm demo`: the Fig. 11 set-up below.
#
# Paper Figs. 9-11 (Section V.B): a PTP path of 8 configurations moving directly away from
# the home base, with 2 landmarks and 5 mobile sensors (sf = 2: nodes 100 mm apart, so a
# tether holds at most 5 nodes, i.e. is at most 500 mm long).
#
# The landmarks are placed so that the paper's connectivity sequence -- L0 for C1-C2, L1 for
# C3-C5, L2 for C6-C8, with two intermediate tethers (to L1 formed at C2, to L2 formed at C5)
# -- is the only feasible one, hence the optimum for any delta(L). Distances [mm] from the
# centroids C_i = (220 i, 0):
#        C1     C2     C3     C4     C5     C6     C7     C8
#   L0   220    440    660    880    1100   1320   1540   1760
#   L1   644.0  470.2  352.6  352.6  470.2  644.0  839.7  1045.1
#   L2   1267.8 1057.8 852.9  657.7  484.4  365.3  359.2  470.6
# L1 is reachable from C2 but not from C1, so the switch to L1 cannot happen before C3 (its
# intermediate tether at C1 would need 7 nodes); L2 is reachable from C5 but not from C4, so
# the switch to L2 cannot happen before C6. L1 is also farther from C2 than L0 is, and L2
# farther from C5 than L1 is, so even a greedy choice agrees.
name: default
description: The demo -- the Fig. 11 set-up (8 configurations, 2 landmarks, 5 sensors).
seed: 11
runs: 100

world:
  bounds: [-300, -600, 2100, 600]
  landmarks:
    - {id: L1, position: [770, 335], variance_scale: 1}
    - {id: L2, position: [1440, -345], variance_scale: 1}

swarm:
  n_robots: 10          # each configuration gets a random topology (paper: "randomly changed")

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
  safety_factor: 2
