# Experiment A, corridor searching (thesis 3.6.2, Table 4.3), 11 reflectors.
# Layout (world frame = the thesis frame converted, start at the origin facing +x):
#   * a start bay 2.4 m wide, x -1.0 .. 1.4, y -1.2 .. 3.4, opening onto
#   * the corridor, 2.2 m wide, y 3.4 .. 5.6, running 10 m along x from -1.0 to 9.0,
#   * with a side room at its far end, x 6.6 .. 9.0, y 1.4 .. 3.4, open to the corridor.
# The robot positions of Table 4.3 lie in it: (0, 0), (2.73, 4.52) in the corridor,
# (7.26, 4.32) at its end and (7.83, 2.31) in the side room.
reflex_world: 1
name: thesis-corridor
description: >-
  Experiment A (thesis 3.6.2): a start bay opening onto a 2.2 m wide, 10 m long corridor with
  a side room at the far end; 11 reflectors. The robot positions of Table 4.3 are reference poses.
start: {x_m: 0.0, y_m: 0.0, heading_deg: 0.0}
environment_area_m2: 37.84   # area inside the outer walls (what the occupied map check compares)
walls:
  - [[-1.0, -1.2], [1.4, -1.2], [1.4, 3.4], [6.6, 3.4], [6.6, 1.4], [9.0, 1.4], [9.0, 5.6],
     [-1.0, 5.6], [-1.0, -1.2]]
reflectors:   # placed by reflex_gym.reflector_placement.place_reflectors(count=11, seed=2), rounded to 1 cm
  - [1.63, 5.50]
  - [-0.90, 3.73]
  - [0.22, 5.50]
  - [7.71, 5.50]
  - [8.90, 2.25]
  - [6.75, 5.50]
  - [1.30, 0.43]
  - [4.39, 5.50]
  - [-0.90, 0.63]
  - [8.90, 3.29]
  - [3.81, 3.50]
reference_poses:
  - {label: step 1, thesis: [0, 0, 0]}
  - {label: step 2, thesis: [-458.8, 269.3, 43.8]}
  - {label: step 3, thesis: [-428.3, 724.5, -5.1]}
  - {label: step 4, thesis: [-228.6, 779.8, -62.6]}
  - {label: target 1, thesis: [-452.4, 273.2, 41.5]}
  - {label: target 2, thesis: [-431.8, 726.1, -3.2]}
  - {label: target 3, thesis: [-231.2, 783.3, -58.6]}
