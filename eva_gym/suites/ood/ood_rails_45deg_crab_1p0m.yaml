name: ood_rails_45deg_crab_1p0m
duration: 25.0
grasps_per_hand: 9
start:
  position:
  - 0.5
  - -0.5
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 2.0
  grasping:
  - left
  - right
goal:
  position:
  - -0.4372
  - -0.1513
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 2.0
surface:
  height: 0.0
handrails:
- start:
  - 0.6633
  - -0.523
  end:
  - -1.258
  - 0.1918
- start:
  - 1.118
  - -0.315
  end:
  - -0.8034
  - 0.3999
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: Both rails run at 45 deg to the start heading; the torso crabs 1.0 m
  along them without turning, so every grasp moves the hand 45 deg off the torso's
  axes.
