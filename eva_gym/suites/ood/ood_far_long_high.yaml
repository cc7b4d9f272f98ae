name: ood_far_long_high
description: >-
  Three out-of-distribution traits at once: start 3.2 m from the origin, surface at +0.35 m, a 1.6
  m crawl.
duration: 19.0
grasps_per_hand: 7
start: {position: [-1.5, -2.8], rpy: [0.0, 0.0, -0.6], grasping: [left, right]}
goal: {position: [-0.1795, -3.7034], rpy: [0.0, 0.0, -0.6]}
surface: {height: 0.35}
handrails:
  - {start: [-1.689, -2.3678], end: [0.5394, -3.8923], standoff: 0.05}
  - {start: [-1.9713, -2.7805], end: [0.2571, -4.305], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
