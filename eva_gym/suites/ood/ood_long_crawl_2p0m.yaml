name: ood_long_crawl_2p0m
description: >-
  A straight 2.0 m crawl along a parallel pair 0.52 m apart: the generator's goal distance stops
  at 1.2 m.
duration: 22.0
grasps_per_hand: 8
start: {position: [0.1, 0.25], rpy: [0.0, 0.0, 0.4], grasping: [left, right]}
goal: {position: [1.9421, 1.0288], rpy: [0.0, 0.0, 0.4]}
surface: {height: 0.0}
handrails:
  - {start: [-0.3697, 0.3337], end: [2.4856, 1.5409], standoff: 0.05}
  - {start: [-0.1672, -0.1452], end: [2.6881, 1.062], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
