# Bounded error along a long path (issue 5): ten configurations, 200 mm apart, moving straight
# away from the home base; beside each configuration, alternately left and right of the path,
# a pair of landmarks 80 mm apart, so that every configuration sees the same geometry.
#
# Why pairs: a range-bearing reading of one landmark fixes a member's position only up to a
# rotation about that landmark (its own heading is unknown), so a tether hanging from a
# single landmark inherits the team's accumulated heading error. A second landmark in view of
# the same node fixes the rotation too, so the swarm's localization error -- and with it the
# corrected motion error -- stays bounded however far the swarm travels. The open-loop
# baseline on the same path accumulates error with every configuration.
name: long_path
description: 10 configurations straight away from home base, a landmark pair beside each.
seed: 5
runs: 50

world:
  bounds: [-400, -600, 2500, 600]
  landmarks:
    - {id: L1, position: [200, 120]}
    - {id: L2, position: [280, 120]}
    - {id: L3, position: [400, -120]}
    - {id: L4, position: [480, -120]}
    - {id: L5, position: [600, 120]}
    - {id: L6, position: [680, 120]}
    - {id: L7, position: [800, -120]}
    - {id: L8, position: [880, -120]}
    - {id: L9, position: [1000, 120]}
    - {id: L10, position: [1080, 120]}
    - {id: L11, position: [1200, -120]}
    - {id: L12, position: [1280, -120]}
    - {id: L13, position: [1400, 120]}
    - {id: L14, position: [1480, 120]}
    - {id: L15, position: [1600, -120]}
    - {id: L16, position: [1680, -120]}
    - {id: L17, position: [1800, 120]}
    - {id: L18, position: [1880, 120]}
    - {id: L19, position: [2000, -120]}
    - {id: L20, position: [2080, -120]}

swarm:
  n_robots: 6

# One topology throughout (a hexagon of radius 60 mm) whose heading changes by 15 deg per
# configuration: every robot moves 200-230 mm per configuration. (With random topologies some
# robots move ~350 mm; at the calibrated noise such a move now and then ends out of range of
# the whole team, a lost robot that only a search could recover -- not what this path tests.)
path:
  configurations:
    - {centroid: [0, 0], theta_deg: 0, robots: &hex [[60, 0], [30, 52], [-30, 52], [-60, 0], [-30, -52], [30, -52]]}
    - {centroid: [200, 0], theta_deg: 15, robots: *hex}
    - {centroid: [400, 0], theta_deg: 0, robots: *hex}
    - {centroid: [600, 0], theta_deg: -15, robots: *hex}
    - {centroid: [800, 0], theta_deg: 0, robots: *hex}
    - {centroid: [1000, 0], theta_deg: 15, robots: *hex}
    - {centroid: [1200, 0], theta_deg: 0, robots: *hex}
    - {centroid: [1400, 0], theta_deg: -15, robots: *hex}
    - {centroid: [1600, 0], theta_deg: 0, robots: *hex}
    - {centroid: [1800, 0], theta_deg: 15, robots: *hex}
    - {centroid: [2000, 0], theta_deg: 0, robots: *hex}

sensors:
  n_sensors: 5

controller:
  max_error: 1.0
  max_corrections: 5

planner:
  safety_factor: 2
