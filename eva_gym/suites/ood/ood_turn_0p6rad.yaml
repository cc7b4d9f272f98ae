name: ood_turn_0p6rad
duration: 16.0
grasps_per_hand: 6
start:
  position:
  - 0.2
  - 0.3
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.3
  grasping:
  - left
  - right
goal:
  position:
  - 0.7277
  - 0.2859
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.9
surface:
  height: 0.0
handrails:
- start:
  - -0.256
  - 0.4206
  end:
  - 1.2725
  - 0.8935
- start:
  - -0.1083
  - -0.057
  end:
  - 1.4203
  - 0.4158
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'Move 0.5 m along a parallel pair and turn the torso by +0.60 rad about
  the hands'' midpoint: the generator''s yaw change stops at 0.5 rad.'
