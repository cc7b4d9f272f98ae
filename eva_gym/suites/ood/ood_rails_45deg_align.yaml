name: ood_rails_45deg_align
duration: 22.0
grasps_per_hand: 8
start:
  position:
  - -0.5
  - 0.2
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.9
  grasping:
  - left
  - right
goal:
  position:
  - -0.365
  - 0.882
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 1.6854
surface:
  height: 0.0
handrails:
- start:
  - -0.4465
  - 0.044
  end:
  - -0.658
  - 1.8819
- start:
  - -0.0548
  - -0.2668
  end:
  - -0.2663
  - 1.5711
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: Both rails run at 45 deg to the start torso's heading; the torso turns
  0.785 rad to align with them while moving along them (a rotated pair and a turn
  no level draws).
