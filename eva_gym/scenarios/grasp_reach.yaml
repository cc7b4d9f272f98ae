name: grasp_reach
description: >-
  Paper Sec. V.B (Figs. 15-18): the robot floats free, 0.10 m above its nominal height, and the
  right arm reaches a grasp pose on a rail in 12 s. Used to compare the tracking controllers.
duration: 12.0
grasps_per_hand: 1
start: {position: [0.0, 0.0, 0.60], rpy: [0, 0, 0], grasping: []}
goal: {position: [0.0, 0.0, 0.60], rpy: [0, 0, 0]}
surface: {height: 0.0}
handrails:
  - {start: [0.15, -0.32], end: [0.85, -0.32]}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
