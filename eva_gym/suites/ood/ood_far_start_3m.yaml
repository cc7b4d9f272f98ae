name: ood_far_start_3m
description: >-
  The start torso is 3.0 m from the world origin (the generator places it within 0.5 m per axis)
  facing yaw 2.7 rad; crawl 0.9 m.
duration: 10.0
grasps_per_hand: 4
start: {position: [2.4, -1.8], rpy: [0.0, 0.0, 2.7], grasping: [left, right]}
goal: {position: [1.5863, -1.4154], rpy: [0.0, 0.0, 2.7]}
surface: {height: 0.0}
handrails:
  - {start: [2.6548, -2.197], end: [0.8466, -1.3422], standoff: 0.05}
  - {start: [2.8685, -1.7449], end: [1.0603, -0.8902], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
