# Experiment B, room searching (thesis 3.6.3, Table 4.4), 9 reflectors.
# Layout: a 9.4 m x 5 m hall, x -1.0 .. 8.4, y -2.2 .. 2.8, split by a paper wall at x = 5.4
# into two areas; the door gap in the paper wall is y 1.1 .. 2.3 (1.2 m). The robot positions of
# Table 4.4: (0, 0) and (3.41, -1.16) in area 1, (3.75, 1.73) in front of the door,
# (7.05, 1.71) in area 2, reached straight through the door.
reflex_world: 1
name: thesis-room
description: >-
  Experiment B (thesis 3.6.3): two areas separated by a paper wall with one door gap;
  9 reflectors. The robot positions of Table 4.4 are reference poses.
start: {x_m: 0.0, y_m: 0.0, heading_deg: 0.0}
environment_area_m2: 47.0   # area inside the outer walls (what the occupied map check compares)
walls:
  - [[-1.0, -2.2], [8.4, -2.2], [8.4, 2.8], [-1.0, 2.8], [-1.0, -2.2]]
  - [[5.4, -2.2], [5.4, 1.1]]
  - [[5.4, 2.3], [5.4, 2.8]]
reflectors:   # placed by reflex_gym.reflector_placement.place_reflectors(count=9, seed=0), rounded to 1 cm
  - [4.55, 2.70]
  - [0.79, 2.70]
  - [5.30, 2.41]
  - [8.07, 2.70]
  - [8.30, 0.60]
  - [-0.90, 0.93]
  - [2.43, -2.10]
  - [5.50, -1.26]
  - [4.12, -2.10]
reference_poses:
  - {label: step 1, thesis: [0, 0, 0]}
  - {label: step 2, thesis: [119.1, 338.9, -28.4]}
  - {label: step 3, thesis: [-175.8, 370.6, 74.1]}
  - {label: step 4, thesis: [-165.3, 699.8, -7.2]}
  - {label: target 1, thesis: [116.3, 341.4, -26.7]}
  - {label: target 2, thesis: [-172.6, 374.8, 72.4]}
  - {label: target 3, thesis: [-170.7, 705.2, -5.8]}
