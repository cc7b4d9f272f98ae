name: along_rail
description: >-
  Paper Sec. V.A.2 (Figs. 5-9): grasping two parallel handrails, move the torso 0.6 m along x
  and turn it -0.25 rad in yaw.
duration: 10.0
grasps_per_hand: 4
start: {position: [0.0, 0.0], rpy: [0, 0, 0], grasping: [left, right]}
goal: {position: [0.6, 0.0], rpy: [0, 0, -0.25]}
surface: {height: 0.0}
handrails:
  - {start: [-0.4, 0.25], end: [1.4, 0.25], standoff: 0.05}
  - {start: [-0.4, -0.25], end: [1.4, -0.25], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
