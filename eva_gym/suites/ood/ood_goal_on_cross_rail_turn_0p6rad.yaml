name: ood_goal_on_cross_rail_turn_0p6rad
description: >-
  The rail pair ends short of the goal; the goal, turned 0.6 rad, is held with both hands on one
  short (0.8 m) rail lying across the heading at 0.3 rad from square.
duration: 16.0
grasps_per_hand: 6
start: {position: [0.0, -0.3], rpy: [0.0, 0.0, 0.0], grasping: [left, right]}
goal: {position: [1.0, -0.3], rpy: [0.0, 0.0, 0.6]}
surface: {height: 0.0}
handrails:
  - {start: [-0.4, -0.05], end: [1.05, -0.05], standoff: 0.05}
  - {start: [-0.4, -0.55], end: [1.05, -0.55], standoff: 0.05}
  - {start: [1.3658, -0.5127], end: [1.1294, 0.2515], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
