name: ood_far_start_unwrapped_yaw
duration: 16.0
grasps_per_hand: 6
start:
  position:
  - -2.6
  - 1.5
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 5.5
  grasping:
  - left
  - right
goal:
  position:
  - -2.0956
  - 0.8727
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 5.8
surface:
  height: 0.0
handrails:
- start:
  - -2.7071
  - 1.9594
  end:
  - -1.3606
  - 0.6189
- start:
  - -3.0599
  - 1.605
  end:
  - -1.7134
  - 0.2645
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: The start is 3.0 m from the origin (-2.6, 1.5) with the yaw written unwrapped
  as 5.5 rad (outside [-pi, pi], the generator's range); crawl 0.8 m and turn to 5.8
  rad.
