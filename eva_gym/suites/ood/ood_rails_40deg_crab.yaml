name: ood_rails_40deg_crab
duration: 16.0
grasps_per_hand: 6
start:
  position:
  - 0.3
  - 0.0
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -2.4
  grasping:
  - left
  - right
goal:
  position:
  - -0.3993
  - -0.0304
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -2.4
surface:
  height: 0.0
handrails:
- start:
  - 0.7971
  - -0.3631
  end:
  - -0.9013
  - -0.437
- start:
  - 0.4594
  - 0.0056
  end:
  - -1.239
  - -0.0683
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: Both rails run at 40 deg to the start torso's heading (the generator
  turns rails by at most 0.12 rad); the torso crabs 0.7 m along them keeping its yaw.
