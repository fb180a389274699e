# A U-shaped obstacle with thin arms (4 mm) opening away from the home base, the swarm ending
# inside it (issue 15). The tether to C4 wraps the tip of the lower arm: two bends 24 mm apart
# (the arm's 4 mm plus twice the 10 mm clearance), both within one node spacing (100 mm).
# Its shortest path is 1,078 mm (eq. 13: 11 nodes) with 4 bends; honouring every bend with the
# links keeping the clearance takes 13 nodes, and the 14 sensors suffice. (A corner rule that
# jumps to the last bend within a spacing cuts the arm's tip: "L0: node 9 is out of sight of
# its predecessor".)
#
# Every straight leg of the swarm is clear: C1 and C2 pass above the U, C3 is beyond the arms'
# tips, and C3 -> C4 enters the U through its opening.
name: u_thin_arms
description: U-shaped obstacle with 4 mm arms; the C4 tether needs 13 nodes, 14 sensors.
seed: 15
runs: 20

world:
  bounds: [-300, -400, 1100, 600]
  obstacles:
    - name: U
      vertices: [[100, -150], [720, -150], [720, -146], [104, -146], [104, 146], [720, 146],
                 [720, 150], [100, 150]]

swarm:
  n_robots: 10

path:
  configurations:
    - centroid: [0, 0]          # C_0, the start
    - centroid: [0, 300]        # C_1: above the home base
    - centroid: [850, 300]      # C_2: above the U, beyond its tips
    - centroid: [850, 0]        # C_3: in front of the opening
    - centroid: [520, 0]        # C_4: inside the U

sensors:
  n_sensors: 14

controller:
  max_error: 1.0
  max_corrections: 5

planner:
  safety_factor: 2
