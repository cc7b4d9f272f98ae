name: ood_rails_narrowing
duration: 13.0
grasps_per_hand: 5
start:
  position:
  - 0.1
  - -0.1
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.8
  grasping:
  - left
  - right
goal:
  position:
  - 0.7967
  - 0.6174
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.8
surface:
  height: 0.0
handrails:
- start:
  - -0.4011
  - -0.171
  end:
  - 1.1553
  - 1.2449
- start:
  - 0.0437
  - -0.6029
  end:
  - 1.4135
  - 0.9941
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: The rail pair narrows from 0.62 m to 0.36 m apart over its length (no
  level draws non-parallel pairs); crawl 1.0 m into the narrow end.
