name: ood_rails_converging_offset
duration: 13.0
grasps_per_hand: 5
start:
  position:
  - 0.0
  - 0.0
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.0
  grasping:
  - left
  - right
goal:
  position:
  - 0.9
  - 0.08
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.0
surface:
  height: 0.0
handrails:
- start:
  - -0.4
  - 0.25
  end:
  - 1.6
  - 0.25
- start:
  - -0.4
  - -0.37
  end:
  - 1.6
  - -0.11
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'An asymmetric non-parallel pair: the left rail is straight, the right
  one closes in from 0.62 m to 0.36 m apart, so the torso must drift left while crawling
  0.9 m.'
