name: ood_common_gap_0p18m
description: >-
  Both rails are cut by a 0.18 m gap at the same place, so both hands must cross it there (level-2
  gaps are staggered between the sides, 0.10-0.20 m); crawl 1.2 m.
duration: 13.0
grasps_per_hand: 5
start: {position: [0.2, 0.1], rpy: [0.0, 0.0, -0.5], grasping: [left, right]}
goal: {position: [1.2531, -0.4753], rpy: [0.0, 0.0, -0.5]}
surface: {height: 0.0}
handrails:
  - {start: [-0.0312, 0.5112], end: [1.0746, -0.0929], standoff: 0.05}
  - {start: [1.2325, -0.1792], end: [1.9873, -0.5915], standoff: 0.05}
  - {start: [-0.2709, 0.0724], end: [0.8349, -0.5317], standoff: 0.05}
  - {start: [0.9928, -0.618], end: [1.7476, -1.0303], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
