name: ood_common_gap_0p36m_turn_0p6rad
duration: 22.0
grasps_per_hand: 8
start:
  position:
  - 0.4
  - -0.2
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -0.4
  grasping:
  - left
  - right
goal:
  position:
  - 1.4393
  - -0.8233
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.2
surface:
  height: 0.0
handrails:
- start:
  - 0.1289
  - 0.186
  end:
  - 1.2066
  - -0.2696
- start:
  - 1.5382
  - -0.4098
  end:
  - 2.2474
  - -0.7096
- start:
  - -0.0658
  - -0.2745
  end:
  - 1.0119
  - -0.7301
- start:
  - 1.3434
  - -0.8703
  end:
  - 2.0527
  - -1.1702
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'A 0.36 m gap cutting both rails at the same place (longer than the hand''s
  0.30 m Eq. 13 box) and a 0.6 rad turn at the goal: crawl 1.2 m.'
