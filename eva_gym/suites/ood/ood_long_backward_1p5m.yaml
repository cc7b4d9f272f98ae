name: ood_long_backward_1p5m
description: >-
  Crawl 1.5 m backwards (behind the start torso) along a parallel pair: longer than any level-2
  backwards draw (at most 1.2 m).
duration: 16.0
grasps_per_hand: 6
start: {position: [0.2, -0.3], rpy: [0.0, 0.0, 2.6], grasping: [left, right]}
goal: {position: [1.4853, -1.0733], rpy: [0.0, 0.0, 2.6]}
surface: {height: 0.0}
handrails:
  - {start: [1.6992, -1.4937], end: [-0.5287, -0.1534], standoff: 0.05}
  - {start: [1.957, -1.0652], end: [-0.2709, 0.2751], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
