# The thesis's localization resolution experiment (thesis 3.6.1, Table 4.1).
# An obstacle-free rectangle, 10 m x 6 m. The sensor starts at the origin facing +x (the thesis's
# Y axis); the six target points of Table 4.1 are converted from the thesis frame (X right, Y
# forward, cm, heading clockwise) by x = Y/100, y = -X/100, heading = -heading_t.
reflex_world: 1
name: thesis-localization
description: >-
  Obstacle-free 10 m x 6 m area of the localization resolution experiment (thesis 3.6.1),
  with the six target points of Table 4.1 as reference poses.
start: {x_m: 0.0, y_m: 0.0, heading_deg: 0.0}
environment_area_m2: 60.0
walls:
  - [[-1.0, -1.5], [9.0, -1.5], [9.0, 4.5], [-1.0, 4.5], [-1.0, -1.5]]
reflectors:   # placed by reflex_gym.reflector_placement.place_reflectors(count=8, seed=3), rounded to 1 cm
  - [1.73, -1.40]
  - [6.91, -1.40]
  - [4.19, 4.40]
  - [1.39, 4.40]
  - [8.10, 4.40]
  - [4.21, -1.40]
  - [-0.90, 1.79]
  - [6.17, 4.40]
reference_poses:
  - {label: target 1, thesis: [0, 300, 0]}
  - {label: target 2, thesis: [-300, 300, 0]}
  - {label: target 3, thesis: [-300, 500, 90]}
  - {label: target 4, thesis: [0, 500, -90]}
  - {label: target 5, thesis: [0, 750, 45]}
  - {label: target 6, thesis: [-300, 750, 135]}
