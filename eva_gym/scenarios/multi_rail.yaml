name: multi_rail
description: >-
  Paper Sec. V.A.3 (Figs. 10-13): move 1 m along x over five shorter handrails whose gaps are
  staggered between the sides, so that each hand must change rail and the hands alternate.
duration: 16.0
grasps_per_hand: 5
start: {position: [0.0, 0.0], rpy: [0, 0, 0], grasping: [left, right]}
goal: {position: [1.0, 0.0], rpy: [0, 0, 0]}
surface: {height: 0.0}
handrails:
  - {start: [-0.3, 0.25], end: [0.55, 0.25]}
  - {start: [0.75, 0.25], end: [1.7, 0.25]}
  - {start: [-0.3, -0.25], end: [0.40, -0.25]}
  - {start: [0.60, -0.25], end: [1.05, -0.25]}
  - {start: [1.25, -0.25], end: [1.7, -0.25]}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
