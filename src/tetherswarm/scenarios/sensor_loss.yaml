# Lost sensors (paper III.C, IV.C) on the Fig. 11 set-up (8 configurations away from the home
# base, 2 landmarks, nodes 100 mm apart at sf = 2) with one sensor more than the paper's five
# (the plan brings the sixth in at the switch to L2).
#
# S3 stops responding while the swarm serves C4 (the controller learns of it only when S3
# does not respond to a command), and every live sensor fails with probability 1 % in every
# configuration (drawn from the trial's own stream). With five sensors left the re-planner
# forms new tethers for C4..C8 (remedy (i)); after a second loss the 5-node tethers of C5 and
# C8 no longer fit, and it re-spaces the remaining four along the tethers (remedy (iii): a
# smaller safety factor, wider spacing). The planner switches connectivity points wherever that
# is what makes the plan feasible; with three sensors left nothing is (the switch from L1 to
# L2 needs four nodes even at sf 1.25) and the run ends with a clear message.
name: sensor_loss
description: Fig. 11 set-up, 6 sensors; S3 fails at C4, and 1 % per sensor and configuration.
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
  n_sensors: 6

controller:
  max_error: 1.0
  max_corrections: 5

planner:
  safety_factor: 2

events:
  - {kind: sensor_failure, configuration: 4, member: S3}

faults:
  sensor_failure_rate: 0.01
