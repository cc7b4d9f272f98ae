name: ood_surface_low_0p4m
duration: 16.0
grasps_per_hand: 6
start:
  position:
  - -0.1
  - 0.3
  - 0.113
  rpy:
  - 0.0
  - 0.0
  - -1.8
  grasping:
  - left
  - right
goal:
  position:
  - -0.4135
  - -0.6537
  - 0.113
  rpy:
  - 0.0
  - 0.0
  - -1.5
surface:
  height: -0.4
handrails:
- start:
  - 0.2343
  - 0.6327
  end:
  - -0.2428
  - -1.4123
- start:
  - -0.2526
  - 0.7463
  end:
  - -0.7297
  - -1.2987
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: The station surface is at -0.4 m (the generator draws -0.2 to 0.2 m);
  crawl 1.0 m and turn 0.3 rad.
