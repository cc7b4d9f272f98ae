name: ood_long_crawl_1p7m
description: >-
  A straight 1.7 m crawl along a parallel pair 0.48 m apart: the generator's goal distance stops
  at 1.2 m.
duration: 19.0
grasps_per_hand: 7
start: {position: [-0.35, 0.4, 0.503], rpy: [0.0, 0.0, -2.0], grasping: [left, right]}
goal: {position: [-1.0574, -1.1458, 0.503], rpy: [0.0, 0.0, -2.0]}
surface: {height: 0.0}
handrails:
  - {start: [0.0347, 0.6638], end: [-1.1305, -1.8822], standoff: 0.05}
  - {start: [-0.4018, 0.8636], end: [-1.567, -1.6824], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
