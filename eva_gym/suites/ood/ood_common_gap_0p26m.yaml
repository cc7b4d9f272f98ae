name: ood_common_gap_0p26m
description: >-
  Both rails are cut by a 0.26 m gap at the same place, so both hands must cross it there (level-2
  gaps are staggered between the sides, 0.10-0.20 m); crawl 1.2 m.
duration: 13.0
grasps_per_hand: 5
start: {position: [0.0, -0.2], rpy: [0.0, 0.0, 1.6], grasping: [left, right]}
goal: {position: [-0.035, 0.9995], rpy: [0.0, 0.0, 1.6]}
surface: {height: 0.0}
handrails:
  - {start: [-0.2382, -0.6071], end: [-0.2738, 0.6124], standoff: 0.05}
  - {start: [-0.2814, 0.8722], end: [-0.3054, 1.6919], standoff: 0.05}
  - {start: [0.2616, -0.5925], end: [0.2259, 0.627], standoff: 0.05}
  - {start: [0.2184, 0.8868], end: [0.1944, 1.7065], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
