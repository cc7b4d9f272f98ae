name: ood_long_crawl_1p4m
description: >-
  A straight 1.4 m crawl along a parallel pair 0.50 m apart: the generator's goal distance stops
  at 1.2 m.
duration: 16.0
grasps_per_hand: 6
start: {position: [0.3, -0.2], rpy: [0.0, 0.0, 1.1], grasping: [left, right]}
goal: {position: [0.935, 1.0477], rpy: [0.0, 0.0, 1.1]}
surface: {height: 0.0}
handrails:
  - {start: [-0.1042, -0.4431], end: [1.0298, 1.7849], standoff: 0.05}
  - {start: [0.3414, -0.6699], end: [1.4754, 1.5581], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
