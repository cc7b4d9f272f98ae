name: ood_narrowing_turn_0p7rad
duration: 22.0
grasps_per_hand: 8
start:
  position:
  - 1.0
  - 1.0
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
  - 2.0125
  - 1.1109
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 1.0
surface:
  height: 0.0
handrails:
- start:
  - 0.5263
  - 1.1779
  end:
  - 2.5709
  - 1.6743
- start:
  - 0.7095
  - 0.5856
  end:
  - 2.6773
  - 1.3304
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'A rail pair narrowing from 0.62 m to 0.36 m apart, crawled 1.0 m into
  the narrow end while turning 0.7 rad: two out-of-distribution traits at once.'
