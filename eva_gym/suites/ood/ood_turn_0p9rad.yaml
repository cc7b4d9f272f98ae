name: ood_turn_0p9rad
duration: 19.0
grasps_per_hand: 7
start:
  position:
  - 0.4
  - 0.0
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -1.3
  grasping:
  - left
  - right
goal:
  position:
  - 0.2806
  - -0.4483
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -0.4
surface:
  height: 0.0
handrails:
- start:
  - 0.505
  - 0.4443
  end:
  - 0.9062
  - -1.0011
- start:
  - 0.081
  - 0.3266
  end:
  - 0.4823
  - -1.1188
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'Move 0.4 m along a parallel pair and turn the torso by +0.90 rad about
  the hands'' midpoint: the generator''s yaw change stops at 0.5 rad.'
