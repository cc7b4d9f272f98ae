name: ood_standoff_0p05_0p13
description: >-
  The left rail stands 0.05 m off the surface, the right one 0.13 m (the generator draws 0.05-0.09
  shared, or 0.05-0.12 per rail); crawl 0.9 m.
duration: 10.0
grasps_per_hand: 4
start: {position: [0.0, 0.2], rpy: [0.0, 0.0, 0.7], grasping: [left, right]}
goal: {position: [0.6884, 0.7798], rpy: [0.0, 0.0, 0.7]}
surface: {height: 0.0}
handrails:
  - {start: [-0.467, 0.1335], end: [1.0627, 1.422], standoff: 0.05}
  - {start: [-0.1449, -0.2489], end: [1.3848, 1.0395], standoff: 0.13}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
