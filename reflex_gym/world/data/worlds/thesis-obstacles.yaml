# Experiment C, multiple obstacles (thesis 3.6.4, Table 4.5), 8 reflectors.
# Layout: an 8 m x 6.4 m area, x -1.0 .. 7.0, y -2.0 .. 4.4, with
#   * a big box in the middle, x 2.2 .. 3.4, y 0.9 .. 2.1 (1.2 m x 1.2 m),
#   * a wooden plate (2 cm) joined to the box's +x face, x 3.4 .. 4.4 at y 1.5,
#   * a second plate to the box's left (+y), x 1.6 .. 3.0 at y 3.0.
# The robot positions of Table 4.5: (0, 0), (3.58, 0.13) and (5.13, -0.87) on the box's right
# (-y) side, (5.13, 3.05) on its left; the straight drive x = 5.13 between the last two passes
# clear of the joined plate.
reflex_world: 1
name: thesis-obstacles
description: >-
  Experiment C (thesis 3.6.4): a big box in the middle, a plate joined to it and a second plate
  to its left; 8 reflectors. The robot positions of Table 4.5 are reference poses.
start: {x_m: 0.0, y_m: 0.0, heading_deg: 0.0}
environment_area_m2: 51.2   # area inside the outer walls (what the occupied map check compares)
walls:
  - [[-1.0, -2.0], [7.0, -2.0], [7.0, 4.4], [-1.0, 4.4], [-1.0, -2.0]]
obstacles:
  - {rect: [2.2, 0.9, 3.4, 2.1]}
  - {rect: [3.4, 1.49, 4.4, 1.51]}
  - {rect: [1.6, 2.99, 3.0, 3.01]}
reflectors:   # placed by reflex_gym.reflector_placement.place_reflectors(count=8, seed=1), rounded to 1 cm
  - [2.72, -1.90]
  - [6.90, 2.18]
  - [6.90, -1.24]
  - [-0.90, 3.06]
  - [1.50, 3.01]
  - [6.90, 0.85]
  - [-0.90, 0.86]
  - [5.38, 4.30]
reference_poses:
  - {label: step 1, thesis: [0, 0, 0]}
  - {label: step 2, thesis: [-8.9, 362.8, -1.2]}
  - {label: step 3, thesis: [91.8, 508.1, 18.2]}
  - {label: step 4, thesis: [-301.1, 507.9, 90.8]}
  - {label: target 1, thesis: [-12.7, 358.4, 2.9]}
  - {label: target 2, thesis: [87.2, 512.7, 15.9]}
  - {label: target 3, thesis: [-304.7, 512.5, 88.4]}
