name: ood_rails_30deg_crab
duration: 16.0
grasps_per_hand: 6
start:
  position:
  - 0.0
  - 0.3
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.2
  grasping:
  - left
  - right
goal:
  position:
  - 0.5995
  - 0.8297
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.2
surface:
  height: 0.0
handrails:
- start:
  - -0.1678
  - 0.2405
  end:
  - 1.1811
  - 1.4322
- start:
  - -0.0685
  - -0.2496
  end:
  - 1.2805
  - 0.9422
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: Both rails run at 30 deg to the start torso's heading (the generator
  turns rails by at most 0.12 rad); the torso crabs 0.8 m along them keeping its yaw.
