name: ood_rails_widening
duration: 13.0
grasps_per_hand: 5
start:
  position:
  - -0.2
  - 0.3
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -1.0
  grasping:
  - left
  - right
goal:
  position:
  - 0.4484
  - -0.7098
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -1.0
surface:
  height: 0.0
handrails:
- start:
  - -0.2647
  - 0.7338
  end:
  - 1.0874
  - -1.1313
- start:
  - -0.5676
  - 0.5393
  end:
  - 0.5657
  - -1.4663
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: The rail pair widens from 0.36 m to 0.62 m apart over its length (non-parallel);
  crawl 1.2 m towards the wide end.
