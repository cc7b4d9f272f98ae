name: ood_goal_on_cross_rail
description: >-
  The rail pair ends 0.2 m short of the goal hands; the goal is held on a single short (0.7 m)
  rail across the heading, both hands on it: no level draws a cross rail.
duration: 13.0
grasps_per_hand: 5
start: {position: [0.0, 0.4], rpy: [0.0, 0.0, 1.2], grasping: [left, right]}
goal: {position: [0.3624, 1.332], rpy: [0.0, 0.0, 1.2]}
surface: {height: 0.0}
handrails:
  - {start: [-0.378, 0.1178], end: [0.1656, 1.5158], standoff: 0.05}
  - {start: [0.0881, -0.0634], end: [0.6316, 1.3347], standoff: 0.05}
  - {start: [0.7973, 1.4848], end: [0.1449, 1.7385], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
