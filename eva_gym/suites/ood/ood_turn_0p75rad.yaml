name: ood_turn_0p75rad
duration: 19.0
grasps_per_hand: 7
start:
  position:
  - -0.1
  - -0.4
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 2.2
  grasping:
  - left
  - right
goal:
  position:
  - -0.6184
  - -0.0352
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 1.45
surface:
  height: 0.0
handrails:
- start:
  - -0.0586
  - -0.8646
  end:
  - -1.0591
  - 0.5098
- start:
  - 0.3294
  - -0.5822
  end:
  - -0.671
  - 0.7923
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'Move 0.6 m along a parallel pair and turn the torso by -0.75 rad about
  the hands'' midpoint: the generator''s yaw change stops at 0.5 rad.'
